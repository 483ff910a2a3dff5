"""Run episodes in-process: the true world simulated, a solver, and the episode loop between them.

:func:`run_episode` runs one world; :func:`run_every_world` runs a solver in every world of a
problem at once, as a tree of histories. Both drive :class:`~portal_service.episode.Episode`;
seeding is :mod:`portal_service.seeding`'s; the solver comes from
:func:`portal_service.solvers.registry.build_solver`, like everywhere else.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable

from portal_service.defaults import MAX_STEPS
from portal_service.episode import GOAL, Episode, Executed, StepRecord
from portal_service.model.observation import GroundNoise, ObservationModel
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG, FastDownward
from portal_service.seeding import draw_world, noise_rng
from portal_service.solvers import registry
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import as_settings, build_solver, needs_planner

DEFAULT_MAX_STEPS = MAX_STEPS

__all__ = ["DEFAULT_MAX_STEPS", "EpisodeResult", "SimulatedWorld", "StepRecord", "WorldRun", "run_episode",
           "run_every_world"]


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


class SimulatedWorld:
    """The true world as the robot would meet it: its state, stepped by an observation model
    whose noise is drawn from a random stream of its own (the seed's noise stream by default)."""

    def __init__(self, problem: Problem, world: int, model: ObservationModel, rng=None):
        self.model = model
        self.state = problem.initial_state(world)
        self.rng = rng

    def execute(self, seq: int, action: int, solver) -> Executed:
        step = self.model.step(self.state, action, self.rng)
        self.state = step.state
        return Executed(step.observation)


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
                on_step: Callable[[StepRecord], None] | None = None,
                world_noise: GroundNoise | None = None, noise_seed: int | None = None) -> EpisodeResult:
    """``settings``: the solver's record, or a map of fields over its defaults (None: defaults).
    ``world_noise``: how the simulated robot's sensor and actions fail, where not as the model
    says (a robot noisier than its model); drawn from the noise stream of ``noise_seed``
    (default: the episode's seed)."""
    sim, planner, solver = _solver(problem, algo, budget, seed, planner_config, settings, planner)
    if world is None:
        world = draw_world(problem, seed)
    model = solver.ctx.model if world_noise is None else ObservationModel(sim, world_noise)
    truth = SimulatedWorld(problem, world, model, noise_rng(seed if noise_seed is None else noise_seed))
    episode = Episode(solver, truth, max_steps, on_step)
    end = episode.run()
    planner_stats = dict(getattr(planner, "stats", {}) or {})
    return EpisodeResult(algo, seed, world, problem.world_facts(world), episode.steps, end.outcome == GOAL,
                         episode.cost, episode.action_names(), episode.seconds(), planner_stats, episode.trace)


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
    same so far hold the same solver and belief: one episode serves the group, and where the
    worlds of a group observe differently it is forked (:meth:`Episode.fork`), one copy per
    observation. Only under an iteration budget, with a deterministic observation model, is each
    run the one :func:`run_episode` makes: under a time budget both are samples (and a noisy
    sensor's draws would be each world's own).
    """
    sim, planner, solver = _solver(problem, algo, budget, seed, planner_config, settings, planner)
    model = solver.ctx.model
    if not model.deterministic:
        raise ValueError("the every-world runner needs a deterministic observation model")
    runs: dict[int, WorldRun] = {}
    # (episode, the worlds (index, P(w), state) that share its history)
    groups = [(Episode(solver, max_steps=max_steps), [(w, p, state) for w, p, state in problem.iter_worlds()])]
    while groups:
        episode, members = groups.pop()
        while True:
            end = episode.finished()
            if end is not None:
                actions = episode.action_names()
                for w, p, _state in members:
                    runs[w] = WorldRun(w, p, episode.steps, end.outcome == GOAL, episode.cost, actions)
                break
            action, _info = episode.decide()
            by_observation: dict[int, list] = {}
            for w, p, state in members:
                step = model.step(state, action)
                by_observation.setdefault(step.observation, []).append((w, p, step.state))
            observations = list(by_observation)
            for observation in observations[1:]:
                other = episode.fork()
                other.advance(action, observation)
                groups.append((other, by_observation[observation]))
            episode.advance(action, observations[0])
            members = by_observation[observations[0]]
    return [runs[w] for w in sorted(runs)]
