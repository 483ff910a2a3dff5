"""The worker pool's bookkeeping: every task's outstanding jobs, each task's place in the queue
and every worker's load (:class:`JobBook`). Not thread-safe: the pool's lock guards it."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol


@dataclass
class TaskQueue:
    """One task's place in the pool: its jobs waiting for a worker (first out first), how many
    are on the workers now, and when it was last served (the pool's turn counter)."""

    pending: deque[str] = field(default_factory=deque)
    assigned: int = 0
    last_turn: int = 0

    def forget(self, job_id: str) -> None:
        try:
            self.pending.remove(job_id)
        except ValueError:
            pass


class QueuedTask(Protocol):
    """What the bookkeeping needs of a job's task (a ``TaskPlanner``): its place in the queue."""

    queue: TaskQueue


@dataclass
class Job:
    """One planning job of one task: which state, on which worker since when, how often sent.
    ``planner`` is its task's planner (``task_planner.TaskPlanner``), which the pool routes the
    job's answer and events to."""

    job_id: str
    state: int
    planner: QueuedTask
    worker: str | None = None
    sent_at: float = 0.0
    attempts: int = 0
    done: bool = False


@dataclass
class WorkerLoad:
    """How busy one worker was: seconds with at least one job on it."""

    jobs: int = 0
    since: float = 0.0
    busy: float = 0.0
    sent: int = 0
    answered: int = 0


class JobBook:
    """Every task's outstanding jobs, by job id, and every worker's load, by worker."""

    def __init__(self) -> None:
        self.jobs: dict[str, Job] = {}
        self.loads: dict[str, WorkerLoad] = {}

    def add(self, job: Job) -> None:
        self.jobs[job.job_id] = job
        job.planner.queue.pending.append(job.job_id)

    def requeue(self, job: Job) -> None:
        """A job to be sent again, first of its task's."""
        if job.job_id in self.jobs and not job.done:
            self.unassign(job)
            job.planner.queue.pending.appendleft(job.job_id)

    def withdraw(self, job: Job) -> None:
        """A job no worker is to plan any more (its task answered it, or closed)."""
        job.done = True
        self.unassign(job)
        self.jobs.pop(job.job_id, None)
        job.planner.queue.forget(job.job_id)

    def answered(self, job: Job, worker: str) -> None:
        """The first answer to ``job`` came, from ``worker`` (whichever it was sent to last): a
        second answer is late."""
        if worker in self.loads:
            self.loads[worker].answered += 1
        if job.worker is not None:
            self.unassign(job)
        else:
            job.planner.queue.forget(job.job_id)
        job.done = True

    def assign(self, job: Job, worker: str, now: float) -> None:
        job.worker, job.sent_at = worker, now
        job.attempts += 1
        job.planner.queue.assigned += 1
        load = self.loads[worker]
        if load.jobs == 0:
            load.since = now
        load.jobs += 1
        load.sent += 1

    def unassign(self, job: Job) -> None:
        if job.worker is None:
            return
        load = self.loads.get(job.worker)
        if load is not None and load.jobs > 0:
            load.jobs -= 1
            if load.jobs == 0:
                load.busy += time.perf_counter() - load.since
        job.planner.queue.assigned -= 1
        job.worker = None

    def busy_fractions(self, now: float, elapsed: float) -> dict[str, dict]:
        """Per worker: jobs sent and answered, and the fraction of ``elapsed`` it had a job."""
        out = {}
        for worker, load in sorted(self.loads.items()):
            busy = load.busy + (now - load.since if load.jobs else 0.0)
            out[worker] = {"sent": load.sent, "answered": load.answered, "busy_fraction": busy / elapsed}
        return out
