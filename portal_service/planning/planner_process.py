"""One planner process: started with the memory limit, awaited within the time limit, and its
exit code read as the job's status (:mod:`.exit_codes`).

Job files (the fast path's log and plan, the driver's job folder) go to a RAM file system when
there is one (:data:`JOB_ROOT`): creating and removing them on a disk file system mounted with
``discard`` costs a sizeable part of a fast job.
"""

from __future__ import annotations

import logging
import os
import resource
import select
import signal
import subprocess
import time
from dataclasses import dataclass
from typing import Callable

from portal_service.errors import PlannerError
from portal_service.planning.exit_codes import status_of
from portal_service.planning.result import PlanStatus

log = logging.getLogger(__name__)


def _job_root() -> str | None:
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK | os.X_OK) else None


JOB_ROOT = _job_root()


@dataclass(frozen=True)
class Ended:
    """How one planner process ended: the job's status, its wall seconds, a detail for people
    (why there is no plan) and, with status PLAN, the plan file's text."""

    status: PlanStatus
    seconds: float
    detail: str = ""
    plan_text: str = ""


def spawn(cmd: list[str], stdin, out, pass_fds: tuple[int, ...], cwd: str | None, memory_limit_mb: int
          ) -> subprocess.Popen:
    """Start a planner process, its output to ``out``, with the memory limit.

    The output goes to a file (no pipe to pump), and the memory limit is applied with prlimit
    after the spawn rather than in a preexec function, which would force Python's slow fork
    path.
    """
    log.debug("running %s", " ".join(cmd))
    try:
        # Its own session, so a timeout kills the driver's translate/search children too.
        proc = subprocess.Popen(cmd, cwd=cwd, stdin=stdin, stdout=out, stderr=subprocess.STDOUT,
                                pass_fds=pass_fds, start_new_session=True)
    except OSError as exc:
        raise PlannerError(f"could not run {cmd[0]}: {exc}") from exc
    limit = memory_limit_mb * 1024 * 1024
    try:
        resource.prlimit(proc.pid, resource.RLIMIT_AS, (limit, limit))
    except (ProcessLookupError, PermissionError, OSError):
        pass  # it already ended, or the platform refuses: the time limit still holds
    return proc


def wait_for_exit(proc: subprocess.Popen, timeout: float) -> bool:
    """Wait until ``proc`` ends or ``timeout`` seconds pass; True if it ended (and is reaped).

    ``Popen.wait(timeout)`` polls, sleeping 0.5, 1, 2, 4, 8, 16 ms...: a search that ends just
    after one look is noticed nearly twice as late as it ended. A pidfd becomes readable the
    moment the process ends, so the wait costs nothing past the search.
    """
    try:
        pidfd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):  # not Linux >= 5.3: the polling wait still works
        try:
            proc.wait(timeout=timeout)
            return True
        except subprocess.TimeoutExpired:
            return False
    try:
        poller = select.poll()
        poller.register(pidfd, select.POLLIN)
        if not poller.poll(timeout * 1000):
            return False
    finally:
        os.close(pidfd)
    proc.wait()
    return True


def finish(proc: subprocess.Popen, start: float, time_limit: float, log_text: Callable[[], str],
           plan_text: Callable[[], str | None]) -> Ended:
    """Wait for a started job within what is left of ``time_limit`` since ``start``
    (``time.perf_counter()``), killing it past that; how it ended.

    ``log_text()`` gives the planner's output, ``plan_text()`` its plan file (None if none); each
    is read only if the outcome needs it.
    """
    if not wait_for_exit(proc, max(0.0, time_limit - (time.perf_counter() - start))):
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return Ended(PlanStatus.TIMEOUT, time.perf_counter() - start, f"over {time_limit}s")
    elapsed = time.perf_counter() - start
    status = status_of(proc.returncode)
    if status is not PlanStatus.PLAN:
        lines = log_text().strip().splitlines() or [""]
        return Ended(status, elapsed, f"exit code {proc.returncode}: {lines[-1]}"[:300])
    text = plan_text()
    if not text:
        return Ended(PlanStatus.ERROR, elapsed, "planner wrote no plan file")
    return Ended(PlanStatus.PLAN, elapsed, plan_text=text)
