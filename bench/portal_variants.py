"""POrTAL's settings side by side: paired episodes (episode i: scenario variant, true world and
solver seed i) under each variant of its settings, with FF-Replan on the same worlds.

    python -m bench.portal_variants [--iterations 200] [--episodes 5]
        [--variants approx=siblings approx=plan ...] [--settings office:8:low elevator:4:low ...]

A variant is comma-separated ``name=value`` pairs of :class:`PortalSettings`, typed and checked
as ``--setting`` is (:func:`portal_service.solvers.registry.parse_settings`); the first is the one the
others are compared with.
Prints mean steps, move reversals per episode (``(move a b)`` then ``(move b a)``, as
:func:`bench.claims.reversals` counts them) and the paired difference of each variant against the
first and against FF-Replan.
"""

from __future__ import annotations

import argparse
import json
import time

from portal_service import scenarios
from portal_service.runner import run_episode
from portal_service.solvers.registry import parse_settings
from portal_service.solvers.base import Budget

from bench.claims import mean_se, reversals


def difference(xs: list[int], ys: list[int]) -> str:
    """Paired: mean ± SE of x - y, episode by episode."""
    m, se = mean_se([x - y for x, y in zip(xs, ys)])
    return f"{m:+.1f} ± {se:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--variants", nargs="+", default=["approx=siblings", "approx=plan"])
    ap.add_argument("--settings", nargs="+", default=["office:8:low", "elevator:4:low", "office:4:high",
                                                       "elevator:4:high"])
    ap.add_argument("--json", help="write every episode here")
    args = ap.parse_args()
    try:
        variants = {v: parse_settings("portal", [p for p in v.split(",") if p]) for v in args.variants}
    except ValueError as exc:
        ap.error(f"--variants: {exc}")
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
            m, se = mean_se(xs)
            print(f"  {label:24s} {m:6.1f} ± {se:4.1f}  reversals {sum(revs[label]) / len(xs):5.1f}   {xs}")
        for label in variants:
            if label != base:
                print(f"  {label} - {base}: {difference(steps[label], steps[base])}")
            print(f"  {label} - ffreplan: {difference(steps[label], steps['ffreplan'])}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
