"""Bounds with the real Fast Downward: the clairvoyant bound and the exact optimum.

Teaser (Figure 1), worked out by hand from ``scenarios/teaser/problem.pddl``: the corridor is
start - hall - kitchen - corridor1..8 - office, with ktable off the kitchen and desk off the
office; the goal is (at cup kitchen); grab needs a sense in the same cell (every move clears
``sensed-here``); put does not.

- cup on the ktable (p = 0.2): move hall, kitchen, ktable, sense, grab, move kitchen, put = 7;
- cup on the desk (p = 0.8): 2 moves to the kitchen, 9 to the office, 1 to the desk, sense,
  grab, 10 moves back to the kitchen, put = 25;
- clairvoyant bound: 0.2 * 7 + 0.8 * 25 = 21.4;
- check the ktable first: 7 if the cup is there, else 4 + 1 (back to the kitchen) + 10 (to the
  desk) + 2 (sense, grab) + 10 (back) + 1 (put) = 28: 0.2 * 7 + 0.8 * 28 = 23.8, the optimum;
- check the desk first: 25 if the cup is there, else 13 (to the desk and sense) + 10 (back to
  the kitchen) + 1 (ktable) + 2 (sense, grab) + 1 (kitchen) + 1 (put) = 28:
  0.8 * 25 + 0.2 * 28 = 25.6.

The numbers the brief stated are confirmed by the layout.
"""

from __future__ import annotations

import time

import pytest

from portal_service import scenarios
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.limit.bounds import OptimalDistances, clairvoyant_bound, exact_optimum


@pytest.fixture(scope="module")
def teaser():
    return scenarios.load("teaser")


def names(problem, actions):
    return [problem.task.actions[a].name for a in actions]


def test_teaser_clairvoyant_bound(teaser):
    mean, costs = clairvoyant_bound(teaser, FastDownward(teaser, "optimal"))
    assert costs == [7, 25]
    assert mean == pytest.approx(0.2 * 7 + 0.8 * 25) == pytest.approx(21.4)


def test_teaser_exact_optimum_checks_the_kitchen_table_first(teaser):
    result = exact_optimum(teaser, FastDownward(teaser, "optimal"), time_limit=60)
    assert result is not None
    assert result.value == pytest.approx(0.2 * 7 + 0.8 * 28) == pytest.approx(23.8)
    assert result.clairvoyant == pytest.approx(21.4)
    assert names(teaser, result.first_segment(teaser).actions) == [
        "(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)"]
    sim = Simulator(teaser)
    assert [result.steps_in_world(teaser, sim, w) for w in range(teaser.n_worlds)] == [7, 28]


def test_teaser_desk_first_costs_25_6(teaser):
    """The other policy of the hand computation, run in the simulator."""
    sim = Simulator(teaser)
    dist = OptimalDistances(teaser, FastDownward(teaser, "optimal"), sim)
    to_desk = [teaser.task.action_index[a] for a in
               ["(move start hall)", "(move hall kitchen)", "(move kitchen corridor1)"]
               + [f"(move corridor{i} corridor{i + 1})" for i in range(1, 8)]
               + ["(move corridor8 office)", "(move office desk)", "(sense desk)"]]
    steps = []
    for w in range(teaser.n_worlds):
        state = teaser.initial_state(w)
        for a in to_desk:
            state = sim.step(state, a).state
        steps.append(len(to_desk) + dist(state))  # the world is known after the sense
    assert steps == [28, 25]
    assert 0.2 * steps[0] + 0.8 * steps[1] == pytest.approx(25.6)


def test_distances_fill_the_plan_suffix(teaser):
    sim = Simulator(teaser)
    dist = OptimalDistances(teaser, FastDownward(teaser, "optimal"), sim)
    state = teaser.initial_state(1)
    assert dist(state) == 25
    searches = dist.searches
    plan = dist.plan(state)
    assert len(plan) == 25
    for i, a in enumerate(plan):
        assert dist.known(state) == 25 - i
        state = sim.step(state, a).state
    assert sim.is_goal(state)
    assert dist.searches == searches  # the suffix came with the first search


def test_limits_give_no_unproven_value(teaser):
    assert exact_optimum(teaser, FastDownward(teaser, "optimal"), max_nodes=3) is None


def test_satisficing_planner_is_refused(teaser):
    with pytest.raises(ValueError):
        clairvoyant_bound(teaser, FastDownward(teaser, "satisficing"))


def _check_optimum(problem, time_limit):
    planner = FastDownward(problem, "optimal")
    clairvoyant, _costs = clairvoyant_bound(problem, planner)
    started = time.perf_counter()
    result = exact_optimum(problem, planner, time_limit=time_limit)
    assert result is not None, f"not solved within {time_limit}s"
    assert time.perf_counter() - started < time_limit + 5
    assert result.clairvoyant == pytest.approx(clairvoyant)
    assert result.value >= clairvoyant - 1e-9
    # The policy the search proved optimal has exactly that value in the simulator.
    sim = Simulator(problem)
    steps = [result.steps_in_world(problem, sim, w) for w in range(problem.n_worlds)]
    assert sum(problem.world_probability(w) * s for w, s in enumerate(steps)) == pytest.approx(result.value)
    return result


def test_elevator_two_locations_optimum_above_clairvoyant():
    result = _check_optimum(scenarios.load("elevator", 2, "low", 0), time_limit=150)
    assert result.value == pytest.approx(54 + 1 / 3)


@pytest.mark.slow
def test_office_two_locations_optimum_above_clairvoyant():
    result = _check_optimum(scenarios.load("office", 2, "low", 0), time_limit=600)
    assert result.value == pytest.approx(34.74074074074074)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["office", "elevator"])
def test_two_locations_high_variance(name):
    _check_optimum(scenarios.load(name, 2, "high", 0), time_limit=900)
