"""A variant's worlds as a tree of histories against one episode per world, side by side.

``runner.run_every_world`` runs a solver in every world of a variant at once: one solver per
group of worlds that have observed the same so far, forked where they observe differently.
``bench.expected_steps`` relies on it giving each world the episode ``runner.run_episode``
gives it. This script checks that on whole variants and prints the seconds of each way, in
one run (this machine is shared: only the ratio measured side by side means anything). Each
way gets a Fast Downward planner of its own, so neither finds the other's plans cached; the
tree goes first, alternating with the episodes would change nothing but the noise.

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


def compare(problem, text: str, seed: int, max_steps: int) -> dict:
    c = parse_contender(text)
    budget = Budget(iterations=c.iterations or 1)

    def planner():
        return FastDownward(problem) if needs_planner(c.algo, c.settings) else None

    started = time.perf_counter()
    together = run_every_world(problem, c.algo, budget, seed, max_steps=max_steps, settings=c.settings,
                               planner=planner())
    tree_seconds = time.perf_counter() - started
    started = time.perf_counter()
    alone = [run_episode(problem, c.algo, budget, seed, world=w, max_steps=max_steps, settings=c.settings,
                         planner=planner()) for w, _p, _s in problem.iter_worlds()]
    episode_seconds = time.perf_counter() - started
    return {"algo": text, "expected": sum(r.probability * r.cost for r in together),
            "tree_seconds": round(tree_seconds, 2), "episodes_seconds": round(episode_seconds, 2),
            "speedup": round(episode_seconds / tree_seconds, 2) if tree_seconds > 0 else None,
            "worlds": len(together), "courses": len({tuple(r.actions) for r in together}),
            "differ": [r.world for r, e in zip(together, alone)
                       if (r.actions, r.cost, r.reached_goal) != (e.actions, e.cost, e.reached_goal)]}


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
                  f"{row['worlds']} worlds (E[cost] {row['expected']:.2f}); tree {row['tree_seconds']} s, "
                  f"one episode per world {row['episodes_seconds']} s: {row['speedup']}x", flush=True)
    machine.write("every_world", {"rows": rows}, started, args.json)
    sys.exit(0 if all(r["same"] for r in rows) else 1)


if __name__ == "__main__":
    main()
