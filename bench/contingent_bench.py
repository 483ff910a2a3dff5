"""The converted contingent-planning benchmarks: POrTAL, FF-Replan, POMCP (tuned c) and the exact
optimum's interval per instance, written as rows for docs/BENCHMARKS.md.

    python -m bench.contingent_bench INSTANCE... [--portal-iterations 100] [--pomcp-iterations 1000]
        [--every-world-max 30] [--sampled 10] [--bounds-seconds 30] [--seed 0] [--max-steps 300]
        [--algos portal,ffreplan,pomcp,exact] [--rows docs/results/contingent-DATE.jsonl] [--gave-up SECONDS]

An INSTANCE is a folder under benchmarks/contingent (``clg/doors/doors5``). An instance with at
most ``--every-world-max`` worlds is run in every world (``runner.run_every_world``: the same
actions in each world as one episode per world, under an iteration budget); one with more, in
``--sampled`` worlds drawn with ``--seed``, one episode each. The worlds of the source format
are equally likely, so the mean over every world is the expected cost. Per contender a row
gives the actions executed (mean over the worlds run, and its SE where sampled), the goal rate,
the seconds per decision (wall, on this shared machine) and the worlds run; the exact row gives
``portal bounds``' interval, the clairvoyant bound and what stopped the search, run as a child
process with ``--time-limit`` and killed ``BOUNDS_GRACE`` seconds after it (then only what it
printed before is kept).

A rerun replaces the rows of the same instance and contender and keeps the others. ``--gave-up
SECONDS`` runs nothing and records, for each of ``--algos``, that a run capped at SECONDS (by the
driver, e.g. ``timeout``) was killed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.expected_steps import parse_contender
from portal_service.journal_lines import read_lines

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = REPO / "benchmarks" / "contingent"
DATE = "2026-12-25"
ROWS = REPO / "docs" / "results" / f"contingent-{DATE}.jsonl"
BOUNDS_GRACE = 30


def contenders(portal_iterations: int, pomcp_iterations: int) -> dict[str, str]:
    # POMCP's c is set by Silver and Veness's rule (the tuned baseline); its sample runs come out of
    # the first action's budget, so at most a third of it goes to them.
    return {"portal": f"portal:{portal_iterations}", "ffreplan": "ffreplan",
            "pomcp": f"pomcp:{pomcp_iterations}:exploration=auto,calibration={min(200, pomcp_iterations // 3)}"}


def _se(xs: list[float]) -> float | None:
    return statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else None


def run_contender(problem, text: str, seed: int, max_steps: int, worlds: list[int] | None) -> dict:
    """``worlds`` None: every world at once; else one episode in each of those worlds."""
    from portal_service.planning.fast_downward import FastDownward
    from portal_service.runner import run_episode, run_every_world
    from portal_service.solvers.base import Budget
    from portal_service.solvers.registry import needs_planner

    c = parse_contender(text)
    budget = Budget(iterations=c.iterations or 1)
    planner = FastDownward(problem) if needs_planner(c.algo, c.settings) else None
    started = time.perf_counter()
    decisions: list[float] = []
    if worlds is None:
        runs = run_every_world(problem, c.algo, budget, seed, max_steps=max_steps, settings=c.settings,
                               planner=planner, decision_seconds=decisions)
        steps = [r.steps for r in runs]
        goals = [r.reached_goal for r in runs]
        probs = [r.probability for r in runs]
        decided = sum(decisions)
        examples = {str(r.world): r.actions for r in runs}
    else:
        steps, goals, probs, decided, examples = [], [], [], 0.0, {}
        for w in worlds:
            r = run_episode(problem, c.algo, budget, seed, world=w, max_steps=max_steps, settings=c.settings,
                            planner=planner)
            steps.append(r.steps)
            goals.append(r.reached_goal)
            probs.append(1.0 / len(worlds))
            decided += r.seconds
            decisions += [0.0] * r.steps
            examples[str(w)] = r.actions
    return {"algo": c.algo, "contender": text, "iterations": c.iterations,
            "actions_mean": sum(p * s for p, s in zip(probs, steps)) / sum(probs),
            "actions_se": _se(steps) if worlds is not None else None,
            "actions_max": max(steps), "goal_rate": sum(goals) / len(goals), "worlds_run": len(steps),
            "decisions": len(decisions), "seconds_per_action": decided / max(1, len(decisions)),
            "wall_seconds": round(time.perf_counter() - started, 2),
            # the trace of the world with the most actions (the first such), to say why where it is long
            "longest": {"world": (w := max(examples, key=lambda k: len(examples[k]))), "actions": examples[w]}}


def run_bounds(folder: Path, seconds: float) -> dict:
    """``portal bounds FOLDER --time-limit seconds`` in a child; its two lines parsed."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    started = time.perf_counter()
    cmd = [sys.executable, "-m", "portal_service.cli", "bounds", str(folder), "--time-limit", str(seconds)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + BOUNDS_GRACE, env=env)
        out, rc = done.stdout, done.returncode
    except subprocess.TimeoutExpired as exc:
        out, rc = (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else (exc.stdout or ""), None
    row: dict = {"algo": "exact", "contender": "exact", "time_limit": seconds, "rc": rc,
                 "wall_seconds": round(time.perf_counter() - started, 2), "clairvoyant": None, "lower": None,
                 "upper": None, "value": None, "stopped_by": None}
    m = re.search(r"clairvoyant bound[^:]*: ([\d.]+)", out)
    if m:
        row["clairvoyant"] = float(m.group(1))
    m = re.search(r"exact optimum: in \[([\d.]+|inf), ([\d.]+|inf)\] \(stopped by ([^;]+);", out)
    if m:
        lower, upper = (float(g) for g in m.group(1, 2))
        row.update(lower=lower, upper=upper if math.isfinite(upper) else None, stopped_by=m.group(3))
        if row["upper"] is not None and abs(row["lower"] - row["upper"]) < 1e-9:  # inf: no policy completed
            row["value"] = row["lower"]
    else:
        m = re.search(r"exact optimum \(expected cost of the best policy\): ([\d.]+)", out)
        if m:
            row.update(lower=float(m.group(1)), upper=float(m.group(1)), value=float(m.group(1)))
    if rc is None:
        row["stopped_by"] = f"no answer {BOUNDS_GRACE} s after the time limit (killed)"
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("instances", nargs="+", help="folders under benchmarks/contingent, e.g. clg/doors/doors5")
    p.add_argument("--portal-iterations", type=int, default=100)
    p.add_argument("--pomcp-iterations", type=int, default=1000)
    p.add_argument("--every-world-max", type=int, default=30)
    p.add_argument("--sampled", type=int, default=10)
    p.add_argument("--bounds-seconds", type=float, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=300)
    p.add_argument("--algos", default="portal,ffreplan,pomcp,exact")
    p.add_argument("--rows", type=Path, default=ROWS)
    p.add_argument("--gave-up", type=float, metavar="SECONDS",
                   help="run nothing: record that --algos were killed after SECONDS on these instances "
                        "(for a driver that ran each under a time cap)")
    args = p.parse_args(argv)

    from portal_service.errors import ProblemError
    from portal_service.model.problem import load_problem

    kept = read_lines(args.rows).entries
    named = contenders(args.portal_iterations, args.pomcp_iterations)
    for name in args.instances:
        folder = BENCHMARKS / name
        try:
            problem = load_problem(folder)
        except ProblemError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        suite, domain, instance = name.strip("/").split("/")
        n = problem.n_worlds
        worlds = None if n <= args.every_world_max else \
            sorted(random.Random(args.seed).sample(range(n), min(args.sampled, n)))
        base = {"benchmark": "contingent", "date": DATE, "suite": suite, "domain": domain, "instance": instance,
                "worlds": n, "how": "every world" if worlds is None else f"{len(worlds)} sampled worlds",
                "seed": args.seed, "max_steps": args.max_steps, "nproc": os.cpu_count(),
                "load_average_start": round(os.getloadavg()[0], 2)}
        for algo in args.algos.split(","):
            if args.gave_up is not None:
                row = {**base, "algo": algo, "contender": named.get(algo, algo), "gave_up_after": args.gave_up}
            elif algo == "exact":
                row = {**base, **run_bounds(folder, args.bounds_seconds)}
            else:
                row = {**base, **run_contender(problem, named[algo], args.seed, args.max_steps, worlds)}
            kept = [r for r in kept if (r["suite"], r["domain"], r["instance"], r["algo"]) !=
                    (suite, domain, instance, row["algo"])] + [row]
            args.rows.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in kept))
            shown = {k: row.get(k) for k in ("actions_mean", "goal_rate", "seconds_per_action", "lower", "upper",
                                             "clairvoyant", "stopped_by", "wall_seconds")
                     if row.get(k) is not None}
            print(f"{name} ({n} worlds, {base['how']}) {row['contender']}: {shown}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
