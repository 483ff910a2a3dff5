"""POrTAL's settings side by side: paired episodes (episode i: scenario variant, true world and
solver seed i) under each variant of its settings, with FF-Replan on the same worlds.

    python bench/portal_variants.py [--iterations 200] [--episodes 5]
        [--variants approx=siblings approx=plan ...] [--settings office:8:low elevator:4:low ...]

A variant is comma-separated ``name=value`` pairs of :class:`PortalSettings` (values read as
JSON where they parse, else as strings); the first is the one the others are compared with.
Prints mean steps, move reversals per episode (``(move a b)`` then ``(move b a)``) and the paired
difference of each variant against the first and against FF-Replan.
"""

from __future__ import annotations

import argparse
import json
import time

from portal_service import scenarios
from portal_service.evaluation.report import Stat
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget

from claims import reversals


def parse_variant(text: str) -> dict:
    out = {}
    for pair in filter(None, text.split(",")):
        name, _, value = pair.partition("=")
        try:
            out[name] = json.loads(value)
        except json.JSONDecodeError:
            out[name] = value
    return out


def mean_se(xs) -> str:
    stat = Stat.of(xs)
    return f"{stat.mean:+.1f} ± {stat.se:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--variants", nargs="+", default=["approx=siblings", "approx=plan"])
    ap.add_argument("--settings", nargs="+", default=["office:8:low", "elevator:4:low", "office:4:high",
                                                       "elevator:4:high"])
    ap.add_argument("--json", help="write every episode here")
    args = ap.parse_args()
    variants = {v: parse_variant(v) for v in args.variants}
    base = args.variants[0]
    rows = []
    for spec in args.settings:
        domain, n, variance = spec.split(":")
        steps: dict[str, list[int]] = {}
        revs: dict[str, list[int]] = {}
        for i in range(args.episodes):
            problem = scenarios.load(domain, int(n), variance, i)
            for label, settings in [("ffreplan", None)] + list(variants.items()):
                t = time.perf_counter()
                r = run_episode(problem, "ffreplan" if settings is None else "portal",
                                Budget(iterations=args.iterations), i, settings=settings)
                steps.setdefault(label, []).append(r.steps)
                revs.setdefault(label, []).append(reversals(r.actions))
                rows.append({"setting": spec, "episode": i, "variant": label, "steps": r.steps,
                             "goal": r.reached_goal, "reversals": revs[label][-1],
                             "seconds": round(time.perf_counter() - t, 2)})
        print(f"{spec} ({args.episodes} episodes, {args.iterations} iterations per action)")
        for label, xs in steps.items():
            stat = Stat.of(xs)
            print(f"  {label:24s} {stat.mean:6.1f} ± {stat.se:4.1f}  reversals {sum(revs[label]) / len(xs):5.1f}"
                  f"   {xs}")
        for label in variants:
            if label != base:
                print(f"  {label} - {base}: {mean_se([a - b for a, b in zip(steps[label], steps[base])])}")
            print(f"  {label} - ffreplan: {mean_se([a - b for a, b in zip(steps[label], steps['ffreplan'])])}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
