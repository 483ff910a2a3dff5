"""The contingent-planning converter (``portal import contingent``): tiny inline problems whose
worlds, observations and knowledge can be worked out by hand, refusals, and one converted
benchmark instance solved by POrTAL with the real Fast Downward.

- ``hall``: a hall with two doors, exactly one of them open (``oneof``); ``look`` observes a
  door; ``enter`` needs the door known open. Knowing one door shut tells the other is open, so
  the robot may enter without looking at it;
- ``probe``: where the robot is (``oneof`` over two places) is observed only through a beep that
  ``ping`` sets by a conditional effect on the hidden place; the goal needs the place known;
- entities from ``unknown`` (a candidate with no fact) and ``or`` constraints, and two parts of
  the initial state tied by a conditional effect (merged into one entity).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from portal_service.model.problem import load_problem
from portal_service.model.simulator import FAILED, Simulator
from portal_service.planning.fast_downward import planner_available
from portal_service.scenarios.contingent import ConversionRefused, convert
from portal_service.solvers.base import Budget

needs_fd = pytest.mark.skipif(not planner_available(), reason="Fast Downward (up-fast-downward) not installed")
REPO = Path(__file__).resolve().parent.parent

HALL_DOMAIN = """
(define (domain hall)
  (:requirements :strips :typing)
  (:types room)
  (:predicates (at ?r - room) (door ?a ?b - room) (open ?r - room) (lit ?r - room))
  (:action look
    :parameters (?from ?r - room)
    :precondition (and (at ?from) (door ?from ?r))
    :observe (open ?r))
  (:action enter
    :parameters (?from ?r - room)
    :precondition (and (at ?from) (door ?from ?r) (open ?r))
    :effect (and (not (at ?from)) (at ?r))))
"""


def hall_problem(extra_init: str = "") -> str:
    return f"""
(define (problem hall-1)
  (:domain hall)
  (:objects hall a b goal - room)
  (:init (at hall) (door hall a) (door hall b) (door a goal) (door b goal) (open goal)
         (oneof (open a) (open b))
         {extra_init})
  (:goal (at goal)))
"""


def write(folder: Path, domain: str, problem: str) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "d.pddl").write_text(domain)
    (folder / "p.pddl").write_text(problem)
    return folder / "d.pddl", folder / "p.pddl"


def converted(tmp_path: Path, domain: str, problem: str, **kwargs):
    d, p = write(tmp_path / "src", domain, problem)
    conversion = convert(d, p, **kwargs)
    out = conversion.write(tmp_path / "out")
    return conversion, load_problem(out)


def act(problem, name: str) -> int:
    return problem.task.action_index[name]


def test_oneof_is_one_entity_uniform_over_its_facts(tmp_path):
    conversion, problem = converted(tmp_path, HALL_DOMAIN, hall_problem())
    assert problem.n_worlds == 2
    (entity,) = problem.uncertainty.entities
    assert [c.facts for c in entity.candidates] == [("(open a)",), ("(open b)",)]
    assert [c.p for c in entity.candidates] == [0.5, 0.5]
    assert [(r.action, r.reveals) for r in problem.uncertainty.observe] == [("look", ("(open ?r)",))]
    assert conversion.sensing_actions == ("look",)
    # (open goal) is the same in every world: no knowledge literal is made for it.
    assert "(possibly-not-open a)" in problem.task.atom_index
    assert "(possibly-not-open goal)" not in problem.task.atom_index


def test_a_door_is_entered_only_once_known_open_and_one_shut_door_tells_the_other(tmp_path):
    _c, problem = converted(tmp_path, HALL_DOMAIN, hall_problem())
    sim = Simulator(problem)
    a_open = 0  # world 0: (open a)
    state = problem.initial_state(a_open)
    # Door a is open, but the robot does not know it yet: entering fails.
    assert sim.step(state, act(problem, "(enter hall a)")).observation == FAILED
    # Looking at door b shows it shut; as exactly one door is open, a is known open.
    look = sim.step(state, act(problem, "(look hall b)"))
    assert sim.describe_observation(look.observation) == "{}"
    assert "(ruled-out cand-1-2)" in problem.task.atoms_of(look.state)
    entered = sim.step(look.state, act(problem, "(enter hall a)"))
    assert entered.observation != FAILED
    assert sim.step(entered.state, act(problem, "(enter a goal)")).observation != FAILED
    # Looking at a itself shows it open, and tells the same.
    seen = sim.step(state, act(problem, "(look hall a)"))
    assert sim.describe_observation(seen.observation) == "{(open a)}"
    assert sim.step(seen.state, act(problem, "(enter hall a)")).observation != FAILED
    # Never through the shut door, whatever the robot saw.
    assert sim.step(seen.state, act(problem, "(enter hall b)")).observation == FAILED


def test_unknown_fact_is_a_two_candidate_entity_with_a_marker_for_absent(tmp_path):
    _c, problem = converted(tmp_path, HALL_DOMAIN, hall_problem("(unknown (lit a))"))
    assert problem.n_worlds == 4
    lit = problem.uncertainty.entities[1]
    assert [c.facts for c in lit.candidates] == [("(lit a)",), ("(chosen cand-2-2)",)]
    facts = {tuple(problem.world_facts(w)) for w in range(4)}
    assert ("(open b)", "(chosen cand-2-2)") in facts


def test_or_constraint_gives_every_model_as_a_candidate(tmp_path):
    _c, problem = converted(tmp_path, HALL_DOMAIN, hall_problem("(or (lit a) (lit b))"))
    lit = problem.uncertainty.entities[1]
    assert sorted(c.facts for c in lit.candidates) == [("(lit a)",), ("(lit a)", "(lit b)"), ("(lit b)",)]
    assert problem.n_worlds == 6


PROBE_DOMAIN = """
(define (domain probe)
  (:requirements :strips :typing :conditional-effects)
  (:types place)
  (:constants l1 l2 - place)
  (:predicates (at ?p - place) (beep) (road ?a ?b - place))
  (:action ping
    :effect (and (when (at l1) (beep)) (when (not (at l1)) (not (beep)))))
  (:action listen
    :observe (beep))
  (:action go
    :parameters (?a ?b - place)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (not (at ?a)) (at ?b))))
"""

PROBE_PROBLEM = """
(define (problem probe-1)
  (:domain probe)
  (:init (road l2 l1) (oneof (at l1) (at l2)))
  (:goal (at l1)))
"""


def test_a_conditional_effect_on_a_hidden_fact_is_followed_per_candidate(tmp_path):
    conversion, problem = converted(tmp_path, PROBE_DOMAIN, PROBE_PROBLEM)
    assert conversion.tracked_predicates == ("at", "beep")
    sim = Simulator(problem)
    at_l1, at_l2 = 0, 1
    # At l1 from the start, but the goal asks for it known: not reached yet.
    start = problem.initial_state(at_l1)
    assert not sim.is_goal(start)
    state = sim.step(start, act(problem, "(ping)")).state
    heard = sim.step(state, act(problem, "(listen)"))
    assert sim.describe_observation(heard.observation) == "{(beep)}"
    assert sim.is_goal(heard.state)
    # At l2: no beep, so the robot knows it is at l2, may go, and then knows it is at l1.
    state = problem.initial_state(at_l2)
    assert sim.step(state, act(problem, "(go l2 l1)")).observation == FAILED
    state = sim.step(sim.step(state, act(problem, "(ping)")).state, act(problem, "(listen)")).state
    assert not sim.is_goal(state)
    moved = sim.step(state, act(problem, "(go l2 l1)"))
    assert moved.observation != FAILED and sim.is_goal(moved.state)


TIED_DOMAIN = """
(define (domain tied)
  (:requirements :strips :conditional-effects)
  (:predicates (a) (b) (both) (done))
  (:action test :effect (when (and (a) (b)) (both)))
  (:action check :observe (both))
  (:action finish :precondition (both) :effect (done))
  (:action give-up :precondition (not (both)) :effect (done)))
"""

TIED_PROBLEM = """
(define (problem tied-1)
  (:domain tied)
  (:init (unknown (a)) (unknown (b)))
  (:goal (done)))
"""


def test_a_conditional_effect_over_two_parts_merges_them(tmp_path):
    conversion, problem = converted(tmp_path, TIED_DOMAIN, TIED_PROBLEM)
    (entity,) = conversion.entities
    assert entity.candidates == 4 and entity.merged_from == 2
    assert "(test)" in entity.merged_by and "(both)" in entity.merged_by
    assert problem.n_worlds == 4
    with pytest.raises(ConversionRefused, match=r"4 candidates \(more than 3\)"):
        convert(tmp_path / "src" / "d.pddl", tmp_path / "src" / "p.pddl", max_candidates=3)


@pytest.mark.parametrize("where, domain, problem, message", [
    ("d.pddl", HALL_DOMAIN.replace("(and (not (at ?from)) (at ?r))", "(oneof (at ?r) (at ?from))"),
     hall_problem(), "non-deterministic"),
    ("d.pddl", HALL_DOMAIN.replace("(open ?r))\n    :effect", "(or (open ?r) (lit ?r)))\n    :effect"),
     hall_problem(), "only literals can be required to be known"),
    ("d.pddl", HALL_DOMAIN.replace(":observe (open ?r))", ":observe (probabilistic 0.8 (open ?r)))"),
     hall_problem(), "noisy sensing"),
    ("p.pddl", HALL_DOMAIN, hall_problem("(invariant (not (lit a)) (open a))"), r"\(invariant \.\.\.\) cannot"),
    ("p.pddl", HALL_DOMAIN, hall_problem().replace("(oneof (open a) (open b))", "(open a)"), "nothing is uncertain"),
])
def test_what_cannot_be_expressed_is_refused_naming_the_file(tmp_path, where, domain, problem, message):
    d, p = write(tmp_path, domain, problem)
    with pytest.raises(ConversionRefused, match=message) as info:
        convert(d, p)
    assert info.value.path == str(tmp_path / where)
    assert "\n" not in str(info.value)


def test_import_command_writes_a_folder_portal_check_accepts(tmp_path, portal_cli):
    d, p = write(tmp_path / "src", HALL_DOMAIN, hall_problem())
    out = tmp_path / "hall"
    done = portal_cli("import", "contingent", str(d), str(p), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "possible worlds 2" in done.stdout
    checked = portal_cli("check", str(out))
    assert checked.returncode == 0, checked.stderr
    assert "possible worlds 2" in checked.stdout


def test_import_command_refuses_in_one_line_with_exit_2(tmp_path, portal_cli):
    d, p = write(tmp_path, HALL_DOMAIN, hall_problem("(invariant (lit a))"))
    done = portal_cli("import", "contingent", str(d), str(p), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.startswith(f"error: {p}: :init: (invariant ...)")
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


@needs_fd
def test_a_converted_benchmark_is_solved_by_portal_in_every_world():
    from portal_service.runner import run_episode

    problem = load_problem(REPO / "benchmarks" / "contingent" / "clg" / "unix" / "unix1")
    assert problem.n_worlds == 4
    for world in range(problem.n_worlds):
        result = run_episode(problem, "portal", Budget(iterations=10), seed=0, world=world, max_steps=40)
        assert result.reached_goal, (world, result.actions)
        # The file is in one of the four sub-directories: the robot must look (ls) before mv.
        assert any(a.startswith("(ls ") for a in result.actions)
        assert result.actions[-1].startswith("(mv my-file ")
