"""CPOR's own contingent plans, executed in every world of the converted instances, as rows for
docs/BENCHMARKS.md beside the online planners.

    python -m bench.cpor_plans CPOR_CHECKOUT [--rows docs/results/contingent-DATE.jsonl]

aiplan4eu/up-cpor (commit in ``benchmarks/contingent/cpor/SOURCE.md``) keeps, beside some of its
test problems, the plan graph CPOR made for it (``Tests/<instance>/out.txt``, Graphviz): an
action per node; a sensing action's node has two edges, to a "False" and a "True" box, each
followed by the branch for that answer; a "Goal" node ends a branch. No paper's figure is read
here: the figure is the plan's own, measured by executing it in this project's conversion of
the same files, world by world. A sensing node takes the "True" branch where the action's
observation holds a fact (the instances here sense one literal per action).

Only plans for files this project converted are executed: CPOR's copy and the converted source
must have the same tokens (``convert_suites.py``'s comparison), or be CPOR's own instance.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from bench.contingent_bench import BENCHMARKS, DATE, ROWS
from portal_service.journal_lines import read_lines

# (CPOR's test folder, the converted instance with the same files)
PLANS = (("unix1", "clg/unix/unix1"), ("doors5", "clg/doors/doors5"),
         ("blocks2", "cpor/blocks/blocks2"), ("blocks3", "cpor/blocks/blocks3"))


class PlanError(Exception):
    """A plan graph this reader cannot follow (said in one line)."""


@dataclass
class Node:
    label: str
    children: list[str] = field(default_factory=list)


def read_graph(text: str, where: str) -> tuple[dict[str, Node], str]:
    """The nodes of a CPOR plan graph and its first node (the target of ``_nil``)."""
    nodes: dict[str, Node] = {}
    for m in re.finditer(r'^\s*(\w+) \[label="([^"]*)"', text, re.M):
        if m.group(1) != "_nil":
            nodes[m.group(1)] = Node(m.group(2))
    start = None
    for m in re.finditer(r"^\s*(\w+) -> (\w+)", text, re.M):
        if m.group(1) == "_nil":
            start = m.group(2)
        elif m.group(1) in nodes and m.group(2) in nodes:
            nodes[m.group(1)].children.append(m.group(2))
        else:
            raise PlanError(f"{where}: edge {m.group(1)} -> {m.group(2)} names an unknown node")
    if start is None:
        raise PlanError(f"{where}: no edge from _nil to the first node")
    return nodes, start


def _action_name(label: str) -> str:
    """``"2180)ls~sub11~my-file"`` -> ``"(ls sub11 my-file)"``."""
    return "(" + " ".join(label.split(")", 1)[1].strip().lower().split("~")) + ")"


def execute(problem, nodes: dict[str, Node], start: str, world: int, where: str, limit: int = 1000) -> tuple[int, bool]:
    """(actions executed, goal reached) of the plan graph in ``world``."""
    from portal_service.model.simulator import FAILED, Simulator

    sim = Simulator(problem)
    index = {a.name: a.index for a in problem.task.actions}
    state, node, actions = problem.initial_state(world), start, 0
    while actions < limit:
        label = nodes[node].label
        if label.endswith("Goal"):
            return actions, sim.is_goal(state)
        name = _action_name(label)
        if name not in index:
            raise PlanError(f"{where}: node {node}: action {name} is not a ground action of the conversion")
        step = sim.step(state, index[name])
        actions += 1
        if step.observation == FAILED:
            return actions, False
        state = step.state
        children = nodes[node].children
        answers = {nodes[c].label: c for c in children}
        if set(answers) == {"True", "False"}:
            facts = sim.observation_facts(step.observation)
            if len(facts) > 1:
                raise PlanError(f"{where}: node {node}: {name} observes {len(facts)} facts, not one literal")
            box = answers["True" if facts else "False"]
            children = nodes[box].children
        if len(children) != 1:
            raise PlanError(f"{where}: node {node} has {len(children)} successors where one was expected")
        node = children[0]
    return actions, False


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkout", type=Path, help="a checkout of aiplan4eu/up-cpor")
    p.add_argument("--rows", type=Path, default=ROWS)
    args = p.parse_args(argv)

    from portal_service.model.problem import load_problem

    kept = read_lines(args.rows).entries
    for test, name in PLANS:
        source = args.checkout / "Tests" / test / "out.txt"
        if not source.is_file():
            print(f"error: {source}: no such file (is it a checkout of aiplan4eu/up-cpor?)", file=sys.stderr)
            return 2
        where = f"Tests/{test}/out.txt"
        problem = load_problem(BENCHMARKS / name)
        try:
            nodes, start = read_graph(source.read_text(), where)
            runs = [execute(problem, nodes, start, w, where) for w in range(problem.n_worlds)]
        except PlanError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        probs = [problem.world_probability(w) for w in range(problem.n_worlds)]
        suite, domain, instance = name.split("/")
        row = {"benchmark": "contingent", "date": DATE, "suite": suite, "domain": domain, "instance": instance,
               "worlds": problem.n_worlds, "how": "every world", "algo": "cpor-plan", "contender": "cpor-plan",
               "plan_source": f"aiplan4eu/up-cpor {where}", "nproc": os.cpu_count(),
               "actions_mean": sum(q * a for q, (a, _) in zip(probs, runs)) / sum(probs),
               "actions_max": max(a for a, _ in runs), "goal_rate": sum(g for _, g in runs) / len(runs),
               "worlds_run": len(runs), "actions_se": None, "seconds_per_action": None}
        kept = [r for r in kept if (r["suite"], r["domain"], r["instance"], r["algo"]) !=
                (suite, domain, instance, "cpor-plan")] + [row]
        print(f"{name}: CPOR's plan {where}: {row['actions_mean']:.2f} actions (mean over {len(runs)} worlds), "
              f"goal rate {row['goal_rate']:.2f}", flush=True)
    args.rows.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in kept))
    return 0


if __name__ == "__main__":
    sys.exit(main())
