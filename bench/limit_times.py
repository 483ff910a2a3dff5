"""Time to the exact optimum (grounding included) per scenario variant, and the interval where a
limit stops the search.

    python -m bench.limit_times [--settings office:2:low elevator:2:high ...] [--seeds 1 2 3]
        [--teaser] [--time-limit 600] [--max-nodes 1000000] [--jsonl PATH]

Each variant is grounded afresh (``scenarios.load``, as ``portal bounds`` does for an exported
folder) and searched with ``limit.exact.optimum``; one line per variant: seconds, solved or the
interval [lower, upper] and the limit that stopped it, expansions, how distances were computed.
The summary gives, per setting, the median and largest time of the solved variants and the
solved fraction.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from bench import machine

from portal_service import scenarios
from portal_service.limit.exact import optimum


def measure(label: str, load, time_limit: float, max_nodes: int) -> dict:
    started = time.perf_counter()
    problem = load()
    grounded = time.perf_counter() - started
    result = optimum(problem, max_nodes=max_nodes, time_limit=time_limit)
    return {"variant": label, "worlds": problem.n_worlds, "solved": result.solved,
            "lower": round(result.lower, 6), "upper": round(result.upper, 6),
            "clairvoyant": round(result.clairvoyant, 6), "stopped_by": result.stopped_by,
            "seconds": round(time.perf_counter() - started, 3), "grounding_seconds": round(grounded, 3),
            "expansions": result.expansions, "distances": result.distances}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settings", nargs="+", default=["office:2:low", "office:2:high", "elevator:2:low",
                                                       "elevator:2:high"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    ap.add_argument("--teaser", action="store_true", help="also the teaser (Figure 1)")
    ap.add_argument("--time-limit", type=float, default=600.0)
    ap.add_argument("--max-nodes", type=int, default=10_000_000)
    ap.add_argument("--jsonl", metavar="PATH", help="append one JSON line per variant")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    jobs = [("teaser", lambda: scenarios.load("teaser"))] if args.teaser else []
    for spec in args.settings:
        domain, n, variance = spec.split(":")
        for seed in args.seeds:
            jobs.append((f"{spec}:{seed}", lambda d=domain, n=int(n), v=variance, s=seed: scenarios.load(d, n, v, s)))
    rows = []
    for label, load in jobs:
        row = measure(label, load, args.time_limit, args.max_nodes)
        row["time_limit"] = args.time_limit
        rows.append(row)
        what = (f"{row['upper']:.4f}" if row["solved"] else
                f"[{row['lower']:.4f}, {row['upper']:.4f}] (stopped by {row['stopped_by']})")
        print(f"{label}: {what} in {row['seconds']:.2f} s ({row['expansions']} expansions, "
              f"distances by {row['distances']['method']})", flush=True)
        if args.jsonl:
            with open(args.jsonl, "a") as f:
                f.write(json.dumps(row) + "\n")
    summary = []
    for setting in dict.fromkeys(r["variant"].rsplit(":", 1)[0] for r in rows):
        mine = [r for r in rows if r["variant"].rsplit(":", 1)[0] == setting]
        solved = [r["seconds"] for r in mine if r["solved"]]
        line = {"setting": setting, "solved": f"{len(solved)}/{len(mine)}",
                "median_s": round(statistics.median(solved), 2) if solved else None,
                "max_s": round(max(solved), 2) if solved else None}
        summary.append(line)
        print(line)
    machine.write("limit_times", {"time_limit": args.time_limit, "rows": rows, "summary": summary}, started,
                 args.json)


if __name__ == "__main__":
    main()
