"""``portal serve``: one long-running coordinator for many robots, each one task at a time.

Tasks arrive as queries (the task interface, ``transport/task_messages.py``); the queryables'
callbacks only enqueue, and one loop thread (:meth:`TaskServer.serve`) answers them, in order.
Each accepted task runs on a thread of its own (:class:`~.task_runner.TaskRunner`), all sharing
the process's one worker pool, which shares the workers fairly between them; a worker that has
not seen a task fetches its definition from serve (:class:`~.task_definitions.TaskDefinitions`),
by the content hash the jobs name it by. One subscription takes every robot's observations and
hands each to the inbox of the robot's running task.

A task's thread journals each action before publishing it and each observation before the
next decision (:mod:`.journal`); a serve restarted on the same journal rebuilds every open
task's belief from it (:mod:`.resume`), publishes the action that was in flight again with its
seq (the robot answers a duplicate from memory, never executing it twice) and carries on with
the next seq.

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
from portal_service.episode import EpisodeStopped
from portal_service.errors import ProblemError
from portal_service.planning.fast_downward import DEFAULT_CONFIG
from portal_service.service.journal import TaskJournal
from portal_service.service.resume import resume_tasks
from portal_service.service.task_definitions import TaskDefinitions
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.task_runner import TaskRunner
from portal_service.service.worker_pool import WorkerPool
from portal_service.solvers import registry
from portal_service.solvers.registry import SOLVERS, settings_from_json
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport import task_keys
from portal_service.transport import task_messages as tm
from portal_service.transport.session import ZenohOptions, close_session, open_session
from portal_service.transport.status_messages import JobRate, ServiceStatus, reply_status, service_status

log = logging.getLogger(__name__)

MAX_TASKS = 32  # tasks running at once; a submit past it is refused ("over a limit")
MAX_REQUESTS = 4096  # submit request ids remembered, the oldest forgotten first
ROBOT_FRESH = 3.0  # a robot heard from within this many seconds is there: its first action goes out at once
RATE_SAMPLE = 0.5  # seconds between two counts of the jobs answered, for jobs per second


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
        self._subscribers: dict[str, object] = {}  # task -> its subscriber to its robot's observations
        self._inbox_lock = threading.Lock()
        self.started_at = time.perf_counter()
        self.first_action_seconds: float | None = None
        self.session = None
        self.journal: TaskJournal | None = None
        self.pool: WorkerPool | None = None
        self.definitions: _Definitions | None = None
        self._job_rate = JobRate()
        self._rate_sampled = -1e9
        self._jobs_per_second = 0.0

    # ---- called from task threads --------------------------------------------------------------

    def done(self, runner: TaskRunner) -> None:
        self.requests.put(("done", runner))

    def inbox_for(self, runner: TaskRunner) -> queue.SimpleQueue:
        """The queue the robot's observations go to while ``runner`` runs (its own subscriber)."""
        inbox: queue.SimpleQueue = queue.SimpleQueue()
        sub = self.session.declare_subscriber(keys.observation_key(runner.robot),
                                              lambda s: inbox.put((str(s.key_expr), bytes(s.payload))))
        with self._inbox_lock:
            self._subscribers[runner.task] = sub
        return inbox

    def release_inbox(self, runner: TaskRunner) -> None:
        with self._inbox_lock:
            sub = self._subscribers.pop(runner.task, None)
        if sub is not None:
            sub.undeclare()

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
                    raise EpisodeStopped(runner.stopped)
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
            queryables.append(self._declare_status())
            self._resume()
            if ready is not None:
                ready()
            while not stop.is_set():
                self._sample_jobs()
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
        if kind == "status":
            self._answer_status(item)
            return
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
            if registry.spec(submit.algo).budgets and not submit.iterations and not submit.seconds:
                raise ValueError("a budget: iterations or seconds")
        except ValueError as exc:
            return self._refuse("bad_request", f"bad settings or budget: {exc}")
        running = self.by_robot.get(submit.robot)
        if running is not None and not submit.preempt:
            return self._refuse("busy", f"robot busy: task {running.task} is running (ask to preempt it)")
        if running is None and sum(r.status == "running" for r in self.tasks.values()) >= self.max_tasks:
            return self._refuse("limit", f"over a limit: {self.max_tasks} tasks are running")
        try:
            ref = ProblemRef.from_wire(submit.problem)
            problem = ref.load()
        except (ProblemError, ValueError, OSError) as exc:
            return self._refuse("bad_problem", f"bad problem: {exc}"[:4000])
        if running is not None:
            running.stop("preempted")
        task_id = uuid.uuid4().hex[:12]
        self.journal.write({"kind": "task", "task": task_id, "submit": submit.wire_dict(),
                            "hash": problem.problem_id})
        self._start(TaskRunner(self, task_id, submit, problem, ref))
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

    # ---- the status (portal status, the live view's /service/status) ----------------------------

    def _declare_status(self):
        """The status queryable: its callback only enqueues; the loop answers (:meth:`_answer_status`)."""
        return self.session.declare_queryable(keys.STATUS_KEY, lambda query: self.requests.put(("status", query)))

    def _sample_jobs(self) -> None:
        """Count the jobs answered, every RATE_SAMPLE s at most, for jobs per second."""
        now = time.monotonic()
        if self.pool is not None and now - self._rate_sampled >= RATE_SAMPLE:
            self._rate_sampled = now
            self._jobs_per_second = self._job_rate.update(self.pool.status().answered_total, now)

    def status(self) -> ServiceStatus:
        """What serve is doing: its tasks (robot, status, steps, outcome, in the order accepted)
        and the pool's workers, jobs and queue (:meth:`WorkerPool.status`)."""
        pool = self.pool.status()
        tasks = {r.task: (r.robot, r.status, r.steps, r.outcome) for r in list(self.tasks.values())}
        return service_status(tasks=tasks, workers_alive=pool.alive, in_flight=pool.in_flight,
                              answered=pool.answered, queued=pool.queued, jobs_per_second=self._jobs_per_second,
                              window=self._job_rate.window, uptime=time.perf_counter() - self.started_at)

    def _answer_status(self, query) -> None:
        try:
            reply_status(query, self.status())
        except Exception:  # a reply to a query that timed out, a session closing: log and go on
            log.exception("could not answer a status query")

    def _resume(self) -> None:
        """Every task the journal has open: its belief rebuilt, its thread started again."""
        for submit, entry in resume_tasks(self.journal_path, self.journal, self.session, self.finished):
            if submit.request:  # a retry after the restart gets the task it was given before
                self._remember(submit.request, submit.fingerprint(),
                               tm.TaskReply(accepted=True, task=entry.task, reason="", stamp=time.time()))
            if entry.ended or entry.cancelled:
                continue
            try:
                ref = ProblemRef.from_wire(submit.problem)
                problem = ref.load()
            except (ProblemError, ValueError, OSError) as exc:
                log.error("task %s cannot be resumed: %s", entry.task, exc)
                self.journal.write({"kind": "end", "task": entry.task, "outcome": "failed"})
                continue
            log.info("resuming task %s of robot %s after %d actions", entry.task, submit.robot, len(entry.actions))
            self._start(TaskRunner(self, entry.task, submit, problem, ref, resumed=entry.steps()))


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
