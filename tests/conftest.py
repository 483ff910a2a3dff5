"""Shared fixtures: cached built-in scenarios and the real ``portal`` command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Callable

import pytest

from portal_service import scenarios
from portal_service.model.problem import Problem


@pytest.fixture(scope="session")
def load_scenario() -> Callable[..., Problem]:
    """``scenarios.load(name, locations, variance, seed)``, grounded once per session and arguments.

    Problems are not changed by the code that uses them, so sharing them is safe.
    """
    cache: dict[tuple, Problem] = {}

    def load(name: str, locations: int = 4, variance: str = "low", seed: int = 0) -> Problem:
        key = (name, locations, variance, seed)
        if key not in cache:
            cache[key] = scenarios.load(name, locations, variance, seed)
        return cache[key]

    return load


@pytest.fixture(scope="session")
def portal_cli() -> Callable[..., subprocess.CompletedProcess]:
    """Run the real ``portal`` command line in a subprocess: ``portal_cli("check", "teaser")``."""

    def run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "portal_service.cli", *args],
                              capture_output=True, text=True, timeout=timeout)

    return run


def write_problem(folder: Path, domain: str, problem: str, uncertainty: str) -> Path:
    """A problem folder as a user brings it: the three files written into ``folder`` (made here)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "domain.pddl").write_text(domain)
    (folder / "problem.pddl").write_text(problem)
    (folder / "uncertainty.toml").write_text(uncertainty)
    return folder


def play(solver, problem: Problem, sim, world: int, limit: int):
    """Run a solver against the simulator in one world through the episode loop: (goal reached,
    action indices, infos)."""
    from portal_service.episode import GOAL, Episode
    from portal_service.runner import SimulatedWorld

    infos = []
    episode = Episode(solver, SimulatedWorld(problem, world, solver.ctx.model), limit,
                      on_step=lambda record: infos.append(record.info))
    end = episode.run()
    return end.outcome == GOAL, list(episode.actions), infos


# A robot that moves between cells, senses the cell it is in and grabs an item it has sensed
# there: the hand-worked problems of several test files share it.
_SENSE_GRAB_DOMAIN = """
(define (domain {name})
  (:requirements :strips :typing :negative-preconditions)
  (:types cell item)
  (:predicates (robot-at ?c - cell) (connected ?a ?b - cell) (at ?i - item ?c - cell)
               (holding ?i - item) (hand-empty) (sensed-here))
  (:action move :parameters (?a ?b - cell)
    :precondition (and (robot-at ?a) (connected ?a ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b) (not (sensed-here))))
  (:action sense :parameters (?c - cell)
    :precondition (and (robot-at ?c) (not (sensed-here))) :effect (sensed-here))
  (:action grab :parameters (?i - item ?c - cell)
    :precondition (and (robot-at ?c) (sensed-here) (at ?i ?c) (hand-empty))
    :effect (and (not (at ?i ?c)) (not (hand-empty)) (holding ?i))))
"""


def sense_grab_domain(name: str) -> str:
    """The sense-and-grab domain's PDDL, named ``name`` (its problem says ``(:domain name)``)."""
    return _SENSE_GRAB_DOMAIN.replace("{name}", name)
