"""``portal serve``: one long-running coordinator for many robots, each one task at a time.

Tasks arrive as queries (the task interface, ``transport/task_messages.py``); the queryables'
callbacks only enqueue, and one loop thread (:meth:`TaskServer.serve`) answers them, in order.
Each accepted task runs on a thread of its own (:class:`TaskRunner`): its solver's ``act`` and
``plan`` block for a budget or a job, and a thread per task keeps every solver unchanged while
the tasks of different robots plan at once (the search is Python, so two tasks share the GIL;
the Fast Downward searches, where the time goes, run in the workers' processes). Jobs go to
the one worker pool of the process (:meth:`~.worker_pool.WorkerPool.planner_for`, which shares
the workers fairly between the tasks); a worker that has not seen a task fetches its
definition from serve (:class:`~.task_definitions.TaskDefinitions`), by the content hash the
jobs name it by.

A task's thread journals each action before publishing it and each observation before the
next decision (:mod:`.journal`); a serve restarted on the same journal rebuilds every open
task's belief from it (the exact world filter and the solver's own update), publishes the
action that was in flight again with its seq (the robot answers a duplicate from memory, never
executing it twice) and carries on with the next seq.

A submit is answered once per request id: a client whose query timed out asks again with the
same ``TaskSubmit.request``, and serve answers the repeat with the reply it gave (the task it
accepted, or the refusal) instead of starting a second task, as an action server does with a
goal id. The accepted ones hold across a restart (the journal has each task's submit, its
request id with it); a cancel is journaled before it is answered, so a repeated cancel, and
one after a restart, answers as the first did.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
import uuid
from collections import OrderedDict
from pathlib import Path

from portal_service.defaults import ACTION_TIMEOUT, JOB_TIMEOUT
from portal_service.errors import ProblemError
from portal_service.model.belief import WorldFilter
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG
from portal_service.service.exchange import ActionExchange
from portal_service.service.journal import TaskJournal
from portal_service.service.task_definitions import TaskDefinitions
from portal_service.service.task_problem import load_task_problem
from portal_service.service.worker_pool import WorkerPool
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import (SOLVERS, build_solver, needs_planner, planner_config, settings_from_json,
                                             settings_json)
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport import task_keys
from portal_service.transport import task_messages as tm
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import ZenohOptions, close_session, open_session

log = logging.getLogger(__name__)

MAX_TASKS = 32  # tasks running at once; a submit past it is refused ("over a limit")
MAX_REQUESTS = 4096  # submit request ids remembered, the oldest forgotten first
ROBOT_FRESH = 3.0  # a robot heard from within this many seconds is there: its first action goes out at once


class TaskStopped(Exception):
    """The task was cancelled, preempted, or serve is stopping."""


def _scalar_info(info: dict) -> dict:
    return {k: v for k, v in info.items() if isinstance(v, (int, float, str, bool))}


def belief_by_entity(problem: Problem, wfilter: WorldFilter) -> dict[str, tuple[str, ...]]:
    """The probability of each candidate of each entity under the exact world filter."""
    if not wfilter.exact or not len(wfilter):
        return {}
    post = wfilter.posterior()
    out: dict[str, tuple[str, ...]] = {}
    sums = [[0.0] * r for r in problem.radix]
    for world, p in zip(wfilter.worlds, post):
        for i, d in enumerate(problem.world_choice(int(world))):
            sums[i][d] += float(p)
    for ent, probs in zip(problem.uncertainty.entities[:m.MAX_MAP_ENTRIES], sums):
        out[ent.name[:m.MAX_MAP_KEY_LEN]] = tuple(f"{p:.4f} {' '.join(c.facts)}"[:m.MAX_TEXT_LEN]
                                                  for p, c in zip(probs, ent.candidates))[:m.MAX_DETAIL_LIST]
    return out


class TaskRunner:
    """One task on its own thread: its solver, its belief, its pool, its actions."""

    def __init__(self, server: "TaskServer", task_id: str, submit: tm.TaskSubmit, problem: Problem, spec: dict,
                 source: m.ProblemSource, resumed: list[tuple[int, str, dict | None]] | None = None):
        self.server = server
        self.task = task_id
        self.submit = submit
        self.robot = submit.robot
        self.problem = problem
        self.spec = spec
        self.source = source
        self.sim = Simulator(problem)
        self.settings = settings_from_json(submit.algo, submit.settings or "{}")
        self.planner_config = planner_config(submit.algo, self.settings, server.planner_config)
        self.budget = Budget(iterations=submit.iterations) if submit.iterations else Budget(seconds=submit.seconds)
        self.resumed = resumed or []
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.lock = threading.Lock()  # held from the cancel check to the publish of an action
        self.stopped: str | None = None  # why: "cancelled", "preempted" or "serve stopping"
        self.status = "running"
        self.outcome = ""
        self.steps = len([s for s in self.resumed if s[2] is not None])
        self.cost = 0.0
        self.started = time.perf_counter()
        self.first_action_at: float | None = None
        self.drops = m.DropCounter(f"task {task_id}")
        self.planner = None  # the task's TaskPlanner on the shared pool
        self.thread = threading.Thread(target=self._run, name=f"task-{task_id}", daemon=True)

    def stop(self, why: str) -> None:
        """No action of this task goes out after this returns."""
        with self.lock:
            if self.stopped is None:
                self.stopped = why

    def _check_stop(self) -> None:
        if self.stopped:
            raise TaskStopped(self.stopped)

    def _publish(self, msg: m.Action, journal: bool = False) -> None:
        """Publish an action unless the task is stopped (checked under the lock :meth:`stop`
        takes); journaled first if ``journal`` (a new action; not the same seq again)."""
        with self.lock:
            self._check_stop()
            if journal:
                self.server.journal.write({"kind": "action", "task": self.task, "seq": msg.seq, "action": msg.action})
            self.action_pub.publish(msg)

    # ---- the task's thread ---------------------------------------------------------------------

    def _run(self) -> None:
        session = self.server.session
        akey = keys.action_key(self.robot)
        subs = []
        result = None
        try:
            self.action_pub = MessagePublisher(session, akey, m.Action)
            self.stats_pub = MessagePublisher(session, keys.stats_key(self.robot), m.Stats, block=False)
            self.event_pub = MessagePublisher(session, keys.event_key(self.robot), m.Event)
            self.feedback_pub = MessagePublisher(session, task_keys.feedback_key(self.robot), tm.TaskFeedback)
            subs.append(session.declare_subscriber(keys.observation_key(self.robot),
                                                   lambda s: self.inbox.put((str(s.key_expr), bytes(s.payload)))))
            result = self._episode()
        except TaskStopped:
            pass
        except Exception as exc:  # a task's failure is its result, never serve's end
            log.exception("task %s failed", self.task)
            result = ("failed", f"{type(exc).__name__}: {exc}"[:4000])
        finally:
            for sub in subs:
                sub.undeclare()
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

    def _finish(self, outcome: str, reason: str) -> None:
        self.status, self.outcome = "done", outcome
        self.server.journal.write({"kind": "end", "task": self.task, "outcome": outcome, "steps": self.steps})
        res = tm.TaskResult(task=self.task, outcome=outcome, reason=reason, steps=self.steps, cost=float(self.cost),
                            seconds=round(time.perf_counter() - self.started, 3), stamp=time.time())
        try:
            MessagePublisher(self.server.session, task_keys.result_key(self.robot), tm.TaskResult).publish(res)
            self.event("task_end", {"task": self.task, "outcome": outcome, "steps": self.steps})
        except Exception:  # serve's session closing under it: the journal has the end
            log.warning("task %s: could not publish its result", self.task)
        self.server.done(self)

    def _reached(self, wfilter: WorldFilter, last_obs: m.Observation | None) -> bool:
        """The goal holds in every world consistent with the history (the robot's own flag is
        for its own problem's goal, which a task's need not be)."""
        if wfilter.exact:
            return bool(len(wfilter)) and all(self.sim.is_goal(s) for s in wfilter.states)
        return bool(last_obs and last_obs.reached_goal)

    def _episode(self):
        sub = self.submit
        planner = None
        self.server.definitions.register(self.problem.problem_id, self.task, self.source)
        if needs_planner(sub.algo, self.settings):
            self.planner = planner = self.server.pool.planner_for(self.task, self.problem, robot=self.robot,
                                                                  config=self.planner_config, on_event=self.event)
            self.server.pool.roster.wait_for(lambda alive: len(alive) > 0, timeout=10.0)
        solver = build_solver(sub.algo, self.problem, planner, sub.seed, self.settings, self.budget,
                              simulator=self.sim)
        wfilter = WorldFilter(self.problem, self.sim)
        seq, pending = 0, None
        for seq, name, obs in self.resumed:  # rebuild the belief from what the robot executed
            action = self.problem.task.action_index[name]
            if obs is None:
                pending = m.Action(seq=seq, episode=self.task, action=name, stamp=time.time())
                break
            observation = self.sim.encode_observation(bool(obs["failed"]), list(obs["facts"]))
            solver.update(action, observation)
            wfilter.update(action, observation)
            self.cost += self.sim.plan_cost([action])
        kind = "task_resumed" if self.resumed else "task_start"
        self.event(kind, {**{k: v for k, v in self.spec.items() if isinstance(v, (str, int, float))},
                          # "seed" stays the spec's (the generator's, as load_recorded reads it)
                          "task": self.task, "algo": sub.algo, "solver_seed": sub.seed, "iterations": sub.iterations,
                          "seconds": float(sub.seconds), "planner_config": self.planner_config,
                          "problem_id": self.problem.problem_id, "solver_settings": settings_json(self.settings),
                          "steps": self.steps, "seq": seq})
        self.server.wait_for_robot(self.robot, self)
        exchange = ActionExchange(self.inbox, self.robot, self.task, self.problem.task.atom_index, self.drops,
                                  self.server.action_timeout, resend=self._publish, check_stop=self._check_stop,
                                  log=log, label=f"task {self.task}: ", count_other_episodes=False)
        last_obs = None
        while True:
            if pending is None:
                if self._reached(wfilter, last_obs):
                    return "goal", ""
                if self.steps >= sub.max_steps:
                    return "not_reached", f"{sub.max_steps} steps without reaching the goal"
                action_index, info = solver.act()
                seq += 1
                name = self.problem.task.actions[action_index].name
                msg = m.Action(seq=seq, episode=self.task, action=name, stamp=time.time())
                self._publish(msg, journal=True)
            else:  # the action in flight when serve died: the same seq again
                msg, pending, info = pending, None, {"resumed": True}
                action_index = self.problem.task.action_index[msg.action]
                self._publish(msg)
            if self.first_action_at is None:
                self.first_action_at = time.perf_counter()
                self.server.first_action(self)
            obs, pondered = exchange.await_observation(solver, msg)
            self.server.journal.write({"kind": "observation", "task": self.task, "seq": obs.seq,
                                       "failed": obs.failed, "facts": list(obs.facts)})
            observation = self.sim.encode_observation(obs.failed, list(obs.facts))
            solver.update(action_index, observation)
            wfilter.update(action_index, observation)
            self.steps += 1
            self.cost += self.sim.plan_cost([action_index])
            last_obs = obs
            info = _scalar_info({**info, "pondered": pondered, "steps": self.steps})
            self.stats_pub.publish(m.Stats(seq=seq, episode=self.task, payload=info))
            self.feedback_pub.publish(tm.TaskFeedback(
                task=self.task, seq=seq, action=msg.action, failed=obs.failed, facts=obs.facts, stats=info,
                belief=belief_by_entity(self.problem, wfilter), stamp=time.time()))


class TaskServer:
    """The loop that answers submit, cancel and list, and owns the task threads."""

    def __init__(self, options: ZenohOptions, journal: str | Path, planner_config: str = DEFAULT_CONFIG, job_timeout: float = JOB_TIMEOUT,
                 action_timeout: float = ACTION_TIMEOUT, max_tasks: int = MAX_TASKS):
        self.options = options
        self.journal_path = Path(journal)
        self.planner_config = planner_config
        self.job_timeout = job_timeout
        self.action_timeout = action_timeout
        self.max_tasks = max_tasks
        self.requests: queue.SimpleQueue = queue.SimpleQueue()
        self.tasks: dict[str, TaskRunner] = {}
        self.by_robot: dict[str, TaskRunner] = {}  # the robot's running task
        self.refused: dict[str, int] = {}
        self.accepted = 0
        self.repeats = 0  # submits answered from memory (a retry of one already answered)
        self.answered: OrderedDict[str, tuple[str, tm.TaskReply]] = OrderedDict()  # request -> (fingerprint, reply)
        self.finished: dict[str, tuple[str, str]] = {}  # journaled before this start: task -> (robot, outcome)
        self.robot_seen: dict[str, float] = {}
        self._seen_cond = threading.Condition()
        self.started_at = time.perf_counter()
        self.first_action_seconds: float | None = None
        self.session = None
        self.journal: TaskJournal | None = None
        self.pool: WorkerPool | None = None
        self.definitions: _Definitions | None = None

    # ---- called from task threads --------------------------------------------------------------

    def done(self, runner: TaskRunner) -> None:
        self.requests.put(("done", runner))

    def first_action(self, runner: TaskRunner) -> None:
        if self.first_action_seconds is None:
            self.first_action_seconds = round(time.perf_counter() - self.started_at, 3)
            log.info("first action %.3f s after start", self.first_action_seconds)

    def wait_for_robot(self, robot: str, runner: TaskRunner, timeout: float = 60.0) -> None:
        """Until the robot is heard from (its state), so its first action is not sent into the void."""
        deadline = time.perf_counter() + timeout
        with self._seen_cond:
            while time.perf_counter() - self.robot_seen.get(robot, -1e9) > ROBOT_FRESH:
                if runner.stopped:
                    raise TaskStopped(runner.stopped)
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise RuntimeError(f"no robot answered on {keys.state_key(robot)} within {timeout:g} s")
                self._seen_cond.wait(min(left, 0.1))

    def _on_state(self, sample) -> None:
        info = keys.parse_key(str(sample.key_expr))
        if info is not None:
            with self._seen_cond:
                self.robot_seen[info.robot] = time.perf_counter()
                self._seen_cond.notify_all()

    # ---- the loop ----------------------------------------------------------------------------------

    def serve(self, stop: threading.Event, ready=None) -> dict:
        self.session = open_session(self.options)
        self.journal = TaskJournal(self.journal_path)
        queryables = []
        try:
            self.pool = WorkerPool(self.session, self.planner_config, job_timeout=self.job_timeout)
            self.definitions = _Definitions(TaskDefinitions(self.session))
            states = self.session.declare_subscriber(task_keys.ALL_ROBOT_STATES, self._on_state)
            for kind, key in (("submit", task_keys.SUBMIT), ("cancel", task_keys.CANCEL), ("list", task_keys.LIST)):
                queryables.append(self.session.declare_queryable(
                    key, lambda query, kind=kind: self.requests.put((kind, query))))
            self._resume()
            if ready is not None:
                ready()
            while not stop.is_set():
                try:
                    kind, item = self.requests.get(timeout=0.1)
                except queue.Empty:
                    continue
                self._handle(kind, item)
            for runner in list(self.tasks.values()):
                if runner.status == "running":
                    runner.stop("serve stopping")
            for runner in list(self.tasks.values()):
                runner.thread.join(10.0)
            states.undeclare()
            for q in queryables:
                q.undeclare()
            return self.summary()
        finally:
            if self.definitions is not None:
                self.definitions.close()
            if self.pool is not None:
                self.pool.close()
            self.journal.close()
            close_session(self.session)

    def summary(self) -> dict:
        return {"accepted": self.accepted, "refused": dict(sorted(self.refused.items())), "repeats": self.repeats,
                "first_action_seconds": self.first_action_seconds,
                "tasks": {t: {"robot": r.robot, "status": r.status, "outcome": r.outcome, "steps": r.steps,
                              "jobs_per_worker": dict(sorted(r.planner.jobs_sent.items())) if r.planner else {}}
                          for t, r in self.tasks.items()}}

    def _handle(self, kind: str, item) -> None:
        if kind == "done":
            if self.by_robot.get(item.robot) is item:
                del self.by_robot[item.robot]
            return
        try:
            if kind == "submit":
                reply = self._submit(item.payload)
            elif kind == "cancel":
                reply = self._cancel(item.payload)
            else:
                reply = self._list()
            item.reply(item.key_expr, reply.encode())
        except Exception:  # a reply to a query that timed out, a session closing: log and go on
            log.exception("could not answer a %s query", kind)

    def _refuse(self, kind: str, reason: str, task: str = "") -> tm.TaskReply:
        self.refused[kind] = self.refused.get(kind, 0) + 1
        log.warning("refused a request (%s): %s", kind, reason)
        return tm.TaskReply(accepted=False, task=task, reason=reason, stamp=time.time())

    def _submit(self, payload) -> tm.TaskReply:
        try:
            submit = tm.decode_task(bytes(payload) if payload is not None else b"", tm.TaskSubmit)
        except tm.TaskMessageError as exc:
            return self._refuse(exc.kind, f"{exc.kind}: {exc.reason}")
        if not submit.request:
            return self._decide(submit)
        fingerprint = submit.fingerprint()
        known = self.answered.get(submit.request)
        if known is not None:
            if known[0] != fingerprint:
                return self._refuse("bad_request", f"bad request: request id {submit.request} was used for "
                                                   "another submit")
            self.repeats += 1
            log.info("submit %s again: answered as before (task %s)", submit.request, known[1].task or "-")
            return known[1]
        reply = self._decide(submit)
        self._remember(submit.request, fingerprint, reply)
        return reply

    def _remember(self, request: str, fingerprint: str, reply: tm.TaskReply) -> None:
        self.answered[request] = (fingerprint, reply)
        while len(self.answered) > MAX_REQUESTS:
            self.answered.popitem(last=False)

    def _decide(self, submit: tm.TaskSubmit) -> tm.TaskReply:
        if submit.algo not in SOLVERS:
            return self._refuse("bad_request", f"unknown algorithm {submit.algo!r} (choose from {', '.join(SOLVERS)})")
        try:
            settings_from_json(submit.algo, submit.settings or "{}")
            if not submit.iterations and not submit.seconds:
                raise ValueError("a budget: iterations or seconds")
        except ValueError as exc:
            return self._refuse("bad_request", f"bad settings or budget: {exc}")
        running = self.by_robot.get(submit.robot)
        if running is not None and not submit.preempt:
            return self._refuse("busy", f"robot busy: task {running.task} is running (ask to preempt it)")
        if running is None and sum(r.status == "running" for r in self.tasks.values()) >= self.max_tasks:
            return self._refuse("limit", f"over a limit: {self.max_tasks} tasks are running")
        try:
            problem, spec, source = load_task_problem(submit)
        except (ProblemError, ValueError, OSError) as exc:
            return self._refuse("bad_problem", f"bad problem: {exc}"[:4000])
        if running is not None:
            running.stop("preempted")
        task_id = uuid.uuid4().hex[:12]
        self.journal.write({"kind": "task", "task": task_id, "submit": submit.wire_dict(),
                            "hash": problem.problem_id})
        self._start(TaskRunner(self, task_id, submit, problem, spec, source))
        self.accepted += 1
        return tm.TaskReply(accepted=True, task=task_id, reason="", stamp=time.time())

    def _start(self, runner: TaskRunner) -> None:
        self.tasks[runner.task] = runner
        self.by_robot[runner.robot] = runner
        runner.thread.start()

    def _cancel(self, payload) -> tm.TaskReply:
        try:
            cancel = tm.decode_task(bytes(payload) if payload is not None else b"", tm.TaskCancel)
        except tm.TaskMessageError as exc:
            return self._refuse(exc.kind, f"{exc.kind}: {exc.reason}")
        runner = self.tasks.get(cancel.task)
        if runner is not None:
            robot, outcome = runner.robot, runner.outcome or runner.stopped or ""
        else:
            robot, outcome = self.finished.get(cancel.task, ("", ""))
        if robot != cancel.robot:
            return self._refuse("unknown_task", f"no task {cancel.task} of robot {cancel.robot}", cancel.task)
        accepted = tm.TaskReply(accepted=True, task=cancel.task, reason="", stamp=time.time())
        if outcome == "cancelled":  # a repeat (its reply was lost, or it was asked twice): the same answer
            return accepted
        if runner is None or runner.status != "running" or runner.stopped:
            return self._refuse("not_running", f"task {cancel.task} is not running "
                                               f"({outcome or (runner.status if runner else 'done')})", cancel.task)
        # Journaled before it is answered: a serve restarted after the reply does not resume it.
        self.journal.write({"kind": "cancel", "task": cancel.task})
        runner.stop("cancelled")  # under the runner's lock: no action of it goes out after this
        return accepted

    def _list(self) -> tm.TaskList:
        recent = list(self.tasks.values())[-m.MAX_MAP_ENTRIES:]
        tasks = {r.task: (r.robot, r.status, str(r.steps), r.outcome) for r in recent}
        refused = dict(list(sorted(self.refused.items()))[:m.MAX_MAP_ENTRIES - 1])
        refused["total"] = sum(self.refused.values())
        return tm.TaskList(tasks=tasks, refused=refused, stamp=time.time())

    def _resume(self) -> None:
        """Every task the journal has open: its belief rebuilt, its thread started again."""
        for entry in TaskJournal.read(self.journal_path).values():
            wire = {k: v for k, v in entry.submit.items() if k not in ("v", "type")}
            wire.setdefault("request", "")  # journaled before submits carried one
            submit = tm.TaskSubmit(**wire)
            if submit.request:  # a retry after the restart gets the task it was given before
                self._remember(submit.request, submit.fingerprint(),
                               tm.TaskReply(accepted=True, task=entry.task, reason="", stamp=time.time()))
            if entry.ended or entry.cancelled:
                outcome = entry.outcome or "cancelled"
                self.finished[entry.task] = (submit.robot, outcome)
                if not entry.ended:  # cancelled, and serve died before the task's thread ended it
                    self._end_cancelled(entry, submit)
                continue
            try:
                problem, spec, source = load_task_problem(submit)
            except (ProblemError, ValueError, OSError) as exc:
                log.error("task %s cannot be resumed: %s", entry.task, exc)
                self.journal.write({"kind": "end", "task": entry.task, "outcome": "failed"})
                continue
            log.info("resuming task %s of robot %s after %d actions", entry.task, submit.robot, len(entry.actions))
            self._start(TaskRunner(self, entry.task, submit, problem, spec, source, resumed=entry.steps()))

    def _end_cancelled(self, entry, submit: tm.TaskSubmit) -> None:
        executed = [name for _seq, name, obs in entry.steps() if obs is not None]
        try:
            problem = load_task_problem(submit)[0]
            cost = Simulator(problem).plan_cost([problem.task.action_index[name] for name in executed])
        except (ProblemError, ValueError, OSError, KeyError):
            cost = 0.0  # the problem no longer loads: the steps are still known
        self.journal.write({"kind": "end", "task": entry.task, "outcome": "cancelled", "steps": len(executed)})
        result = tm.TaskResult(task=entry.task, outcome="cancelled", reason="", steps=len(executed),
                               cost=float(cost), seconds=0.0, stamp=time.time())
        MessagePublisher(self.session, task_keys.result_key(submit.robot), tm.TaskResult).publish(result)


class _Definitions:
    """The definitions queryable, counting the tasks that share a content hash (two robots with
    the same problem), so the first to end does not take the definition from the other."""

    def __init__(self, definitions: TaskDefinitions):
        self._definitions = definitions
        self._users: dict[str, set[str]] = {}
        self._lock = threading.Lock()

    def register(self, content: str, task: str, source: m.ProblemSource) -> None:
        with self._lock:
            self._users.setdefault(content, set()).add(task)
            self._definitions.register(content, source)

    def unregister(self, content: str, task: str) -> None:
        with self._lock:
            users = self._users.get(content, set())
            users.discard(task)
            if not users:
                self._definitions.unregister(content)

    def close(self) -> None:
        self._definitions.close()


def serve_main(options: ZenohOptions, journal: str, stop: threading.Event, ready=None, **kwargs) -> dict:
    return TaskServer(options, journal, **kwargs).serve(stop, ready)


def summary_json(summary: dict) -> str:
    return json.dumps(summary, sort_keys=True)
