"""What every online solver shares: the budget, the context it runs in, and what planners and
solvers can do, declared as protocols and checked where they are used (``isinstance``).

A solver is built from a frozen settings dataclass (one documented field per hyperparameter)
and a :class:`Context` (see :func:`portal_service.solvers.registry.build_solver`); it owns its
RNG, tree and caches, and offers (:class:`OnlineSolver`)

- ``act() -> (action index, info dict)`` — plan from the current history and choose an action;
- ``update(action, observation)`` — advance the history by the real action and observation;

and, if it can go on growing its tree while the robot executes an action, ``ponder(seconds)``
(:class:`Ponders`). A planner plans for one state (:class:`Planner`); a worker pool also takes
several jobs at once (:class:`PipelinedPlanner`).
"""

from __future__ import annotations

import copy
import sys
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.planner import PipelinedPlanner, Planner  # noqa: F401 (the solvers' planner, re-exported)


@dataclass(frozen=True)
class Budget:
    """Planning budget per action: seconds, or a fixed number of iterations (reproducible).

    The first action gets ``first_action_factor`` times the budget: the paper's startup
    allowance, in which the initial tree is built before the robot moves.
    """

    seconds: float | None = None
    iterations: int | None = None
    first_action_factor: float = 5.0

    def __post_init__(self):
        if (self.seconds is None) == (self.iterations is None):
            raise ValueError("give exactly one of seconds or iterations")
        if self.seconds is not None and self.seconds <= 0:
            raise ValueError("seconds must be positive")
        if self.iterations is not None and self.iterations < 1:
            raise ValueError("iterations must be at least 1")

    def start(self, first: bool) -> "BudgetClock":
        factor = self.first_action_factor if first else 1.0
        if self.seconds is not None:
            return BudgetClock(deadline=time.perf_counter() + self.seconds * factor, iterations=None)
        return BudgetClock(deadline=None, iterations=max(1, int(round(self.iterations * factor))))


def budget_kind(budget: Budget | None) -> str:
    """What a recording says of a budget: "iterations", "seconds", or "none" (a solver that
    takes none: FF-Replan, hindsight, the optimal policy)."""
    if budget is None:
        return "none"
    return "iterations" if budget.iterations is not None else "seconds"


@dataclass
class BudgetClock:
    deadline: float | None
    iterations: int | None
    done: int = 0

    def more(self) -> bool:
        if self.iterations is not None:
            return self.done < self.iterations
        return time.perf_counter() < self.deadline

    def tick(self) -> None:
        self.done += 1


@dataclass
class Context:
    """Everything a solver needs from the model layer, passed in explicitly.

    ``belief`` is the episode's one belief over worlds: the solver reads it (to draw its
    particles, its most likely world) and never updates it; the episode loop does, once per real
    step, before it calls the solver's ``update``."""

    problem: Problem
    simulator: Simulator
    planner: Planner | None
    rng: np.random.Generator
    belief: WorldBelief | None = None  # None: the problem's prior, under its own observation model

    def __post_init__(self):
        if self.belief is None:
            self.belief = WorldBelief(self.problem, ObservationModel(self.simulator, self.problem.noise))

    @property
    def model(self) -> ObservationModel:
        return self.belief.model


def argmax_random(values: list[float], rng: np.random.Generator) -> int:
    """Index of the largest value; ties broken by the solver's RNG (reproducible)."""
    best = max(values)
    ties = [i for i, v in enumerate(values) if v == best]
    return ties[0] if len(ties) == 1 else ties[int(rng.integers(len(ties)))]


@runtime_checkable
class OnlineSolver(Protocol):
    name: str

    def act(self) -> tuple[int, dict]: ...

    def update(self, action: int, observation: int) -> None: ...


# Deep copying a search tree recurses once per level of it (several frames a node); a plan of
# a hundred steps inserted as a branch is deeper than Python's default limit allows.
_FORK_RECURSION_LIMIT = 100_000


def fork(solver):
    """An independent copy of ``solver`` at its current history: what a run in another world
    that shared this history so far would hold. Its tree, the episode's belief it reads, RNG and
    counters are copied, so the copy and the original go on alike from the same updates; the
    model (problem, simulator, observation model), the planner and
    the attributes the solver names in its ``FORK_SHARES`` (caches of functions of the state
    alone, such as d*) are shared, since they answer the same whichever copy asks."""
    ctx = solver.ctx
    shared = [ctx.problem, ctx.simulator, ctx.planner, ctx.belief.model,
              *(getattr(solver, name) for name in getattr(solver, "FORK_SHARES", ()))]
    memo = {id(obj): obj for obj in shared if obj is not None}
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, _FORK_RECURSION_LIMIT))
    try:
        return copy.deepcopy(solver, memo)
    finally:
        sys.setrecursionlimit(limit)


@runtime_checkable
class Ponders(Protocol):
    """A solver that can go on planning while the robot executes the action it chose."""

    def ponders_while_acting(self) -> bool:
        """Whether its settings ask it to (with its budget): the coordinator asks before it ponders."""
        ...

    def ponder(self, seconds: float) -> int:
        """Grow the tree for about ``seconds``; the iterations done."""
        ...
