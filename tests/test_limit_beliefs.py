"""The value iteration over the reachable belief graph (limit/beliefspace.py), the reduction to the
atoms something reads (limit/relevance.py) and `portal bounds --search` (limit/interval.py), on
hand-written contingent problems with knowledge flags (tests/limit_problems.py).

Doors 3 x 3 (one wall, column 2, its door in row 1, 2 or 3 with p = 1/3 each; start p2-1, goal
p2-3; a door is passed only once sensed open, a sense costs 1 like a move):

- knowing the world: door 2: sense, pass, move = 3; door 1 or 3: move to its row, sense, pass,
  move on, move to row 2 = 5; clairvoyant (3 + 5 + 5) / 3 = 13/3;
- best: sense door 2 (1); open: pass, move (3 in all). Closed: to p1-1 (2), sense door 1 (3);
  open: pass, move, move down (6). Closed: door 3 is the one left, but the robot must still
  sense it: down to p3-1 (5), sense (6), pass, move, move up (9). (3 + 6 + 9) / 3 = 6;
  starting at door 1 instead costs (5 + 6 + 9) / 3 = 20/3.

Unix with four places (root -> a, b; a -> a1, a2; b -> b1, b2; the file in a1, a2, b1, b2 with
p = 0.4, 0.2, 0.3, 0.1; cd and ls cost 1, mv-to-root 1 from where ls found it):

- clairvoyant: cd, cd, ls, mv = 4 in every world;
- depth first, a1 before a2 and the a side first: a1 4, a2 7 (up, cd, ls, mv after a1's ls),
  b1 12, b2 15: 0.4 * 4 + 0.2 * 7 + 0.3 * 12 + 0.1 * 15 = 8.1; the b side first gives 9.7,
  and leaving a subtree before it is done (a1, b1, a2, b2) 9.0.

CLG's unix-2 (12 places: the four directories two down and the eight three down, uniform):
depth first, each directory listed when first entered, the file in s11, s111, s112, s12, s121,
s122 costs 4, 6, 9, 13, 15, 18 and the same places under s2 twenty more each (three cd-up to
the root, one cd down): (65 + 185) / 12 = 250/12, which both exact methods prove optimal.
"""

from __future__ import annotations

import pytest

from conftest import write_problem
from limit_problems import doors, unix, unix2
from portal_service.limit.exact import make_distances, optimum
from portal_service.limit.interval import bounds
from portal_service.limit.relevance import ProjectedSimulator, read_atoms
from portal_service.model.problem import load_problem
from portal_service.model.simulator import Simulator

UNIX4 = ({"root": ["a", "b"], "a": ["a1", "a2"], "b": ["b1", "b2"]}, {"a1": 0.4, "a2": 0.2, "b1": 0.3, "b2": 0.1})


def _load(tmp_path_factory, name, texts):
    return load_problem(write_problem(tmp_path_factory.mktemp(name), *texts))


@pytest.fixture(scope="module")
def doors3(tmp_path_factory):
    return _load(tmp_path_factory, "doors3", doors(3, 3))


@pytest.fixture(scope="module")
def unix4(tmp_path_factory):
    return _load(tmp_path_factory, "unix4", unix(*UNIX4))


def expectation(problem, result):
    sim = Simulator(problem)
    costs = [sim.plan_cost(result.policy.run(sim, problem, w)) for w in range(problem.n_worlds)]
    return sum(problem.world_probability(w) * c for w, c in enumerate(costs))


@pytest.mark.parametrize("method", ["beliefs", "exact"])
def test_doors_and_unix_by_hand(doors3, unix4, method):
    for problem, clairvoyant, optimal in ((doors3, 13 / 3, 6.0), (unix4, 4.0, 8.1)):
        result = bounds(problem, method, time_limit=60)
        assert result.solved and result.method == method
        assert result.clairvoyant == pytest.approx(clairvoyant)
        assert result.value == pytest.approx(optimal)
        assert expectation(problem, result) == pytest.approx(optimal)  # its policy, run in every world


def test_doors_policy_senses_the_middle_door_first(doors3):
    result = bounds(doors3, "beliefs", time_limit=60)
    names = [doors3.task.actions[a].name for a in result.policy.nodes[result.policy.root].actions]
    assert names == ["(sense-door p2-1 p2-2)"]


def test_unix2_closes_by_value_iteration_where_the_exact_search_does_not(tmp_path_factory):
    problem = _load(tmp_path_factory, "unix2", unix2())
    assert problem.n_worlds == 12
    closed = bounds(problem, "beliefs", time_limit=120)
    assert closed.solved and closed.value == pytest.approx(250 / 12)
    assert expectation(problem, closed) == pytest.approx(250 / 12)
    stopped = bounds(problem, "exact", time_limit=3)
    assert not stopped.solved and stopped.stopped_by == "time"
    assert stopped.lower <= 250 / 12 + 1e-9 <= stopped.upper + 2e-9


def test_both_knowledge_flags_reduce_to_the_read_ones(tmp_path_factory):
    """Doors 5 x 5 (two walls, 25 worlds) with a known-closed flag that no action reads: the
    same optimum as without it, found over the same states, by either method."""
    plain = _load(tmp_path_factory, "doors5", doors(5, 5))
    flagged = _load(tmp_path_factory, "doors5b", doors(5, 5, both_flags=True))
    read = read_atoms(flagged)
    closed_flags = [i for i, atom in enumerate(flagged.task.atoms) if atom.startswith("(known-closed")]
    assert closed_flags and not any(read >> i & 1 for i in closed_flags)
    assert all(read >> i & 1 for i, atom in enumerate(flagged.task.atoms) if atom.startswith("(known-open"))
    values = {}
    for label, problem in (("plain", plain), ("flagged", flagged)):
        dist = make_distances(problem, relevant_only=True)
        assert isinstance(dist.sim, ProjectedSimulator) == (label == "flagged")
        for method in ("beliefs", "exact"):
            result = bounds(problem, method, time_limit=60)
            assert result.solved, (label, method)
            values[label, method] = result.value
            assert expectation(problem, result) == pytest.approx(result.value)
    assert len({round(v, 9) for v in values.values()}) == 1, values
    # Without the reduction: the same distances over many more states, and the same optimum.
    full, reduced = make_distances(flagged), make_distances(flagged, relevant_only=True)
    for w in range(flagged.n_worlds):
        state = flagged.initial_state(w)
        assert full(state) == reduced(reduced.sim.project(state))
    assert reduced.enumerated < full.enumerated
    unreduced = optimum(flagged, time_limit=60, distances=full)
    assert unreduced.solved and unreduced.value == pytest.approx(values["plain", "exact"])


def test_auto_runs_both_and_says_which_closed(doors3):
    result = bounds(doors3, "auto", time_limit=60)
    assert result.solved and result.value == pytest.approx(6.0)
    assert result.method in ("exact", "beliefs") and result.method in {r.method for r in result.runs}
