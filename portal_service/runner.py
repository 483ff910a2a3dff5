"""Run episodes in-process: the true world, a solver, and the simulator as the robot.

:func:`run_episode` runs one world; :func:`run_every_world` runs a solver in every world of a
problem at once, as a tree of histories. Seeding is :mod:`portal_service.seeding`'s; the solver
comes from :func:`portal_service.solvers.registry.build_solver`, like everywhere else.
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
from portal_service.solvers.base import Budget, fork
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


def _solver(problem: Problem, algo: str, budget: Budget, seed: int, planner_config: str, settings, planner):
    """(simulator, planner, solver) of a run: Fast Downward made here if the solver needs one and
    none was given."""
    sim = Simulator(problem)
    settings = as_settings(algo, settings)
    if planner is None and needs_planner(algo, settings):
        planner = FastDownward(problem, registry.planner_config(algo, settings, planner_config))
    return sim, planner, build_solver(algo, problem, planner, seed, settings, budget, simulator=sim)


def run_episode(problem: Problem, algo: str, budget: Budget, seed: int, world: int | None = None,
                max_steps: int = DEFAULT_MAX_STEPS, planner_config: str = DEFAULT_CONFIG,
                settings=None, planner=None,
                on_step: Callable[[StepRecord], None] | None = None) -> EpisodeResult:
    """``settings``: the solver's record, or a map of fields over its defaults (None: defaults)."""
    sim, planner, solver = _solver(problem, algo, budget, seed, planner_config, settings, planner)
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


@dataclass
class WorldRun:
    """One world's episode in :func:`run_every_world`: what :class:`EpisodeResult` says of it,
    without the per-step trace and seconds (the steps are shared with other worlds)."""
    world: int
    probability: float
    steps: int
    reached_goal: bool
    cost: int
    actions: list[str]


def run_every_world(problem: Problem, algo: str, budget: Budget, seed: int, max_steps: int = DEFAULT_MAX_STEPS,
                    planner_config: str = DEFAULT_CONFIG, settings=None, planner=None) -> list[WorldRun]:
    """The episode of solver seed ``seed`` in each world of ``problem``, in world order: the
    same actions as :func:`run_episode` in each world, for far fewer decisions.

    A solver sees only actions and observations, so the runs in worlds that have observed the
    same so far hold the same solver: one solver serves the group, and where the worlds of a
    group observe differently it is forked (:func:`~portal_service.solvers.base.fork`), one
    copy per observation. On an elevator variant of 64 worlds that is 544 to 786 decisions in
    place of the 3,000 to 3,700 steps of 64 episodes (docs/limit.md). Only under an iteration
    budget is each run the one :func:`run_episode` makes: under a time budget both are samples.
    """
    sim, planner, solver = _solver(problem, algo, budget, seed, planner_config, settings, planner)
    runs: dict[int, WorldRun] = {}
    # (solver, the worlds (index, P(w), state) that share its history, the history's actions, its
    # cost); a history's list of actions is never changed in place, so groups and runs share it
    groups = [(solver, [(w, p, state) for w, p, state in problem.iter_worlds()], [], 0)]
    while groups:
        solver, members, actions, cost = groups.pop()
        while True:
            running = []
            for w, p, state in members:
                if sim.is_goal(state) or len(actions) >= max_steps:
                    runs[w] = WorldRun(w, p, len(actions), sim.is_goal(state), cost, actions)
                else:
                    running.append((w, p, state))
            if not running:
                break
            action, _info = solver.act()
            by_observation: dict[int, list] = {}
            for w, p, state in running:
                step = sim.step(state, action)
                by_observation.setdefault(step.observation, []).append((w, p, step.state))
            actions = actions + [problem.task.actions[action].name]
            cost += sim.cost(action)
            observations = list(by_observation)
            for observation in observations[1:]:
                other = fork(solver)
                other.update(action, observation)
                groups.append((other, by_observation[observation], actions, cost))
            solver.update(action, observations[0])
            members = by_observation[observations[0]]
    return [runs[w] for w in sorted(runs)]
