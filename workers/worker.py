"""A planning worker: serves determinized Fast Downward jobs for one problem over Zenoh.

It declares a liveliness token ``portal/<robot>/worker/<id>/alive`` (short lease, so a hung
worker is noticed in about a second), takes jobs from ``.../worker/<id>/job`` and answers on
``.../worker/<id>/result``. It has its own translated task and plan cache. Jobs run one at a
time on the main thread; the Zenoh callback only enqueues. A malformed job is dropped, counted
and logged; a job for another problem is answered with status "error".
"""

from __future__ import annotations

import logging
import queue
import threading
import time

from portal_service.model.problem import Problem
from portal_service.planning.fast_downward import DEFAULT_CONFIG, CONFIGS, FastDownward
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import (WORKER_LEASE_MS, ZenohOptions, close_session,
                                              declare_worker_token, open_session)

log = logging.getLogger(__name__)


class Worker:
    def __init__(self, problem: Problem, robot: str, worker_id: str, zenoh_options: ZenohOptions,
                 config: str = DEFAULT_CONFIG):
        self.problem = problem
        self.robot = keys.validate_robot(robot)
        self.worker_id = keys.validate_worker(worker_id)
        self.options = zenoh_options
        self.planners: dict[str, FastDownward] = {config: FastDownward(problem, config)}
        self.planners[config].template  # translate once, before taking jobs
        self.drops = m.DropCounter(f"worker {worker_id}")
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.sent = 0
        self.served = 0

    def _planner(self, config: str) -> FastDownward | None:
        if config not in CONFIGS:
            return None
        if config not in self.planners:
            self.planners[config] = FastDownward(self.problem, config)
        return self.planners[config]

    def serve(self, stop: threading.Event, ready=None) -> None:
        opts = self.options
        if opts.lease_ms is None:
            opts = ZenohOptions(**{**opts.__dict__, "lease_ms": WORKER_LEASE_MS})
        session = open_session(opts)
        try:
            sub = session.declare_subscriber(keys.job_key(self.robot, self.worker_id),
                                             lambda s: self.inbox.put((str(s.key_expr), bytes(s.payload))))
            pub = MessagePublisher(session, keys.result_key(self.robot, self.worker_id), m.PlanResult)
            token = declare_worker_token(session, self.robot, self.worker_id)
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
            close_session(session)

    def answer(self, job: m.PlanJob) -> m.PlanResult:
        def result(status, plan=(), search_time=0.0, cached=False):
            return m.PlanResult(job_id=job.job_id, worker=self.worker_id, status=status, plan=tuple(plan),
                                cost=len(plan), search_time=float(search_time), cached=cached, stamp=time.time())

        if job.problem_id != self.problem.problem_id:
            log.warning("job %s is for problem %s, this worker serves %s", job.job_id, job.problem_id,
                        self.problem.problem_id)
            return result("error")
        planner = self._planner(job.config)
        index = self.problem.task.atom_index
        if planner is None or any(a not in index for a in job.state):
            self.drops.record(keys.job_key(self.robot, self.worker_id), "invalid", "unknown config or atom")
            return result("error")
        planner.time_limit = min(job.time_limit, 600.0)
        res = planner.plan(self.problem.task.state_of(job.state))
        self.served += 1
        return result(res.status.value, planner.action_names(res.plan), res.search_time, res.cached)
