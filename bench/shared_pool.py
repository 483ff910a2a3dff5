"""Two tasks on one shared worker pool: at once against one after the other.

Starts two real worker processes (``portal worker``, no problem given: each fetches the tasks'
definitions by query) on 127.0.0.1 and one WorkerPool in this process, with two tasks (office,
4 locations, high variance, seeds 0 and 1: different content hashes). Each run has fresh
workers (empty plan caches); both tasks are translated on both workers before the clock
starts. Per task, ``--jobs`` distinct states (initial states of its worlds) are submitted:

- ``sequential``: task A's jobs, all collected, then task B's;
- ``concurrent``: both tasks submit theirs at once, each from its own thread.

Per run: wall time, jobs per second, each worker's busy fraction (time with at least one job
on it, over the run) and, per task, the longest wait of a job from submit to result and the
time of its last result. The judged figure is the concurrent run's spread between the tasks'
last results (small: neither task waited for the other to finish) beside its jobs per second
against the sequential run's (about equal: sharing costs no throughput).

    python -m bench.shared_pool [--jobs 30] [--rounds 2] [--json PATH]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import threading
import time

import numpy as np
from bench import machine

from portal_service import scenarios
from portal_service.service.processes import free_port
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.task_definitions import TaskDefinitions, source_of
from portal_service.service.worker_pool import WorkerPool
from portal_service.transport.session import close_session, hub_options, open_session

SEEDS = (0, 1)


def start_workers(port: int) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-m", "portal_service.cli", "worker", "--id", f"s{i}",
                               "--connect", f"tcp/127.0.0.1:{port}"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True) for i in range(2)]
    for p in procs:
        while not p.stdout.readline().startswith("READY"):
            pass
    return procs


def drain(planner, states: list[int], waits: dict, done: list) -> None:
    sent = {}
    for s in states:
        sent[s] = time.perf_counter()
        planner.submit(s)
    got = 0
    while got < len(states):
        for state, _result in planner.collect(timeout=0.05):
            waits[state] = time.perf_counter() - sent[state]
            got += 1
    done.append(time.perf_counter())


def run(mode: str, problems, states, warm) -> dict:
    port = free_port()
    session = open_session(hub_options(port))
    definitions = TaskDefinitions(session)
    for problem, seed in zip(problems, SEEDS):
        definitions.register(problem.problem_id, source_of(ProblemRef.builtin("office", 4, "high", seed)))
    procs = start_workers(port)
    try:
        pool = WorkerPool(session)
        pool.roster.wait_for(lambda alive: len(alive) >= 2, timeout=30)
        planners = [pool.planner_for(name, p, robot=f"r{name}") for name, p in zip("AB", problems)]
        for planner, ws in zip(planners, warm):  # every worker translates both tasks
            for s in ws:
                planner.submit(s)
        for planner in planners:
            while planner.in_flight():
                planner.collect(timeout=0.05)
        busy0 = {w: f["busy_fraction"] * pool.figures()["seconds"] for w, f in pool.figures()["workers"].items()}
        waits = [{}, {}]
        done: list[list[float]] = [[], []]
        t0 = time.perf_counter()
        if mode == "sequential":
            for i in range(2):
                drain(planners[i], states[i], waits[i], done[i])
        else:
            threads = [threading.Thread(target=drain, args=(planners[i], states[i], waits[i], done[i]))
                       for i in range(2)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
        elapsed = time.perf_counter() - t0
        figures = pool.figures()
        busy = {w: round((f["busy_fraction"] * figures["seconds"] - busy0.get(w, 0.0)) / elapsed, 3)
                for w, f in figures["workers"].items()}
        for planner in planners:
            planner.close()
        pool.close()
        jobs = sum(len(s) for s in states)
        return {"mode": mode, "seconds": round(elapsed, 3), "jobs_per_s": round(jobs / elapsed, 2),
                "busy_fraction": busy,
                "tasks": {name: {"max_wait_s": round(max(waits[i].values()), 3),
                                 "last_result_s": round(done[i][0] - t0, 3)} for i, name in enumerate("AB")}}
    finally:
        for p in procs:
            p.terminate()
            p.wait(10)
        definitions.close()
        close_session(session)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=30, help="jobs per task (at most 60)")
    ap.add_argument("--rounds", type=int, default=2, help="sequential and concurrent runs, alternating order")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    problems = [scenarios.load("office", 4, "high", seed) for seed in SEEDS]
    states, warm = [], []
    for i, problem in enumerate(problems):
        all_states = [s for _w, _p, s in problem.iter_worlds()]
        np.random.default_rng(i).shuffle(all_states)
        warm.append(all_states[:4])
        states.append(all_states[4:4 + args.jobs])
    rounds = []
    for r in range(args.rounds):
        got = {}
        for mode in (("sequential", "concurrent") if r % 2 == 0 else ("concurrent", "sequential")):
            got[mode] = run(mode, problems, states, warm)
        c = got["concurrent"]["tasks"]
        rounds.append({**got, "concurrent_over_sequential_jobs_per_s":
                       round(got["concurrent"]["jobs_per_s"] / got["sequential"]["jobs_per_s"], 2),
                       "concurrent_last_result_spread_s": round(abs(c["A"]["last_result_s"] - c["B"]["last_result_s"]), 3)})
    machine.write("shared_pool", {"scenario": "office[locations=4,variance=high,seeds=0,1]", "jobs_per_task": args.jobs,
                                 "rounds": rounds,
                                 "ratio_median": statistics.median(r["concurrent_over_sequential_jobs_per_s"] for r in rounds)},
                  started, args.json)


if __name__ == "__main__":
    main()
