"""Planning jobs over Zenoh: jobs per second with 1 and 2 workers, and the coordinator's overhead.

Starts real worker processes (``portal worker``) on 127.0.0.1 and a WorkerPool in this process,
one run with 1 worker and one with 2, each on fresh workers (empty plan caches), and Fast
Downward called in-process on the same states beside them. Per run:

- ``overhead``: jobs sent one at a time (``pool.plan``) for states no cache holds; per job, the
  round trip minus the search time the worker reports (``PlanResult.search_time``, from the
  task written to the planner process's exit): what transport, coordinator and the worker's own
  handling add to a search. The worker's handling includes the SAS+ text, checking the plan in
  the simulator, caching its suffixes and starting the next job's ``downward`` process (which
  blocks until that process has exec'd: 0.2 ms on a quiet core, several ms on a busy one).
  Median over the jobs;
- ``rtt_cached``: the round trip of a job the worker answers from its cache: transport, the
  coordinator and message handling alone, no planner at all;
- ``jobs_per_s``: all the throughput states submitted at once, collected as they come.

The judged ratio is jobs_per_s with 2 workers over 1 (target >= 1.7 on this 2-core machine).

    python -m bench.pool_scaling [--jobs 40] [--overhead-jobs 12] [--rounds 4]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import numpy as np
from bench import machine

from portal_service import scenarios
from portal_service.planning.fast_downward import FastDownward
from portal_service.service.processes import free_port
from portal_service.service.worker_pool import WorkerPool
from portal_service.transport.session import close_session, hub_options, open_session

SCENARIO = ["--scenario", "office", "--locations", "4", "--variance", "high", "--seed", "0"]


def start_workers(n: int, port: int) -> list[subprocess.Popen]:
    procs = []
    for i in range(n):
        procs.append(subprocess.Popen([sys.executable, "-m", "portal_service.cli", "worker",
                                       "--id", f"b{i}", *SCENARIO, "--connect", f"tcp/127.0.0.1:{port}"],
                                      stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True))
    for p in procs:
        while not p.stdout.readline().startswith("READY"):
            pass
    return procs


def ms(xs: list[float]) -> float:
    return round(1000 * statistics.median(xs), 3)


def run(n_workers: int, overhead_states: list[int], throughput_states: list[int], problem) -> dict:
    port = free_port()
    session = open_session(hub_options(port))
    procs = start_workers(n_workers, port)
    try:
        shared = WorkerPool(session)
        pool = shared.planner_for(f"bench{n_workers}", problem, robot="bench")
        pool.roster.wait_for(lambda alive: len(alive) >= n_workers, timeout=30)
        # one at a time, nothing cached anywhere: round trip against the worker's search time
        rtt, search, overhead = [], [], []
        for s in overhead_states:
            t0 = time.perf_counter()
            result = pool.plan(s)
            elapsed = time.perf_counter() - t0
            assert not result.cached, "an overhead state was cached"
            rtt.append(elapsed)
            search.append(result.search_time)
            overhead.append(elapsed - result.search_time)
        # the same states again: the workers answer from their caches (the pool's own is cleared)
        cached = []
        for s in overhead_states:
            pool._cache.clear()
            t0 = time.perf_counter()
            pool.plan(s)
            cached.append(time.perf_counter() - t0)
        pool._cache.clear()
        # throughput: all jobs submitted, collected as they come
        t0 = time.perf_counter()
        for s in throughput_states:
            pool.submit(s)
        done = 0
        while done < len(throughput_states):
            done += len(pool.collect(timeout=0.05))
        elapsed = time.perf_counter() - t0
        pool.close()
        shared.close()
        return {"workers": n_workers, "rtt_median_ms": ms(rtt), "worker_search_median_ms": ms(search),
                "overhead_median_ms": ms(overhead), "overhead_max_ms": round(1000 * max(overhead), 3),
                "rtt_cached_median_ms": ms(cached),
                "jobs_per_s": round(len(throughput_states) / elapsed, 2)}
    finally:
        for p in procs:
            p.terminate()
            p.wait(10)
        close_session(session)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=40, help="jobs of the throughput measurement")
    ap.add_argument("--overhead-jobs", type=int, default=12, help="jobs sent one at a time")
    ap.add_argument("--rounds", type=int, default=4, help="1- and 2-worker runs, in alternating order")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    problem = scenarios.load("office", 4, "high", 0)
    # distinct initial states of the 64 worlds, then states one step on, if more are wanted
    states = [s for _w, _p, s in problem.iter_worlds()]
    rng = np.random.default_rng(1)
    rng.shuffle(states)
    need = args.jobs + args.overhead_jobs + 1
    if len(states) < need:
        raise SystemExit(f"at most {len(states) - 1} jobs in all on this scenario")
    overhead_states, throughput_states = states[:args.overhead_jobs], states[args.overhead_jobs:need - 1]
    local = FastDownward(problem)
    local.plan(states[-1])
    t0 = time.perf_counter()
    for _ in range(20):
        local.plan(states[-1])  # cache hit: the in-process floor
    local_rtt = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    for s in throughput_states:
        local.plan(s)
    local_rate = len(throughput_states) / (time.perf_counter() - t0)
    local.close()
    # Rounds in alternating order (1 then 2, 2 then 1, ...), so a change of the machine's load
    # during the run does not favour one side.
    rounds = []
    for r in range(args.rounds):
        got = {}
        for n in ((1, 2) if r % 2 == 0 else (2, 1)):
            got[n] = run(n, overhead_states, throughput_states, problem)
        rounds.append({"one_worker": got[1], "two_workers": got[2],
                       "scaling_2_over_1": round(got[2]["jobs_per_s"] / got[1]["jobs_per_s"], 2)})
    scaling = statistics.median(r["scaling_2_over_1"] for r in rounds)
    machine.write("worker_pool", {"scenario": problem.files.label, "jobs": len(throughput_states),
                                 "overhead_jobs": len(overhead_states),
                                 "in_process_cached_ms": round(1000 * local_rtt, 4),
                                 "in_process_jobs_per_s": round(local_rate, 2), "rounds": rounds,
                                 "scaling_2_over_1_median": round(scaling, 2), "target": ">= 1.7x",
                                 "target_met": scaling >= 1.7}, started, args.json)


if __name__ == "__main__":
    main()
