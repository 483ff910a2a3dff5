"""Median time of one planning job: fast path (search only on the swapped SAS+ task) against
the full fast-downward.py driver, side by side on the same determinized problems, in one run.

    python bench/planning_job.py [--scenario office] [--jobs 20] [--config satisficing]
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np

from portal_service import scenarios
from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG, FastDownward


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="office")
    ap.add_argument("--locations", type=int, default=4)
    ap.add_argument("--variance", default="high")
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    args = ap.parse_args()
    problem = scenarios.load(args.scenario, args.locations, args.variance, 0)
    planner = FastDownward(problem, args.config)
    planner.template  # translation happens once per problem, not per job
    rng = np.random.default_rng(0)
    states = [problem.initial_state(problem.sample_world(rng)) for _ in range(args.jobs)]
    fast, driver, same = [], [], 0
    for state in states:  # interleaved, so load on this shared machine hits both alike
        a = planner.plan_fast(state)
        b = planner.plan_driver(state)
        fast.append(a.search_time)
        driver.append(b.search_time)
        same += a.cost == b.cost
    result = {"scenario": problem.files.label, "config": args.config, "jobs": args.jobs,
              "fast_median_s": round(statistics.median(fast), 4),
              "driver_median_s": round(statistics.median(driver), 4),
              "ratio": round(statistics.median(driver) / statistics.median(fast), 2),
              "same_cost": same}
    print(json.dumps(result))


if __name__ == "__main__":
    main()
