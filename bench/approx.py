"""POrTAL's Approx choices side by side: paired episodes (episode i: scenario variant, true world
and solver seed i) under each ``approx`` setting, with FF-Replan on the same worlds.

    python bench/approx.py [--iterations 200] [--episodes 5] [--settings office:8:low elevator:4:low ...]

Prints mean steps and the paired difference of each approx against "siblings" and FF-Replan.
"""

from __future__ import annotations

import argparse
import json
import time

from portal_service import scenarios
from portal_service.evaluation.report import Stat
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget


def mean_se(xs):
    stat = Stat.of(xs)
    return stat.mean, stat.se


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--approx", nargs="+", default=["siblings", "plan"])
    ap.add_argument("--settings", nargs="+", default=["office:8:low", "elevator:4:low", "office:4:high",
                                                       "elevator:4:high"])
    ap.add_argument("--json", help="write every episode here")
    args = ap.parse_args()
    rows = []
    for spec in args.settings:
        domain, n, variance = spec.split(":")
        steps: dict[str, list[int]] = {}
        for i in range(args.episodes):
            problem = scenarios.load(domain, int(n), variance, i)
            for algo, approx in [("ffreplan", None)] + [("portal", a) for a in args.approx]:
                label = algo if approx is None else f"portal/{approx}"
                t = time.perf_counter()
                r = run_episode(problem, algo, Budget(iterations=args.iterations), i,
                                settings={"approx": approx} if approx else None)
                steps.setdefault(label, []).append(r.steps)
                rows.append({"setting": spec, "episode": i, "algo": label, "steps": r.steps,
                             "goal": r.reached_goal, "seconds": round(time.perf_counter() - t, 2)})
        print(f"{spec} ({args.episodes} episodes, {args.iterations} iterations per action)")
        for label, xs in steps.items():
            m, se = mean_se(xs)
            print(f"  {label:16s} {m:6.1f} ± {se:4.1f}   {xs}")
        for label in steps:
            if label.startswith("portal/") and label != "portal/siblings" and "portal/siblings" in steps:
                m, se = mean_se([a - b for a, b in zip(steps[label], steps["portal/siblings"])])
                print(f"  {label} - portal/siblings: {m:+.1f} ± {se:.1f}")
            if label.startswith("portal/"):
                m, se = mean_se([a - b for a, b in zip(steps[label], steps["ffreplan"])])
                print(f"  {label} - ffreplan: {m:+.1f} ± {se:.1f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
