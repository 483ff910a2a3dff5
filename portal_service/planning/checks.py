"""Checks of a problem that need a planner: is the goal reachable in every possible world?

The model's own check is delete-relaxed (sound, cheap, run on every load); it cannot see, for
example, a cell the robot can enter but never leave. This one asks Fast Downward for a plan from
each world's initial state (every world up to ``max_worlds``, else a seeded sample of them).
"""

from __future__ import annotations

import numpy as np

from portal_service.model.problem import Problem
from portal_service.planning.fast_downward import FastDownward, PlanStatus


def worlds_to_check(problem: Problem, max_worlds: int) -> list[int]:
    if problem.n_worlds <= max_worlds:
        return list(range(problem.n_worlds))
    rng = np.random.default_rng(0)
    return sorted(int(w) for w in rng.choice(problem.n_worlds, max_worlds, replace=False))


def unreachable_world(problem: Problem, planner: FastDownward, max_worlds: int = 256) -> int | None:
    """The first checked world from which no plan reaches the goal, or None."""
    for world in worlds_to_check(problem, max_worlds):
        if planner.plan(problem.initial_state(world)).status is PlanStatus.UNSOLVABLE:
            return world
    return None
