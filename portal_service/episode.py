"""The episode loop, the one every caller drives: ``portal run`` (a simulated world), the every-world
runner (a group of worlds at once), the coordinator and ``portal serve`` (a robot over Zenoh) and
``portal replay --verify`` (a recording).

Per step: if the episode is over, stop; else the solver decides (``act``), the action is executed
where the caller says (:class:`Executor`: it returns the observation, and may let the solver
ponder meanwhile), then the episode's one belief is updated with the observation and the solver
after it (:meth:`Episode.advance`). The loop owns what every caller must agree on:

- **the goal test**: the goal holds in every world the belief holds (the robot *knows* it is done;
  a robot's own "reached" flag is about its own problem, which a task's need not be);
- **the cost**: the sum of the executed actions' costs, failed ones included;
- **the step record** (:class:`StepRecord`) handed to ``on_step`` after every step;
- **the stop conditions**: the goal, ``max_steps`` actions, the caller's stop (a cancel, a
  shutdown), which :class:`EpisodeStopped` carries out of a wait, or observations the model
  cannot explain, ``MAX_SURPRISES_IN_A_ROW`` of them in a row.

One observation no world explains does not end the episode: the belief recovers and the step
record says so (``surprise``).
"""

from __future__ import annotations

import copy
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Protocol

from portal_service.defaults import MAX_STEPS
from portal_service.model.belief import Surprise
from portal_service.solvers.base import OnlineSolver, fork

GOAL, MAX_STEPS_REACHED, STOPPED, CONTRADICTED = "goal", "max_steps", "stopped", "contradicted"
# Observations in a row that no world explained before the episode ends: one may be a sensor's
# glitch the belief recovers from; several in a row say the model does not describe this robot
# (it is not where the problem says, say), and acting on such a belief only wanders.
MAX_SURPRISES_IN_A_ROW = 3


class EpisodeStopped(Exception):
    """The caller stopped the episode (cancelled, preempted, shutting down); ``str`` says why."""


@dataclass(frozen=True)
class Executed:
    """What executing one action gave: its observation, and what the wait adds to the step's info
    (iterations pondered meanwhile, for one)."""

    observation: int
    info: dict = field(default_factory=dict)


class Executor(Protocol):
    """Where a real step happens: the simulated world, a robot over Zenoh, a recording."""

    def execute(self, seq: int, action: int, solver: OnlineSolver) -> Executed:
        """Execute ``action`` (the episode's ``seq``-th) and return its observation; raises
        :class:`EpisodeStopped` if the episode must end while waiting."""
        ...


@dataclass
class StepRecord:
    step: int
    action: str
    observation: str
    info: dict
    surprise: str = ""  # how the belief recovered from an observation no world explained


@dataclass(frozen=True)
class EpisodeEnd:
    outcome: str  # GOAL, MAX_STEPS_REACHED, STOPPED or CONTRADICTED
    reason: str = ""


def scalar_info(info: dict) -> dict:
    """The statistics of a step that a message can carry (scalars only)."""
    return {k: v for k, v in info.items() if isinstance(v, (int, float, str, bool))}


class Episode:
    """One episode of a solver: its belief (the solver's context holds it), its steps and cost."""

    def __init__(self, solver: OnlineSolver, executor: Executor | None = None, max_steps: int = MAX_STEPS,
                 on_step: Callable[[StepRecord], None] | None = None,
                 stop: Callable[[], str | None] | None = None):
        """``stop``: returns why the episode must end now (a cancel), or None; asked before each
        decision and after it, so no action goes out once it answers."""
        self.solver = solver
        self.executor = executor
        self.max_steps = max_steps
        self.on_step = on_step
        self.stop = stop
        ctx = solver.ctx
        self.problem = ctx.problem
        self.sim = ctx.simulator
        self.belief = ctx.belief
        self.seq = 0  # actions decided (and sent)
        self.actions: list[int] = []  # actions executed
        self.cost = 0
        self.trace: list[StepRecord] = []
        self.surprises_in_a_row = 0
        self.started = time.perf_counter()

    @property
    def steps(self) -> int:
        return len(self.actions)

    def action_names(self) -> list[str]:
        return [self.problem.task.actions[a].name for a in self.actions]

    def seconds(self) -> float:
        return round(time.perf_counter() - self.started, 3)

    # ---- the pieces of a step ---------------------------------------------------------------

    def finished(self) -> EpisodeEnd | None:
        if self.surprises_in_a_row >= MAX_SURPRISES_IN_A_ROW:
            last = self.trace[-1]
            return EpisodeEnd(CONTRADICTED, f"{self.surprises_in_a_row} observations in a row contradict the model "
                                            f"(the last: {last.observation} after {last.action})")
        if self.belief.goal_reached():
            return EpisodeEnd(GOAL)
        if len(self.actions) >= self.max_steps:
            return EpisodeEnd(MAX_STEPS_REACHED, f"{self.max_steps} steps without reaching the goal")
        return None

    def _check_stop(self) -> None:
        why = self.stop() if self.stop is not None else None
        if why:
            raise EpisodeStopped(why)

    def decide(self) -> tuple[int, dict]:
        """The solver's next action and its statistics; the episode's ``seq`` advances."""
        self._check_stop()
        action, info = self.solver.act()
        self._check_stop()
        self.seq += 1
        return action, info

    def advance(self, action: int, observation: int, info: dict | None = None, report: bool = True) -> StepRecord:
        """The real step happened: update the belief, then the solver; count its cost; record
        it (and hand it to ``on_step`` if ``report``)."""
        surprise = self.belief.update(action, observation)
        self.solver.update(action, observation)
        self.actions.append(action)
        self.cost += self.sim.cost(action)
        record = StepRecord(len(self.actions), self.problem.task.actions[action].name,
                            self.sim.describe_observation(observation), dict(info or {}),
                            _surprise_text(self.sim, surprise))
        self.trace.append(record)
        self.surprises_in_a_row = self.surprises_in_a_row + 1 if surprise is not None else 0
        if report and self.on_step is not None:
            self.on_step(record)
        return record

    # ---- the loop ---------------------------------------------------------------------------

    def run(self, pending: tuple[int, int] | None = None) -> EpisodeEnd:
        """Step until the episode is over. ``pending``: (seq, action) of an action already sent
        whose observation has not come (a resumed task): it is executed first, with its seq."""
        try:
            while True:
                if pending is None:
                    end = self.finished()
                    if end is not None:
                        return end
                    action, info = self.decide()
                    seq = self.seq
                else:
                    (seq, action), pending, info = pending, None, {"resumed": True}
                    self.seq = max(self.seq, seq)
                executed = self.executor.execute(seq, action, self.solver)
                self.advance(action, executed.observation, {**info, **executed.info})
        except EpisodeStopped as stopped:
            return EpisodeEnd(STOPPED, str(stopped))

    def fork(self) -> "Episode":
        """An independent copy at this history (the every-world runner's worlds that observe
        differently from here on): solver and belief copied together, the rest shared."""
        other = copy.copy(self)
        other.solver = fork(self.solver)
        other.belief = other.solver.ctx.belief
        other.actions = list(self.actions)
        other.trace = list(self.trace)
        return other

    def summary(self) -> dict:
        return {"steps": self.steps, "cost": self.cost, "actions": self.action_names(),
                "trace": [asdict(t) for t in self.trace]}


def _surprise_text(sim, surprise: Surprise | None) -> str:
    if surprise is None:
        return ""
    return (f"observation {sim.describe_observation(surprise.observation)} explained by no world; kept the "
            f"{surprise.kept} closest (disagreeing on {surprise.disagreement})")
