"""Where a run's tasks execute: the local process pool (the default) or a dask.distributed cluster.

Both offer the same four things to :func:`portal_service.evaluation.run.execute`: ``slots``
(tasks that run at once), ``submit(fn, *args)`` returning a future, ``as_completed()`` (an
iterator of finished futures that more can be ``add``-ed to while it runs, so tasks are handed
out as slots free up) and ``shutdown(ok)``. A task is a top-level function of picklable arguments returning a dict
(:func:`portal_service.evaluation.episodes.run_task`), so it runs the same in either; with the
same seeds and iteration budgets its record is the same, only the timings and the process
differ.

**Why dask.distributed** (not Ray): scheduler and workers are pure Python, ``pip install``-able
into the project's own venv (the ``cluster`` extra) and started with two commands
(``dask scheduler``, ``dask worker ADDRESS``); ``Client.submit`` and ``as_completed`` are the
shape of the local pool's ``submit`` and ``wait``, so a result is appended the moment it
arrives and an interrupted run resumes from the JSONL files as before. Ray's object store,
dashboard and raylet are much more machinery than a grid of independent episodes needs.

**Workers.** Each worker must have this project installed at the same commit, and a thread per
task (``dask worker ADDRESS --nthreads 1``: two episodes in one Python process would share its
interpreter lock, and a time budget would buy less than it says). The reference values run the
exact optimum in a child process, which a daemonic process may not start: run workers with
``--no-nanny`` (one worker per command), or with a nanny and
``DASK_DISTRIBUTED__WORKER__DAEMON=False``.
"""

from __future__ import annotations

import concurrent.futures
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable, Iterator

from portal_service.errors import PortalError

CONNECT_TIMEOUT = 30.0  # seconds to wait for the scheduler
STOP_GRACE = 5.0  # seconds an interrupted run's worker has to end at SIGTERM before SIGKILL


class ClusterError(PortalError):
    """The cluster cannot be used (dask.distributed missing, the scheduler not reachable)."""


class _Completed:
    """Finished futures of a local pool, as they finish; ``add`` puts another in while iterating
    (``concurrent.futures.as_completed`` takes a fixed set)."""

    def __init__(self, futures: Iterable = ()):
        self._pending = set(futures)

    def add(self, future) -> None:
        self._pending.add(future)

    def __iter__(self) -> Iterator:
        return self

    def __next__(self):
        if not self._pending:
            raise StopIteration
        done, _ = concurrent.futures.wait(self._pending, return_when=concurrent.futures.FIRST_COMPLETED)
        future = next(iter(done))
        self._pending.discard(future)
        return future


def _worker_signals() -> None:
    """A worker ignores Ctrl-C, which reaches the run too, and dies of the SIGTERM the run then ends
    it with (a forked worker would otherwise inherit the run's own SIGTERM handler)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class LocalPool:
    """``jobs`` local worker processes."""

    def __init__(self, jobs: int):
        self.slots = jobs
        self.where = f"{jobs} processes"
        self._pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_signals)

    def submit(self, fn: Callable, *args):
        return self._pool.submit(fn, *args)

    def as_completed(self, futures: Iterable = ()) -> "_Completed":
        return _Completed(futures)

    def shutdown(self, ok: bool) -> None:
        if not ok:
            self._stop_workers()
        # Wait even when interrupted: the workers are gone, so this only joins the executor's own
        # thread, which the interpreter's exit would otherwise race (Python 3.11 writes to that
        # thread's wakeup pipe while the thread may be closing it: an EBADF traceback at exit).
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _stop_workers(self) -> None:
        """End the worker processes now (an interrupted run must not wait for long episodes).

        SIGTERM first, then SIGKILL for any still running after ``STOP_GRACE`` seconds: a SIGTERM
        that reaches a worker in its first moments after the fork is often lost, and the worker then
        runs its episode to the end while the bench's exit waits for it (a Ctrl-C in a run's first
        milliseconds does this). The executor has no public way to reach its workers; its
        ``_processes`` map is read defensively.
        """
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        for process in processes:
            try:
                process.terminate()
            except (OSError, ValueError):
                pass
        deadline = time.monotonic() + STOP_GRACE
        for process in processes:
            try:
                process.join(max(0.0, deadline - time.monotonic()))
                if process.exitcode is None:
                    process.kill()
                    process.join(STOP_GRACE)
            except (OSError, ValueError):
                pass


class ClusterPool:
    """The workers of an existing dask.distributed scheduler at ``address`` (``tcp://HOST:8786``)."""

    def __init__(self, address: str, timeout: float = CONNECT_TIMEOUT):
        try:
            from distributed import Client
        except ImportError:
            raise ClusterError("--cluster needs dask.distributed: install the project with its cluster "
                               "extra (scripts/setup.sh cluster)") from None
        try:
            self._client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"cannot reach the dask scheduler at {address}: "
                               f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
        self.address = address
        threads = self._client.nthreads()  # {worker address: threads}
        self.workers = len(threads)
        self.threads_per_worker = max(threads.values(), default=0)
        self.slots = sum(threads.values())
        self.where = f"the dask cluster at {address} ({self.workers} workers, {self.slots} threads)"
        self._futures: list = []

    def submit(self, fn: Callable, *args):
        # pure=False: every task is its own run, never merged with an equal-looking one.
        future = self._client.submit(fn, *args, pure=False)
        self._futures.append(future)
        return future

    def as_completed(self, futures: Iterable = ()):
        from distributed import as_completed

        # dask's own, which takes ``add`` too; its loop, not the default client's: we set none.
        return as_completed(list(futures), loop=self._client.loop)

    def shutdown(self, ok: bool) -> None:
        """Cancel what is left (an interrupted run) and disconnect; the cluster itself stays up."""
        try:
            if not ok:
                self._client.cancel(self._futures, force=True)
        finally:
            self._client.close()
