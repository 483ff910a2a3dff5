"""Problems written to be large in one dimension, for the admission tests and
``bench/admission_memory.py``: each function writes a problem folder and returns it."""

from __future__ import annotations

from pathlib import Path


def _write(folder: Path, domain: str, problem: str, uncertainty: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "domain.pddl").write_text(domain)
    (folder / "problem.pddl").write_text(problem)
    (folder / "uncertainty.toml").write_text(uncertainty)
    return folder


def hop_problem(folder: Path, cells: int) -> Path:
    """A robot that hops with a 4-parameter action over ``cells`` cells: cells^4 ground actions,
    every one reachable (the shape of issue 37's 955-byte problem that froze serve's request
    loop while it grounded)."""
    names = " ".join(f"c{i}" for i in range(cells))
    return _write(Path(folder), """(define (domain hop)
  (:requirements :strips :typing)
  (:types cell item)
  (:predicates (robot-at ?c - cell) (at ?i - item ?c - cell) (holding ?i - item) (seen ?c - cell))
  (:action hop :parameters (?a ?b ?c ?d - cell)
    :precondition (robot-at ?a)
    :effect (and (not (robot-at ?a)) (robot-at ?d) (seen ?b) (seen ?c)))
  (:action grab :parameters (?i - item ?c - cell)
    :precondition (and (robot-at ?c) (at ?i ?c))
    :effect (and (not (at ?i ?c)) (holding ?i))))
""", f"""(define (problem hop) (:domain hop)
  (:objects {names} - cell cup - item)
  (:init (robot-at c0))
  (:goal (holding cup)))
""", """[[entity]]
name = "cup"
candidates = [ { facts = ["(at cup c1)"], p = 0.5 }, { facts = ["(at cup c2)"], p = 0.5 } ]

[[observe]]
action = "grab"
reveals = ["(holding ?i)"]
""")


def items_problem(folder: Path, items: int, cells: int) -> Path:
    """``items`` items, each on one of ``cells`` cells with equal probability: cells^items worlds
    and few ground actions."""
    cell_names = " ".join(f"c{i}" for i in range(cells + 1))
    links = " ".join(f"(link c{a} c{b})" for a in range(cells + 1) for b in range(cells + 1) if a != b)
    goal = " ".join(f"(holding i{j})" for j in range(items))
    entities = "".join(
        f'[[entity]]\nname = "i{j}"\ncandidates = ['
        + ", ".join(f'{{ facts = ["(at i{j} c{c})"], p = {1 / cells!r} }}' for c in range(1, cells + 1)) + "]\n\n"
        for j in range(items))
    return _write(Path(folder), """(define (domain items)
  (:requirements :strips :typing)
  (:types cell item)
  (:predicates (robot-at ?c - cell) (link ?a ?b - cell) (at ?i - item ?c - cell) (holding ?i - item))
  (:action move :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (link ?a ?b)) :effect (and (not (robot-at ?a)) (robot-at ?b)))
  (:action grab :parameters (?i - item ?c - cell)
    :precondition (and (robot-at ?c) (at ?i ?c)) :effect (and (not (at ?i ?c)) (holding ?i))))
""", f"""(define (problem items) (:domain items)
  (:objects {cell_names} - cell {" ".join(f"i{j}" for j in range(items))} - item)
  (:init (robot-at c0) {links})
  (:goal (and {goal})))
""", entities + '[[observe]]\naction = "move"\nreveals = ["(at ?x ?b)"]\n')
