"""The local process pool of ``portal bench``: an interrupted run ends its worker processes, even
one that a SIGTERM does not end."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path

from child_process import alive, wait_until

from portal_service.evaluation import cluster
from portal_service.evaluation.cluster import LocalPool


def _deaf_task(ready: str) -> int:
    """A task whose worker ignores SIGTERM, as a worker does whose SIGTERM was lost after its fork."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    Path(ready).write_text(str(os.getpid()))
    time.sleep(120)
    return 0


def _long_task() -> int:
    time.sleep(120)
    return 0


def _worker_pids(pool: LocalPool) -> list[int]:
    return [p.pid for p in (pool._pool._processes or {}).values()]


def _kill(pid: int) -> None:
    """Leave no worker behind when a check fails."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


def test_an_interrupted_pool_kills_a_worker_that_outlives_sigterm(tmp_path, monkeypatch):
    monkeypatch.setattr(cluster, "STOP_GRACE", 0.5)
    pool = LocalPool(1)
    ready = tmp_path / "ready"
    pool.submit(_deaf_task, str(ready))
    assert wait_until(ready.exists, 60), "the task did not start within 60 s"
    pid = int(ready.read_text())
    manager = pool._pool._executor_manager_thread
    try:
        pool.shutdown(ok=False)
        assert not alive(pid), "the worker still runs after the interrupted pool's shutdown"
        # Left running, the interpreter's exit races it (see LocalPool.shutdown).
        assert not manager.is_alive(), "the executor's thread still runs after the pool's shutdown"
    finally:
        _kill(pid)


def test_an_interrupt_right_after_the_first_submit_ends_every_worker(monkeypatch):
    """Ctrl-C in a run's first milliseconds: SIGTERM reaches a worker just forked, where it is
    often lost (the worker lives on), so the pool must not rely on it."""
    monkeypatch.setattr(cluster, "STOP_GRACE", 0.5)
    survivors = []
    for _ in range(10):
        pool = LocalPool(1)
        pool.submit(_long_task)
        pids = _worker_pids(pool)
        pool.shutdown(ok=False)
        survivors += [pid for pid in pids if alive(pid)]
    for pid in survivors:
        _kill(pid)
    assert not survivors, f"{len(survivors)} of 10 workers still run after their pool's shutdown"
