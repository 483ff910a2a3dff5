"""One task's view of the shared worker pool (:mod:`.worker_pool`): the ``Planner`` and
``PipelinedPlanner`` its solver sees, with its own plan cache, statistics, re-sends and
in-process fallback. Results are untrusted input: each plan is checked in the task's own
simulator, on the task's thread, before it is used."""

from __future__ import annotations

import itertools
import queue
import time
from typing import Protocol

from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward, PlanStatus, SearchResult
from portal_service.planning.plan_cache import PlanCache
from portal_service.service.worker_jobs import Job, TaskQueue
from portal_service.transport import messages as m
from portal_service.transport.liveliness import LivelinessRoster


class SharedPool(Protocol):
    """What a task's planner uses of the pool that shares the workers (``worker_pool.WorkerPool``)."""

    roster: LivelinessRoster
    drops: m.DropCounter
    max_attempts: int
    no_worker_grace: float

    def submit_job(self, job: Job) -> None: ...

    def requeue(self, job: Job) -> None: ...

    def withdraw(self, job: Job) -> None: ...

    def release(self, planner: "TaskPlanner", jobs: list[Job]) -> None: ...

    def share(self, planner: "TaskPlanner") -> int: ...

    def workers_alone_for(self) -> float: ...


class TaskPlanner:
    """One task's view of the shared pool: a ``Planner`` and a ``PipelinedPlanner``.

    Used from one thread (the task's); the pool's scheduler hands it results and events through
    its inbox, and it checks each plan in its own simulator before it is used."""

    def __init__(self, pool: SharedPool, task_id: str, problem: Problem, robot: str, episode: str, config: str,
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
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()  # results and events from the scheduler
        self._ids = itertools.count(1)
        self._outstanding: dict[str, Job] = {}
        self._by_state: dict[int, str] = {}
        self.queue = TaskQueue()  # its place in the pool's queue (the pool's lock guards it)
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

    # ---- what the pool's scheduler hands it -------------------------------------------------

    def post_result(self, job: Job, msg: m.PlanResult) -> None:
        """A worker's answer to one of its jobs; checked on the task's thread, in :meth:`collect`."""
        self._inbox.put(("result", job, msg))

    def post_event(self, kind: str, detail: dict) -> None:
        """A worker joined or left, or a job was re-sent; heard on the task's thread."""
        self._inbox.put(("event", kind, detail))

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
        job = Job(f"{self.task_id}-{next(self._ids)}", state, self)
        self._outstanding[job.job_id] = job
        self._by_state[state] = job.job_id
        self.stats["jobs"] += 1
        self.pool.submit_job(job)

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

    def _take(self, job: Job, msg: m.PlanResult) -> tuple[int, SearchResult] | None:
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
            self.pool.requeue(job)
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

    def _finish(self, job: Job, result: SearchResult) -> None:
        self.pool.withdraw(job)
        self._outstanding.pop(job.job_id, None)
        self._by_state.pop(job.state, None)
        self._cache.put(job.state, result)

    def _plan_here(self, job: Job, why: str) -> tuple[int, SearchResult]:
        if self._local is None:
            self._local = FastDownward(self.problem, self.config, self.time_limit)
        if not self._said_local:
            self.on_event("planning_in_process", {"reason": why})
            self._said_local = True
        self.pool.withdraw(job)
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
        self.pool.release(self, list(self._outstanding.values()))
        if self._local is not None:
            self._local.close()
