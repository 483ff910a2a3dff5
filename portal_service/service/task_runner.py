"""One task of ``portal serve`` on a thread of its own: its solver, its episode, its robot link.

A solver's ``act`` blocks for its budget or its jobs, so a thread per task keeps every solver as
it is while the tasks of different robots plan at once (the search is Python, so two tasks share
the GIL; the Fast Downward searches, where the time goes, run in the workers' processes). Jobs go
to the process's one worker pool (:meth:`~.worker_pool.WorkerPool.planner_for`).

The thread first loads the task's problem through serve's one
:class:`~portal_service.admission.ProblemLoader` (a child process with a time and a memory
limit), off serve's request loop; a problem the loader refuses ends the task ``failed`` with the
refusal's reason. Then it runs the episode loop (:class:`~portal_service.episode.Episode`) with
the robot as its executor (:class:`~.exchange.RobotLink`). It journals each action before
publishing it, under the lock :meth:`TaskRunner.stop` takes, and each observation before the
next decision; a task resumed from the journal feeds its journaled steps to the episode (belief
and solver) without executing them, and sends the action that was in flight again with its seq.

A stop (cancel, preempt, serve stopping) ends whatever the thread is doing within a fraction of
a second: the load (its child is killed), the wait for the robot or for a worker (the task
planner's waits ask :meth:`TaskRunner.check_stop`), a decision whatever its budget (the solver's
budget clock asks it too), the wait for an observation.

A robot not heard from (its ``RobotState``) within serve's ``robot_timeout`` ends the task
``failed``, freeing its slot; one that falls silent mid-task (``SILENT_RESENDS`` re-sends of an
action and nothing heard from it since the action went out) too. A robot whose state comes while
an action has waited over ``RESEND_ON_STATE`` seconds for its answer has come back without
answering it (restarted): the action goes out again at once, not after ``action_timeout``.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

from portal_service.admission import LoadCancelled, particles_of
from portal_service.episode import CONTRADICTED, GOAL, MAX_STEPS_REACHED, Episode, EpisodeStopped, StepRecord, \
    scalar_info
from portal_service.errors import LimitError, PortalError, ProblemError
from portal_service.model.belief import WorldBelief
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.exchange import ActionExchange, RobotLink
from portal_service.service.pictures import EpisodePictures
from portal_service.solvers.base import Budget, budget_kind
from portal_service.solvers.registry import build_solver, needs_planner, planner_config, settings_from_json, \
    settings_json, spec
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport import task_keys
from portal_service.transport import task_messages as tm
from portal_service.transport.pubsub import MessagePublisher

log = logging.getLogger(__name__)

RESEND_ON_STATE = 0.5
"""Seconds an action waits for its answer before the robot's state, heard after it went out,
says the robot came back without it (restarted) and it is sent again."""
STATE_GRACE = 0.1
"""Seconds after such a state before the re-send: an observation sent just before the state, on
another subscriber's thread, is taken first."""
SILENT_RESENDS = 3
"""Re-sends of one action, with nothing heard from the robot since it went out, after which the
robot is taken to be gone and the task ends."""
WORKER_WAIT = 10.0
"""Seconds a task that plans with workers waits for one to be alive before it starts (then its
planner plans in-process)."""


class RobotSilent(PortalError):
    """The task's robot did not answer: not heard from in time, or silent mid-task."""


class LoadRefused(PortalError):
    """The task's problem was refused by the loader; ``kind`` is the refusal's kind
    ("limit" or "bad_problem"), ``str`` the reason its result carries."""

    def __init__(self, kind: str, reason: str):
        super().__init__(reason)
        self.kind = kind


def belief_lines(belief: WorldBelief) -> dict[str, tuple[str, ...]]:
    """The belief per entity as a TaskFeedback carries it: "probability facts" per candidate."""
    return {name[:m.MAX_MAP_KEY_LEN]: tuple(f"{p:.4f} {' '.join(facts)}"[:m.MAX_TEXT_LEN]
                                            for facts, p in candidates)[:m.MAX_DETAIL_LIST]
            for name, candidates in belief.by_entity()[:m.MAX_MAP_ENTRIES]}


def task_budget(submit: tm.TaskSubmit) -> Budget | None:
    """The budget a submit asks for; None for a solver that takes none, whatever was sent, so its
    recording verifies. Raises ValueError for a budget that is none (no iterations nor seconds)."""
    if not spec(submit.algo).budgets:
        return None
    return Budget(iterations=submit.iterations) if submit.iterations else Budget(seconds=submit.seconds)


@dataclass(frozen=True)
class TaskSummary:
    """What serve keeps of a task that ended (its runner, problem, solver and publishers freed):
    what ``task list`` and serve's summary say of it."""

    task: str
    robot: str
    status: str
    outcome: str
    steps: int
    jobs_per_worker: dict


class TaskRunner:
    """One task on its own thread: its problem, solver, episode, pool and actions."""

    def __init__(self, server, task_id: str, submit: tm.TaskSubmit, ref: ProblemRef,
                 resumed: list[tuple[int, str, dict | None]] | None = None):
        self.server = server
        self.task = task_id
        self.submit = submit
        self.robot = submit.robot
        self.ref = ref
        self.problem: Problem | None = None  # loaded on the task's thread
        self.sim: Simulator | None = None
        self.settings = settings_from_json(submit.algo, submit.settings or "{}")
        self.planner_config = planner_config(submit.algo, self.settings, server.planner_config)
        self.budget = task_budget(submit)
        self.resumed = resumed or []
        self.lock = threading.Lock()  # held from the cancel check to the publish of an action
        self.stopped: str | None = None  # why: "cancelled", "preempted" or "serve stopping"
        self.cancelled = threading.Event()  # set with ``stopped``: ends a load at once
        self.status = "running"
        self.outcome = ""
        self.refusal = ""  # the kind of the loader's refusal, if it refused the problem
        self.episode: Episode | None = None
        self.started = time.perf_counter()
        self.first_action_at: float | None = None
        self.drops = m.DropCounter(f"task {task_id}")
        self.planner = None  # the task's TaskPlanner on the shared pool
        self._publishers: list[MessagePublisher] = []
        self._in_flight: tuple[m.Action, float] | None = None  # the action awaiting its answer, sent when
        self._resends = 0  # of the action in flight
        self._state_resend_at = 0.0  # when a robot state last had it sent again
        self.pictures: EpisodePictures | None = None
        self.thread = threading.Thread(target=self._run, name=f"task-{task_id}", daemon=True)

    @property
    def steps(self) -> int:
        if self.episode is not None:
            return self.episode.steps
        return len([s for s in self.resumed if s[2] is not None])

    @property
    def cost(self) -> float:
        return float(self.episode.cost) if self.episode is not None else 0.0

    @property
    def jobs_per_worker(self) -> dict:
        return dict(sorted(self.planner.jobs_sent.items())) if self.planner is not None else {}

    def summary(self) -> TaskSummary:
        return TaskSummary(self.task, self.robot, self.status, self.outcome, self.steps, self.jobs_per_worker)

    def stop(self, why: str) -> None:
        """No action of this task goes out after this returns; whatever the task's thread is
        doing ends within a fraction of a second."""
        with self.lock:
            if self.stopped is None:
                self.stopped = why
        self.cancelled.set()

    def check_stop(self) -> None:
        """Raises :class:`EpisodeStopped` once the task is stopped: what every wait of the task
        and the solver's budget clock ask (:data:`portal_service.solvers.base.Stop`)."""
        if self.stopped:
            raise EpisodeStopped(self.stopped)

    def _publish(self, msg: m.Action, new: bool) -> None:
        """Publish an action unless the task is stopped (checked under the lock :meth:`stop`
        takes); journaled first if ``new`` (not the same seq again). A robot silent through
        ``SILENT_RESENDS`` re-sends of it is taken to be gone (:class:`RobotSilent`)."""
        now = time.perf_counter()
        if new or self._in_flight is None or self._in_flight[0].seq != msg.seq:
            self._in_flight, self._resends = (msg, now), 0
        else:
            if self._resends >= SILENT_RESENDS and self.server.last_heard(self.robot) < self._in_flight[1]:
                raise RobotSilent(f"robot {self.robot} did not answer: nothing heard from it in {self._resends} "
                                  f"re-sends of action {msg.seq}")
            self._resends += 1
        with self.lock:
            self.check_stop()
            if new:
                self.server.journal.write({"kind": "action", "task": self.task, "seq": msg.seq, "action": msg.action})
            self.action_pub.publish(msg)
        if self.first_action_at is None:
            self.first_action_at = time.perf_counter()
            self.server.first_action(self)

    def _observed(self, obs: m.Observation) -> None:
        self._in_flight = None
        self.server.journal.write({"kind": "observation", "task": self.task, "seq": obs.seq, "failed": obs.failed,
                                   "facts": list(obs.facts)})

    def _wait_turn(self) -> None:
        """Each turn of the wait for an observation: stop if the task is stopped; send the action
        in flight again at once if the robot's state, heard after it went out, says the robot
        came back without answering it (see the module doc)."""
        self.check_stop()
        if self._in_flight is None:
            return
        msg, sent_at = self._in_flight
        now = time.perf_counter()
        heard = self.server.last_heard(self.robot)
        if (now - sent_at > RESEND_ON_STATE and heard > sent_at + RESEND_ON_STATE and now - heard > STATE_GRACE
                and heard > self._state_resend_at):
            log.info("task %s: robot %s is back without answering action %d; sending it again",
                     self.task, self.robot, msg.seq)
            self._state_resend_at = heard
            self._publish(msg, False)

    # ---- the task's thread ---------------------------------------------------------------------

    def _publisher(self, key: str, msg_type, **kwargs) -> MessagePublisher:
        pub = MessagePublisher(self.server.session, key, msg_type, **kwargs)
        self._publishers.append(pub)
        return pub

    def _run(self) -> None:
        result = None
        try:
            self.inbox = self.server.inbox_for(self)
            self.action_pub = self._publisher(keys.action_key(self.robot), m.Action)
            self.stats_pub = self._publisher(keys.stats_key(self.robot), m.Stats, block=False)
            self.event_pub = self._publisher(keys.event_key(self.robot), m.Event)
            self.feedback_pub = self._publisher(task_keys.feedback_key(self.robot), tm.TaskFeedback)
            self._load()
            self.pictures = EpisodePictures(self.server.session, self.robot, self.problem, episode=self.task)
            result = self._episode()
        except (EpisodeStopped, LoadCancelled):
            pass
        except LoadRefused as exc:
            self.refusal = exc.kind
            result = ("failed", str(exc))
        except RobotSilent as exc:
            log.warning("task %s: %s", self.task, exc)
            result = ("failed", str(exc))
        except Exception as exc:  # a task's failure is its result, never serve's end
            log.exception("task %s failed", self.task)
            result = ("failed", f"{type(exc).__name__}: {exc}"[:4000])
        finally:
            self.server.release_inbox(self)
            if self.pictures is not None:
                self.pictures.close()
            if self.planner is not None:
                self.planner.close()
            if self.problem is not None:
                self.server.definitions.unregister(self.problem.problem_id, self.task)
        if result is None:
            if self.stopped == "serve stopping":
                self.status = "interrupted"  # open in the journal: a restart resumes it
                self._free()
                self.server.done(self)
                return
            result = (self.stopped or "cancelled", "")
        self._finish(*result)

    def _load(self) -> None:
        """The task's problem, through serve's loader (a child process with its limits first);
        a ``task_loading`` event says it began."""
        self.event("task_loading", {"task": self.task, "kind": self.ref.kind, "problem": self.ref.name or "<inline>"})
        try:
            self.problem, _sizes = self.server.loader.load(self.ref, particles_of(self.settings),
                                                           cancel=self.cancelled)
        except LimitError as exc:
            raise LoadRefused("limit", f"over a limit ({exc.limit}): {exc}"[:4000]) from None
        except (ProblemError, ValueError, OSError) as exc:
            raise LoadRefused("bad_problem", f"bad problem: {exc}"[:4000]) from None
        self.sim = Simulator(self.problem)

    def event(self, kind: str, detail: dict) -> None:
        self.event_pub.publish(m.Event(episode=self.task, kind=kind, detail=detail, stamp=time.time()))
        if self.pictures is not None:
            self.pictures.note(kind, detail)  # into the step's log picture

    def _finish(self, outcome: str, reason: str) -> None:
        self.status, self.outcome = "done", outcome
        self.server.journal.write({"kind": "end", "task": self.task, "outcome": outcome, "steps": self.steps})
        res = tm.TaskResult(task=self.task, outcome=outcome, reason=reason, steps=self.steps, cost=self.cost,
                            seconds=round(time.perf_counter() - self.started, 3), stamp=time.time())
        # The robot is free before anyone hears of the result: a submit its client sends on it is
        # taken after this, in serve's one queue.
        self.server.done(self)
        try:
            with MessagePublisher(self.server.session, task_keys.result_key(self.robot), tm.TaskResult) as pub:
                pub.publish(res)
            self.event("task_end", {"task": self.task, "outcome": outcome, "steps": self.steps})
        except Exception:  # serve's session closing under it: the journal has the end
            log.warning("task %s: could not publish its result", self.task)
        self._free()

    def _free(self) -> None:
        """Let go of what the task held (its publishers; its problem, solver and episode go with
        the runner once serve keeps only its summary)."""
        for pub in self._publishers:
            pub.close()
        self._publishers.clear()

    def _on_step(self, record: StepRecord) -> None:
        info = scalar_info({**record.info, "steps": record.step})
        seq = self.episode.seq
        last = self.link.last
        self.stats_pub.publish(m.Stats(seq=seq, episode=self.task, payload=info))
        if record.surprise:
            self.event("unexpected_observation", {"seq": seq, "action": record.action,
                                                  "observation": record.observation[:m.MAX_TEXT_LEN],
                                                  "recovery": record.surprise[:m.MAX_TEXT_LEN]})
        self.feedback_pub.publish(tm.TaskFeedback(
            task=self.task, seq=seq, action=record.action, failed=last.failed, facts=last.facts, stats=info,
            belief=belief_lines(self.episode.belief), stamp=time.time()))
        self.pictures.after_step(record, self.episode.belief, seq=seq)

    def _unknown(self, obs: m.Observation, atoms: list[str]) -> None:
        log.warning("task %s: observation %d names atoms the task does not have: %s", self.task, obs.seq, atoms)
        self.event("unexpected_observation", {"seq": obs.seq, "action": obs.action,
                                              "unknown_atoms": tuple(a[:m.MAX_TEXT_LEN]
                                                                     for a in atoms[:m.MAX_DETAIL_LIST])})

    def _episode(self):
        sub = self.submit
        planner = None
        self.server.definitions.register(self.problem.problem_id, self.task, self.submit.problem)
        if needs_planner(sub.algo, self.settings):
            self.planner = planner = self.server.pool.planner_for(self.task, self.problem, robot=self.robot,
                                                                  config=self.planner_config, on_event=self.event,
                                                                  stop=self.check_stop)
            self._wait_for_a_worker()
        solver = build_solver(sub.algo, self.problem, planner, sub.seed, self.settings, self.budget,
                              simulator=self.sim, stop=self.check_stop)
        exchange = ActionExchange(self.inbox, self.robot, self.task, self.problem.task.atom_index, self.drops,
                                  self.server.action_timeout, resend=lambda msg: self._publish(msg, False),
                                  check_stop=self._wait_turn, log=log, label=f"task {self.task}: ",
                                  count_other_episodes=False, idle=planner.hear_events if planner else None)
        pending = next(((seq, name) for seq, name, obs in self.resumed if obs is None), None)
        self.link = RobotLink(exchange, self.sim, self.task, self._publish, self._observed, self._unknown,
                              resent=pending[0] if pending else 0)
        self.episode = episode = Episode(solver, self.link, sub.max_steps, self._on_step, stop=lambda: self.stopped)
        seq = 0
        for seq, name, obs in self.resumed:  # rebuild the belief from what the robot executed
            if obs is None:
                break
            observation = self.sim.encode_observation(bool(obs["failed"]), list(obs["facts"]))
            episode.advance(self.problem.task.action_index[name], observation, report=False)
            episode.seq = seq
        kind = "task_resumed" if self.resumed else "task_start"
        self.event(kind, {**self.ref.record(), "task": self.task, "algo": sub.algo, "solver_seed": sub.seed, "iterations": sub.iterations,
                          "seconds": float(sub.seconds), "budget": budget_kind(self.budget),
                          "planner_config": self.planner_config, "problem_id": self.problem.problem_id,
                          "solver_settings": settings_json(self.settings), "steps": self.steps, "seq": seq})
        self.server.wait_for_robot(self.robot, self)  # RobotSilent after serve's robot_timeout
        end = episode.run(pending=(pending[0], self.problem.task.action_index[pending[1]]) if pending else None)
        if end.outcome == GOAL:
            return "goal", ""
        if end.outcome == MAX_STEPS_REACHED:
            return "not_reached", end.reason
        if end.outcome == CONTRADICTED:
            return "failed", end.reason
        raise EpisodeStopped(end.reason)

    def _wait_for_a_worker(self) -> None:
        """Until a worker is alive, at most ``WORKER_WAIT`` seconds (then the task's planner
        plans in-process), looking at the stop on every turn."""
        deadline = time.perf_counter() + WORKER_WAIT
        roster = self.server.pool.roster
        if not roster.alive():
            self.event("waiting_for_worker", {"task": self.task, "seconds": WORKER_WAIT})
        while time.perf_counter() < deadline:
            self.check_stop()
            if roster.wait_for(lambda alive: len(alive) > 0, timeout=0.05):
                return
