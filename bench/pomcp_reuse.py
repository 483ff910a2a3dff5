"""POMCP's tree reuse: compacting the lists to the new root every step against now and then.

One POMCP episode (the paper's c, ward by default, seed 0) under an iteration budget per action,
played twice in one run, one after the other: once compacting the lists to the new root's
subtree after every step (what ``update`` did before), once as ``update`` does now (compaction
only once the lists hold twice what the last one kept; ``POMCP.COMPACT_MIN_NODES``). With the
same iterations the two make the same tree, so the same actions (checked); the figures are the
CPU seconds of ``update`` and of ``act`` per step and the observation nodes the lists hold at the
end. The grid's POMCP runs on seconds, and ``update`` is outside that budget, so what it costs
is episode wall time the search does not get back.

    python -m bench.pomcp_reuse [--domain ward] [--locations 2] [--iterations 7000] [--steps 60]
"""

from __future__ import annotations

import argparse
import time

from bench import machine

from portal_service.episode import Episode
from portal_service import scenarios
from portal_service.model.simulator import Simulator
from portal_service.seeding import draw_world, solver_rng
from portal_service.solvers.base import Budget, Context
from portal_service.solvers.pomcp import POMCP, POMCPSettings


def play(problem, iterations: int, steps: int, every_step: bool) -> dict:
    sim = Simulator(problem)
    solver = POMCP(POMCPSettings(), Context(problem, sim, None, solver_rng(0)),
                   Budget(iterations=iterations, first_action_factor=1.0))
    state = problem.initial_state(draw_world(problem, 0))
    actions, act_s, update_s, compactions = [], 0.0, 0.0, 0
    compact = solver._compact

    def counted(root):
        nonlocal compactions
        compactions += 1
        return compact(root)

    solver._compact = counted
    episode = Episode(solver)
    while len(actions) < steps and not sim.is_goal(state):
        t0 = time.process_time()
        action, _info = solver.act()
        t1 = time.process_time()
        step = sim.step(state, action)
        episode.advance(action, step.observation)  # the belief, then the solver's tree
        if every_step and solver._root != 0:
            solver._root = counted(solver._root)
        t2 = time.process_time()
        act_s, update_s = act_s + t1 - t0, update_s + t2 - t1
        actions.append(action)
        state = step.state
    n = max(1, len(actions))
    return {"compaction": "every step" if every_step else "now and then", "steps": len(actions),
            "compactions": compactions, "act_cpu_s_per_step": round(act_s / n, 4),
            "update_cpu_s_per_step": round(update_s / n, 4), "nodes_held_at_end": len(solver.tree.h_n),
            "actions": actions}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="ward")
    ap.add_argument("--locations", type=int, default=2)
    ap.add_argument("--variance", default="low")
    ap.add_argument("--iterations", type=int, default=7000,
                    help="per action (the grid's POMCP does about 7,000 in its 1 s in ward)")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    problem = scenarios.load(args.domain, args.locations, args.variance, 0)
    old = play(problem, args.iterations, args.steps, every_step=True)
    new = play(problem, args.iterations, args.steps, every_step=False)
    if old["actions"] != new["actions"]:
        raise SystemExit("the two runs chose different actions: compaction changed the tree")
    for row in (old, new):
        row.pop("actions")
    ratio = old["update_cpu_s_per_step"] / max(new["update_cpu_s_per_step"], 1e-9)
    machine.write("pomcp_reuse", {"scenario": problem.files.label, "iterations_per_action": args.iterations,
                                  "same_actions": True, "rows": [old, new],
                                  "update_cpu_ratio_every_step_to_now_and_then": round(ratio, 1)},
                  started, args.json)


if __name__ == "__main__":
    main()
