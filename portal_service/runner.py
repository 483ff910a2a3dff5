"""Run one episode in-process: the true world, a solver, and the simulator as the robot.

Seeding: one episode seed gives the scenario variant (candidate locations, for built-ins), the
true world (``rng([seed, 1])``) and the solver's RNG (``rng([seed, 2])``), each from its own
stream. The true world therefore depends only on the seed and the scenario, never on the
algorithm: every algorithm meets the same worlds (common random numbers).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG, FastDownward
from portal_service.solvers.base import Budget, Context

ALGORITHMS = ("portal", "pomcp", "ffreplan", "hindsight")
DEFAULT_MAX_STEPS = 300


def world_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 1])


def solver_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 2])


def draw_world(problem: Problem, seed: int) -> int:
    return problem.sample_world(world_rng(seed))


def make_solver(algo: str, ctx: Context, budget: Budget, settings: dict | None = None):
    """Build a solver by name with its default settings, overridden by ``settings``."""
    settings = settings or {}
    if algo == "portal":
        from portal_service.solvers.portal import Portal, PortalSettings
        return Portal(PortalSettings(**settings), ctx, budget)
    if algo == "ffreplan":
        from portal_service.solvers.ffreplan import FFReplan, FFReplanSettings
        return FFReplan(FFReplanSettings(**settings), ctx, budget)
    if algo == "pomcp":
        from portal_service.solvers.pomcp import POMCP, POMCPSettings
        return POMCP(POMCPSettings(**settings), ctx, budget)
    if algo == "hindsight":
        from portal_service.solvers.hindsight import Hindsight, HindsightSettings
        return Hindsight(HindsightSettings(**settings), ctx, budget)
    raise ValueError(f"unknown algorithm {algo!r} (choose from {', '.join(ALGORITHMS)})")


@dataclass
class StepRecord:
    step: int
    action: str
    observation: str
    info: dict


@dataclass
class EpisodeResult:
    algo: str
    seed: int
    world: int
    world_facts: list[str]
    steps: int
    reached_goal: bool
    actions: list[str]
    seconds: float
    planner: dict = field(default_factory=dict)
    trace: list[StepRecord] = field(default_factory=list)

    def summary(self) -> dict:
        out = asdict(self)
        out["trace"] = [asdict(t) for t in self.trace]
        return out


def run_episode(problem: Problem, algo: str, budget: Budget, seed: int, world: int | None = None,
                max_steps: int = DEFAULT_MAX_STEPS, planner_config: str = DEFAULT_CONFIG,
                settings: dict | None = None, planner=None,
                on_step: Callable[[StepRecord], None] | None = None) -> EpisodeResult:
    sim = Simulator(problem)
    if planner is None and algo != "pomcp":
        planner = FastDownward(problem, planner_config)
    ctx = Context(problem, sim, planner, solver_rng(seed))
    solver = make_solver(algo, ctx, budget, settings)
    if world is None:
        world = draw_world(problem, seed)
    state = problem.initial_state(world)
    actions: list[str] = []
    trace: list[StepRecord] = []
    start = time.perf_counter()
    while not sim.is_goal(state) and len(actions) < max_steps:
        action, info = solver.act()
        step = sim.step(state, action)
        solver.update(action, step.observation)
        state = step.state
        name = problem.task.actions[action].name
        actions.append(name)
        record = StepRecord(len(actions), name, sim.describe_observation(step.observation), info)
        trace.append(record)
        if on_step is not None:
            on_step(record)
    planner_stats = dict(getattr(planner, "stats", {}) or {})
    return EpisodeResult(algo, seed, world, problem.world_facts(world), len(actions), sim.is_goal(state),
                         actions, round(time.perf_counter() - start, 3), planner_stats, trace)
