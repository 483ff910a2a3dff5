"""A variant's worlds as a tree of histories against one episode per world, side by side.

``runner.run_every_world`` runs a solver in every world of a variant at once: one solver per
group of worlds that have observed the same so far, forked where they observe differently.
``bench.expected_steps`` relies on it giving each world the episode ``runner.run_episode``
gives it. This script checks that on whole variants and prints the seconds of each way, in
one run (this machine is shared: only the ratio measured side by side means anything): the
tree, the episodes, the tree again, and the ratio of the episodes' seconds to the mean of the
two trees', so a load that changes during the run shows as two different tree times rather
than as a false ratio. Each of the three gets a Fast Downward planner of its own (the
episodes share theirs, as one world after another did), so none finds another's plans cached.

    python -m bench.every_world [--settings elevator:4:low office:2:low] [--variant 0]
        [--algos portal:100 hindsight:1:samples=16,distances=state-space ...] [--json PATH]

A row says ``same`` when every world's actions, cost and goal agree; any other answer is a
bug in the fork (the exit code is then 1).
"""

from __future__ import annotations

import argparse
import sys
import time

from bench import machine
from bench.expected_steps import parse_contender
from portal_service import scenarios
from portal_service.defaults import MAX_STEPS
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_episode, run_every_world
from portal_service.solvers.base import Budget
from portal_service.solvers.registry import needs_planner


def compare(problem, text: str, seed: int, max_steps: int, repeat: bool = True) -> dict:
    """Both ways on one variant; ``repeat=False`` runs the tree once (a check, not a timing)."""
    c = parse_contender(text)
    budget = Budget(iterations=c.iterations or 1)

    def planner():
        return FastDownward(problem) if needs_planner(c.algo, c.settings) else None

    def tree():
        started = time.perf_counter()
        runs = run_every_world(problem, c.algo, budget, seed, max_steps=max_steps, settings=c.settings,
                               planner=planner())
        return runs, time.perf_counter() - started

    together, before = tree()
    started = time.perf_counter()
    shared = planner()  # one for all the episodes, as bench.expected_steps had before the tree
    alone = [run_episode(problem, c.algo, budget, seed, world=w, max_steps=max_steps, settings=c.settings,
                         planner=shared) for w, _p, _s in problem.iter_worlds()]
    episode_seconds = time.perf_counter() - started
    again, after = tree() if repeat else (together, before)
    tree_seconds = (before + after) / 2
    return {"algo": text, "expected": sum(r.probability * r.cost for r in together),
            "tree_seconds": [round(before, 2), round(after, 2)], "episodes_seconds": round(episode_seconds, 2),
            "speedup": round(episode_seconds / tree_seconds, 2) if tree_seconds > 0 else None,
            "worlds": len(together), "courses": len({tuple(r.actions) for r in together}),
            "differ": [r.world for r, e, a in zip(together, alone, again)
                       if not (r.actions, r.cost, r.reached_goal) == (e.actions, e.cost, e.reached_goal)
                       == (a.actions, a.cost, a.reached_goal)]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settings", nargs="+", default=["elevator:2:low", "office:2:low"])
    ap.add_argument("--variant", type=int, default=0)
    ap.add_argument("--algos", nargs="+", default=["ffreplan", "portal:100", "pomcp:100:rollout=plan",
                                                   "hindsight:1:samples=16"])
    ap.add_argument("--max-steps", type=int, default=MAX_STEPS)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    rows = []
    for spec in args.settings:
        domain, n, variance = spec.split(":")
        problem = scenarios.load(domain, int(n), variance, args.variant)
        for text in args.algos:
            row = {"setting": spec, "variant": args.variant, **compare(problem, text, args.variant, args.max_steps)}
            row["same"] = not row["differ"]
            rows.append(row)
            print(f"{spec} variant {args.variant} {text}: {'same' if row['same'] else 'DIFFERENT'} in all "
                  f"{row['worlds']} worlds (E[cost] {row['expected']:.2f}); tree {row['tree_seconds'][0]} s, "
                  f"one episode per world {row['episodes_seconds']} s, tree again {row['tree_seconds'][1]} s: "
                  f"{row['speedup']}x", flush=True)
    machine.write("every_world", {"rows": rows}, started, args.json)
    sys.exit(0 if all(r["same"] for r in rows) else 1)


if __name__ == "__main__":
    main()
