"""Search: POrTAL and POMCP iterations per second, and tree memory per node, in-process.

For office with 4 and 10 locations, each solver (built as in tests/test_portal.py and
tests/test_pomcp.py: a Context over the scenario, its own RNG, the paper's settings; POrTAL
with the real Fast Downward) plays the first few actions of the same episode (seed 1: the same
true world for both) under a fixed seconds budget per action (no 5x allowance for the first,
so every action is alike). Per action: iterations, seconds, tree nodes; for POrTAL also planner
calls, cache hits and the seconds spent waiting for Fast Downward.

Tree memory is a ``sys.getsizeof`` walk after the last action, over everything the tree owns
(nodes, their dicts, beliefs and the particle ints in them; for POMCP the parallel lists),
each object counted once; divided by the tree's observation plus action nodes.

    python -m bench.search [--locations 4 10] [--seconds 1.0] [--actions 3] [--variance low]
"""

from __future__ import annotations

import argparse
import sys
import time

from bench import machine

from portal_service.episode import Episode
from portal_service import scenarios
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.seeding import draw_world, solver_rng
from portal_service.solvers.base import Budget, Context
from portal_service.solvers.pomcp import POMCP, POMCPSettings
from portal_service.solvers.portal import ActionNode, ObservationNode, Portal, PortalSettings


def deep_size(root, skip=("parent",)) -> int:
    """Bytes of ``root`` and everything reachable through containers, slots and ``__dict__``."""
    seen: set[int] = set()
    total, stack = 0, [root]
    while stack:
        obj = stack.pop()
        if obj is None or id(obj) in seen:
            continue
        seen.add(id(obj))
        total += sys.getsizeof(obj)
        if isinstance(obj, dict):
            stack.extend(obj.keys())
            stack.extend(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        elif isinstance(obj, (ObservationNode, ActionNode)):
            stack.extend(getattr(obj, name) for name in obj.__slots__ if name not in skip)
        elif hasattr(obj, "__dict__") and not isinstance(obj, type):
            stack.append(obj.__dict__)
    return total


def portal_tree(solver: Portal) -> tuple[int, int]:
    return deep_size(solver.root), solver.tree_size()


def pomcp_tree(solver: POMCP) -> tuple[int, int]:
    tree = solver.tree
    lists = [tree.h_n, tree.h_belief, tree.h_found, tree.h_sensed, tree.h_children,
             tree.h_actions, tree.a_n, tree.a_q, tree.a_action, tree.a_children]
    return deep_size(lists), len(tree.h_n) + len(tree.a_n)


def play(algo: str, problem, seconds: float, actions: int, seed: int) -> dict:
    sim = Simulator(problem)
    budget = Budget(seconds=seconds, first_action_factor=1.0)
    planner = FastDownward(problem) if algo == "portal" else None
    ctx = Context(problem, sim, planner, solver_rng(seed))
    settings = PortalSettings() if algo == "portal" else POMCPSettings()
    solver = Portal(settings, ctx, budget) if algo == "portal" else POMCP(settings, ctx, budget)
    state = problem.initial_state(draw_world(problem, seed))
    rows = []
    episode = Episode(solver)
    try:
        for _ in range(actions):
            waited = planner.stats["search_seconds"] if planner else 0.0
            t0 = time.perf_counter()
            action, info = solver.act()
            wall = time.perf_counter() - t0
            row = {"action": problem.task.actions[action].name, "iterations": info["iterations"],
                   "seconds": round(wall, 3), "tree_nodes": info["tree_nodes"] + info.get("action_nodes", 0)}
            if planner:
                row.update(planner_calls=info["planner_calls"], cache_hits=info["cache_hits"],
                           planner_seconds=round(planner.stats["search_seconds"] - waited, 3))
            rows.append(row)
            step = sim.step(state, action)
            episode.advance(action, step.observation)
            state = step.state
            if sim.is_goal(state):
                break
        size, nodes = portal_tree(solver) if algo == "portal" else pomcp_tree(solver)
    finally:
        if planner:
            planner.close()
    iterations = sum(r["iterations"] for r in rows)
    wall = sum(r["seconds"] for r in rows)
    out = {"algo": algo, "settings": repr(settings), "actions": rows, "iterations_per_s": round(iterations / wall, 1),
           "tree_bytes": size, "tree_nodes": nodes, "bytes_per_node": round(size / max(1, nodes))}
    if planner:
        out["planner_share_of_time"] = round(sum(r["planner_seconds"] for r in rows) / wall, 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--locations", nargs="+", type=int, default=[4, 10])
    ap.add_argument("--variance", default="low")
    ap.add_argument("--seconds", type=float, default=1.0, help="budget per action")
    ap.add_argument("--actions", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    rows = []
    for n in args.locations:
        problem = scenarios.load("office", n, args.variance, args.seed)
        for algo in ("portal", "pomcp"):
            rows.append({"scenario": problem.files.label, "seconds_per_action": args.seconds,
                         **play(algo, problem, args.seconds, args.actions, args.seed)})
    machine.write("search", {"memory": "sys.getsizeof walk of the tree after the last action", "rows": rows},
                 started, args.json)


if __name__ == "__main__":
    main()
