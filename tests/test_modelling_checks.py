"""portal check's modelling warnings, as data: each rule fires on the mistake it names, what it
says about the run is true in the simulator, and the built-in scenarios have none."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from portal_service import scenarios
from portal_service.model.modelling_checks import ModellingWarning, modelling_warnings, world_dependent_atoms
from portal_service.model.simulator import Simulator


def ward_folder(tmp_path: Path, old: str | None = None, new: str | None = None) -> Path:
    """The ward (N = 2) as a user's folder, its uncertainty.toml with ``old`` replaced by ``new``."""
    out = scenarios.write_folder(scenarios.builtin_files("ward", 2, "low", 0), tmp_path / "ward")
    if old is not None:
        unc = out / "uncertainty.toml"
        text = unc.read_text()
        assert old in text
        unc.write_text(text.replace(old, new))
    return out


def rules(problem) -> list[str]:
    return [w.rule for w in modelling_warnings(problem)]


@pytest.mark.parametrize("name, locations", [("teaser", 2), ("office", 2), ("elevator", 2), ("ward", 2),
                                             ("ward", 10)])
def test_built_in_scenarios_have_no_warning(load_scenario, name, locations):
    assert modelling_warnings(load_scenario(name, locations)) == []


def test_a_reveals_pattern_copied_from_the_teaser_reveals_the_whole_world(tmp_path):
    """The issue's mistake: ``(lies-at ?m ?c)`` where look's parameter is ?p."""
    problem = scenarios.load(str(ward_folder(tmp_path, '"(lies-at ?m ?p)"', '"(lies-at ?m ?c)"')))
    (warning,) = modelling_warnings(problem)
    assert isinstance(warning, ModellingWarning)
    assert warning.rule == "reveals-unbound" and warning.file.endswith("uncertainty.toml")
    assert "(lies-at ?m ?c)" in warning.message and "?p" in warning.message
    # What it says is what happens: the first look, at the start, sees where the insulin is.
    sim = Simulator(problem)
    look = problem.task.action_index["(look h0)"]
    for world, _p, state in problem.iter_worlds():
        obs = sim.step(state, look).observation
        where = next(f for f in problem.world_facts(world) if f.startswith("(lies-at"))
        assert (obs >> 1) >> problem.task.atom_index[where] & 1  # bit 0 of an observation: failed


def test_sensing_by_conditional_effects_flags_is_not_a_mistake(tmp_path):
    """``(spotted ?m)`` names no look parameter, but look sets it only for what is here."""
    folder = ward_folder(tmp_path, '"(lies-at ?m ?p)", "(waits-at ?q ?p)"', '"(spotted ?m)", "(met ?q)"')
    problem = scenarios.load(str(folder))
    assert modelling_warnings(problem) == []
    dependent = world_dependent_atoms(problem.task, problem.uncertain_mask)
    index = problem.task.atom_index
    assert dependent >> index["(spotted insulin)"] & 1 and dependent >> index["(met ada)"] & 1
    assert not dependent >> index["(robot-at h0)"] & 1 and not dependent >> index["(treated ada)"] & 1


def test_a_pattern_that_sees_nothing_world_dependent_is_blind(tmp_path):
    folder = ward_folder(tmp_path, '"(waits-at ?q ?p)"', '"(waits-at ?q ?p)", "(treated ?q)"')
    problem = scenarios.load(str(folder))
    (warning,) = modelling_warnings(problem)
    assert warning.rule == "reveals-blind" and "(treated ?q)" in warning.message
    worlds = [int(w) for w in re.findall(r"world (\d+)", warning.message)]
    assert worlds == [0, 1]
    # Along one history (here: the plan of world 3), treated is the same in every world.
    sim = Simulator(problem)
    treated = 1 << problem.task.atom_index["(treated ada)"]
    states = [s for _w, _p, s in problem.iter_worlds()]
    history = ["(walk h0 h1)", "(walk h1 h2)", "(pass-door h2 room2)", "(walk room2 bed2a)", "(look bed2a)"]
    for name in history:
        a = problem.task.action_index[name]
        states = [sim.step(s, a).state for s in states]
        assert len({s & treated for s in states}) == 1


def test_a_predicate_that_never_holds_is_blind(load_scenario, tmp_path):
    """The issue's other mistake: a pattern on a predicate no action and no candidate makes true
    (the teaser's domain declares ``in`` but the teaser has no container)."""
    folder = tmp_path / "teaser"
    scenarios.write_folder(scenarios.builtin_files("teaser"), folder)
    unc = folder / "uncertainty.toml"
    unc.write_text(unc.read_text().replace('reveals = ["(at ?x ?c)"]', 'reveals = ["(at ?x ?c)", "(in ?x ?c)"]'))
    (warning,) = modelling_warnings(scenarios.load(str(folder)))
    assert warning.rule == "reveals-blind" and "matches no fluent atom" in warning.message


def test_an_entity_no_rule_reveals_is_named(tmp_path):
    problem = scenarios.load(str(ward_folder(tmp_path, ', "(waits-at ?q ?p)"', "")))
    (warning,) = modelling_warnings(problem)
    assert warning.rule == "entity-unrevealed" and "'ada'" in warning.message and "insulin" not in warning.message


def test_a_subgoal_true_from_the_start_is_named_with_its_world(tmp_path):
    folder = ward_folder(tmp_path, 'subgoals = ["(carrying insulin)", "(treated ada)"]',
                         'subgoals = ["(carrying insulin)", "(hands-free)", "(waits-at ada bed2a)"]')
    problem = scenarios.load(str(folder))
    warnings = modelling_warnings(problem)
    assert [w.rule for w in warnings] == ["subgoal-already-true"] * 2
    hands, waits = warnings
    assert "(hands-free)" in hands.message and "world 0 " in hands.message  # known :init: every world
    world = int(re.search(r"world (\d+)", waits.message).group(1))
    assert "(waits-at ada bed2a)" in problem.world_facts(world)
