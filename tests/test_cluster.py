"""``portal bench --cluster``: the smoke grid on a real dask.distributed scheduler with two worker
processes on 127.0.0.1 gives the same records as the local process pool (same seeds, same
iteration budgets), timings and process ids aside.

The scheduler and workers are the ``dask`` command line's, started here as subprocesses, as a
user would start them (workers without a nanny: see :mod:`portal_service.evaluation.cluster`).
"""

from __future__ import annotations

import json

import pytest

from bench.cluster_wall import differing, local_cluster
from portal_service.evaluation import store

distributed = pytest.importorskip("distributed", reason="the cluster extra is not installed")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two single-thread worker processes on 127.0.0.1: (address, worker pids)."""
    with local_cluster(tmp_path_factory.mktemp("cluster")) as (address, worker_pids):
        assert address.startswith("tcp://127.0.0.1:")
        yield address, worker_pids


def _compare(cluster, tmp_path, portal_cli, *selection: str) -> None:
    address, worker_pids = cluster
    local, remote = tmp_path / "local", tmp_path / "cluster"
    for args in (("--jobs", "2", "--out", str(local)), ("--cluster", address, "--out", str(remote))):
        done = portal_cli("bench", "--grid", "smoke", *selection, *args, timeout=900)
        assert done.returncode == 0, done.stderr
    assert "on the dask cluster at " + address + " (2 workers, 2 threads)" in done.stderr
    assert (local / store.RESULTS).read_text() and (local / store.BOUNDS).read_text()
    assert differing(local, remote) == []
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
