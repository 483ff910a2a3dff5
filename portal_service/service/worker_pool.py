"""Planning jobs over Zenoh: the coordinator's side of the worker pool.

Zenoh semantics this relies on (see transport/session.py for what was verified):

- Zenoh does no load balancing, so jobs go to one worker's own key
  (``portal/<robot>/worker/<id>/job``) and this pool schedules them itself, over a roster kept
  from the workers' liveliness tokens. A killed worker's token goes within milliseconds; a hung
  one when its short lease (1 s) expires.
- Publications are reliable and in order per publisher/subscriber pair, but nothing is
  guaranteed across a worker's death: a job whose worker vanishes, or that is not answered
  within ``job_timeout``, is re-sent to another worker. A late or duplicate answer to a job
  that was already answered is counted and ignored.
- Results are untrusted input: a malformed message is dropped and counted; a plan is checked in
  the simulator before it is used.

The Zenoh callback only enqueues the raw payload; everything else happens in ``collect``, on
the coordinator's thread.
"""

from __future__ import annotations

import itertools
import logging
import queue
import time
from dataclasses import dataclass

from portal_service.defaults import JOB_TIMEOUT, PLANNER_TIME_LIMIT
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG, FastDownward, PlanResult, PlanStatus
from portal_service.planning.plan_cache import PlanCache
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import worker_roster

log = logging.getLogger(__name__)


@dataclass
class _Job:
    job_id: str
    state: int
    worker: str | None = None
    sent_at: float = 0.0
    attempts: int = 0


class WorkerPool:
    """Submit determinized particles to workers; collect plans. One coordinator thread uses it."""

    def __init__(self, session, robot: str, problem: Problem, episode: str, config: str = DEFAULT_CONFIG,
                 time_limit: float = PLANNER_TIME_LIMIT, job_timeout: float = JOB_TIMEOUT, jobs_per_worker: int = 2,
                 no_worker_grace: float = 3.0, on_event=None):
        self.session = session
        self.robot = robot
        self.problem = problem
        self.sim = Simulator(problem)
        self.episode = episode
        self.config = config
        self.time_limit = time_limit
        self.job_timeout = job_timeout
        self.jobs_per_worker = jobs_per_worker
        self.no_worker_grace = no_worker_grace
        self.on_event = on_event or (lambda kind, detail: None)
        self.drops = m.DropCounter("worker_pool")
        self.roster = worker_roster(session)
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._sub = session.declare_subscriber(keys.results_pattern(), self._on_result)
        self._publishers: dict[str, object] = {}
        self._ids = itertools.count(1)
        self._jobs: dict[str, _Job] = {}  # outstanding, by job id
        self._by_state: dict[int, str] = {}
        self._unassigned: list[str] = []
        self._cache = PlanCache(self.sim)
        self._local: FastDownward | None = None  # in-process fallback when no worker is alive
        self._no_worker_since: float | None = None
        self.sent: dict[str, int] = {}
        # Jobs sent to each worker (re-sends included), 0 for one seen alive and never sent any:
        # under an iteration budget one job is in flight at a time, so the first worker gets all.
        self.jobs_sent: dict[str, int] = {}
        self.stats = {"jobs": 0, "resent": 0, "results": 0, "late_results": 0, "invalid_plans": 0,
                      "cache_hits": 0, "local_plans": 0, "calls": 0}

    # ---- the Zenoh side: only enqueue ------------------------------------------------------

    def _on_result(self, sample) -> None:
        self._inbox.put((str(sample.key_expr), bytes(sample.payload)))

    def _publisher(self, worker: str):
        pub = self._publishers.get(worker)
        if pub is None:
            pub = MessagePublisher(self.session, keys.job_key(worker), m.PlanJob)
            self._publishers[worker] = pub
        return pub

    # ---- the planner interface POrTAL uses -------------------------------------------------

    def capacity(self) -> int:
        return max(1, len(self.roster.alive())) * self.jobs_per_worker

    def in_flight(self) -> int:
        return len(self._jobs)

    def cached(self, state: int) -> PlanResult | None:
        self.stats["calls"] += 1
        hit = self._cache.get(state)
        if hit is not None:
            self.stats["cache_hits"] += 1
            return hit
        if self.sim.is_goal(state):
            return PlanResult(PlanStatus.PLAN, ())
        return None

    def submit(self, state: int) -> None:
        if state in self._by_state:
            return
        job = _Job(f"{self.episode}-{next(self._ids)}", state)
        self._jobs[job.job_id] = job
        self._by_state[state] = job.job_id
        self._unassigned.append(job.job_id)
        self.stats["jobs"] += 1
        self._dispatch()

    def plan(self, state: int) -> PlanResult:
        """Synchronous: the plan for one state (iteration budgets use this, for reproducibility)."""
        hit = self.cached(state)
        if hit is not None:
            return hit
        self.submit(state)
        while True:
            for got_state, result in self.collect(timeout=0.05):
                if got_state == state:
                    return result

    def collect(self, timeout: float = 0.0) -> list[tuple[int, PlanResult]]:
        """Results that arrived (waiting up to ``timeout`` for the first), after re-sends."""
        out: list[tuple[int, PlanResult]] = []
        deadline = time.perf_counter() + timeout
        while True:
            try:
                remaining = deadline - time.perf_counter()
                key, payload = self._inbox.get(timeout=remaining) if remaining > 0 and not out \
                    else self._inbox.get_nowait()
            except queue.Empty:
                break
            got = self._handle(key, payload)
            if got is not None:
                out.append(got)
        self._watch()
        out.extend(self._plan_locally_if_alone())
        return out

    # ---- bookkeeping ------------------------------------------------------------------------

    def _dispatch(self) -> None:
        alive = sorted(self.roster.alive())
        if not alive:
            return
        for worker in alive:
            self.jobs_sent.setdefault(worker, 0)
        load = {w: 0 for w in alive}
        for job in self._jobs.values():
            if job.worker in load:
                load[job.worker] += 1
        while self._unassigned:
            worker = min(alive, key=lambda w: (load[w], w))
            if load[worker] >= self.jobs_per_worker:
                break
            job = self._jobs.get(self._unassigned.pop(0))
            if job is None:
                continue
            self._send(job, worker)
            load[worker] += 1

    def _send(self, job: _Job, worker: str) -> None:
        job.worker, job.sent_at = worker, time.perf_counter()
        job.attempts += 1
        msg = m.PlanJob(job_id=job.job_id, episode=self.episode,
                        state=tuple(self.problem.task.atoms_of(job.state)), config=self.config,
                        time_limit=float(self.time_limit), task=self.problem.problem_id, robot=self.robot,
                        stamp=time.time())
        self._publisher(worker).publish(msg)
        key = keys.job_key(worker)
        self.sent[key] = self.sent.get(key, 0) + 1
        self.jobs_sent[worker] = self.jobs_sent.get(worker, 0) + 1

    def _resend(self, job: _Job, why: str) -> None:
        self.stats["resent"] += 1
        self.on_event("job_resent", {"job_id": job.job_id, "worker": job.worker or "", "why": why})
        job.worker = None
        self._unassigned.insert(0, job.job_id)

    def _watch(self) -> None:
        alive = self.roster.alive()
        for change in self.roster.drain_changes():
            self.on_event("worker_joined" if change.alive else "worker_left", {"worker": change.member})
        now = time.perf_counter()
        for job in list(self._jobs.values()):
            if job.worker is None:
                continue
            if job.worker not in alive:
                self._resend(job, "worker vanished")
            elif now - job.sent_at > self.job_timeout:
                self._resend(job, "timeout")
        self._dispatch()

    def _handle(self, key: str, payload: bytes) -> tuple[int, PlanResult] | None:
        msg = m.decode_or_drop(payload, m.PlanResult, key, self.drops)
        if msg is None or msg.robot != self.robot or msg.task != self.problem.problem_id:
            return None  # another task's answer on the shared result keys
        job = self._jobs.get(msg.job_id)
        if job is None:
            self.stats["late_results"] += 1
            return None
        result = self._to_result(job.state, msg)
        if result is None:
            self.stats["invalid_plans"] += 1
            self._resend(job, "invalid plan")
            return None
        self.stats["results"] += 1
        self._finish(job, result)
        return job.state, result

    def _to_result(self, state: int, msg: m.PlanResult) -> PlanResult | None:
        status = PlanStatus(msg.status)
        if status is not PlanStatus.PLAN:
            if status is PlanStatus.ERROR:
                return None
            return PlanResult(status, (), msg.search_time, msg.cached, "worker", msg.worker)
        index = self.problem.task.action_index
        try:
            plan = tuple(index[name] for name in msg.plan)
        except KeyError:
            return None
        final, ok = self.sim.run_plan(state, list(plan))
        if not (ok and self.sim.is_goal(final)):
            return None
        return PlanResult(PlanStatus.PLAN, plan, msg.search_time, msg.cached, "worker", msg.worker,
                          self.sim.plan_cost(plan))

    def _finish(self, job: _Job, result: PlanResult) -> None:
        del self._jobs[job.job_id]
        self._by_state.pop(job.state, None)
        if job.job_id in self._unassigned:
            self._unassigned.remove(job.job_id)
        self._cache.put(job.state, result)

    def _plan_locally_if_alone(self) -> list[tuple[int, PlanResult]]:
        """All workers gone for a while: plan in-process so the robot is not left waiting."""
        if self.roster.alive() or not self._jobs:
            self._no_worker_since = None
            return []
        now = time.perf_counter()
        if self._no_worker_since is None:
            self._no_worker_since = now
            return []
        if now - self._no_worker_since < self.no_worker_grace:
            return []
        if self._local is None:
            self._local = FastDownward(self.problem, self.config, self.time_limit)
            self.on_event("planning_in_process", {"reason": "no worker alive"})
        out = []
        for job in list(self._jobs.values()):
            result = self._local.plan(job.state)
            self.stats["local_plans"] += 1
            self._finish(job, result)
            out.append((job.state, result))
        return out

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception:  # closing a session twice or after shutdown is harmless
            pass
        self.roster.close()
