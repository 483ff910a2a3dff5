"""One planning job: the fast path against a cold fast-downward.py run, with the floors under both.

On the same determinized problems (initial states of sampled worlds), interleaved state by
state so the load of this shared machine hits every contender alike, median per job of:

- ``driver``: ``FastDownward.plan_driver``, the full fast-downward.py driver (translate + search)
  on a written PDDL problem: what a job costs without the translate-once template;
- ``fast``: ``FastDownward.plan_fast``, search only on the swapped SAS+ task (no plan cache), its
  ``downward`` process started after the previous job and waiting for its task (the default);
- ``fast_fresh``: the same with ``standby=False``: the process is started inside the job;
- ``fast_before``: ``fast_fresh`` with what the first speed change removed put back
  (``Popen.wait(timeout)``'s polling instead of the pidfd wait, job folders on the disk instead
  of ``/dev/shm``); it reads its task from a pipe, where the old code wrote a file;
- ``floor_search``: the ``downward`` binary started by hand on the same SAS+ file, blocking
  wait, nothing else: the least any job that starts a search process can cost;
- ``floor_start``: ``downward < /dev/null`` (it starts, fails to read a task and exits): the
  cost of starting and ending the process alone;
- ``downward_total``: the "Total time" Fast Downward itself reports in the floor run;
- ``shell_loop``: ``downward < task.sas`` in a bash loop, per run (bash's fork included).

Then ``back_to_back``: ``fast`` and ``fast_fresh`` each planning every state in a tight loop
(four rounds, alternating which goes first; median jobs per second): a saturated worker, where a started-ahead process has
no idle time to start in.

Every time is the wall time of the whole call (temporary folder, writing the task, parsing the
plan included). The judged ratio is ``driver / fast`` (target >= 20). ``driver / floor_search`` says how far any
per-job process could go. Then one POrTAL episode (``portal run --scenario office --locations 4
--seed 1 --algo portal --iterations 20``, in-process) gives the plan cache's hit rate.

    python -m bench.planning_job [--scenario office] [--jobs 20] [--config satisficing] [--no-episode]
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from bench import machine

from portal_service import scenarios
from portal_service.planning import planner_process
from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG, SEARCH_BINARY, FastDownward
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def cpu_seconds() -> float:
    """CPU time of this process and of its reaped children (the planner processes)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def polling_wait(proc: subprocess.Popen, timeout: float) -> bool:
    try:
        proc.wait(timeout=timeout)
        return True
    except subprocess.TimeoutExpired:
        return False


def fast_before(planner: FastDownward, state: int) -> None:
    saved = planner_process.wait_for_exit, planner_process.JOB_ROOT
    planner_process.wait_for_exit, planner_process.JOB_ROOT = polling_wait, None
    try:
        planner.plan_fast(state)
    finally:
        planner_process.wait_for_exit, planner_process.JOB_ROOT = saved


def floor_search(sas: Path, cmd: list[str], log: Path) -> None:
    with open(sas, "rb") as inp, open(log, "wb") as out:
        subprocess.run(cmd, stdin=inp, stdout=out, stderr=subprocess.STDOUT)


def floor_start() -> None:
    subprocess.run([str(SEARCH_BINARY)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)


def shell_loop(sas: Path, cmd: list[str], runs: int) -> float:
    quoted = " ".join(f"'{c}'" for c in cmd)
    script = f"for i in $(seq {runs}); do {quoted} < '{sas}' > /dev/null; done"
    return timed(lambda: subprocess.run(["bash", "-c", script], check=True)) / runs


def ms(xs: list[float]) -> float:
    return round(1000 * statistics.median(xs), 2)


def cache_episode(config: str) -> dict:
    """The hit rate of the plan cache (suffixes included) over one POrTAL episode."""
    problem = scenarios.load("office", 4, "low", 1)
    planner = FastDownward(problem, config)
    result = run_episode(problem, "portal", Budget(iterations=20), seed=1, planner=planner)
    planner.close()
    # The planner's own counters: every plan() call (Rollout's and Approx's), and those the cache answered.
    calls, hits = planner.stats["calls"], planner.stats["cache_hits"]
    return {"episode": "office[locations=4,variance=low,seed=1] portal --iterations 20",
            "steps": result.steps, "reached_goal": result.reached_goal,
            "plan_calls": calls, "cache_hits": hits, "hit_rate": round(hits / calls, 4),
            "searches": planner.stats["fast"] + planner.stats["driver"],
            "portal_planner_calls": sum(t.info["planner_calls"] for t in result.trace),
            "first_step_cache_hits": result.trace[0].info["cache_hits"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="office")
    ap.add_argument("--locations", type=int, default=4)
    ap.add_argument("--variance", default="high")
    ap.add_argument("--jobs", type=int, default=30)
    ap.add_argument("--config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    ap.add_argument("--no-episode", action="store_true", help="skip the cache hit-rate episode")
    ap.add_argument("--json", metavar="PATH", help="where to write the result (default bench/results/)")
    args = ap.parse_args()
    started = machine.machine()
    problem = scenarios.load(args.scenario, args.locations, args.variance, 0)
    planner = FastDownward(problem, args.config)
    planner.template  # translation happens once per problem, not per job
    fresh = FastDownward(problem, args.config, standby=False)
    fresh._template = planner.template
    rng = np.random.default_rng(0)
    states = [problem.initial_state(problem.sample_world(rng)) for _ in range(args.jobs)]
    wall: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}
    downward_total: list[float] = []
    costs: dict[str, list[int]] = {"driver": [], "fast": [], "fast_fresh": []}
    with tempfile.TemporaryDirectory(prefix="bench-fd-", dir=planner_process.JOB_ROOT) as tmp:
        sas, log = Path(tmp) / "task.sas", Path(tmp) / "log"
        cmd = [str(SEARCH_BINARY), *planner.search_args, "--internal-plan-file", str(Path(tmp) / "plan")]
        contenders = {
            "driver": lambda s: costs["driver"].append(planner.plan_driver(s).cost),
            "fast": lambda s: costs["fast"].append(planner.plan_fast(s).cost),
            "fast_fresh": lambda s: costs["fast_fresh"].append(fresh.plan_fast(s).cost),
            "fast_before": lambda s: fast_before(fresh, s),
            "floor_search": lambda s: floor_search(sas, cmd, log),
            "floor_start": lambda s: floor_start(),
        }
        names = list(contenders)
        for i, state in enumerate(states):
            sas.write_text(planner.template.sas_text(state))
            # A rotating order, so no contender always runs right after the same other one.
            for name in names[i % len(names):] + names[:i % len(names)]:
                c0, t0 = cpu_seconds(), time.perf_counter()
                contenders[name](state)
                wall.setdefault(name, []).append(time.perf_counter() - t0)
                cpu.setdefault(name, []).append(cpu_seconds() - c0)
                if name == "floor_search":
                    total = re.search(r"Total time: ([0-9.]+)s", log.read_text())
                    downward_total.append(float(total.group(1)) if total else float("nan"))
        shell = shell_loop(sas, cmd, args.jobs)
    loop: dict[str, list[float]] = {"fast": [], "fast_fresh": []}
    for r in range(4):  # alternating which goes first: the load drifts between blocks
        for name in (("fast", "fast_fresh") if r % 2 == 0 else ("fast_fresh", "fast")):
            who = planner if name == "fast" else fresh
            loop[name].append(len(states) / timed(lambda: [who.plan_fast(s) for s in states]))
    planner.close()
    med = {k: ms(v) for k, v in wall.items()}
    result = {"scenario": problem.files.label, "config": args.config, "jobs": args.jobs,
              "median_ms": {**med, "downward_total": ms(downward_total), "shell_loop": round(1000 * shell, 2)},
              "median_cpu_ms": {k: ms(v) for k, v in cpu.items()},
              "back_to_back_jobs_per_s": {k: round(statistics.median(v), 1) for k, v in loop.items()},
              "back_to_back_rounds": {k: [round(x, 1) for x in v] for k, v in loop.items()},
              "ratio_driver_over": {k: round(med["driver"] / med[k], 2) for k in med if k != "driver"},
              "ratio_driver_over_back_to_back_fast": round(med["driver"] / 1000 * statistics.median(loop["fast"]), 2),
              "target": ">= 20x driver/fast", "target_met": med["driver"] / med["fast"] >= 20,
              "same_cost": sum(a == b == c for a, b, c in zip(*costs.values()))}
    if not args.no_episode:
        result["plan_cache"] = cache_episode(args.config)
    machine.write(f"planning_job-{args.scenario}", result, started, args.json)


if __name__ == "__main__":
    main()
