"""One planning job: the fast path against a cold fast-downward.py run, with the floors under both.

On the same determinized problems (initial states of sampled worlds), interleaved state by
state so the load of this shared machine hits every contender alike, median per job of:

- ``driver``: ``FastDownward.plan_driver``, the full fast-downward.py driver (translate + search)
  on a written PDDL problem: what a job costs without the translate-once template;
- ``fast``: ``FastDownward.plan_fast``, search only on the swapped SAS+ task (no plan cache);
- ``fast_before``: the same as the code was before this benchmark's changes (``Popen.wait(timeout)``
  instead of the pidfd wait, job folders on the disk instead of ``/dev/shm``), side by side;
- ``floor_search``: the ``downward`` binary started by hand on the same SAS+ file, blocking
  wait, nothing else: the least any job that starts a search process can cost;
- ``floor_start``: ``downward < /dev/null`` (it starts, fails to read a task and exits): the
  cost of starting and ending the process alone;
- ``downward_total``: the "Total time" Fast Downward itself reports in the floor run;
- ``shell_loop``: ``downward < task.sas`` in a bash loop, per run (bash's fork included).

Every time is the wall time of the whole call (temporary folder, writing the task, parsing the
plan included). The judged ratio is ``driver / fast`` (target >= 20). ``driver / floor_search`` says how far any
per-job process could go. Then one POrTAL episode (``portal run --scenario office --locations 4
--seed 1 --algo portal --iterations 20``, in-process) gives the plan cache's hit rate.

    python bench/planning_job.py [--scenario office] [--jobs 20] [--config satisficing] [--no-episode]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import report

from portal_service import scenarios
from portal_service.planning import fast_downward
from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG, SEARCH_BINARY, FastDownward
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def polling_wait(proc: subprocess.Popen, timeout: float) -> bool:
    try:
        proc.wait(timeout=timeout)
        return True
    except subprocess.TimeoutExpired:
        return False


def fast_before(planner: FastDownward, state: int) -> float:
    saved = fast_downward.wait_for_exit, fast_downward.JOB_ROOT
    fast_downward.wait_for_exit, fast_downward.JOB_ROOT = polling_wait, None
    try:
        return timed(lambda: planner.plan_fast(state))
    finally:
        fast_downward.wait_for_exit, fast_downward.JOB_ROOT = saved


def floor_search(sas: Path, cmd: list[str], log: Path) -> float:
    with open(sas, "rb") as inp, open(log, "wb") as out:
        return timed(lambda: subprocess.run(cmd, stdin=inp, stdout=out, stderr=subprocess.STDOUT))


def floor_start() -> float:
    return timed(lambda: subprocess.run([str(SEARCH_BINARY)], stdin=subprocess.DEVNULL,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))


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
    calls = sum(t.info["planner_calls"] for t in result.trace)
    hits = sum(t.info["cache_hits"] for t in result.trace)
    return {"episode": "office[locations=4,variance=low,seed=1] portal --iterations 20",
            "steps": result.steps, "reached_goal": result.reached_goal,
            "planner_calls": calls, "cache_hits": hits, "hit_rate": round(hits / calls, 4),
            "searches": planner.stats["fast"] + planner.stats["driver"],
            "first_step_calls": result.trace[0].info["planner_calls"],
            "first_step_hits": result.trace[0].info["cache_hits"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="office")
    ap.add_argument("--locations", type=int, default=4)
    ap.add_argument("--variance", default="high")
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    ap.add_argument("--no-episode", action="store_true", help="skip the cache hit-rate episode")
    ap.add_argument("--json", metavar="PATH", help="where to write the result (default bench/results/)")
    args = ap.parse_args()
    started = report.machine()
    problem = scenarios.load(args.scenario, args.locations, args.variance, 0)
    planner = FastDownward(problem, args.config)
    planner.template  # translation happens once per problem, not per job
    rng = np.random.default_rng(0)
    states = [problem.initial_state(problem.sample_world(rng)) for _ in range(args.jobs)]
    times: dict[str, list[float]] = {k: [] for k in ("driver", "fast", "fast_before", "floor_search",
                                                     "floor_start", "downward_total")}
    same = 0
    with tempfile.TemporaryDirectory(prefix="bench-fd-", dir=fast_downward.JOB_ROOT) as tmp:
        sas, log = Path(tmp) / "task.sas", Path(tmp) / "log"
        cmd = [str(SEARCH_BINARY), *CONFIGS[args.config], "--internal-plan-file", str(Path(tmp) / "plan")]
        for state in states:
            sas.write_text(planner.template.sas_text(state))
            t0 = time.perf_counter()
            a = planner.plan_driver(state)
            t1 = time.perf_counter()
            b = planner.plan_fast(state)
            times["driver"].append(t1 - t0)
            times["fast"].append(time.perf_counter() - t1)
            times["fast_before"].append(fast_before(planner, state))
            times["floor_search"].append(floor_search(sas, cmd, log))
            times["floor_start"].append(floor_start())
            total = re.search(r"Total time: ([0-9.]+)s", log.read_text())
            times["downward_total"].append(float(total.group(1)) if total else float("nan"))
            same += a.cost == b.cost
        shell = shell_loop(sas, cmd, args.jobs)
    med = {k: ms(v) for k, v in times.items()}
    result = {"scenario": problem.files.label, "config": args.config, "jobs": args.jobs,
              "median_ms": {**med, "shell_loop": round(1000 * shell, 2)},
              "python_overhead_ms": round(med["fast"] - med["floor_search"], 2),
              "ratio_driver_over_fast": round(med["driver"] / med["fast"], 2),
              "ratio_driver_over_fast_polling_wait": round(med["driver"] / med["fast_before"], 2),
              "ratio_driver_over_floor_search": round(med["driver"] / med["floor_search"], 2),
              "target": ">= 20x driver/fast", "target_met": med["driver"] / med["fast"] >= 20,
              "same_cost": same}
    if not args.no_episode:
        result["plan_cache"] = cache_episode(args.config)
    report.write(f"planning_job-{args.scenario}", result, started, args.json)


if __name__ == "__main__":
    main()
