"""Layouts: every place of a problem gets x/y coordinates (model/layout.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from portal_service import scenarios
from portal_service.errors import ProblemError
from portal_service.model.layout import LAYOUT_FILE, PositionPredicate, layout_of, stress_layout
from portal_service.model.problem import Problem, ProblemFiles

# A depot user's domain: a robot `r1` (not a "robot-at" predicate: (pos ?r ?l)) on a T-shaped
# graph of six locations, one parcel at one of two docks; no coordinates anywhere.
DOMAIN = """
(define (domain depot)
  (:requirements :strips :typing)
  (:types loc robot parcel)
  (:predicates (pos ?r - robot ?l - loc) (link ?a ?b - loc) (lies ?p - parcel ?l - loc)
               (looked ?l - loc) (carrying ?r - robot ?p - parcel))
  (:action drive
    :parameters (?r - robot ?a ?b - loc)
    :precondition (and (pos ?r ?a) (link ?a ?b))
    :effect (and (not (pos ?r ?a)) (pos ?r ?b)))
  (:action look
    :parameters (?r - robot ?l - loc)
    :precondition (pos ?r ?l)
    :effect (looked ?l))
  (:action lift
    :parameters (?r - robot ?p - parcel ?l - loc)
    :precondition (and (pos ?r ?l) (looked ?l) (lies ?p ?l))
    :effect (and (not (lies ?p ?l)) (carrying ?r ?p))))
"""
LINKS = [("gate", "yard"), ("yard", "west"), ("yard", "east"), ("west", "dock1"), ("east", "dock2")]
PROBLEM = """
(define (problem depot1)
  (:domain depot)
  (:objects gate yard west east dock1 dock2 - loc r1 - robot box - parcel)
  (:init (pos r1 gate) {links})
  (:goal (carrying r1 box)))
""".format(links=" ".join(f"(link {a} {b}) (link {b} {a})" for a, b in LINKS))
UNCERTAINTY = """
[[entity]]
name = "box"
candidates = [{ facts = ["(lies box dock1)"], p = 0.3 }, { facts = ["(lies box dock2)"], p = 0.7 }]

[[observe]]
action = "look"
reveals = ["(lies ?x ?l)"]
"""


def depot_folder(tmp_path: Path, layout: str | None = None) -> Path:
    folder = tmp_path / "depot"
    folder.mkdir()
    (folder / "domain.pddl").write_text(DOMAIN)
    (folder / "problem.pddl").write_text(PROBLEM)
    (folder / "uncertainty.toml").write_text(UNCERTAINTY)
    if layout is not None:
        (folder / LAYOUT_FILE).write_text(layout)
    return folder


@pytest.mark.parametrize("name", scenarios.BUILTINS)
def test_builtins_carry_a_coordinate_for_every_place(load_scenario, name):
    problem = load_scenario(name)
    layout = layout_of(problem)
    assert layout.position == PositionPredicate("robot-at", 0, ())
    assert len(layout.places) >= 10
    assert set(layout.source.values()) == {"problem"}  # the generators laid out every place
    assert all(layout.places[p] == problem.coords[p] for p in layout.places)
    assert layout.edges and all(a in layout.places and b in layout.places for a, b in layout.edges)
    # every candidate of every hidden entity is drawn at a place of the map
    for entity in problem.uncertainty.entities:
        for candidate in entity.candidates:
            assert layout.place_in(candidate.facts) in layout.places, (entity.name, candidate.facts)
    start = layout.place_of(problem.task.atoms_of(problem.task.known_init))
    assert start in layout.places


def test_teaser_moves_and_places(load_scenario):
    layout = layout_of(load_scenario("teaser"))
    assert layout.move_of("(move start hall)") == ("start", "hall")
    assert layout.move_of("move  START hall") == ("start", "hall")  # as a plan line may write it
    assert layout.move_of("(sense hall)") is None
    assert layout.place_of(["(hand-empty)", "(robot-at kitchen)"]) == "kitchen"
    assert layout.place_of(["(hand-empty)"]) is None


def test_user_folder_without_coordinates_gets_a_readable_automatic_layout(tmp_path):
    problem = Problem(ProblemFiles.folder(depot_folder(tmp_path)))
    layout = layout_of(problem)
    assert layout.position == PositionPredicate("pos", 1, ("r1",))
    assert set(layout.places) == {"gate", "yard", "west", "east", "dock1", "dock2"}
    assert set(layout.source.values()) == {"automatic"}
    assert set(layout.edges) == {tuple(sorted(pair)) for pair in LINKS}
    assert layout.move_of("(drive r1 gate yard)") == ("gate", "yard")
    assert layout.place_of(["(pos r1 west)"]) == "west"
    # readable: every move about one unit long, no two places on top of each other
    for a, b in layout.edges:
        assert 0.7 < math.dist(layout.places[a], layout.places[b]) < 1.3, (a, b)
    names = list(layout.places)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert math.dist(layout.places[a], layout.places[b]) > 0.6, (a, b)
    # deterministic: the same problem gives the same layout
    assert layout_of(Problem(ProblemFiles.folder(tmp_path / "depot"))).places == layout.places


def test_layout_toml_places_are_kept_and_the_rest_laid_out_around_them(tmp_path):
    folder = depot_folder(tmp_path, '[places]\ngate = [0, 0]\nyard = [0, 2]\nDOCK1 = [-4, 4]\n')
    layout = layout_of(Problem(ProblemFiles.folder(folder)))
    assert layout.places["gate"] == (0.0, 0.0) and layout.places["yard"] == (0.0, 2.0)
    assert layout.places["dock1"] == (-4.0, 4.0)  # names are lower-cased, as PDDL's
    assert layout.source["gate"] == LAYOUT_FILE and layout.source["west"] == "automatic"
    # the unit is the given places' distance per move (2 here): west lies between yard and dock1
    west = layout.places["west"]
    assert math.dist(west, layout.places["yard"]) < 3.5 and math.dist(west, layout.places["dock1"]) < 3.5


@pytest.mark.parametrize("text, fault", [
    ("[places]\ngate = [0]\n", "places.gate: expected [x, y]"),
    ("[places]\ngate = ['a', 1]\n", "places.gate: expected [x, y]"),
    ("[places\n", "invalid TOML"),
    ("[places]\nnowhere = [0, 0]\n", "places.nowhere: no such object"),
])
def test_a_bad_layout_toml_is_refused_naming_the_file(tmp_path, text, fault):
    folder = depot_folder(tmp_path, text)
    problem = Problem(ProblemFiles.folder(folder))
    with pytest.raises(ProblemError) as err:
        layout_of(problem)
    assert LAYOUT_FILE in str(err.value) and fault in str(err.value)


def test_stress_layout_draws_a_grid_as_a_grid():
    import numpy as np

    nodes = [f"c{x}{y}" for x in range(3) for y in range(3)]
    edges = [(f"c{x}{y}", f"c{x + 1}{y}") for x in range(2) for y in range(3)]
    edges += [(f"c{x}{y}", f"c{x}{y + 1}") for x in range(3) for y in range(2)]
    pos = stress_layout(nodes, edges, {}, np.random.default_rng(0))
    lengths = [math.dist(pos[a], pos[b]) for a, b in edges]
    assert 0.9 < min(lengths) and max(lengths) < 1.25 and max(lengths) - min(lengths) < 0.1
    # a square: its two diagonals equal, its centre cell in the middle, the corners farthest out
    assert abs(math.dist(pos["c00"], pos["c22"]) - math.dist(pos["c02"], pos["c20"])) < 0.05
    assert math.dist(pos["c11"], (0.0, 0.0)) < 0.05
    assert min(math.dist(pos[c], (0, 0)) for c in ("c00", "c02", "c20", "c22")) > 1.4
    assert stress_layout(nodes, edges, {}, np.random.default_rng(0)) == pos
