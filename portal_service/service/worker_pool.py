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
thread; :meth:`WorkerPool.planner_for` gives each task a :class:`TaskPlanner`, which is the
``Planner`` and ``PipelinedPlanner`` its solver sees, with its own plan cache, statistics and
in-process fallback. The Zenoh callback only enqueues the raw payload; the scheduler thread
decodes results, routes each to its task, re-sends and dispatches; each task checks its plans
and hears its events on its own thread, in ``collect``.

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
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG, FastDownward, SearchResult, PlanStatus
from portal_service.planning.plan_cache import PlanCache
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import worker_roster

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 3  # answers of "error" (or invalid plans) before a job is planned in-process


@dataclass
class _Job:
    job_id: str
    state: int
    planner: "TaskPlanner"
    worker: str | None = None
    sent_at: float = 0.0
    attempts: int = 0
    done: bool = False


@dataclass
class _WorkerLoad:
    """How busy one worker was: seconds with at least one job on it."""

    jobs: int = 0
    since: float = 0.0
    busy: float = 0.0
    sent: int = 0
    answered: int = 0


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
        self._jobs: dict[str, _Job] = {}  # every task's outstanding jobs, by job id
        self._planners: dict[str, TaskPlanner] = {}
        self._publishers: dict[str, MessagePublisher] = {}
        self._loads: dict[str, _WorkerLoad] = {}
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
                    on_event=None) -> "TaskPlanner":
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

    def _submit(self, job: _Job) -> None:
        with self._lock:
            self._jobs[job.job_id] = job
            job.planner._pending.append(job.job_id)
        self._inbox.put(None)  # wake the scheduler

    def _requeue(self, job: _Job) -> None:
        with self._lock:
            if job.job_id in self._jobs and not job.done:
                self._unassign(job)
                job.planner._pending.appendleft(job.job_id)
        self._inbox.put(None)

    def _withdraw(self, job: _Job) -> None:
        """A job its task answered itself (in-process): no worker is to plan it any more."""
        with self._lock:
            job.done = True
            self._unassign(job)
            self._jobs.pop(job.job_id, None)
            try:
                job.planner._pending.remove(job.job_id)
            except ValueError:
                pass

    def _release(self, planner: "TaskPlanner") -> None:
        with self._lock:
            for job in list(planner._outstanding.values()):
                self._withdraw(job)
            self._planners.pop(planner.task_id, None)

    def workers_alone_for(self) -> float:
        """Seconds since the last worker left (0 while any is alive)."""
        with self._lock:
            since = self._no_worker_since
        return 0.0 if since is None else time.perf_counter() - since

    def share(self, planner: "TaskPlanner") -> int:
        """The slots one task may count on: all of them split among the tasks with jobs out."""
        slots = max(1, len(self.roster.alive())) * self.jobs_per_worker
        with self._lock:
            busy = sum(1 for p in self._planners.values() if p._outstanding or p is planner)
        return max(1, slots // max(1, busy))

    def figures(self) -> dict:
        """Per-worker jobs and busy fraction since the pool started (for benchmarks)."""
        now = time.perf_counter()
        with self._lock:
            elapsed = max(now - self._started, 1e-9)
            out = {}
            for worker, load in sorted(self._loads.items()):
                busy = load.busy + (now - load.since if load.jobs else 0.0)
                out[worker] = {"sent": load.sent, "answered": load.answered, "busy_fraction": busy / elapsed}
            return {"seconds": elapsed, "workers": out, **self.stats}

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
            job = self._jobs.get(msg.job_id)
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
            if msg.worker in self._loads:
                self._loads[msg.worker].answered += 1
            if job.worker is not None:
                self._unassign(job)
            else:
                try:
                    job.planner._pending.remove(job.job_id)
                except ValueError:
                    pass
            job.done = True  # answered: a second answer is late
            job.planner._inbox.put(("result", job, msg))

    def _unassign(self, job: _Job) -> None:
        if job.worker is None:
            return
        load = self._loads.get(job.worker)
        if load is not None and load.jobs > 0:
            load.jobs -= 1
            if load.jobs == 0:
                load.busy += time.perf_counter() - load.since
        job.planner._assigned -= 1
        job.worker = None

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
                    planner._inbox.put(("event", kind, {"worker": change.member}))
            if alive:
                self._no_worker_since = None
            elif self._no_worker_since is None:
                self._no_worker_since = now
            for job in list(self._jobs.values()):
                if job.worker is None or job.done:
                    continue
                if job.worker not in alive:
                    self._resend(job, "worker vanished")
                elif now - job.sent_at > self.job_timeout:
                    self._resend(job, "timeout")

    def _resend(self, job: _Job, why: str) -> None:
        planner = job.planner  # its thread counts the re-send when it hears of it (collect)
        planner._inbox.put(("event", "job_resent", {"job_id": job.job_id, "worker": job.worker or "", "why": why}))
        self._unassign(job)
        planner._pending.appendleft(job.job_id)

    def _dispatch(self) -> None:
        alive = sorted(self.roster.alive())
        if not alive:
            return
        with self._lock:
            for worker in alive:
                self._loads.setdefault(worker, _WorkerLoad())
            while True:
                waiting = [p for p in self._planners.values() if p._pending]
                if not waiting:
                    return
                worker = min(alive, key=lambda w: (self._loads[w].jobs, w))
                if self._loads[worker].jobs >= self.jobs_per_worker:
                    return
                planner = min(waiting, key=lambda p: (p._assigned, p._last_turn))
                job = self._jobs.get(planner._pending.popleft())
                if job is None or job.done:
                    continue
                planner._last_turn = next(self._turn)
                self._send(job, worker, tuple((p.task_id, p._assigned) for p in waiting))

    def _send(self, job: _Job, worker: str, shares: tuple[tuple[str, int], ...] = ()) -> None:
        planner = job.planner
        now = time.perf_counter()
        job.worker, job.sent_at = worker, now
        job.attempts += 1
        planner._assigned += 1
        load = self._loads[worker]
        if load.jobs == 0:
            load.since = now
        load.jobs += 1
        load.sent += 1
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


class TaskPlanner:
    """One task's view of the shared pool: a ``Planner`` and a ``PipelinedPlanner``.

    Used from one thread (the task's); the pool's scheduler hands it results and events through
    its inbox, and it checks each plan in its own simulator before it is used."""

    def __init__(self, pool: WorkerPool, task_id: str, problem: Problem, robot: str, episode: str, config: str,
                 time_limit: float):
        self.pool = pool
        self.task_id = task_id
        self.problem = problem
        self.robot = robot
        self.episode = episode
        self.config = config
        self.time_limit = time_limit
        self.sim = Simulator(problem)
        self.on_event = lambda kind, detail: None
        self.drops = pool.drops
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._ids = itertools.count(1)
        self._outstanding: dict[str, _Job] = {}
        self._by_state: dict[int, str] = {}
        self._pending: deque[str] = deque()  # guarded by the pool's lock
        self._assigned = 0  # jobs on workers now (the pool's lock)
        self._last_turn = 0
        self._cache = PlanCache(self.sim)
        self._local: FastDownward | None = None
        self._said_local = False
        self.sent: dict[str, int] = {}
        # Jobs sent to each worker (re-sends included), 0 for one seen alive and never sent any:
        # under an iteration budget one job is in flight at a time, so the first worker gets all.
        self.jobs_sent: dict[str, int] = {}
        self.stats = {"jobs": 0, "resent": 0, "results": 0, "late_results": 0, "invalid_plans": 0,
                      "cache_hits": 0, "local_plans": 0, "calls": 0}

    @property
    def roster(self):
        return self.pool.roster

    # ---- the planner interface a solver uses ----------------------------------------------

    def capacity(self) -> int:
        return self.pool.share(self)

    def in_flight(self) -> int:
        return len(self._outstanding)

    def cached(self, state: int) -> SearchResult | None:
        self.stats["calls"] += 1
        hit = self._cache.get(state)
        if hit is not None:
            self.stats["cache_hits"] += 1
            return hit
        if self.sim.is_goal(state):
            return SearchResult(PlanStatus.PLAN, ())
        return None

    def submit(self, state: int) -> None:
        if state in self._by_state:
            return
        job = _Job(f"{self.task_id}-{next(self._ids)}", state, self)
        self._outstanding[job.job_id] = job
        self._by_state[state] = job.job_id
        self.stats["jobs"] += 1
        self.pool._submit(job)

    def plan(self, state: int) -> SearchResult:
        """Synchronous: the plan for one state (iteration budgets use this, for reproducibility)."""
        hit = self.cached(state)
        if hit is not None:
            return hit
        self.submit(state)
        while True:
            for got_state, result in self.collect(timeout=0.05):
                if got_state == state:
                    return result

    def collect(self, timeout: float = 0.0) -> list[tuple[int, SearchResult]]:
        """Results that arrived (waiting up to ``timeout`` for the first), checked."""
        out: list[tuple[int, SearchResult]] = []
        deadline = time.perf_counter() + timeout
        while True:
            remaining = deadline - time.perf_counter()
            try:
                item = self._inbox.get(timeout=remaining) if remaining > 0 and not out else self._inbox.get_nowait()
            except queue.Empty:
                break
            if item[0] == "event":
                if item[1] == "job_resent":
                    self.stats["resent"] += 1
                self.on_event(item[1], item[2])
                continue
            got = self._take(item[1], item[2])
            if got is not None:
                out.append(got)
        out.extend(self._plan_locally_if_alone())
        return out

    # ---- bookkeeping --------------------------------------------------------------------------

    def _take(self, job: _Job, msg: m.PlanResult) -> tuple[int, SearchResult] | None:
        if job.job_id not in self._outstanding:
            return None
        result = self._to_result(job.state, msg)
        if result is None:
            self.stats["invalid_plans"] += 1
            if job.attempts >= self.pool.max_attempts:
                return self._plan_here(job, f"{job.attempts} answers without a valid plan")
            self.on_event("job_resent", {"job_id": job.job_id, "worker": msg.worker, "why": "invalid plan"})
            self.stats["resent"] += 1
            job.done = False
            self.pool._requeue(job)
            return None
        self.stats["results"] += 1
        self._finish(job, result)
        return job.state, result

    def _to_result(self, state: int, msg: m.PlanResult) -> SearchResult | None:
        status = PlanStatus(msg.status)
        if status is not PlanStatus.PLAN:
            if status is PlanStatus.ERROR:
                return None
            return SearchResult(status, (), msg.search_time, msg.cached, "worker", msg.worker)
        index = self.problem.task.action_index
        try:
            plan = tuple(index[name] for name in msg.plan)
        except KeyError:
            return None
        final, ok = self.sim.run_plan(state, list(plan))
        if not (ok and self.sim.is_goal(final)):
            return None
        return SearchResult(PlanStatus.PLAN, plan, msg.search_time, msg.cached, "worker", msg.worker,
                          self.sim.plan_cost(plan))

    def _finish(self, job: _Job, result: SearchResult) -> None:
        self.pool._withdraw(job)
        self._outstanding.pop(job.job_id, None)
        self._by_state.pop(job.state, None)
        self._cache.put(job.state, result)

    def _plan_here(self, job: _Job, why: str) -> tuple[int, SearchResult]:
        if self._local is None:
            self._local = FastDownward(self.problem, self.config, self.time_limit)
        if not self._said_local:
            self.on_event("planning_in_process", {"reason": why})
            self._said_local = True
        self.pool._withdraw(job)
        result = self._local.plan(job.state)
        self.stats["local_plans"] += 1
        self._finish(job, result)
        return job.state, result

    def _plan_locally_if_alone(self) -> list[tuple[int, SearchResult]]:
        """All workers gone for a while: plan in-process so the robot is not left waiting."""
        if not self._outstanding or self.pool.roster.alive():
            return []
        if self.pool.workers_alone_for() < self.pool.no_worker_grace:
            return []
        return [self._plan_here(job, "no worker alive") for job in list(self._outstanding.values())]

    def close(self) -> None:
        """This task is done: its jobs are withdrawn and the pool forgets it."""
        self.pool._release(self)
        if self._local is not None:
            self._local.close()
