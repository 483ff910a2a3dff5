"""Where POrTAL's plans come from: Fast Downward jobs against a world's own state space
(setting ``plans``), side by side on the same variants, every world at once.

    python -m bench.plan_sources --settings elevator:2:high elevator:4:high office:2:low ward:2:low \
        --variants 3 --iterations 100 --rows docs/results/plan-sources.jsonl

Per (setting, variant, source): the expected cost over every world, the wall seconds of the whole
every-world run and the Fast Downward searches it ran (with their seconds), so what each source
costs and buys can be set side by side. The two sources run alternately, variant by variant, so the machine's
load falls on both alike.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from bench import machine
from portal_service import scenarios
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_every_world
from portal_service.solvers.base import Budget

SOURCES = ("planner", "state-space")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", nargs="+", default=["elevator:2:high", "elevator:4:high", "office:2:low",
                                                          "ward:2:low"])
    parser.add_argument("--variants", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--rows", required=True)
    args = parser.parse_args(argv)
    path = Path(args.rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    info = machine.machine()
    for setting in args.settings:
        domain, n, variance = setting.split(":")
        for variant in range(args.variants):
            problem = scenarios.load(domain, int(n), variance, variant)
            for source in SOURCES:
                planner = FastDownward(problem)
                started = time.perf_counter()
                runs = run_every_world(problem, "portal", Budget(iterations=args.iterations), variant, planner=planner,
                                       settings={"plans": source})
                wall = time.perf_counter() - started
                expected = sum(r.probability * r.cost for r in runs)
                fd = planner.stats
                row = {"setting": setting, "variant": variant, "source": source, "iterations": args.iterations,
                       "expected_cost": expected, "wall_seconds": round(wall, 2),
                       "downward_searches": fd.get("fast", 0) + fd.get("driver", 0),
                       "downward_search_seconds": round(fd.get("search_seconds", 0.0), 3),
                       "goal_in_every_world": all(r.reached_goal for r in runs), "machine": info}
                with path.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                print(f"{setting} v{variant} {source}: E {expected:.3f}, {wall:.1f} s wall, "
                      f"{row['downward_searches']} Fast Downward searches ({row['downward_search_seconds']} s)",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
