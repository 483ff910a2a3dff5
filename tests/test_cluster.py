"""``portal bench --cluster``: the smoke grid on a real dask.distributed scheduler with two worker
processes on 127.0.0.1 gives the same records as the local process pool (same seeds, same
iteration budgets), timings and process ids aside.

The scheduler and workers are the ``dask`` command line's, started here as subprocesses, as a
user would start them (workers without a nanny: see :mod:`portal_service.evaluation.cluster`).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from portal_service.evaluation import store
from portal_service.service.processes import stop_all

distributed = pytest.importorskip("distributed", reason="the cluster extra is not installed")

DASK = str(Path(sys.executable).with_name("dask"))
ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT = 60.0


def _wait_for(path: Path, procs: list[subprocess.Popen]) -> dict:
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        if path.exists():
            try:
                return json.loads(path.read_text())
            except json.JSONDecodeError:
                pass  # being written
        for p in procs:
            assert p.poll() is None, f"{p.args[:2]} exited with {p.returncode}"
        time.sleep(0.2)
    raise AssertionError(f"the scheduler wrote no {path.name} in {START_TIMEOUT:.0f} s")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two single-thread worker processes on 127.0.0.1: (address, worker pids)."""
    folder = tmp_path_factory.mktemp("cluster")
    scheduler_file = folder / "scheduler.json"
    procs: list[subprocess.Popen] = []
    logs = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(folder / f"{name}.log", "w")
        logs.append(log)
        p = subprocess.Popen([DASK, *args], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
        procs.append(p)
        return p

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file))
        address = _wait_for(scheduler_file, procs)["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [start(f"worker{i}", "worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1",
                         "--nthreads", "1", "--no-nanny", "--no-dashboard", "--death-timeout", "60")
                   for i in range(2)]
        with distributed.Client(address, timeout=START_TIMEOUT, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT)
        yield address, {w.pid for w in workers}
    finally:
        # The workers, and only once they are gone the scheduler, so each worker closes while its
        # scheduler still answers.
        for group in (procs[1:], procs[:1]):
            stop_all(group, timeout=20)
        for log in logs:
            log.close()


def _records(out: Path, name: str) -> dict:
    """A run's records by key, minus what differs between two runs of the same tasks: timings
    (any field named ``*seconds*``, nested ones too) and the process id."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if "seconds" not in k and k != "pid"}
        return x

    lines = [json.loads(line) for line in (out / name).read_text().splitlines() if line.strip()]
    key = store.episode_key if name == store.RESULTS else (lambda r: f"{r['setting']}#{r['seed']}")
    return {key(r): strip(r) for r in lines}


def _compare(cluster, tmp_path, portal_cli, *selection: str) -> None:
    address, worker_pids = cluster
    local, remote = tmp_path / "local", tmp_path / "cluster"
    for args in (("--jobs", "2", "--out", str(local)), ("--cluster", address, "--out", str(remote))):
        done = portal_cli("bench", "--grid", "smoke", *selection, *args, timeout=900)
        assert done.returncode == 0, done.stderr
    assert "on the dask cluster at " + address + " (2 workers, 2 threads)" in done.stderr
    for name in (store.RESULTS, store.BOUNDS):
        here, there = _records(local, name), _records(remote, name)
        assert here and here.keys() == there.keys()
        assert [k for k in here if here[k] != there[k]] == []
    # The episodes ran in the two worker processes, not in the command's own.
    pids = {json.loads(line)["pid"] for line in (remote / store.RESULTS).read_text().splitlines()}
    assert pids == worker_pids
    (run,) = [json.loads(line) for line in (remote / store.RUNS).read_text().splitlines()]
    assert run["cluster"] == {"scheduler": address, "workers": 2, "threads_per_worker": 1}


def test_the_teasers_smoke_cells_on_the_cluster_match_the_local_run(cluster, tmp_path, portal_cli):
    _compare(cluster, tmp_path, portal_cli, "--domains", "teaser")


@pytest.mark.slow
def test_the_smoke_grid_on_the_cluster_matches_the_local_run(cluster, tmp_path, portal_cli):
    _compare(cluster, tmp_path, portal_cli)


def test_an_unreachable_scheduler_is_a_one_line_error(tmp_path):
    from portal_service.evaluation.cluster import ClusterError, ClusterPool

    with pytest.raises(ClusterError, match="cannot reach the dask scheduler at tcp://127.0.0.1:9"):
        ClusterPool("tcp://127.0.0.1:9", timeout=2)
