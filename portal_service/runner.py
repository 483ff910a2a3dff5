"""Run one episode in-process: the true world, a solver, and the simulator as the robot.

Seeding: one episode seed gives the scenario variant (candidate locations, for built-ins), the
true world (``rng([seed, 1])``) and the solver's RNG (``rng([seed, 2])``), each from its own
stream. The true world therefore depends only on the seed and the scenario, never on the
algorithm: every algorithm meets the same worlds (common random numbers).
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG, FastDownward
from portal_service.solvers.base import Budget, Context

ALGORITHMS = ("portal", "pomcp", "ffreplan", "hindsight", "optimal")
DEFAULT_MAX_STEPS = 300


def world_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 1])


def solver_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 2])


def draw_world(problem: Problem, seed: int) -> int:
    return problem.sample_world(world_rng(seed))


SOLVERS = {  # algorithm -> (module, solver class, settings class); imported when first used
    "portal": ("portal_service.solvers.portal", "Portal", "PortalSettings"),
    "ffreplan": ("portal_service.solvers.ffreplan", "FFReplan", "FFReplanSettings"),
    "pomcp": ("portal_service.solvers.pomcp", "POMCP", "POMCPSettings"),
    "hindsight": ("portal_service.solvers.hindsight", "Hindsight", "HindsightSettings"),
    "optimal": ("portal_service.solvers.optimal", "Optimal", "OptimalSettings"),
}


def solver_classes(algo: str):
    """(solver class, settings class) of ``algo``; its module's import errors propagate."""
    if algo not in SOLVERS:
        raise ValueError(f"unknown algorithm {algo!r} (choose from {', '.join(ALGORITHMS)})")
    module, solver, settings = SOLVERS[algo]
    mod = importlib.import_module(module)
    return getattr(mod, solver), getattr(mod, settings)


def needs_planner(algo: str, settings: dict | None = None) -> bool:
    """Whether ``algo`` with these settings calls Fast Downward (a solver class says so with a
    ``uses_planner(settings)`` static method; one without it always plans)."""
    solver, settings_class = solver_classes(algo)
    check = getattr(solver, "uses_planner", None)
    return True if check is None else bool(check(settings_class(**(settings or {}))))


def make_solver(algo: str, ctx: Context, budget: Budget, settings: dict | None = None):
    """Build a solver by name with its default settings, overridden by ``settings``."""
    solver, settings_class = solver_classes(algo)
    return solver(settings_class(**(settings or {})), ctx, budget)


def parse_settings(algo: str, texts: Sequence[str]) -> dict:
    """``NAME=VALUE`` texts (the command line's ``--setting``) as typed settings of ``algo``'s
    solver, checked by building them; ValueError says which one is wrong and why."""
    _solver, settings_class = solver_classes(algo)
    defaults = {f.name: f.default for f in dataclasses.fields(settings_class)}
    out: dict = {}
    for text in texts:
        name, eq, value = text.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ValueError(f"setting {text!r} is not NAME=VALUE")
        if name not in defaults:
            known = ", ".join(defaults) or "none"
            raise ValueError(f"{algo} has no setting {name!r} (its settings: {known})")
        kind = type(defaults[name])
        value = value.strip()
        try:
            if kind is bool:
                if value.lower() not in ("true", "false"):
                    raise ValueError
                out[name] = value.lower() == "true"
            else:
                out[name] = kind(value)
        except ValueError:
            raise ValueError(f"setting {name}={value!r}: not {'an' if kind is int else 'a'} {kind.__name__}") from None
    try:
        settings_class(**out)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{algo} settings {', '.join(texts)}: {exc}") from None
    return out


def settings_texts(settings: dict) -> list[str]:
    """The inverse of :func:`parse_settings` (for a recording's episode_start event)."""
    return [f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in settings.items()]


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
    if planner is None and needs_planner(algo, settings):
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
