"""POrTAL's gap to the exact optimum as its budget grows, with and without widening over primitive
actions (setting ``widen``): the expected cost over every world of a variant against the exact
optimum of that variant, at iteration budgets 25, 100, 400 and 1,600.

    python -m bench.convergence --settings office:2:low elevator:2:high ward:2:low --variants 3 \
        --budgets 25 100 400 1600 --widen 0 1 --rows docs/results/convergence.jsonl

Each row is one (setting, variant, widen, budget): the expected cost sum_w P(w) cost(w) over every
world (the every-world runner: the same actions as one episode per world), the exact optimum
(``limit.exact``) and the gap between them. Rows already in ``--rows`` are not run again, so an
interrupted run resumes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from bench import machine
from portal_service import scenarios
from portal_service.journal_lines import append, read_lines
from portal_service.limit.exact import optimum
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_every_world
from portal_service.solvers.base import Budget

# Widening engages at a node once it has this many visits: below it the plans' own actions
# have the node to themselves (the measured budgets 25 to 400 give the root fewer).
WIDEN_AFTER = 1000


def key(row: dict) -> tuple:
    return row["setting"], row["variant"], row["widen"], row.get("widen_after", WIDEN_AFTER), row["iterations"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", nargs="+", default=["office:2:low", "elevator:2:high", "ward:2:low"])
    parser.add_argument("--variants", type=int, default=3)
    parser.add_argument("--budgets", type=int, nargs="+", default=[25, 100, 400, 1600])
    parser.add_argument("--widen", type=float, nargs="+", default=[0.0, 1.0])
    parser.add_argument("--widen-after", type=int, default=WIDEN_AFTER,
                        help="visits of a node before it widens (setting widen_after)")
    parser.add_argument("--exact-seconds", type=float, default=120.0)
    parser.add_argument("--rows", required=True, help="JSONL file the rows are appended to (and resumed from)")
    args = parser.parse_args(argv)
    path = Path(args.rows)
    done = {key(row) for row in read_lines(path).entries}
    path.parent.mkdir(parents=True, exist_ok=True)
    info = machine.machine()
    for setting in args.settings:
        domain, n, variance = setting.split(":")
        for variant in range(args.variants):
            problem = scenarios.load(domain, int(n), variance, variant)
            exact = None
            planner = FastDownward(problem)
            for budget in args.budgets:
                for widen in args.widen:
                    row_key = (setting, variant, widen, args.widen_after, budget)
                    if row_key in done:
                        continue
                    if exact is None:
                        exact = optimum(problem, time_limit=args.exact_seconds)
                    started = time.perf_counter()
                    runs = run_every_world(problem, "portal", Budget(iterations=budget), variant, planner=planner,
                                           settings={"widen": widen, "widen_after": args.widen_after})
                    expected = sum(r.probability * r.cost for r in runs)
                    row = {"setting": setting, "variant": variant, "widen": widen, "widen_after": args.widen_after,
                           "iterations": budget, "expected_cost": expected, "exact_lower": exact.lower,
                           "exact_upper": exact.upper, "exact_solved": exact.solved,
                           "gap": (expected - exact.upper) / exact.upper, "goal_in_every_world": all(r.reached_goal for r in runs),
                           "seconds": round(time.perf_counter() - started, 1), "machine": info}
                    append(path, row)  # a torn last line (an interrupted run) is cut first
                    print(f"{setting} v{variant} widen={widen:g} after {args.widen_after} {budget} it: E {expected:.3f}, exact "
                          f"{exact.upper:.3f}{'' if exact.solved else ' (upper)'}, gap {100 * row['gap']:+.2f}% "
                          f"({row['seconds']} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
