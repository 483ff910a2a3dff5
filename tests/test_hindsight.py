"""Hindsight optimization with the real Fast Downward.

Teaser, by hand (layout in ``tests/test_bounds.py``): hindsight scores an action by the mean
optimal plan length after it, as if the world were then revealed. In the kitchen, with f the
fraction of sampled worlds that have the cup on the ktable,

    to the ktable:    -1 - (4 f + 24 (1 - f))      (4 = sense, grab, move, put; 24 via the desk)
    to corridor1:     -1 - (6 f + 22 (1 - f)),

so it turns to the ktable only if f > 1/2, and the same comparison holds at every corridor
cell on the way to the desk (back towards the ktable: 2 cheaper there, 2 dearer at the desk).
With the exact posterior (f = 0.2) it goes to the desk first: 0.8 * 25 + 0.2 * 28 = 25.6
expected steps, 1.8 more than the optimum 23.8 (ktable first). With 200 samples f > 1/2 has
probability about 1e-20 at each step, so the run is exactly that. With the default 8 samples
a draw of f >= 1/2 (about 6% per step) can send it back a step, so only the bounds hold:
between the optimum 23.8 and the 25.6 plus detours.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import play

from portal_service import scenarios
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_every_world
from portal_service.solvers.base import Budget, Context
from portal_service.solvers.hindsight import Hindsight, HindsightSettings

STEP_LIMIT = 200


def run(problem, sim, planner, world, seed, settings=HindsightSettings()):
    solver = Hindsight(settings, Context(problem, sim, planner, np.random.default_rng(seed)),
                       Budget(iterations=1))
    return play(solver, problem, sim, world, STEP_LIMIT)


@pytest.fixture(scope="module")
def teaser():
    problem = scenarios.load("teaser")
    return problem, Simulator(problem), FastDownward(problem, "optimal")


def expected_steps(problem, sim, planner, seed, settings):
    total = 0.0
    for w in range(problem.n_worlds):
        done, actions, _infos = run(problem, sim, planner, w, seed + w, settings)
        assert done
        total += problem.world_probability(w) * len(actions)
    return total


def test_teaser_exact_expectation_goes_to_the_desk_first(teaser):
    problem, sim, planner = teaser
    settings = HindsightSettings(samples=200)
    assert expected_steps(problem, sim, planner, 0, settings) == pytest.approx(25.6)
    _done, actions, _infos = run(problem, sim, planner, 0, 0, settings)
    names = [problem.task.actions[a].name for a in actions]
    assert names[:3] == ["(move start hall)", "(move hall kitchen)", "(move kitchen corridor1)"]


def test_teaser_default_samples_within_bounds(teaser):
    problem, sim, planner = teaser
    for seed in range(3):
        value = expected_steps(problem, sim, planner, 10 * seed, HindsightSettings())
        assert 23.8 - 1e-9 <= value <= 25.6 + 10


def test_same_seed_same_actions(teaser):
    problem, sim, planner = teaser
    first = run(problem, sim, planner, 1, 7)[1]
    assert run(problem, sim, planner, 1, 7)[1] == first


def test_info_reports_planner_work(teaser):
    problem, sim, _planner = teaser
    _done, _actions, infos = run(problem, sim, FastDownward(problem, "optimal"), 1, 3)
    assert infos[0]["planner_calls"] > 0
    assert sum(i["cache_hits"] for i in infos) > 0
    assert {"samples", "q", "planner_calls", "cache_hits", "seconds"} <= set(infos[0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_state_space_distances_give_the_planners_actions(teaser, seed):
    """Same d*, same pruning of the maximal actions, same ties: the same run to the action, in
    every world, with no Fast Downward search once the teaser's state space is enumerated."""
    problem, sim, planner = teaser
    by_space = HindsightSettings(distances="state-space")
    for w in range(problem.n_worlds):
        _done, planned, _infos = run(problem, sim, planner, w, seed)
        _done, enumerated, infos = run(problem, sim, planner, w, seed, by_space)
        assert enumerated == planned
        assert sum(i["planner_calls"] for i in infos) == 0


def test_state_space_distances_on_elevator_need_no_planner():
    problem = scenarios.load("elevator", 2, "high", 0)
    sim = Simulator(problem)
    done, actions, infos = run(problem, sim, None, 3, 0, HindsightSettings(samples=4, distances="state-space"))
    assert done and len(actions) < STEP_LIMIT
    assert sum(i["planner_calls"] for i in infos) == 0


def test_satisficing_context_planner_is_replaced(teaser):
    problem, sim, _planner = teaser
    solver = Hindsight(HindsightSettings(), Context(problem, sim, FastDownward(problem, "satisficing"),
                                                    np.random.default_rng(0)), Budget(seconds=1.0))
    assert solver.dist.planners[0].config == "optimal"


@pytest.mark.parametrize("name", ["office", "elevator"])
def test_reaches_the_goal_in_every_world_two_locations(name):
    """One solver seed in every world, by the every-world runner: each world's run is the one
    run_episode makes, the decisions shared while the worlds' histories are."""
    problem = scenarios.load(name, 2, "low", 0)
    runs = run_every_world(problem, "hindsight", Budget(iterations=1), 0, max_steps=STEP_LIMIT,
                           settings=HindsightSettings(), planner=FastDownward(problem, "optimal"))
    assert [r.world for r in runs] == list(range(problem.n_worlds))
    for r in runs:
        assert r.reached_goal, f"world {r.world}: no goal in {STEP_LIMIT} steps"


@pytest.mark.slow
@pytest.mark.parametrize("name, variance", [
    ("office", "low"), ("office", "high"), ("elevator", "low"),
    # Hindsight gives information no value (it plans as if told the world after one step). With
    # the worlds split between the floors, moving up, moving down and sensing in the elevator
    # all leave the mean distance unchanged; the tie is broken at random and, resampled each
    # step, the robot random-walks in the shaft (world 14: no goal in 200 steps).
    pytest.param("elevator", "high", marks=pytest.mark.xfail(
        reason="hindsight dithers when the posterior is split between floors", strict=False)),
])
def test_reaches_the_goal_in_sampled_worlds_four_locations(name, variance):
    problem = scenarios.load(name, 4, variance, 0)
    sim, planner = Simulator(problem), FastDownward(problem, "optimal")
    rng = np.random.default_rng(0)
    for w in sorted({problem.sample_world(rng) for _ in range(6)}):
        done, _actions, _infos = run(problem, sim, planner, w, w)
        assert done, f"world {w}: no goal in {STEP_LIMIT} steps"


def test_run_episode_gives_hindsight_the_optimal_planner_it_searches_with():
    """The builders plan hindsight's jobs with the configuration it needs, so the planner whose
    searches an episode reports (and a worker pool's jobs) are the ones it used; a satisficing
    planner built beside it would report none."""
    from portal_service.runner import run_episode
    from portal_service.solvers.registry import planner_config

    problem = scenarios.load("teaser")
    assert planner_config("hindsight", None, "satisficing") == "optimal"
    assert planner_config("portal", None, "satisficing") == "satisficing"
    result = run_episode(problem, "hindsight", Budget(iterations=1), seed=0, world=0, max_steps=40,
                         planner_config="satisficing")
    assert result.reached_goal
    assert result.planner.get("fast", 0) + result.planner.get("driver", 0) > 0, result.planner
