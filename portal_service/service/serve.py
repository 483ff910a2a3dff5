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

Every submit is checked before any work is done for it (:mod:`portal_service.admission`): its
settings, budget and steps against the declared limits, its problem's texts by size; a refusal
names the limit and is counted by kind. An accepted task loads its problem on its own thread,
through the process's one :class:`~portal_service.admission.ProblemLoader` (a child process
with a time and a memory limit): the request loop never parses or grounds, so no submit delays
another's answer or a cancel, and a problem the loader refuses ends its task ``failed`` with the
refusal (counted under the same kinds). No slot is held by an absent robot: a task whose robot
is not heard from within ``robot_timeout`` ends ``failed``, and at most ``max_unseen`` tasks
wait for robots never heard from. A task that ended is freed; serve keeps a bounded summary of
the last ``MAX_ENDED`` for ``task list``.

With per-robot authority (``authority``: user -> the robots it may command, from the router's
access control, ``transport/acl/``), serve takes submits and cancels only on each user's own
keys (``portal/tasks/submit/<user>``, which the router lets only that user query) and refuses,
counted as ``forbidden``, one for a robot the user may not command.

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
from collections import OrderedDict, deque
from pathlib import Path

from typing import Mapping

from portal_service.admission import ProblemLoader, check_request, check_texts
from portal_service.defaults import ACTION_TIMEOUT, JOB_TIMEOUT
from portal_service.episode import EpisodeStopped
from portal_service.errors import LimitError, ProblemError
from portal_service.limits import DEFAULT_LIMITS, Limits
from portal_service.planning.fast_downward import DEFAULT_CONFIG
from portal_service.service.journal import TaskJournal
from portal_service.service.resume import resume_tasks
from portal_service.service.task_definitions import TaskDefinitions
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.task_runner import RobotSilent, TaskRunner, TaskSummary, task_budget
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
MAX_UNSEEN = 4  # tasks at once for robots never heard from; a submit past it is refused ("over a limit")
MAX_REQUESTS = 4096  # submit request ids remembered, the oldest forgotten first
MAX_ENDED = 256  # summaries of ended tasks kept for task list, the oldest forgotten first
MAX_OUTCOMES = 4096  # outcomes of ended tasks remembered for a repeated cancel, the oldest forgotten first
ROBOT_FRESH = 3.0  # a robot heard from within this many seconds is there: its first action goes out at once
ROBOT_TIMEOUT = 10.0  # a task whose robot is not heard from within this many seconds ends failed
RATE_SAMPLE = 0.5  # seconds between two counts of the jobs answered, for jobs per second


class TaskServer:
    """The loop that answers submit, cancel and list, and owns the task threads."""

    def __init__(self, options: ZenohOptions, journal: str | Path, planner_config: str = DEFAULT_CONFIG, job_timeout: float = JOB_TIMEOUT,
                 action_timeout: float = ACTION_TIMEOUT, max_tasks: int = MAX_TASKS, limits: Limits = DEFAULT_LIMITS,
                 robot_timeout: float = ROBOT_TIMEOUT, max_unseen: int = MAX_UNSEEN,
                 authority: Mapping[str, frozenset[str]] | None = None):
        """``limits``: what a request may ask for (``portal_service/limits.py``); ``authority``:
        user -> the robots it may submit for and cancel the tasks of (None: anyone may, for any
        robot, on any key)."""
        self.options = options
        self.journal_path = Path(journal)
        self.planner_config = planner_config
        self.job_timeout = job_timeout
        self.action_timeout = action_timeout
        self.max_tasks = max_tasks
        self.limits = limits
        self.robot_timeout = robot_timeout
        self.max_unseen = max_unseen
        self.authority = None if authority is None else {u: frozenset(r) for u, r in authority.items()}
        self.loader = ProblemLoader(limits)  # one per process: at most limits.concurrent_loads children
        self.requests: queue.SimpleQueue = queue.SimpleQueue()
        # Running tasks by their runner, ended ones by their summary (the last MAX_ENDED), in the
        # order accepted.
        self.tasks: OrderedDict[str, TaskRunner | TaskSummary] = OrderedDict()
        self._ended: deque[str] = deque()
        self.by_robot: dict[str, TaskRunner] = {}  # the robot's running task
        self.refused: dict[str, int] = {}
        self.accepted = 0
        self.repeats = 0  # submits answered from memory (a retry of one already answered)
        # (user, request) -> (fingerprint, reply)
        self.answered: OrderedDict[tuple[str, str], tuple[str, tm.TaskReply]] = OrderedDict()
        # Ended tasks (journaled before this start, or since): task -> (robot, outcome), the last MAX_OUTCOMES.
        self.finished: OrderedDict[str, tuple[str, str]] = OrderedDict()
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

    def wait_for_robot(self, robot: str, runner: TaskRunner) -> None:
        """Until the robot is heard from (its state), so its first action is not sent into the
        void: at once when its state comes; :class:`RobotSilent` after ``robot_timeout``."""
        deadline = time.perf_counter() + self.robot_timeout
        with self._seen_cond:
            while time.perf_counter() - self.robot_seen.get(robot, -1e9) > ROBOT_FRESH:
                if runner.stopped:
                    raise EpisodeStopped(runner.stopped)
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise RobotSilent(f"robot {robot} did not answer: no state on {keys.state_key(robot)} "
                                      f"within {self.robot_timeout:g} s")
                self._seen_cond.wait(min(left, 0.1))

    def last_heard(self, robot: str) -> float:
        """When the robot's state was last heard (``time.perf_counter``; -inf: never)."""
        return self.robot_seen.get(robot, float("-inf"))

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
            for kind, key in (("submit", task_keys.SUBMIT), ("cancel", task_keys.CANCEL), ("list", task_keys.LIST),
                              ("submit", task_keys.SUBMIT_AS), ("cancel", task_keys.CANCEL_AS)):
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
                item = None  # an ended task's runner is not kept alive by this loop until the next request
            running = self._running()
            for runner in running:
                runner.stop("serve stopping")
            for runner in running:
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
                              "jobs_per_worker": r.jobs_per_worker}
                          for t, r in self.tasks.items()}}

    def _running(self) -> list[TaskRunner]:
        return [r for r in self.tasks.values() if isinstance(r, TaskRunner) and r.status == "running"]

    def _ended_task(self, runner: TaskRunner) -> None:
        """A task's thread is done: its robot is free, its runner (problem, solver, publishers)
        goes, its summary stays (the last MAX_ENDED); a load its loader refused is counted."""
        if self.by_robot.get(runner.robot) is runner:
            del self.by_robot[runner.robot]
        if runner.refusal:
            self.refused[runner.refusal] = self.refused.get(runner.refusal, 0) + 1
        if runner.status == "done":
            self._remember_outcome(runner.task, runner.robot, runner.outcome)
        self.tasks[runner.task] = runner.summary()
        self._ended.append(runner.task)
        while len(self._ended) > MAX_ENDED:
            self.tasks.pop(self._ended.popleft(), None)

    def _remember_outcome(self, task: str, robot: str, outcome: str) -> None:
        self.finished[task] = (robot, outcome)
        self.finished.move_to_end(task)
        while len(self.finished) > MAX_OUTCOMES:
            self.finished.popitem(last=False)

    def _handle(self, kind: str, item) -> None:
        if kind == "status":
            self._answer_status(item)
            return
        if kind == "done":
            self._ended_task(item)
            return
        try:
            user = task_keys.requester(str(item.key_expr))
            if kind == "submit":
                reply = self._submit(item.payload, user)
            elif kind == "cancel":
                reply = self._cancel(item.payload, user)
            else:
                reply = self._list()
            item.reply(item.key_expr, reply.encode())
        except Exception:  # a reply to a query that timed out, a session closing: log and go on
            log.exception("could not answer a %s query", kind)

    def _refuse(self, kind: str, reason: str, task: str = "") -> tm.TaskReply:
        self.refused[kind] = self.refused.get(kind, 0) + 1
        log.warning("refused a request (%s): %s", kind, reason)
        return tm.TaskReply(accepted=False, task=task, reason=reason, stamp=time.time())

    def _submit(self, payload, user: str | None = None) -> tm.TaskReply:
        try:
            submit = tm.decode_task(bytes(payload) if payload is not None else b"", tm.TaskSubmit)
        except tm.TaskMessageError as exc:
            return self._refuse(exc.kind, f"{exc.kind}: {exc.reason}")
        if not submit.request:
            return self._decide(submit, user)
        fingerprint = submit.fingerprint()
        known = self.answered.get((user or "", submit.request))
        if known is not None:
            if known[0] != fingerprint:
                return self._refuse("bad_request", f"bad request: request id {submit.request} was used for "
                                                   "another submit")
            self.repeats += 1
            log.info("submit %s again: answered as before (task %s)", submit.request, known[1].task or "-")
            return known[1]
        reply = self._decide(submit, user)
        self._remember((user or "", submit.request), fingerprint, reply)
        return reply

    def _remember(self, request: tuple[str, str], fingerprint: str, reply: tm.TaskReply) -> None:
        self.answered[request] = (fingerprint, reply)
        while len(self.answered) > MAX_REQUESTS:
            self.answered.popitem(last=False)

    def _forbidden(self, user: str | None, robot: str, what: str) -> str | None:
        """Why ``user`` may not ``what`` for ``robot`` under per-robot authority (None: it may)."""
        if self.authority is None:
            return None
        if user is None:
            return (f"forbidden: serve checks who may {what} for which robot; {what} on "
                    f"{task_keys.SUBMIT if what == 'submit' else task_keys.CANCEL}/<your user name>")
        if robot not in self.authority.get(user, frozenset()):
            return f"forbidden: user {user} may not {what} for robot {robot}"
        return None

    def _decide(self, submit: tm.TaskSubmit, user: str | None = None) -> tm.TaskReply:
        """Accept or refuse a submit from what it says alone: no parse, no grounding, nothing
        that takes longer than checking its fields (the task's thread loads its problem)."""
        forbidden = self._forbidden(user, submit.robot, "submit")
        if forbidden:
            return self._refuse("forbidden", forbidden)
        if submit.algo not in SOLVERS:
            return self._refuse("bad_request", f"bad request: unknown algorithm {submit.algo!r} (choose from {', '.join(SOLVERS)})")
        try:
            settings = settings_from_json(submit.algo, submit.settings or "{}")
            if registry.spec(submit.algo).budgets and not submit.iterations and not submit.seconds:
                raise ValueError("a budget: iterations or seconds")
            budget = task_budget(submit)
        except LimitError as exc:
            return self._refuse("limit", f"over a limit ({exc.limit}): {exc}")
        except ValueError as exc:
            return self._refuse("bad_request", f"bad request: settings or budget: {exc}")
        try:
            check_request(submit.algo, settings, budget, submit.max_steps, self.limits)
        except LimitError as exc:
            return self._refuse("limit", f"over a limit ({exc.limit}): {exc}")
        try:
            ref = ProblemRef.from_wire(submit.problem)
            check_texts(ref, self.limits)
        except LimitError as exc:
            return self._refuse("limit", f"over a limit ({exc.limit}): {exc}"[:4000])
        except (ProblemError, ValueError, OSError) as exc:
            return self._refuse("bad_problem", f"bad problem: {exc}"[:4000])
        running = self.by_robot.get(submit.robot)
        if running is not None and not submit.preempt:
            return self._refuse("busy", f"robot busy: task {running.task} is running (ask to preempt it)")
        refused = self._over_a_slot_limit(submit.robot, running)
        if refused:
            return self._refuse("limit", refused)
        if running is not None:
            running.stop("preempted")
        task_id = uuid.uuid4().hex[:12]
        self.journal.write({"kind": "task", "task": task_id, "submit": submit.wire_dict(), "user": user or ""})
        self._start(TaskRunner(self, task_id, submit, ref))
        self.accepted += 1
        return tm.TaskReply(accepted=True, task=task_id, reason="", stamp=time.time())

    def _over_a_slot_limit(self, robot: str, running: TaskRunner | None) -> str | None:
        """Why a new task for ``robot`` would take a slot it may not (None: it may): all
        ``max_tasks`` are taken, or ``max_unseen`` wait for robots never heard from already."""
        if running is not None:  # a preempt: the robot's slot passes to the new task
            return None
        tasks = self._running()
        if len(tasks) >= self.max_tasks:
            return f"over a limit (tasks): {self.max_tasks} tasks are running"
        if robot not in self.robot_seen:
            unseen = sum(1 for r in tasks if r.robot not in self.robot_seen)
            if unseen >= self.max_unseen:
                return (f"over a limit (unseen_robot_tasks): {unseen} tasks wait for robots never heard from "
                        f"(robot {robot} has not been heard from either)")
        return None

    def _start(self, runner: TaskRunner) -> None:
        self.tasks[runner.task] = runner
        self.by_robot[runner.robot] = runner
        runner.thread.start()

    def _cancel(self, payload, user: str | None = None) -> tm.TaskReply:
        try:
            cancel = tm.decode_task(bytes(payload) if payload is not None else b"", tm.TaskCancel)
        except tm.TaskMessageError as exc:
            return self._refuse(exc.kind, f"{exc.kind}: {exc.reason}")
        forbidden = self._forbidden(user, cancel.robot, "cancel")
        if forbidden:
            return self._refuse("forbidden", forbidden, cancel.task)
        runner = self.tasks.get(cancel.task)
        if runner is not None:
            robot, outcome = runner.robot, runner.outcome or getattr(runner, "stopped", None) or ""
        else:
            robot, outcome = self.finished.get(cancel.task, ("", ""))
        if robot != cancel.robot:
            return self._refuse("unknown_task", f"no task {cancel.task} of robot {cancel.robot}", cancel.task)
        accepted = tm.TaskReply(accepted=True, task=cancel.task, reason="", stamp=time.time())
        if outcome == "cancelled":  # a repeat (its reply was lost, or it was asked twice): the same answer
            return accepted
        if not isinstance(runner, TaskRunner) or runner.status != "running" or runner.stopped:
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
        for submit, entry, user in resume_tasks(self.journal_path, self.journal, self.session, self.finished,
                                               self.loader):
            if submit.request:  # a retry after the restart gets the task it was given before
                self._remember((user, submit.request), submit.fingerprint(),
                               tm.TaskReply(accepted=True, task=entry.task, reason="", stamp=time.time()))
            if entry.ended or entry.cancelled:
                continue
            try:
                ref = ProblemRef.from_wire(submit.problem)
            except (ProblemError, ValueError) as exc:
                log.error("task %s cannot be resumed: %s", entry.task, exc)
                self.journal.write({"kind": "end", "task": entry.task, "outcome": "failed"})
                continue
            log.info("resuming task %s of robot %s after %d actions", entry.task, submit.robot, len(entry.actions))
            # Its problem is loaded on its own thread, through the loader, as a new task's is.
            self._start(TaskRunner(self, entry.task, submit, ref, resumed=entry.steps()))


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
