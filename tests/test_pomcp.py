"""POMCP with the paper's settings (c = 0.1, gamma = 0.97, epsilon = 0.01, shaping on).

Shaping on the teaser, by hand (its ``[shaping]``: subgoal (at cup kitchen) worth 1, finding
the cup worth 1, each sense 0.1, every step -1):

- a move: -1;
- the first sense that sees the cup: -1 + 0.1 + 1 = 0.1;
- a sense of a cell not sensed before on the history that finds nothing new: -0.9;
- sensing a cell again on the same history: -1 (the bonus is paid once per cell);
- putting the cup down in the kitchen (the subgoal becomes true): -1 + 1 = 0.

Goal reaching: POMCP reaches the goal on the teaser when the cup is on the kitchen table (world
0, the goal is 7 steps away and random rollouts find it). When the cup is on the far desk
(world 1) it needs the bonus for sensing paid once per cell (``sense_reward_repeats = false``,
the shipped default): with the literal "0.1 per sense" it did not reach the goal within 200
steps at 1000, 2000 or 5000 iterations per step (also with c = 20), because moving away and
sensing again is the best return random rollouts see once the cup is found. Both, and the
all-worlds check behind the README's budget, are slow-marked (minutes each).
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from conftest import play, write_problem

from portal_service.episode import Episode
from portal_service import scenarios
from portal_service.model.problem import Problem, ProblemFiles
from portal_service.model.simulator import FAILED, Simulator
from portal_service.planning.fast_downward import FastDownward, planner_available
from portal_service.runner import run_every_world
from portal_service.solvers.base import Budget, Context
from portal_service.solvers.pomcp import POMCP, POMCPSettings

STEP_LIMIT = 200
POMCP_GOAL_ITERATIONS = 2000  # the budget tried for "POMCP reaches the goal in every world" (README)


@pytest.fixture(scope="module")
def teaser():
    problem = scenarios.load("teaser")
    return problem, Simulator(problem)


def make(problem, sim, seed, iterations, settings=POMCPSettings()):
    return POMCP(settings, Context(problem, sim, None, np.random.default_rng(seed)), Budget(iterations=iterations))


def run(problem, sim, world, seed, iterations, limit=STEP_LIMIT, settings=POMCPSettings()):
    solver = make(problem, sim, seed, iterations, settings)
    return play(solver, problem, sim, world, limit)


def replace_shaping(problem, **changes):
    """The same problem with its [shaping] table changed (the model is otherwise shared)."""
    clone = copy.copy(problem)
    clone.uncertainty = dataclasses.replace(
        problem.uncertainty, shaping=dataclasses.replace(problem.uncertainty.shaping, **changes))
    return clone


def act(problem, name):
    return problem.task.action_index[name]


def test_paper_settings_and_horizon():
    settings = POMCPSettings()
    assert (settings.c, settings.gamma, settings.epsilon, settings.particles, settings.min_particles) == \
        (0.1, 0.97, 0.01, 1000, 20)
    assert settings.horizon == 152  # log(0.01) / log(0.97) = 151.2
    with pytest.raises(ValueError):
        POMCPSettings(gamma=1.0)


# A fork without uncertainty that matters: from s one move reaches the goal g, the other a dead
# end d (no action applies there). The box is only there to make the problem a POMDP.
FORK_DOMAIN = """
(define (domain fork)
  (:requirements :strips :typing)
  (:types cell item)
  (:predicates (robot-at ?c - cell) (connected ?a ?b - cell) (at ?i - item ?c - cell))
  (:action move :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (connected ?a ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b))))
"""
FORK_PROBLEM = """
(define (problem fork) (:domain fork)
  (:objects s g d x y - cell box - item)
  (:init (robot-at s) (connected s d) (connected s g))
  (:goal (robot-at g)))
"""
FORK_UNCERTAINTY = """
[[entity]]
name = "box"
candidates = [{ facts = ["(at box x)"], p = 0.5 }, { facts = ["(at box y)"], p = 0.5 }]
"""


@pytest.fixture(scope="module")
def fork(tmp_path_factory):
    folder = write_problem(tmp_path_factory.mktemp("fork"), FORK_DOMAIN, FORK_PROBLEM, FORK_UNCERTAINTY)
    problem = Problem(ProblemFiles.folder(folder))
    return problem, Simulator(problem)


def test_auto_exploration_is_the_range_of_the_sample_runs_returns_by_hand(fork):
    """Sample runs with c = 0 try both moves (untried first), then keep to the better one:
    returns -1 (one step to the goal, terminal) and -1 + gamma * (dead end at depth 1) =
    -1 - gamma (1 - gamma^(H-1)) / (1 - gamma). So c = R_hi - R_lo = (gamma - gamma^H) / (1 - gamma),
    32.008 for gamma = 0.97 and H = 152."""
    problem, sim = fork
    settings = POMCPSettings(exploration="auto", calibration=10, shaping=False)
    solver = make(problem, sim, 0, 20, settings)
    _a, info = solver.act()
    gamma, horizon = settings.gamma, settings.horizon
    assert info["exploration_c"] == pytest.approx((gamma - gamma ** horizon) / (1 - gamma))
    assert info["exploration_c"] == pytest.approx(32.008, abs=1e-3)
    assert info["calibration"] == 10 and info["iterations"] == 100  # the sample runs are in the budget
    # The search after them starts from a fresh tree: 90 visits, the dead end tried again under c = 32.
    assert info["root_visits"] == 90 and info["visits"][act(problem, "(move s d)")] > 1
    _a, info = solver.act()
    assert info["calibration"] == 0 and info["exploration_c"] == pytest.approx(32.008, abs=1e-3)


def test_fixed_exploration_keeps_c_and_runs_no_samples(fork):
    problem, sim = fork
    _a, info = make(problem, sim, 0, 20, POMCPSettings(shaping=False)).act()
    assert info["exploration_c"] == 0.1 and info["calibration"] == 0
    assert info["visits"][act(problem, "(move s d)")] == 1  # tried once, never again under c = 0.1


def test_exploration_settings_are_validated():
    from portal_service.solvers.registry import parse_settings

    assert parse_settings("pomcp", ["exploration=auto", "calibration=50"]) == {"exploration": "auto",
                                                                              "calibration": 50}
    with pytest.raises(ValueError, match="exploration"):
        POMCPSettings(exploration="tuned")
    with pytest.raises(ValueError, match="calibration"):
        POMCPSettings(exploration="auto", calibration=0)


def test_auto_exploration_spreads_the_teasers_first_step_visits(teaser):
    """The issue's symptom: after 10,000 first-step simulations under c = 0.1 one action had
    nearly all of them. With c from the sample runs both first moves get a share."""
    problem, sim = teaser
    _a, fixed = make(problem, sim, 0, 2000).act()  # 5 x 2000 for the first action
    assert max(fixed["visits"].values()) > 0.99 * fixed["root_visits"]
    _a, auto = make(problem, sim, 0, 2000, POMCPSettings(exploration="auto")).act()
    assert auto["exploration_c"] > 1.0
    assert len(auto["visits"]) == len(sim.applicable_actions(problem.initial_state(0)))
    assert min(auto["visits"].values()) > 0.01 * auto["root_visits"]


def test_auto_exploration_solves_the_teaser_in_both_worlds(teaser):
    problem, sim = teaser
    settings = POMCPSettings(exploration="auto")
    for world in (0, 1):
        done, actions, _infos = run(problem, sim, world, 0, 500, settings=settings)
        assert done, f"world {world}: no goal in {STEP_LIMIT} steps"
    assert run(problem, sim, 1, 0, 500, settings=settings)[1] == actions  # seeded: the same actions


def test_shaped_rewards_by_hand(teaser):
    problem, sim = teaser
    solver = make(problem, sim, 0, 1)
    state = problem.initial_state(0)  # cup on the ktable
    found = sensed = 0
    expected = [("(move start hall)", -1.0), ("(move hall kitchen)", -1.0), ("(sense kitchen)", -0.9),
                ("(move kitchen ktable)", -1.0), ("(sense ktable)", 0.1), ("(grab cup ktable)", -1.0),
                ("(move ktable kitchen)", -1.0), ("(put cup kitchen)", 0.0)]
    for name, reward in expected:
        step = sim.step(state, act(problem, name))
        assert step.observation != FAILED
        r, found, sensed = solver.reward(state, act(problem, name), step.state, step.observation, found, sensed)
        assert r == pytest.approx(reward), name
        state = step.state
    assert sim.is_goal(state)
    # Seeing the cup again is no longer a find.
    again = sim.step(problem.initial_state(0), act(problem, "(move start hall)")).state
    r, _found, _sensed = solver.reward(again, act(problem, "(sense hall)"), again, 0, found, sensed)
    assert r == pytest.approx(-0.9)
    # Sensing the kitchen a second time on the history earns no bonus (sense_reward_repeats =
    # false): -1. The literal reading pays every sense: -0.9.
    kitchen = act(problem, "(sense kitchen)")
    r, _found, again_sensed = solver.reward(again, kitchen, again, 0, found, sensed)
    assert r == pytest.approx(-1.0) and again_sensed == sensed
    literal = make(replace_shaping(problem, sense_reward_repeats=True), sim, 0, 1)
    r, _found, _sensed = literal.reward(again, kitchen, again, 0, found, sensed)
    assert r == pytest.approx(-0.9)


def test_no_shaping_is_minus_one_per_step(teaser):
    problem, sim = teaser
    solver = make(problem, sim, 0, 1, POMCPSettings(shaping=False))
    state = problem.initial_state(0)
    for name in ["(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)"]:
        step = sim.step(state, act(problem, name))
        r, found, sensed = solver.reward(state, act(problem, name), step.state, step.observation, 0, 0)
        assert r == -1.0 and found == 0 and sensed == 0
        state = step.state


def test_same_seed_and_budget_same_actions(teaser):
    problem, sim = teaser
    first = run(problem, sim, 1, 5, 200, limit=15)[1]
    assert run(problem, sim, 1, 5, 200, limit=15)[1] == first


def test_info_and_tree_reuse(teaser):
    problem, sim = teaser
    solver = make(problem, sim, 0, 300)
    state = problem.initial_state(1)
    a, info = solver.act()
    assert {"iterations", "tree_nodes", "root_visits", "max_depth", "seconds"} <= set(info)
    assert info["iterations"] == 1500  # the first action gets 5x
    assert info["root_visits"] == 1500 and info["root_particles"] == 1000
    step = sim.step(state, a)
    Episode(solver).advance(a, step.observation)
    a, info = solver.act()
    # The child kept its subtree: its visits from the first search plus this search's 300.
    assert info["iterations"] == 300
    assert info["root_visits"] > 300
    assert info["root_particles"] >= POMCPSettings().min_particles


@pytest.mark.parametrize("when", ["when the lists double", "never"])
def test_compaction_changes_no_decision(when, monkeypatch):
    """The lists are compacted to the root's subtree only now and then (Tree reuse): the same
    actions, Q, visits and particles as compacting every step (the earlier behaviour), whether
    they are compacted whenever they double (no minimum) or never."""
    problem = scenarios.load("office", 2, "low", 1)
    sim = Simulator(problem)
    compactions = []
    monkeypatch.setattr(POMCP, "COMPACT_MIN_NODES", 0 if when != "never" else 1 << 40)

    def trace(every_step: bool):
        solver = make(problem, sim, 3, 300)
        state, steps = problem.initial_state(0), []
        episode = Episode(solver)
        compact = solver._compact
        solver._compact = lambda root: compactions.append(root) or compact(root)
        while not sim.is_goal(state) and len(steps) < 25:
            action, info = solver.act()
            step = sim.step(state, action)
            episode.advance(action, step.observation)
            if every_step:
                solver._root = compact(solver._root)
            state = step.state
            steps.append((action, info["q"], info["visits"], info["root_visits"], info["root_particles"]))
        return steps, len(solver.tree.h_n)

    reference, _ = trace(every_step=True)
    compactions.clear()
    steps, held = trace(every_step=False)
    assert len(reference) == 25 and steps == reference
    if when == "never":
        assert compactions == [] and held > 2 * 300 * 25 // 4, held
    else:
        assert 0 < len(compactions) < 25, compactions


def test_refill_when_the_child_has_too_few_particles(teaser):
    problem, sim = teaser
    solver = POMCP(POMCPSettings(), Context(problem, sim, None, np.random.default_rng(0)),
                   Budget(iterations=1, first_action_factor=1.0))
    a, _info = solver.act()
    Episode(solver).advance(a, sim.step(problem.initial_state(0), a).observation)
    _a, info = solver.act()
    assert info["root_particles"] == 1000  # refilled from the exact posterior
    assert info["root_visits"] == 1


def test_teaser_reaches_the_goal_when_the_cup_is_near(teaser):
    problem, sim = teaser
    for seed in range(3):
        done, actions, _infos = run(problem, sim, 0, seed, 500)
        assert done, f"seed {seed}: no goal in {STEP_LIMIT} steps"
        assert len(actions) >= 7


@pytest.mark.slow
def test_teaser_far_cup_reached_with_the_first_sense_bonus_only(teaser):
    """The desk world: 2000 iterations per step reach the goal (105 steps with seed 0), where
    the literal shaping (every sense earns 0.1) wanders in sense-move loops for 200 steps."""
    problem, sim = teaser
    done, actions, _infos = run(problem, sim, 1, 0, 2000)
    assert done, f"no goal in {STEP_LIMIT} steps"
    literal = replace_shaping(problem, sense_reward_repeats=True)
    done, actions, _infos = run(literal, sim, 1, 0, 2000)
    assert not done, f"the literal shaping reached the goal in {len(actions)} steps: update the docs"


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured 2026-12-15 (40 min): at 2000 iterations per step POMCP "
                   "missed office worlds 1, 2, 4, 5, 6 and every elevator world within 300 steps")
@pytest.mark.parametrize("scenario", ["office", "elevator"])
def test_reaches_the_goal_in_every_world_with_two_locations(scenario):
    """The issue's "POMCP reaches the goal in every world with 2 locations at a stated budget",
    with the paper's random rollouts. It does not at POMCP_GOAL_ITERATIONS (the most this machine
    affords for 16 episodes of up to 300 steps; office world 1 at 20000 made the same first 14
    moves): a record, strict, so that reaching the goal fails it and the README is updated. With
    rollout="plan" it does (test_plan_rollout_reaches_the_goal_in_every_world_with_two_locations)."""
    problem = scenarios.load(scenario, locations=2, variance="low", seed=0)
    sim = Simulator(problem)
    missed = []
    for world in range(problem.n_worlds):
        done, actions, _infos = run(problem, sim, world, world, POMCP_GOAL_ITERATIONS, limit=300)
        if not done:
            missed.append(world)
    assert not missed, f"no goal within 300 steps in worlds {missed}"


# ---- rollout="plan": a new node valued by its particle's plan (not the paper's baseline)

PLAN_ROLLOUT_ITERATIONS = 100  # the budget the README states for the every-world check below

needs_fd = pytest.mark.skipif(not planner_available(), reason="Fast Downward is not installed")


def make_planned(problem, sim, planner, seed, iterations, **changes):
    settings = POMCPSettings(rollout="plan", **changes)
    return POMCP(settings, Context(problem, sim, planner, np.random.default_rng(seed)), Budget(iterations=iterations))


@needs_fd
def test_plan_rollout_is_the_discounted_return_of_the_particles_plan(teaser):
    """Without shaping every step is -1, so a plan of L steps from depth d is worth
    -(1 + gamma + ... + gamma^(m-1)) with m = min(L, horizon - d): the plan is cut at the horizon."""
    problem, sim = teaser
    planner = FastDownward(problem)
    solver = make_planned(problem, sim, planner, 0, 1, shaping=False)
    gamma, horizon = solver.settings.gamma, solver.horizon
    for world in range(problem.n_worlds):
        state = problem.initial_state(world)
        length = len(planner.plan(state).plan)
        assert length >= 5
        assert solver._plan_rollout(state, 0, 0, 0) == pytest.approx(-(1 - gamma ** length) / (1 - gamma))
        assert solver._plan_rollout(state, 0, 0, horizon - 2) == pytest.approx(-(1 + gamma))
    goal_state = problem.initial_state(0)
    for action in planner.plan(goal_state).plan:
        goal_state = sim.step(goal_state, action).state
    assert sim.is_goal(goal_state) and solver._plan_rollout(goal_state, 0, 0, 0) == 0.0
    planner.close()


@needs_fd
def test_plan_rollout_with_shaping_adds_the_bonuses_along_the_plan(teaser):
    """World 0 (cup on the kitchen table), by hand with the teaser's shaping (module docstring):
    three moves -1 each, the sense that finds the cup +0.1, the grab and a move -1 each, putting
    the cup down in the kitchen 0."""
    problem, sim = teaser
    planner = FastDownward(problem)
    solver = make_planned(problem, sim, planner, 0, 1)
    state = problem.initial_state(0)
    plan = [problem.task.actions[a].name for a in planner.plan(state).plan]
    assert plan == ["(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)",
                    "(grab cup ktable)", "(move ktable kitchen)", "(put cup kitchen)"]
    g = solver.settings.gamma
    by_hand = -1 - g - g ** 2 + 0.1 * g ** 3 - g ** 4 - g ** 5 + 0 * g ** 6
    assert solver._plan_rollout(state, 0, 0, 0) == pytest.approx(by_hand)
    planner.close()


def test_plan_rollout_needs_a_planner(teaser):
    problem, sim = teaser
    with pytest.raises(ValueError, match="needs a planner"):
        make_planned(problem, sim, None, 0, 1)


@needs_fd
@pytest.mark.parametrize("scenario", ["office", "elevator"])
def test_plan_rollout_reaches_the_goal_in_every_world_with_two_locations(scenario):
    """The issue's "POMCP reaches the goal in every 2-location world at a stated budget", met
    with rollout="plan" at PLAN_ROLLOUT_ITERATIONS per step (the paper's random rollouts do not:
    the strict xfail above). One solver seed in every world, by the every-world runner: each
    world's run is the one run_episode makes, the decisions shared while the worlds' histories
    are."""
    problem = scenarios.load(scenario, locations=2, variance="low", seed=0)
    planner = FastDownward(problem)
    runs = run_every_world(problem, "pomcp", Budget(iterations=PLAN_ROLLOUT_ITERATIONS), 0, max_steps=300,
                           settings=POMCPSettings(rollout="plan"), planner=planner)
    planner.close()
    assert [r.world for r in runs] == list(range(problem.n_worlds))
    missed = [r.world for r in runs if not r.reached_goal]
    assert not missed, f"no goal within 300 steps in worlds {missed}"
