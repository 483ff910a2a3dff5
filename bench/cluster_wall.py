"""The same grid on the local process pool and on a local dask cluster: wall time of each, and
whether their records agree.

Starts a real dask scheduler and two single-thread worker processes on 127.0.0.1 (the ``dask``
command line's, as a user starts them: README, "On a cluster"), then runs ``portal bench`` on
the grid ``--rounds`` times each way, alternating (local first in odd rounds, the cluster first
in even ones), each run into a fresh folder, and prints the wall seconds of every run and the
records that differ between a local and a cluster run, timings and process ids aside (none, for
iteration budgets and the same seeds). Run side by side because the machine is shared: the
ratio is the figure, not the seconds.

    python -m bench.cluster_wall [--grid smoke] [--rounds 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench import machine

from portal_service.evaluation import store
from portal_service.service.processes import stop_all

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
            if p.poll() is not None:
                raise RuntimeError(f"{' '.join(p.args[:2])} exited with {p.returncode}")
        time.sleep(0.2)
    raise RuntimeError(f"the scheduler wrote no {path.name} in {START_TIMEOUT:.0f} s")


@contextlib.contextmanager
def local_cluster(folder: Path, workers: int = 2):
    """A scheduler and ``workers`` single-thread worker processes on 127.0.0.1, their logs in
    ``folder``: yields (address, worker pids). Workers run without a nanny (see
    :mod:`portal_service.evaluation.cluster`)."""
    import distributed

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
        started = [start(f"worker{i}", "worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1",
                         "--nthreads", "1", "--no-nanny", "--no-dashboard", "--death-timeout", "60")
                   for i in range(workers)]
        with distributed.Client(address, timeout=START_TIMEOUT, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT)
        yield address, {w.pid for w in started}
    finally:
        # The workers, and only once they are gone the scheduler, so each worker closes while its
        # scheduler still answers.
        for group in (procs[1:], procs[:1]):
            stop_all(group, timeout=20)
        for log in logs:
            log.close()


def comparable_records(out: Path, name: str) -> dict:
    """A run's records by key, minus what differs between two runs of the same tasks: timings
    (any field named ``*seconds*``, nested ones too) and the process id."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if "seconds" not in k and k != "pid"}
        return x

    path = out / name
    if not path.exists():
        return {}
    lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    key = store.episode_key if name == store.RESULTS else (lambda r: f"{r['setting']}#{r['seed']}")
    return {key(r): strip(r) for r in lines}


def differing(a: Path, b: Path) -> list[str]:
    """The keys whose records differ between two runs' folders (or that only one has)."""
    out = []
    for name in (store.RESULTS, store.BOUNDS):
        here, there = comparable_records(a, name), comparable_records(b, name)
        out += [f"{name}:{k}" for k in sorted(here.keys() | there.keys()) if here.get(k) != there.get(k)]
    return out


def bench_run(grid: str, out: Path, *where: str) -> float:
    """One ``portal bench`` run into ``out``: its wall seconds."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "portal_service.cli", "bench", "--grid", grid, *where,
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"portal bench {' '.join(where)}: exit {done.returncode}: {done.stderr.strip()[-500:]}")
    return seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", default="smoke")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    started = machine.machine()
    walls: dict[str, list[float]] = {"local": [], "cluster": []}
    differences: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "cluster").mkdir()
        with local_cluster(tmp / "cluster") as (address, _):
            for r in range(args.rounds):
                order = ("local", "cluster") if r % 2 == 0 else ("cluster", "local")
                for way in order:
                    where = ("--jobs", "2") if way == "local" else ("--cluster", address)
                    walls[way].append(bench_run(args.grid, tmp / f"{way}{r}", *where))
                    print(f"round {r + 1}: {way}: {walls[way][-1]:.1f} s", flush=True)
                differences += differing(tmp / f"local{r}", tmp / f"cluster{r}")
    result = {"grid": args.grid, "rounds": args.rounds, "local_seconds": [round(x, 1) for x in walls["local"]],
              "cluster_seconds": [round(x, 1) for x in walls["cluster"]],
              "cluster_over_local": round(statistics.fmean(walls["cluster"]) / statistics.fmean(walls["local"]), 2),
              "records_that_differ": differences}
    print(f"grid {args.grid}, 2 local processes against a dask scheduler with 2 workers on 127.0.0.1: "
          f"local {', '.join(f'{x:.1f}' for x in walls['local'])} s; cluster "
          f"{', '.join(f'{x:.1f}' for x in walls['cluster'])} s; cluster / local {result['cluster_over_local']}; "
          f"records that differ: {len(differences)}")
    if args.json:
        machine.write("cluster_wall", result, started, args.json)


if __name__ == "__main__":
    main()
