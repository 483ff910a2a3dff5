"""The fast path: only the compiled ``downward`` search, on the SAS+ task translated once with the
particle's initial state swapped in (:class:`~.determinize.SasTemplate`).

Each job runs in its own search process, started right after the previous job and waiting for
its task on a pipe, so its start-up (exec, loading, set-up) overlaps the caller's own work
instead of being part of the next job. Its log and plan go to anonymous files (the plan through
``/dev/fd/N``), so there is no folder to remove and none is left behind when the owner dies: the
pipe closes then, and the process, reading end of file, exits.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from typing import Callable

from portal_service.errors import PlannerError
from portal_service.planning import planner_process
from portal_service.planning.downward_install import SEARCH_BINARY
from portal_service.planning.planner_process import Ended


class SearchProcess:
    """One fast job's ``downward`` process, which can be started before its task is known."""

    def __init__(self, cmd: list[str], memory_limit_mb: int):
        self.owner = os.getpid()  # a forked child must not feed or end its parent's process
        root = planner_process.JOB_ROOT
        self.log = tempfile.TemporaryFile(dir=root)
        self.plan = tempfile.TemporaryFile(dir=root)
        try:
            fd = self.plan.fileno()
            self.proc: subprocess.Popen = planner_process.spawn(
                [*cmd, "--internal-plan-file", f"/dev/fd/{fd}"], subprocess.PIPE, self.log, (fd,),
                root or tempfile.gettempdir(), memory_limit_mb)
        except BaseException:
            self.log.close()
            self.plan.close()
            raise

    def waiting(self) -> bool:
        return self.owner == os.getpid() and self.proc.poll() is None

    def feed(self, sas: bytes) -> bool:
        """Give it its task; False if it is gone."""
        try:
            self.proc.stdin.write(sas)
            self.proc.stdin.close()
            return True
        except (BrokenPipeError, ValueError):
            return False

    @staticmethod
    def _text(file) -> str:
        file.seek(0)
        return file.read().decode(errors="replace")

    def log_text(self) -> str:
        return self._text(self.log)

    def plan_text(self) -> str:
        return self._text(self.plan)

    def end(self) -> None:
        if self.owner != os.getpid():
            return
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        for file in (self.proc.stdin, self.log, self.plan):
            try:
                file.close()
            except OSError:  # a pipe whose reader is gone
                pass


def end_all(processes: list[SearchProcess]) -> None:
    while processes:
        processes.pop().end()


def _waiting(standby: list[SearchProcess], start_new: Callable[[], SearchProcess]) -> SearchProcess:
    """The process started after the previous job, if it is still waiting; else a new one."""
    while standby:
        job = standby.pop()
        if job.waiting():
            return job
        job.end()
    return start_new()


def search_fast(standby: list[SearchProcess], sas: bytes, start_new: Callable[[], SearchProcess],
           time_limit: float) -> Ended:
    """One search of ``sas`` in a process from ``standby`` (or a new one), within ``time_limit``."""
    job = _waiting(standby, start_new)
    try:
        start = time.perf_counter()
        if not job.feed(sas):
            # It died while waiting (killed from outside): this job starts its own.
            job.end()
            job = start_new()
            start = time.perf_counter()
            if not job.feed(sas):
                raise PlannerError(f"{SEARCH_BINARY.name} exited before reading its task: "
                                   f"{job.log_text().strip()[-300:]}")
        return planner_process.finish(job.proc, start, time_limit, job.log_text, job.plan_text)
    finally:
        job.end()
