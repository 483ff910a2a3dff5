"""``:init`` overrides mean what they say: a fact replaces the facts of its mutex groups (the
translator's invariants), ``not`` removes one, and an override that would leave a group with two
true facts, or that states what the uncertainty file leaves open, is refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from portal_service import scenarios
from portal_service.errors import ProblemError
from portal_service.model.mutex_groups import mutex_groups
from portal_service.scenarios.reference import ProblemRef

TEASER = Path(scenarios.__file__).parent / "teaser"


def submit(problem: str = "teaser", init=(), **inline) -> ProblemRef:
    """The problem ``portal task submit PROBLEM --init ...`` sends (a built-in, or three texts)."""
    if inline:
        return ProblemRef.inline(inline["domain"], inline["problem_text"], inline["uncertainty"], init=tuple(init))
    return ProblemRef.builtin(problem, init=tuple(init))


def initial_atoms(problem, predicate: str) -> list[set[str]]:
    """Per world, the true atoms of ``predicate`` in its initial state."""
    return [{a for a in problem.task.atoms_of(problem.initial_state(w)) if a.startswith(f"({predicate} ")
             or a == f"({predicate})"} for w in range(problem.n_worlds)]


def teaser_with_plate(problem_init_extra: str = "(at plate hall)") -> dict:
    """The teaser's three texts with a plate whose place is known (in :init)."""
    problem = (TEASER / "problem.pddl").read_text().replace("cup - item)", "cup plate - item)")
    problem = problem.replace("(hand-empty)", f"(hand-empty)\n    {problem_init_extra}")
    return {"problem": "", "domain": (TEASER / "domain.pddl").read_text(), "problem_text": problem,
            "uncertainty": (TEASER / "uncertainty.toml").read_text()}


def test_the_robot_is_only_where_the_override_says_in_every_world():
    """``portal task submit teaser --init "(robot-at kitchen)"`` (issue 37, finding 5)."""
    moved = submit(init=["(robot-at kitchen)"])
    problem = moved.load()
    assert initial_atoms(problem, "robot-at") == [{"(robot-at kitchen)"}] * problem.n_worlds == [{"(robot-at kitchen)"}] * 2
    assert initial_atoms(problem, "hand-empty") == [{"(hand-empty)"}] * 2  # its own group is untouched
    plain = submit().load()
    assert initial_atoms(plain, "robot-at") == [{"(robot-at start)"}] * 2
    assert problem.problem_id != plain.problem_id and moved.record()["init"] == ["robot-at kitchen"]


@pytest.mark.parametrize("init", [["robot-at kitchen"], ["robot-at kitchen", "not robot-at start"],
                                  ["not (robot-at start)", "(robot-at kitchen)"]])
def test_every_form_of_the_override_gives_the_same_start(init):
    problem = submit(init=init).load()
    assert initial_atoms(problem, "robot-at") == [{"(robot-at kitchen)"}] * 2


def test_two_places_for_the_robot_are_refused_naming_the_group():
    with pytest.raises(ProblemError) as caught:
        submit(init=["(robot-at kitchen)", "(robot-at hall)"]).load()
    assert "{(robot-at ?X)}" in caught.value.message and "at most one" in caught.value.message


def test_holding_a_known_item_replaces_its_place_and_the_empty_hand():
    problem = submit(init=["(holding plate)"], **teaser_with_plate()).load()
    for world in range(problem.n_worlds):
        atoms = set(problem.task.atoms_of(problem.initial_state(world)))
        assert "(holding plate)" in atoms
        assert "(hand-empty)" not in atoms and not any(a.startswith("(at plate ") for a in atoms)
        assert "(robot-at start)" in atoms
    moved = submit(init=["(at plate kitchen)"], **teaser_with_plate()).load()
    assert initial_atoms(moved, "at") == [{"(at plate kitchen)", "(at cup ktable)"}, {"(at plate kitchen)",
                                                                                      "(at cup desk)"}]
    assert initial_atoms(moved, "hand-empty") == [{"(hand-empty)"}] * 2


def test_an_override_on_what_the_uncertainty_file_leaves_open_is_refused():
    with pytest.raises(ProblemError, match="candidate of an uncertain entity"):
        submit(init=["(at cup desk)"]).load()
    with pytest.raises(ProblemError) as caught:  # the cup's group holds its candidates
        submit(init=["(holding cup)"]).load()
    assert "{(at cup ?X), (holding cup)}" in caught.value.message and "(at cup ktable)" in caught.value.message


def test_a_fact_in_no_mutex_group_is_only_added():
    problem = submit(init=["(connected start kitchen)"]).load()
    assert "(connected start kitchen)" in problem.task.static_facts
    assert "(connected start hall)" in problem.task.static_facts
    assert initial_atoms(problem, "robot-at") == [{"(robot-at start)"}] * 2


@pytest.mark.parametrize("init, words", [
    (["not (robot-at hall)"], "is not in :init"),
    (["(robot-at kitchen)", "not (robot-at kitchen)"], "contradict"),
])
def test_overrides_that_cannot_mean_anything_are_refused(init, words):
    with pytest.raises(ProblemError, match=words):
        submit(init=init).load()


def test_the_builtins_have_the_robots_place_as_a_mutex_group():
    for name in scenarios.BUILTINS:
        files = scenarios.builtin_files(name)
        groups = mutex_groups(files.domain, files.problem)
        assert [groups.describe(g) for g in groups.groups_of("robot-at", ("x",))] == ["{(robot-at ?X)}"], name


def test_a_source_names_its_overrides_in_its_hash():
    moved = submit(init=["(robot-at kitchen)"])
    assert submit(init=["(robot-at kitchen)"]).load().problem_id == moved.content_hash()
