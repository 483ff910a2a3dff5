"""bench.cpor_plans: a CPOR plan graph, executed world by world in a converted instance, takes the
branch its sensing action's answer names, and a graph it cannot follow is refused in one line."""

from pathlib import Path

import pytest

from bench.cpor_plans import PlanError, execute, read_graph
from portal_service.model.problem import load_problem

UNIX1 = Path(__file__).resolve().parents[1] / "benchmarks" / "contingent" / "clg" / "unix" / "unix1"

# Look in sub11 only: found there, move the file up to root; not found, stop (no goal).
GRAPH = """digraph contingent_plan {
    _nil [style="invis"];
    0 [label="1)cd-down~root~sub1"];
    1 [label="2)cd-down~sub1~sub11"];
    2 [label="3)ls~sub11~my-file"];
    3 [label="False" ,shape="box"];
    4 [label="True" ,shape="box"];
    5 [label="4)mv~my-file~sub11~root"];
    6 [label="5) Goal"];
    7 [label="6) Goal"];
    0 -> 1;
    1 -> 2;
    2 -> 3;
    3 -> 7;
    2 -> 4;
    4 -> 5;
    5 -> 6;
    _nil -> 0 [label=""];
}
"""


def test_each_world_follows_the_answer_of_its_sensing_action():
    problem = load_problem(UNIX1)
    nodes, start = read_graph(GRAPH, "inline")
    in_sub11 = [w for w in range(problem.n_worlds) if "(file-in-dir my-file sub11)" in problem.world_facts(w)]
    assert len(in_sub11) == 1
    for w in range(problem.n_worlds):
        got = execute(problem, nodes, start, w, "inline")
        assert got == ((4, True) if w in in_sub11 else (3, False))


def test_an_action_the_conversion_lacks_is_refused_naming_the_node():
    problem = load_problem(UNIX1)
    nodes, start = read_graph(GRAPH.replace("cd-down~root~sub1", "fly~root~sub1"), "inline")
    with pytest.raises(PlanError, match=r"inline: node 0: action \(fly root sub1\)"):
        execute(problem, nodes, start, 0, "inline")
