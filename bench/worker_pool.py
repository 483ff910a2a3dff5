"""Planning jobs over Zenoh: round-trip overhead and jobs per second with 1 and 2 workers.

Starts real worker processes on 127.0.0.1 and a WorkerPool in this process, and compares with
Fast Downward called in-process on the same states (run side by side in one run).

    python bench/worker_pool.py [--jobs 40]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np

from portal_service import scenarios
from portal_service.planning.fast_downward import FastDownward
from portal_service.service.processes import free_port
from portal_service.service.worker_pool import WorkerPool
from portal_service.transport.session import close_session, hub_options, open_session

SCENARIO = ["--scenario", "office", "--locations", "4", "--variance", "high", "--seed", "0"]


def start_workers(n: int, port: int) -> list[subprocess.Popen]:
    procs = []
    for i in range(n):
        procs.append(subprocess.Popen([sys.executable, "-m", "portal_service.cli", "worker", "--robot", "bench",
                                       "--id", f"b{i}", *SCENARIO, "--connect", f"tcp/127.0.0.1:{port}"],
                                      stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True))
    for p in procs:
        while not p.stdout.readline().startswith("READY"):
            pass
    return procs


def run(n_workers: int, states: list[int], problem) -> dict:
    port = free_port()
    session = open_session(hub_options(port))
    procs = start_workers(n_workers, port)
    try:
        pool = WorkerPool(session, "bench", problem, f"bench{n_workers}")
        pool.roster.wait_for(lambda alive: len(alive) >= n_workers, timeout=30)
        # round trip of a job the worker answers from its cache: transport + coordinator overhead
        warm = states[0]
        pool.plan(warm)
        pool._cache.clear()
        rtt = []
        for _ in range(20):
            t0 = time.perf_counter()
            pool.plan(warm)
            rtt.append(time.perf_counter() - t0)
            pool._cache.clear()
        # throughput: all jobs submitted, collected as they come
        t0 = time.perf_counter()
        for s in states:
            pool.submit(s)
        done = 0
        while done < len(states):
            done += len(pool.collect(timeout=0.05))
        elapsed = time.perf_counter() - t0
        pool.close()
        return {"workers": n_workers, "rtt_cached_median_ms": round(1000 * statistics.median(rtt), 2),
                "jobs_per_s": round(len(states) / elapsed, 2)}
    finally:
        for p in procs:
            p.terminate()
            p.wait(10)
        close_session(session)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=40)
    args = ap.parse_args()
    problem = scenarios.load("office", 4, "high", 0)
    rng = np.random.default_rng(1)
    states = list(dict.fromkeys(problem.initial_state(problem.sample_world(rng)) for _ in range(args.jobs * 3)))
    states = states[:args.jobs]
    local = FastDownward(problem)
    local.plan(states[0])
    t0 = time.perf_counter()
    for _ in range(20):
        local.plan(states[0])  # cache hit: the in-process floor
    local_rtt = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    for s in states[1:]:
        local.plan(s)
    local_rate = (len(states) - 1) / (time.perf_counter() - t0)
    one = run(1, states, problem)
    two = run(2, states, problem)
    print(json.dumps({"jobs": len(states), "in_process_cached_ms": round(1000 * local_rtt, 4),
                      "in_process_jobs_per_s": round(local_rate, 2), "one_worker": one, "two_workers": two,
                      "scaling_2_over_1": round(two["jobs_per_s"] / one["jobs_per_s"], 2)}))


if __name__ == "__main__":
    main()
