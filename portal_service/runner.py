"""Run one episode in-process: the true world, a solver, and the simulator as the robot.

Seeding is :mod:`portal_service.seeding`'s; the solver comes from
:func:`portal_service.solvers.registry.build_solver`, like everywhere else.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

from portal_service.defaults import MAX_STEPS
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG, FastDownward
from portal_service.seeding import draw_world
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import as_settings, build_solver, needs_planner
from portal_service.solvers import registry

DEFAULT_MAX_STEPS = MAX_STEPS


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
    # The sum of the executed actions' costs, failed ones included (the simulator charges an
    # action whether or not it applies); equal to ``steps`` in a domain without action costs.
    cost: int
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
                settings=None, planner=None,
                on_step: Callable[[StepRecord], None] | None = None) -> EpisodeResult:
    """``settings``: the solver's record, or a map of fields over its defaults (None: defaults)."""
    sim = Simulator(problem)
    settings = as_settings(algo, settings)
    if planner is None and needs_planner(algo, settings):
        planner = FastDownward(problem, registry.planner_config(algo, settings, planner_config))
    solver = build_solver(algo, problem, planner, seed, settings, budget, simulator=sim)
    if world is None:
        world = draw_world(problem, seed)
    state = problem.initial_state(world)
    actions: list[str] = []
    cost = 0
    trace: list[StepRecord] = []
    start = time.perf_counter()
    while not sim.is_goal(state) and len(actions) < max_steps:
        action, info = solver.act()
        step = sim.step(state, action)
        cost += sim.cost(action)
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
                         cost, actions, round(time.perf_counter() - start, 3), planner_stats, trace)
