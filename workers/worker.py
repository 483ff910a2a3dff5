"""A planning worker: serves determinized Fast Downward jobs of any task over Zenoh.

Workers are shared by every robot: a worker declares a liveliness token
``portal/workers/<id>/alive`` (short lease, so a hung worker is noticed in about a second),
takes jobs from ``portal/workers/<id>/job`` and answers on ``portal/workers/<id>/result``. A job
names its task by content hash; a task the worker has not seen is fetched with a query on
``portal/tasks/<task>/definition``, loaded and translated once, and kept with its plan cache in
a bounded LRU of tasks (the least recently used goes first). Jobs run one at a time on the main
thread; the Zenoh callback only enqueues. A malformed job is dropped, counted and logged; a job
whose task cannot be had (no definition, not a valid problem, not the hash it claims) is
answered with status "error", and the coordinator plans it elsewhere.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import OrderedDict

from portal_service.errors import PlannerError, ProblemError
from portal_service.model.problem import Problem
from portal_service.planning.fast_downward import DEFAULT_CONFIG, CONFIGS, FastDownward
from portal_service.scenarios.reference import ProblemRef
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.definition_query import DEFINITION_TIMEOUT, fetch_definition
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import (WORKER_LEASE_MS, ZenohOptions, close_session,
                                              declare_worker_token, open_session)

log = logging.getLogger(__name__)

MAX_TASKS = 8  # translated tasks a worker keeps


class _Task:
    """One task a worker knows: its problem and a translated planner per configuration."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.planners: dict[str, FastDownward] = {}

    def planner(self, config: str) -> FastDownward | None:
        if config not in CONFIGS:
            return None
        if config not in self.planners:
            self.planners[config] = FastDownward(self.problem, config)
            self.planners[config].template  # translate once, before its first job
        return self.planners[config]


class Worker:
    """``problem``: a task to translate before taking jobs (optional: any other is fetched)."""

    def __init__(self, worker_id: str, zenoh_options: ZenohOptions, problem: Problem | None = None,
                 config: str = DEFAULT_CONFIG, max_tasks: int = MAX_TASKS,
                 definition_timeout: float = DEFINITION_TIMEOUT):
        if max_tasks < 1:
            raise ValueError("max_tasks must be at least 1")
        self.worker_id = keys.validate_worker(worker_id)
        self.options = zenoh_options
        self.config = config
        self.max_tasks = max_tasks
        self.definition_timeout = definition_timeout
        self.tasks: OrderedDict[str, _Task] = OrderedDict()  # least recently used first
        if problem is not None:
            self._keep(problem.problem_id, _Task(problem)).planner(config)
        self.drops = m.DropCounter(f"worker {worker_id}")
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.session = None
        self.sent = 0
        self.served = 0
        self.stats = {"fetched": 0, "fetch_failed": 0, "evicted": 0}

    def _keep(self, task_id: str, task: _Task) -> _Task:
        self.tasks[task_id] = task
        self.tasks.move_to_end(task_id)
        while len(self.tasks) > self.max_tasks:
            gone, old = self.tasks.popitem(last=False)
            for planner in old.planners.values():
                planner.close()
            self.stats["evicted"] += 1
            log.info("worker %s: task %s evicted (least recently used)", self.worker_id, gone)
        return task

    def task(self, task_id: str) -> _Task | None:
        """The task of that hash: kept, or fetched by query and translated once; None if it
        cannot be had."""
        known = self.tasks.get(task_id)
        if known is not None:
            self.tasks.move_to_end(task_id)
            return known
        if self.session is None:
            return None
        source = fetch_definition(self.session, task_id, self.drops, self.definition_timeout)
        if source is None:
            self.stats["fetch_failed"] += 1
            log.warning("worker %s: no definition of task %s", self.worker_id, task_id)
            return None
        try:
            problem = ProblemRef.from_wire(source).load()
        except (ProblemError, PlannerError) as exc:
            self.stats["fetch_failed"] += 1
            self.drops.record(keys.definition_key(task_id), "invalid", str(exc)[:200])
            return None
        if problem.problem_id != task_id:
            self.stats["fetch_failed"] += 1
            self.drops.record(keys.definition_key(task_id), "invalid",
                              f"the definition is of task {problem.problem_id}")
            return None
        self.stats["fetched"] += 1
        return self._keep(task_id, _Task(problem))

    def serve(self, stop: threading.Event, ready=None) -> None:
        opts = self.options
        if opts.lease_ms is None:
            opts = ZenohOptions(**{**opts.__dict__, "lease_ms": WORKER_LEASE_MS})
        session = open_session(opts)
        self.session = session
        try:
            sub = session.declare_subscriber(keys.job_key(self.worker_id),
                                             lambda s: self.inbox.put((str(s.key_expr), bytes(s.payload))))
            pub = MessagePublisher(session, keys.result_key(self.worker_id), m.PlanResult)
            token = declare_worker_token(session, self.worker_id)
            if ready is not None:
                ready()
            while not stop.is_set():
                try:
                    key, payload = self.inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                job = m.decode_or_drop(payload, m.PlanJob, key, self.drops)
                if job is None:
                    continue
                pub.publish(self.answer(job))
                self.sent += 1
            token.undeclare()
            sub.undeclare()
        finally:
            self.session = None
            for task in self.tasks.values():
                for planner in task.planners.values():
                    planner.close()
            close_session(session)

    def answer(self, job: m.PlanJob) -> m.PlanResult:
        def result(status, plan=(), cost=0, search_time=0.0, cached=False):
            return m.PlanResult(job_id=job.job_id, worker=self.worker_id, status=status, plan=tuple(plan),
                                cost=cost, search_time=float(search_time), cached=cached, task=job.task,
                                robot=job.robot, stamp=time.time())

        task = self.task(job.task)
        if task is None:
            return result("error")
        try:
            planner = task.planner(job.config)
        except PlannerError as exc:
            self.drops.record(keys.job_key(self.worker_id), "invalid", str(exc)[:200])
            return result("error")
        index = task.problem.task.atom_index
        if planner is None or any(a not in index for a in job.state):
            self.drops.record(keys.job_key(self.worker_id), "invalid", "unknown config or atom")
            return result("error")
        planner.time_limit = min(job.time_limit, 600.0)
        res = planner.plan(task.problem.task.state_of(job.state))
        self.served += 1
        # The plan's cost as the search result carries it (from the model), never its length.
        return result(res.status.value, planner.action_names(res.plan), res.cost, res.search_time, res.cached)
