"""The stop a solver's budget clock asks (``solvers/base.py``): it ends a decision at once, whatever
its budget, and a run that nothing stops decides exactly as one without a stop."""

from __future__ import annotations

import time

import pytest

from portal_service.planning.fast_downward import FastDownward
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import build_solver


class Cancelled(Exception):
    pass


class StopAfter:
    """A stop that lets the search look at its clock ``looks`` times, then raises."""

    def __init__(self, looks: int):
        self.looks = looks
        self.asked = 0

    def __call__(self) -> None:
        self.asked += 1
        if self.asked > self.looks:
            raise Cancelled()


def _planner(algo: str, problem):
    return FastDownward(problem) if algo == "portal" else None


def _decisions(algo: str, problem, stop, steps: int = 3) -> list[tuple[int, int]]:
    solver = build_solver(algo, problem, _planner(algo, problem), 7, budget=Budget(iterations=30), stop=stop)
    sim = solver.ctx.simulator
    state = problem.initial_state(0)
    out = []
    for _ in range(steps):
        action, info = solver.act()
        step = sim.step(state, action)
        solver.ctx.belief.update(action, step.observation)
        solver.update(action, step.observation)
        state = step.state
        out.append((action, info["iterations"]))
    return out


@pytest.mark.parametrize("algo", ["portal", "pomcp"])
def test_a_stop_that_never_stops_changes_no_decision(algo, load_scenario):
    teaser = load_scenario("teaser")
    looks = StopAfter(10 ** 9)
    assert _decisions(algo, teaser, looks) == _decisions(algo, teaser, None)
    assert looks.asked > 0  # it was asked, at every look


@pytest.mark.parametrize("algo", ["portal", "pomcp"])
def test_a_stop_ends_a_decision_of_a_huge_budget_at_once(algo, load_scenario):
    teaser = load_scenario("teaser")
    stop = StopAfter(50)
    solver = build_solver(algo, teaser, _planner(algo, teaser), 7, budget=Budget(iterations=1_000_000), stop=stop)
    started = time.perf_counter()
    with pytest.raises(Cancelled):
        solver.act()
    assert time.perf_counter() - started < 5.0
    assert stop.asked == 51
