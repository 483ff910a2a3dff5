"""run_every_world: every world of a problem at once, as a tree of histories with forked solvers,
must give each world the episode run_episode gives it (same actions, cost, goal) under an
iteration budget (bench.every_world.compare runs both): real Fast Downward, real solvers."""

import pytest

from bench.every_world import compare
from portal_service.episode import Episode
from portal_service import scenarios
from portal_service.limit.exact import optimum
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_every_world
from portal_service.solvers.base import Budget, fork
from portal_service.solvers.registry import as_settings, build_solver

MAX_STEPS = 40  # POMCP with random rollouts rarely reaches the goal: the cut is part of the check


@pytest.fixture(scope="module")
def elevator():
    return scenarios.load("elevator", 2, "low", 0)


@pytest.mark.parametrize("text,max_steps", [("ffreplan", MAX_STEPS), ("portal:25", MAX_STEPS), ("pomcp:20", MAX_STEPS),
                                            ("pomcp:10:rollout=plan", 15),
                                            ("hindsight:1:samples=2,distances=state-space", MAX_STEPS)])
def test_every_world_at_once_is_each_world_on_its_own(elevator, text, max_steps):
    row = compare(elevator, text, 3, max_steps, repeat=False)
    assert row["worlds"] == elevator.n_worlds
    assert row["differ"] == []
    # The worlds do not all act alike, or the tree would never have forked.
    assert row["courses"] > 1


def test_the_optimal_policy_run_in_every_world_costs_the_exact_optimum(elevator):
    """Its policy is shared by the forks (FORK_SHARES), and each world follows its own branch."""
    runs = run_every_world(elevator, "optimal", Budget(iterations=1), 0)
    expected = sum(r.probability * r.cost for r in runs)
    assert all(r.reached_goal for r in runs)
    assert expected == pytest.approx(optimum(elevator).value, abs=1e-9)


def test_a_fork_goes_on_alone(elevator):
    """Updating a fork leaves the original as it was: its next action is the one a copy made
    before the update chooses."""
    sim = Simulator(elevator)
    settings = as_settings("portal", {})
    solver = build_solver("portal", elevator, FastDownward(elevator), 5, settings, Budget(iterations=20),
                          simulator=sim)
    action, _ = solver.act()
    state = elevator.initial_state(0)
    observation = sim.step(state, action).observation
    episode = Episode(solver)
    reference = episode.fork()
    other = episode.fork()
    other.advance(action, observation)
    other.solver.act()
    episode.advance(action, observation)
    reference.advance(action, observation)
    assert solver.act()[0] == reference.solver.act()[0]
    assert solver.rng is not other.solver.rng and solver.root is not other.solver.root
    assert episode.belief is not other.belief and other.belief is other.solver.ctx.belief
    assert solver.ctx.planner is other.solver.ctx.planner  # plans depend on the state alone: shared


def test_decision_seconds_has_one_entry_per_shared_decision():
    """Worlds that have observed the same share a decision, so there are at least as many as the
    longest episode's steps and fewer than the steps of all worlds together."""
    from pathlib import Path

    from portal_service.model.problem import load_problem

    unix1 = load_problem(Path(__file__).resolve().parents[1] / "benchmarks" / "contingent" / "clg" / "unix" / "unix1")
    seconds: list[float] = []
    runs = run_every_world(unix1, "ffreplan", Budget(iterations=1), 0, decision_seconds=seconds)
    steps = [r.steps for r in runs]
    assert len(runs) == unix1.n_worlds > 1
    assert max(steps) <= len(seconds) < sum(steps)
    assert all(s > 0 for s in seconds)
