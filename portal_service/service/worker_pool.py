"""Planning jobs over Zenoh: one worker pool shared by every task a process plans.

Zenoh semantics this relies on (see transport/session.py for what was verified):

- Zenoh does no load balancing, so jobs go to one worker's own key
  (``portal/workers/<id>/job``) and this pool schedules them itself, over a roster kept from
  the workers' liveliness tokens. A killed worker's token goes within milliseconds; a hung one
  when its short lease (1 s) expires.
- Publications are reliable and in order per publisher/subscriber pair, but nothing is
  guaranteed across a worker's death: a job whose worker vanishes, or that is not answered
  within ``job_timeout``, is re-sent to another worker. A late or duplicate answer to a job
  that was already answered is counted and ignored.
- Results are untrusted input: a malformed message is dropped and counted; a plan is checked in
  the simulator of its task before it is used.

One :class:`WorkerPool` per process owns the roster, the result subscription and a scheduler
thread; :meth:`WorkerPool.planner_for` gives each task a :class:`~.task_planner.TaskPlanner`,
which is the ``Planner`` and ``PipelinedPlanner`` its solver sees, with its own plan cache,
statistics and in-process fallback. The Zenoh callback only enqueues the raw payload; the
scheduler thread decodes results, routes each to its task, re-sends and dispatches; each task
checks its plans and hears its events on its own thread, in ``collect``. What is outstanding
where is kept in a :class:`~.worker_jobs.JobBook`.

Fair sharing (the rule): every worker takes at most ``jobs_per_worker`` jobs at once. Whenever a
slot is free, it goes to the task, among those with jobs waiting, that has the fewest jobs on
the workers now; ties go to the task served longest ago (round robin). So a task that submits
while another keeps the workers busy gets the next slot that frees, and then holds about its
share: with T tasks waiting, each holds ``ceil(slots / T)`` or one fewer. A task's pipelined
solver is told a capacity of its share (``slots // tasks`` with jobs out, at least one), so
it does not queue jobs that would only wait. A job waits at most for its task's turn: with
``slots`` slots and T tasks, no more than T - 1 other jobs are sent before it once one of its
task's jobs is first in line.
"""

from __future__ import annotations

import itertools
import logging
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass

from portal_service.defaults import JOB_TIMEOUT, PLANNER_TIME_LIMIT
from portal_service.model.problem import Problem
from portal_service.planning.fast_downward import DEFAULT_CONFIG
from portal_service.service.task_planner import TaskPlanner
from portal_service.service.worker_jobs import Job, JobBook, WorkerLoad
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import worker_roster

__all__ = ["WorkerPool", "TaskPlanner", "PoolStatus", "MAX_ATTEMPTS"]

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 3  # answers of "error" (or invalid plans) before a job is planned in-process


@dataclass(frozen=True)
class PoolStatus:
    """What the pool is doing now (:meth:`WorkerPool.status`): the workers alive, the jobs each
    worker has in flight and has answered since the pool started (a worker gone keeps its
    count), and the jobs waiting for a free slot."""

    alive: tuple[str, ...]
    in_flight: dict[str, int]
    answered: dict[str, int]
    queued: int

    @property
    def answered_total(self) -> int:
        return sum(self.answered.values())


class WorkerPool:
    """The shared roster and scheduler; :meth:`planner_for` gives one task its planner."""

    def __init__(self, session, config: str = DEFAULT_CONFIG, time_limit: float = PLANNER_TIME_LIMIT,
                 job_timeout: float = JOB_TIMEOUT, jobs_per_worker: int = 2, no_worker_grace: float = 3.0,
                 max_attempts: int = MAX_ATTEMPTS, tick: float = 0.05):
        if jobs_per_worker < 1:
            raise ValueError("jobs_per_worker must be at least 1")
        self.session = session
        self.config = config
        self.time_limit = time_limit
        self.job_timeout = job_timeout
        self.jobs_per_worker = jobs_per_worker
        self.no_worker_grace = no_worker_grace
        self.max_attempts = max_attempts
        self.tick = tick
        self.drops = m.DropCounter("worker_pool")
        self.roster = worker_roster(session)
        self._lock = threading.RLock()
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._book = JobBook()  # every task's outstanding jobs and every worker's load (the lock)
        self._planners: dict[str, TaskPlanner] = {}
        self._publishers: dict[str, MessagePublisher] = {}
        self._turn = itertools.count(1)
        self._no_worker_since: float | None = None
        self._started = time.perf_counter()
        self.stats = {"late_results": 0, "foreign_results": 0, "sent": 0}
        # (time, task id, job id, worker, shares) of every send, newest last: how the workers were
        # shared; shares are (task id, jobs on the workers) of every task with jobs waiting then
        self.dispatched: deque[tuple[float, str, str, str, tuple[tuple[str, int], ...]]] = deque(maxlen=100_000)
        self._stop = threading.Event()
        self._sub = session.declare_subscriber(keys.results_pattern(), self._on_result)
        self._thread = threading.Thread(target=self._run, name="worker-pool", daemon=True)
        self._thread.start()

    # ---- the tasks' side ---------------------------------------------------------------------

    def planner_for(self, task_id: str, problem: Problem, *, robot: str, episode: str | None = None,
                    config: str | None = None, time_limit: float | None = None,
                    on_event=None) -> TaskPlanner:
        """The planner of one task (``task_id`` unique among the pool's open tasks; the jobs
        name the task by its content hash, ``problem.problem_id``). ``on_event(kind, detail)``
        hears of workers joining and leaving, re-sent jobs and in-process planning, on the
        task's thread."""
        with self._lock:
            if task_id in self._planners:
                raise ValueError(f"task {task_id!r} already has a planner in this pool")
            planner = TaskPlanner(self, keys.validate_name(task_id, "task id"), problem, keys.validate_robot(robot),
                                  episode or task_id, config or self.config,
                                  self.time_limit if time_limit is None else time_limit)
            if on_event is not None:
                planner.on_event = on_event
            self._planners[task_id] = planner
        for worker in sorted(self.roster.alive()):
            planner.jobs_sent.setdefault(worker, 0)
        return planner

    def submit_job(self, job: Job) -> None:
        """A task's new job, to be sent when its turn comes."""
        with self._lock:
            self._book.add(job)
        self._inbox.put(None)  # wake the scheduler

    def requeue(self, job: Job) -> None:
        """A job its task found no valid plan in: to be sent again, first of its task's."""
        with self._lock:
            self._book.requeue(job)
        self._inbox.put(None)

    def withdraw(self, job: Job) -> None:
        """A job its task answered itself (in-process): no worker is to plan it any more."""
        with self._lock:
            self._book.withdraw(job)

    def release(self, planner: TaskPlanner, jobs: list[Job]) -> None:
        """A task is done: its ``jobs`` are withdrawn and the pool forgets it."""
        with self._lock:
            for job in jobs:
                self._book.withdraw(job)
            self._planners.pop(planner.task_id, None)

    def workers_alone_for(self) -> float:
        """Seconds since the last worker left (0 while any is alive)."""
        with self._lock:
            since = self._no_worker_since
        return 0.0 if since is None else time.perf_counter() - since

    def share(self, planner: TaskPlanner) -> int:
        """The slots one task may count on: all of them split among the tasks with jobs out."""
        slots = max(1, len(self.roster.alive())) * self.jobs_per_worker
        with self._lock:
            busy = sum(1 for p in self._planners.values() if p.in_flight() or p is planner)
        return max(1, slots // max(1, busy))

    def figures(self) -> dict:
        """Per-worker jobs and busy fraction since the pool started (for benchmarks)."""
        now = time.perf_counter()
        with self._lock:
            elapsed = max(now - self._started, 1e-9)
            return {"seconds": elapsed, "workers": self._book.busy_fractions(now, elapsed), **self.stats}

    def status(self) -> PoolStatus:
        """The workers alive, jobs in flight and answered per worker, and jobs queued, read
        under the pool's lock at one moment (``portal serve``'s status answer)."""
        alive = tuple(sorted(self.roster.alive()))
        with self._lock:
            loads = self._book.loads
            return PoolStatus(alive=alive, in_flight={w: load.jobs for w, load in sorted(loads.items()) if load.jobs},
                              answered={w: load.answered for w, load in sorted(loads.items())},
                              queued=sum(len(p.queue.pending) for p in self._planners.values()))

    # ---- the Zenoh side: only enqueue ---------------------------------------------------------

    def _on_result(self, sample) -> None:
        self._inbox.put((str(sample.key_expr), bytes(sample.payload)))

    # ---- the scheduler thread -----------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._inbox.get(timeout=self.tick)
            except queue.Empty:
                item = None
            try:
                while True:
                    if item is not None:
                        self._handle(*item)
                    item = self._inbox.get_nowait()
            except queue.Empty:
                pass
            try:
                self._watch()
                self._dispatch()
            except Exception:  # the scheduler must outlive any one bad moment; say what it was
                log.exception("worker pool scheduler")

    def _handle(self, key: str, payload: bytes) -> None:
        msg = m.decode_or_drop(payload, m.PlanResult, key, self.drops)
        if msg is None:
            return
        with self._lock:
            job = self._book.jobs.get(msg.job_id)
            if job is None or job.done:
                owner = self._planners.get(msg.job_id.rsplit("-", 1)[0])
                if owner is None:
                    self.stats["foreign_results"] += 1  # another process's task, or a closed one
                else:
                    self.stats["late_results"] += 1
                    owner.stats["late_results"] += 1
                return
            if msg.task != job.planner.problem.problem_id:
                self.drops.record(key, "invalid", f"result for task {msg.task}, job of {job.planner.problem.problem_id}")
                return
            # The first answer counts, from whichever worker: one re-sent (or waiting to be) may
            # still be answered by the worker it left, and then need not be planned again.
            self._book.answered(job, msg.worker)
            job.planner.post_result(job, msg)

    def _watch(self) -> None:
        alive = self.roster.alive()
        changes = self.roster.drain_changes()
        now = time.perf_counter()
        with self._lock:
            planners = list(self._planners.values())
            for change in changes:
                kind = "worker_joined" if change.alive else "worker_left"
                for planner in planners:
                    if change.alive:
                        planner.jobs_sent.setdefault(change.member, 0)
                    planner.post_event(kind, {"worker": change.member})
            if alive:
                self._no_worker_since = None
            elif self._no_worker_since is None:
                self._no_worker_since = now
            for job in list(self._book.jobs.values()):
                if job.worker is None or job.done:
                    continue
                if job.worker not in alive:
                    self._resend(job, "worker vanished")
                elif now - job.sent_at > self.job_timeout:
                    self._resend(job, "timeout")

    def _resend(self, job: Job, why: str) -> None:
        planner = job.planner  # its thread counts the re-send when it hears of it (collect)
        planner.post_event("job_resent", {"job_id": job.job_id, "worker": job.worker or "", "why": why})
        self._book.unassign(job)
        planner.queue.pending.appendleft(job.job_id)

    def _dispatch(self) -> None:
        alive = sorted(self.roster.alive())
        if not alive:
            return
        with self._lock:
            loads = self._book.loads
            for worker in alive:
                loads.setdefault(worker, WorkerLoad())
            while True:
                waiting = [p for p in self._planners.values() if p.queue.pending]
                if not waiting:
                    return
                worker = min(alive, key=lambda w: (loads[w].jobs, w))
                if loads[worker].jobs >= self.jobs_per_worker:
                    return
                planner = min(waiting, key=lambda p: (p.queue.assigned, p.queue.last_turn))
                job = self._book.jobs.get(planner.queue.pending.popleft())
                if job is None or job.done:
                    continue
                planner.queue.last_turn = next(self._turn)
                self._send(job, worker, tuple((p.task_id, p.queue.assigned) for p in waiting))

    def _send(self, job: Job, worker: str, shares: tuple[tuple[str, int], ...] = ()) -> None:
        planner = job.planner
        now = time.perf_counter()
        self._book.assign(job, worker, now)
        msg = m.PlanJob(job_id=job.job_id, episode=planner.episode,
                        state=tuple(planner.problem.task.atoms_of(job.state)), config=planner.config,
                        time_limit=float(planner.time_limit), task=planner.problem.problem_id,
                        robot=planner.robot, stamp=time.time())
        pub = self._publishers.get(worker)
        if pub is None:
            pub = self._publishers[worker] = MessagePublisher(self.session, keys.job_key(worker), m.PlanJob)
        pub.publish(msg)
        self.dispatched.append((now, planner.task_id, job.job_id, worker, shares))
        key = keys.job_key(worker)
        planner.sent[key] = planner.sent.get(key, 0) + 1
        planner.jobs_sent[worker] = planner.jobs_sent.get(worker, 0) + 1
        self.stats["sent"] += 1

    def close(self) -> None:
        self._stop.set()
        self._inbox.put(None)
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        try:
            self._sub.undeclare()
        except Exception:  # closing a session twice or after shutdown is harmless
            pass
        self.roster.close()
