"""One task of ``portal serve`` on a thread of its own: its solver, its episode, its robot link.

A solver's ``act`` blocks for its budget or its jobs, so a thread per task keeps every solver as
it is while the tasks of different robots plan at once (the search is Python, so two tasks share
the GIL; the Fast Downward searches, where the time goes, run in the workers' processes). Jobs go
to the process's one worker pool (:meth:`~.worker_pool.WorkerPool.planner_for`).

The task runs the episode loop (:class:`~portal_service.episode.Episode`) with the robot as its
executor (:class:`~.exchange.RobotLink`). It journals each action before publishing it, under
the lock :meth:`TaskRunner.stop` takes, and each observation before the next decision; a task
resumed from the journal feeds its journaled steps to the episode (belief and solver) without
executing them, and sends the action that was in flight again with its seq.
"""

from __future__ import annotations

import logging
import threading
import time

from portal_service.episode import CONTRADICTED, GOAL, MAX_STEPS_REACHED, Episode, EpisodeStopped, StepRecord, \
    scalar_info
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


def belief_lines(belief: WorldBelief) -> dict[str, tuple[str, ...]]:
    """The belief per entity as a TaskFeedback carries it: "probability facts" per candidate."""
    return {name[:m.MAX_MAP_KEY_LEN]: tuple(f"{p:.4f} {' '.join(facts)}"[:m.MAX_TEXT_LEN]
                                            for facts, p in candidates)[:m.MAX_DETAIL_LIST]
            for name, candidates in belief.by_entity()[:m.MAX_MAP_ENTRIES]}


class TaskRunner:
    """One task on its own thread: its solver, its episode, its pool, its actions."""

    def __init__(self, server, task_id: str, submit: tm.TaskSubmit, problem: Problem, ref: ProblemRef,
                 resumed: list[tuple[int, str, dict | None]] | None = None):
        self.server = server
        self.task = task_id
        self.submit = submit
        self.robot = submit.robot
        self.problem = problem
        self.ref = ref
        self.sim = Simulator(problem)
        self.settings = settings_from_json(submit.algo, submit.settings or "{}")
        self.planner_config = planner_config(submit.algo, self.settings, server.planner_config)
        # A solver that takes no budget gets none, whatever was sent, so its recording verifies.
        self.budget = None if not spec(submit.algo).budgets else \
            Budget(iterations=submit.iterations) if submit.iterations else Budget(seconds=submit.seconds)
        self.resumed = resumed or []
        self.inbox = server.inbox_for(self)
        self.lock = threading.Lock()  # held from the cancel check to the publish of an action
        self.stopped: str | None = None  # why: "cancelled", "preempted" or "serve stopping"
        self.status = "running"
        self.outcome = ""
        self.episode: Episode | None = None
        self.started = time.perf_counter()
        self.first_action_at: float | None = None
        self.drops = m.DropCounter(f"task {task_id}")
        self.planner = None  # the task's TaskPlanner on the shared pool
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

    def stop(self, why: str) -> None:
        """No action of this task goes out after this returns."""
        with self.lock:
            if self.stopped is None:
                self.stopped = why

    def _check_stop(self) -> None:
        if self.stopped:
            raise EpisodeStopped(self.stopped)

    def _publish(self, msg: m.Action, new: bool) -> None:
        """Publish an action unless the task is stopped (checked under the lock :meth:`stop`
        takes); journaled first if ``new`` (not the same seq again)."""
        with self.lock:
            self._check_stop()
            if new:
                self.server.journal.write({"kind": "action", "task": self.task, "seq": msg.seq, "action": msg.action})
            self.action_pub.publish(msg)
        if self.first_action_at is None:
            self.first_action_at = time.perf_counter()
            self.server.first_action(self)

    def _observed(self, obs: m.Observation) -> None:
        self.server.journal.write({"kind": "observation", "task": self.task, "seq": obs.seq, "failed": obs.failed,
                                   "facts": list(obs.facts)})

    # ---- the task's thread ---------------------------------------------------------------------

    def _run(self) -> None:
        session = self.server.session
        result = None
        try:
            self.action_pub = MessagePublisher(session, keys.action_key(self.robot), m.Action)
            self.stats_pub = MessagePublisher(session, keys.stats_key(self.robot), m.Stats, block=False)
            self.event_pub = MessagePublisher(session, keys.event_key(self.robot), m.Event)
            self.feedback_pub = MessagePublisher(session, task_keys.feedback_key(self.robot), tm.TaskFeedback)
            self.pictures = EpisodePictures(session, self.robot, self.problem, episode=self.task)
            result = self._episode()
        except EpisodeStopped:
            pass
        except Exception as exc:  # a task's failure is its result, never serve's end
            log.exception("task %s failed", self.task)
            result = ("failed", f"{type(exc).__name__}: {exc}"[:4000])
        finally:
            self.server.release_inbox(self)
            if self.pictures is not None:
                self.pictures.close()
            if self.planner is not None:
                self.planner.close()
            self.server.definitions.unregister(self.problem.problem_id, self.task)
        if result is None:
            if self.stopped == "serve stopping":
                self.status = "interrupted"  # open in the journal: a restart resumes it
                self.server.done(self)
                return
            result = (self.stopped or "cancelled", "")
        self._finish(*result)

    def event(self, kind: str, detail: dict) -> None:
        self.event_pub.publish(m.Event(episode=self.task, kind=kind, detail=detail, stamp=time.time()))
        if self.pictures is not None:
            self.pictures.note(kind, detail)  # into the step's log picture

    def _finish(self, outcome: str, reason: str) -> None:
        self.status, self.outcome = "done", outcome
        self.server.journal.write({"kind": "end", "task": self.task, "outcome": outcome, "steps": self.steps})
        res = tm.TaskResult(task=self.task, outcome=outcome, reason=reason, steps=self.steps, cost=self.cost,
                            seconds=round(time.perf_counter() - self.started, 3), stamp=time.time())
        try:
            MessagePublisher(self.server.session, task_keys.result_key(self.robot), tm.TaskResult).publish(res)
            self.event("task_end", {"task": self.task, "outcome": outcome, "steps": self.steps})
        except Exception:  # serve's session closing under it: the journal has the end
            log.warning("task %s: could not publish its result", self.task)
        self.server.done(self)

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
                                                                  config=self.planner_config, on_event=self.event)
            self.server.pool.roster.wait_for(lambda alive: len(alive) > 0, timeout=10.0)
        solver = build_solver(sub.algo, self.problem, planner, sub.seed, self.settings, self.budget,
                              simulator=self.sim)
        exchange = ActionExchange(self.inbox, self.robot, self.task, self.problem.task.atom_index, self.drops,
                                  self.server.action_timeout, resend=lambda msg: self._publish(msg, False),
                                  check_stop=self._check_stop, log=log, label=f"task {self.task}: ",
                                  count_other_episodes=False)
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
        self.server.wait_for_robot(self.robot, self)
        end = episode.run(pending=(pending[0], self.problem.task.action_index[pending[1]]) if pending else None)
        if end.outcome == GOAL:
            return "goal", ""
        if end.outcome == MAX_STEPS_REACHED:
            return "not_reached", end.reason
        if end.outcome == CONTRADICTED:
            return "failed", end.reason
        raise EpisodeStopped(end.reason)
