"""The paper grid's hindsight episodes with d* from Fast Downward and from the state space, side
by side: the same actions, and what each costs.

Hindsight's decisions do not depend on where d* comes from (``SolverSpec.same_decisions``), so
the grid computes it by a Dijkstra over each world's reachable states where that space closes,
and by the planner where it does not (the office overflows its state cap once per episode and
falls back). For each setting and episode this runs the grid's hindsight cell both ways, in
turns, and reports wall seconds, CPU seconds (this process and its Fast Downward children) and
Fast Downward searches; it fails if the actions differ.

    python -m bench.hindsight_distances [--settings elevator:4:low ward:4:low office:2:low] [--episodes 0 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from bench import machine
from portal_service.evaluation import grid as grids
from portal_service.evaluation.episodes import run_cell_episode

SOURCES = ("planner", "state-space")


def cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def timed(cell: grids.Cell, episode: int) -> dict:
    wall, cpu = time.perf_counter(), cpu_seconds()
    record = run_cell_episode(cell, episode, "bench")
    return {"record": record, "wall_seconds": round(time.perf_counter() - wall, 2),
            "cpu_seconds": round(cpu_seconds() - cpu, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settings", nargs="+", default=["elevator:4:low", "ward:4:low", "office:2:low"],
                    metavar="DOMAIN:N:VARIANCE")
    ap.add_argument("--episodes", nargs="+", type=int, default=[0])
    ap.add_argument("--out", help="JSON output (default bench/results/hindsight_distances.json)")
    args = ap.parse_args(argv)
    started = machine.machine()
    paper = grids.paper_grid()
    rows, differ = [], []
    for text in args.settings:
        domain, n, variance = text.split(":")
        cell = next(c for c in paper.algorithm_comparison if c.algo == "hindsight" and c.domain == domain
                    and c.locations == int(n) and c.variance == variance)
        for episode in args.episodes:
            runs = {}
            for source in SOURCES:
                runs[source] = timed(dataclasses.replace(cell, speed_settings=(("distances", source),)), episode)
                print(f"{text} #{episode} {source}: {runs[source]['wall_seconds']} s", file=sys.stderr, flush=True)
            same = runs["planner"]["record"]["actions"] == runs["state-space"]["record"]["actions"]
            if not same:
                differ.append(f"{text} #{episode}")
            row = {"setting": text, "episode": episode, "steps": runs["planner"]["record"]["steps"],
                   "same_actions": same}
            for source, run in runs.items():
                row[source] = {"wall_seconds": run["wall_seconds"], "cpu_seconds": run["cpu_seconds"],
                               "planner_calls": run["record"]["info_totals"].get("planner_calls")}
            row["wall_ratio"] = round(runs["planner"]["wall_seconds"] / max(runs["state-space"]["wall_seconds"], 1e-9), 1)
            rows.append(row)
    machine.write("hindsight_distances", {"rows": rows}, started, args.out)
    if differ:
        print(f"error: the actions differ between the sources of d* in {', '.join(differ)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
