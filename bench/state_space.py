"""d* by state-space Dijkstra (``StateSpaceDistances``), its successors from ``Simulator.successors``
against the same loop over ``applicable_actions`` and ``step``, side by side.

Each turn builds fresh distances and solves every world of a scenario variant from its initial
state (the exact search's and the grid's hindsight's first work), once with the simulator's
one-pass ``successors`` and once with it replaced by ``applicable_actions`` + ``step`` (the
simulator's cache cleared first); turns alternate, twice each, and the d* of every initial state
must agree. The judged figure is the ratio of the medians.

    python -m bench.state_space [--scenario elevator:4:high:0] [--worlds 16] [--turns 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from bench import machine
from portal_service import scenarios
from portal_service.limit.statespace import StateSpaceDistances
from portal_service.model.simulator import Simulator


def solve(problem, worlds, one_pass: bool) -> tuple[float, list, int]:
    sim = Simulator(problem)
    if not one_pass:
        sim.successors = lambda s: [(a, sim.step(s, a).state) for a in sim.applicable_actions(s)]
    dist = StateSpaceDistances(problem, sim, planner=object())  # never falls back: checked below
    started = time.process_time()
    values = [dist(problem.initial_state(w)) for w in worlds]
    seconds = time.process_time() - started
    if dist.overflowed:
        raise SystemExit(f"error: {problem.files.label}: the state space passes its cap; choose a smaller one")
    return seconds, values, dist.enumerated


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="elevator:4:high:0", metavar="DOMAIN:N:VARIANCE:SEED")
    ap.add_argument("--worlds", type=int, default=16, help="the first K worlds of the variant")
    ap.add_argument("--turns", type=int, default=2)
    ap.add_argument("--out", help="JSON output (default bench/results/state_space.json)")
    args = ap.parse_args(argv)
    started = machine.machine()
    domain, n, variance, seed = args.scenario.split(":")
    problem = scenarios.load(domain, int(n), variance, int(seed))
    worlds = range(min(args.worlds, problem.n_worlds))
    times = {"one_pass": [], "applicable_and_step": []}
    reference = None
    for _ in range(args.turns):
        for name, one_pass in (("applicable_and_step", False), ("one_pass", True)):
            seconds, values, states = solve(problem, worlds, one_pass)
            if reference is None:
                reference = values
            elif values != reference:
                print(f"error: {name}: d* differs from the first turn's", file=sys.stderr)
                return 1
            times[name].append(round(seconds, 3))
    medians = {k: statistics.median(v) for k, v in times.items()}
    machine.write("state_space", {
        "scenario": args.scenario, "worlds": len(worlds), "states_enumerated": states,
        "cpu_seconds": times, "median_cpu_seconds": medians,
        "speedup": round(medians["applicable_and_step"] / medians["one_pass"], 2)}, started, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
