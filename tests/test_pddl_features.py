"""The PDDL that Fast Downward's translator accepts, in every part: tiny domains written into a
folder, each with values worked out by hand.

- ``ward``: sensing by conditional effects under ``forall``, a universally quantified effect
  (a move forgets what was spotted) and action costs (the direct corridor costs 5, the way round
  two moves of 1);
- ``lamps``: a disjunctive precondition (mains or battery), existential preconditions, a negated
  existential (Fast Downward makes it an axiom), derived predicates with stratified negation
  (``dark`` is ``not lit``), a conditional effect and a negative goal.

The simulator is also checked against an independent reference, unified-planning's
SequentialSimulator, state by state on seeded random walks in every world of ``ward``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import write_problem

from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import load_problem
from portal_service.model.simulator import FAILED, Simulator
from portal_service.planning.determinize import pddl_problem_text
from portal_service.planning.fast_downward import FastDownward, PlanStatus, planner_available

needs_fd = pytest.mark.skipif(not planner_available(), reason="Fast Downward (up-fast-downward) not installed")

WARD_DOMAIN = """
(define (domain ward)
  (:requirements :typing :conditional-effects :negative-preconditions :action-costs)
  (:types place medicine)
  (:predicates (robot-at ?p - place) (link ?a ?b - place) (lies-at ?m - medicine ?p - place)
               (spotted ?m - medicine) (carrying ?m - medicine))
  (:functions (total-cost) - number (distance ?a ?b - place) - number)
  (:action move
    :parameters (?a ?b - place)
    :precondition (and (robot-at ?a) (link ?a ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b)
                 (forall (?m - medicine) (not (spotted ?m)))
                 (increase (total-cost) (distance ?a ?b))))
  (:action look
    :parameters (?p - place)
    :precondition (robot-at ?p)
    :effect (and (forall (?m - medicine) (when (lies-at ?m ?p) (spotted ?m)))
                 (increase (total-cost) 1)))
  (:action take
    :parameters (?m - medicine ?p - place)
    :precondition (and (robot-at ?p) (spotted ?m) (lies-at ?m ?p))
    :effect (and (not (lies-at ?m ?p)) (carrying ?m) (increase (total-cost) 1))))
"""

# home -- a -- b, and a corridor home -- b that costs 5 (every distance is defined, as
# unified-planning wants it).
WARD_PROBLEM = """
(define (problem ward-1)
  (:domain ward)
  (:objects home a b - place pill syrup - medicine)
  (:init (robot-at home)
         (link home a) (link a home) (link a b) (link b a) (link home b) (link b home)
         (= (distance home a) 1) (= (distance a home) 1) (= (distance a b) 1) (= (distance b a) 1)
         (= (distance home b) 5) (= (distance b home) 5)
         (= (distance home home) 0) (= (distance a a) 0) (= (distance b b) 0)
         (= (total-cost) 0))
  (:goal (and (carrying pill)))
  (:metric minimize (total-cost)))
"""

WARD_UNCERTAINTY = """
[[entity]]
name = "pill"
candidates = [{ facts = ["(lies-at pill a)"], p = 0.5 }, { facts = ["(lies-at pill b)"], p = 0.5 }]

[[entity]]
name = "syrup"
candidates = [{ facts = ["(lies-at syrup home)"], p = 0.25 }, { facts = ["(lies-at syrup b)"], p = 0.75 }]

[[observe]]
action = "look"
reveals = ["(spotted ?m)"]
"""

LAMPS_DOMAIN = """
(define (domain lamps)
  (:requirements :typing :negative-preconditions :disjunctive-preconditions
                 :existential-preconditions :conditional-effects :derived-predicates)
  (:types lamp)
  (:predicates (on ?l - lamp) (broken ?l - lamp) (mains) (battery) (alarm) (looked) (lit) (dark))
  (:derived (lit) (exists (?l - lamp) (and (on ?l) (not (broken ?l)))))
  (:derived (dark) (not (lit)))
  (:action switch-on
    :parameters (?l - lamp)
    :precondition (and (not (on ?l)) (or (mains) (battery)))
    :effect (and (on ?l) (when (broken ?l) (alarm))))
  (:action switch-off
    :parameters (?l - lamp)
    :precondition (on ?l)
    :effect (not (on ?l)))
  (:action reset
    :parameters ()
    :precondition (and (alarm) (not (exists (?l - lamp) (and (on ?l) (broken ?l)))))
    :effect (not (alarm)))
  (:action look
    :parameters ()
    :precondition (exists (?l - lamp) (on ?l))
    :effect (looked))
  (:action cut
    :parameters ()
    :precondition (mains)
    :effect (and (not (mains)) (battery))))
"""

LAMPS_PROBLEM = """
(define (problem lamps-1)
  (:domain lamps)
  (:objects l1 l2 - lamp)
  (:init (mains))
  (:goal (and (lit) (not (alarm)))))
"""

LAMPS_UNCERTAINTY = """
[[entity]]
name = "fault"
candidates = [{ facts = ["(broken l1)"], p = 0.5 }, { facts = ["(broken l2)"], p = 0.5 }]

[[observe]]
action = "look"
reveals = ["(dark)"]
"""


@pytest.fixture(scope="module")
def ward(tmp_path_factory):
    return load_problem(write_problem(tmp_path_factory.mktemp("ward") / "ward", WARD_DOMAIN, WARD_PROBLEM,
                                      WARD_UNCERTAINTY))


@pytest.fixture(scope="module")
def lamps(tmp_path_factory):
    return load_problem(write_problem(tmp_path_factory.mktemp("lamps") / "lamps", LAMPS_DOMAIN, LAMPS_PROBLEM,
                                      LAMPS_UNCERTAINTY))


def world_of(problem, facts: set[str]) -> int:
    return next(w for w in range(problem.n_worlds) if set(problem.world_facts(w)) == facts)


def run(sim: Simulator, state: int, names: list[str]) -> list:
    """The Steps of the named actions from ``state``, in order."""
    steps = []
    for name in names:
        step = sim.step(state, sim.problem.task.action_index[name])
        steps.append(step)
        state = step.state
    return steps


# ---- ward: forall + when sensing, a quantified effect, action costs -------------------------

def test_sensing_by_a_conditional_effect_under_forall(ward):
    sim, task = Simulator(ward), ward.task
    look_a = task.action_index["(look a)"]
    assert not task.actions[look_a].plain  # one conditional effect per medicine
    pill_a = world_of(ward, {"(lies-at pill a)", "(lies-at syrup b)"})
    pill_b = world_of(ward, {"(lies-at pill b)", "(lies-at syrup b)"})
    # home -> a, look: the pill is spotted exactly where it lies, and the observation says so.
    move, look = run(sim, ward.initial_state(pill_a), ["(move home a)", "(look a)"])
    assert sim.describe_observation(look.observation) == "{(spotted pill)}"
    assert "(spotted pill)" in task.atoms_of(look.state) and "(spotted syrup)" not in task.atoms_of(look.state)
    _move, look = run(sim, ward.initial_state(pill_b), ["(move home a)", "(look a)"])
    assert sim.describe_observation(look.observation) == "{}"
    assert not any(a.startswith("(spotted") for a in task.atoms_of(look.state))
    # The exact filter keeps the two worlds that agree with "pill spotted at a".
    wf = WorldBelief(ward, ObservationModel(sim))
    for name in ("(move home a)", "(look a)"):
        a = task.action_index[name]
        wf.update(a, sim.step(wf.states[list(wf.worlds).index(pill_a)], a).observation)
    assert sorted(int(w) for w in wf.worlds) == sorted(
        world_of(ward, {"(lies-at pill a)", s}) for s in ("(lies-at syrup home)", "(lies-at syrup b)"))


def test_a_universally_quantified_effect_clears_every_medicine(ward):
    sim, task = Simulator(ward), ward.task
    both_b = world_of(ward, {"(lies-at pill b)", "(lies-at syrup b)"})
    steps = run(sim, ward.initial_state(both_b), ["(move home a)", "(move a b)", "(look b)", "(move b a)"])
    assert {"(spotted pill)", "(spotted syrup)"} <= set(task.atoms_of(steps[2].state))
    assert task.atoms_of(steps[3].state) == ["(lies-at pill b)", "(lies-at syrup b)", "(robot-at a)"]
    # take needs the spotted flag the move cleared.
    assert sim.step(steps[3].state, task.action_index["(take pill a)"]).observation == FAILED


def test_rewards_are_minus_action_costs_failed_or_not(ward):
    sim, task = Simulator(ward), ward.task
    state = ward.initial_state(0)
    assert task.has_costs
    assert [task.actions[task.action_index[n]].cost for n in ("(move home b)", "(move home a)", "(look b)")] \
        == [5, 1, 1]
    assert sim.step(state, task.action_index["(move home b)"]).reward == -5.0
    assert sim.step(state, task.action_index["(move home a)"]).reward == -1.0
    failed = sim.step(state, task.action_index["(move a b)"])  # the robot is not at a
    assert failed.observation == FAILED and failed.state == state and failed.reward == -1.0
    failed = sim.step(state, task.action_index["(move b home)"])
    assert failed.observation == FAILED and failed.reward == -5.0
    plan = [task.action_index[n] for n in ("(move home a)", "(move a b)", "(move b home)")]
    assert sim.plan_cost(plan) == 7


@needs_fd
@pytest.mark.parametrize("config", ["optimal", "satisficing"])
def test_fast_downward_plans_are_cheapest_under_the_costs(ward, config):
    """Pill at b: home-a-b (2), look, take = cost 4 in 4 steps; the corridor home-b is one step
    shorter (3 steps) but costs 7. Pill at a: home-a, look, take = 3."""
    fd = FastDownward(ward, config)
    sim = fd.sim
    try:
        if config == "optimal":
            assert "hmax" in fd.chosen_config and "conditional effects" in fd.chosen_config
        for w in range(ward.n_worlds):
            state = ward.initial_state(w)
            pill_at_b = "(lies-at pill b)" in ward.world_facts(w)
            for result in (fd.plan(state), fd.plan_driver(state)):
                assert result.status is PlanStatus.PLAN, result.detail
                final, ok = sim.run_plan(state, list(result.plan))
                assert ok and sim.is_goal(final)
                assert result.cost == sim.plan_cost(result.plan)
                if config == "optimal":
                    assert result.cost == (4 if pill_at_b else 3)
                    assert len(result.plan) == (4 if pill_at_b else 3)
        # Suffixes in the cache carry their own costs: after (move home a) the rest costs 3.
        w = world_of(ward, {"(lies-at pill b)", "(lies-at syrup b)"})
        first = fd.plan(ward.initial_state(w))
        after = sim.step(ward.initial_state(w), first.plan[0]).state
        assert fd.plan(after).cached and fd.plan(after).cost == first.cost - sim.cost(first.plan[0])
    finally:
        fd.close()


# ---- lamps: disjunctive and existential preconditions, axioms, a negative goal --------------

def test_derived_atoms_in_every_initial_state(lamps):
    task = lamps.task
    assert task.axiom_strata and task.derived_mask
    for w in range(lamps.n_worlds):
        basic = [a for a in task.atoms_of(lamps.initial_state(w)) if not a.startswith("(new-axiom")]
        assert basic == sorted([*lamps.world_facts(w), "(dark)", "(mains)"])


def test_disjunctive_existential_and_negated_existential_preconditions(lamps):
    sim, task = Simulator(lamps), lamps.task
    broken1 = world_of(lamps, {"(broken l1)"})
    s0 = lamps.initial_state(broken1)
    on1 = task.action_index["(switch-on l1)"]
    assert task.actions[on1].alternatives  # mains or battery: Fast Downward's two operators are one action
    # look needs some lamp on (existential): it fails at first.
    assert sim.step(s0, task.action_index["(look)"]).observation == FAILED
    # With the mains cut the battery variant holds; with neither, switch-on fails.
    cut = run(sim, s0, ["(cut)"])[-1].state
    assert set(task.atoms_of(cut)) >= {"(battery)"} and "(mains)" not in task.atoms_of(cut)
    assert sim.is_applicable(cut, on1) and on1 in sim.applicable_actions(cut)
    neither = task.derive(task.state_of(["(broken l1)"]))
    assert not sim.is_applicable(neither, on1) and on1 not in sim.applicable_actions(neither)
    assert sim.step(neither, on1) == (neither, FAILED, -1.0)
    # Switching on the broken lamp raises the alarm (conditional effect); reset needs no broken
    # lamp on (a negated existential): not before l1 is off again.
    steps = run(sim, s0, ["(switch-on l1)"])
    assert {"(alarm)", "(dark)", "(on l1)"} <= set(task.atoms_of(steps[0].state))
    reset = task.action_index["(reset)"]
    assert sim.step(steps[0].state, reset).observation == FAILED
    steps = run(sim, steps[0].state, ["(switch-off l1)", "(reset)"])
    assert "(alarm)" not in task.atoms_of(steps[-1].state)


def test_derived_atoms_follow_every_step_and_a_negative_goal(lamps):
    sim, task = Simulator(lamps), lamps.task
    broken1 = world_of(lamps, {"(broken l1)"})
    s0 = lamps.initial_state(broken1)
    # l2 works in this world: on -> lit, not dark, no alarm: the goal.
    on2 = run(sim, s0, ["(switch-on l2)"])[0].state
    assert "(lit)" in task.atoms_of(on2) and "(dark)" not in task.atoms_of(on2) and sim.is_goal(on2)
    # l1 first: alarm; then l2: lit but the alarm is up, so not the goal (not (alarm)).
    steps = run(sim, s0, ["(switch-on l1)", "(switch-on l2)"])
    assert "(lit)" in task.atoms_of(steps[1].state) and not sim.is_goal(steps[1].state)
    # look reveals the derived (dark): {} here, {(dark)} where only the broken lamp is on.
    assert sim.describe_observation(run(sim, steps[1].state, ["(look)"])[0].observation) == "{}"
    assert sim.describe_observation(run(sim, steps[0].state, ["(look)"])[0].observation) == "{(dark)}"
    # and back: l2 off again makes it dark.
    off = run(sim, steps[1].state, ["(switch-off l2)"])[0].state
    assert "(dark)" in task.atoms_of(off) and "(lit)" not in task.atoms_of(off)


@needs_fd
@pytest.mark.parametrize("config", ["optimal", "satisficing"])
def test_fast_downward_plans_with_axioms(lamps, config):
    """After (switch-on l1) with l1 broken: switch-off l1, reset, switch-on l2 is a cheapest plan
    (3); from the start, one switch-on of the working lamp (1)."""
    sim, task = Simulator(lamps), lamps.task
    fd = FastDownward(lamps, config)
    try:
        if config == "optimal":
            assert "blind" in fd.chosen_config and "axioms" in fd.chosen_config
        broken1 = world_of(lamps, {"(broken l1)"})
        alarmed = sim.step(lamps.initial_state(broken1), task.action_index["(switch-on l1)"]).state
        for state, cost in [(lamps.initial_state(w), 1) for w in range(lamps.n_worlds)] + [(alarmed, 3)]:
            fast, driver = fd.plan_fast(state), fd.plan_driver(state)
            for result in (fast, driver):
                assert result.status is PlanStatus.PLAN, result.detail
                final, ok = sim.run_plan(state, list(result.plan))
                assert ok and sim.is_goal(final)
                if config == "optimal":
                    assert result.cost == cost
    finally:
        fd.close()


def test_the_determinized_problem_leaves_derived_atoms_to_the_domain(lamps):
    text = pddl_problem_text(lamps, lamps.initial_state(0))
    init = text[text.index("(:init"):text.index("(:goal")]
    assert "(dark)" not in init and "(mains)" in init and "(broken l1)" in init
    assert "(not (alarm))" in text  # the goal as written


# ---- the simulator against unified-planning's, in every world of ward -----------------------

def up_side(problem, state: int, folder: Path):
    up_io = pytest.importorskip("unified_planning.io")
    from unified_planning.shortcuts import SequentialSimulator, get_environment
    get_environment().credits_stream = None
    path = folder / "problem.pddl"
    path.write_text(pddl_problem_text(problem, state))
    up = up_io.PDDLReader().parse_problem(str(problem.files.domain), str(path))
    em = up.environment.expression_manager
    atoms = []
    for i, atom in enumerate(problem.task.atoms):
        pred, *args = atom.strip("()").split()
        fluent = up.fluent(pred)
        atoms.append((i, fluent(*[up.object(x) for x in args]) if args else em.FluentExp(fluent)))
    return up, SequentialSimulator(problem=up), atoms


def up_name(action, params) -> str:
    return "(" + " ".join([action.name, *(str(p) for p in params)]) + ")"


@pytest.mark.parametrize("seed", [0, 1])
def test_simulator_agrees_with_unified_planning_on_random_walks_in_every_world(ward, tmp_path, seed):
    sim, task = Simulator(ward), ward.task
    rng = np.random.default_rng(seed)
    compared = 0
    for w in range(ward.n_worlds):
        state = ward.initial_state(w)
        folder = tmp_path / f"w{w}"
        folder.mkdir()
        up, up_sim, atoms = up_side(ward, state, folder)
        up_state = up_sim.get_initial_state()
        for _ in range(40):
            ours_true = {task.atoms[i] for i, _e in atoms if state >> i & 1}
            theirs_true = {task.atoms[i] for i, exp in atoms if up_state.get_value(exp).bool_constant_value()}
            assert ours_true == theirs_true
            theirs = {up_name(a, p): (a, p) for a, p in up_sim.get_applicable_actions(up_state)}
            ours = {task.actions[a].name for a in sim.applicable_actions(state)}
            assert ours == set(theirs)
            assert sim.is_goal(state) == up_sim.is_goal(up_state)
            name = sorted(ours)[int(rng.integers(len(ours)))]
            state = sim.step(state, task.action_index[name]).state
            up_state = up_sim.apply(up_state, *theirs[name])
            compared += 1
    assert compared == 40 * ward.n_worlds


def test_fast_paths_agree_with_step_on_conditional_effects_and_axioms(ward, lamps):
    """step_all and step_slices give what step gives, particle by particle, for every action in
    every reachable state (both domains are small enough to enumerate)."""
    for problem in (ward, lamps):
        sim = Simulator(problem)
        seen, frontier = set(), [problem.initial_state(w) for w in range(problem.n_worlds)]
        while frontier:
            state = frontier.pop()
            if state in seen:
                continue
            seen.add(state)
            frontier.extend(sim.step(state, a).state for a in sim.applicable_actions(state))
        states = sorted(seen)
        columns = sim.slices(states)
        everyone = (1 << len(states)) - 1
        for action in range(len(problem.task.actions)):
            expected = [sim.step(s, action) for s in states]
            nxt, obs = sim.step_all(states, action)
            assert nxt == [e.state for e in expected] and obs == [e.observation for e in expected]
            sliced, groups = sim.step_slices(columns, everyone, action)
            assert sim.unslice(sliced, len(states)) == nxt
            for p, e in enumerate(expected):
                assert [o for o, mask in groups.items() if mask >> p & 1] == [e.observation]
            assert [sim.is_applicable(s, action) for s in states] == [e.observation != FAILED for e in expected]
            assert [action in sim.applicable_actions(s) for s in states] == [e.observation != FAILED
                                                                           for e in expected]
        assert len(states) > 10


def test_a_goal_unreachable_in_a_world_is_refused_with_conditional_effects(tmp_path):
    """The relaxed check counts a conditional effect only where its condition can hold: with the
    syrup never at a place the robot can look at, (carrying syrup) is unreachable there."""
    from portal_service.errors import ProblemError
    problem = WARD_PROBLEM.replace("(carrying pill)", "(carrying syrup)").replace(
        "(link home b) (link b home)", "").replace("(link a b) (link b a)", "")
    folder = write_problem(tmp_path / "w", WARD_DOMAIN, problem, WARD_UNCERTAINTY)
    with pytest.raises(ProblemError, match="unreachable in world"):
        load_problem(folder)


def test_every_world_of_the_filter_starts_with_its_derived_atoms(lamps):
    """iter_worlds (the exact filter's source) derives as initial_state does: dark everywhere."""
    for w, _p, state in lamps.iter_worlds():
        assert state == lamps.initial_state(w) and "(dark)" in lamps.task.atoms_of(state)
    wf = WorldBelief(lamps, ObservationModel(Simulator(lamps)))
    assert all("(dark)" in lamps.task.atoms_of(s) for s in wf.states)


# ---- the solvers count costs, not steps -------------------------------------------------------

@needs_fd
def test_solvers_value_the_expensive_corridor_by_its_cost(ward, tmp_path):
    """From home, (move home b) costs 5 and whatever follows costs at least 2 (look, take): its
    value is at most -7, where with one step per action it would be -3 or -4. (move home a)
    costs 1 and then 2 or 3 (the pill at a, or a-b first): -3 to -4. Without the home-a link
    every way goes through the corridor, so POrTAL's root value is at most -7 too."""
    from portal_service.solvers.base import Budget, Context
    from portal_service.solvers.hindsight import Hindsight, HindsightSettings
    from portal_service.solvers.pomcp import POMCP, POMCPSettings
    from portal_service.solvers.portal import Portal, PortalSettings

    sim, task = Simulator(ward), ward.task
    home_a, home_b = task.action_index["(move home a)"], task.action_index["(move home b)"]
    planner = FastDownward(ward, "optimal")
    try:
        hindsight = Hindsight(HindsightSettings(samples=8), Context(ward, sim, planner, np.random.default_rng(0)),
                              Budget(iterations=1))
        choice, info = hindsight.act()
        assert choice == home_a
        assert -4.0 <= info["q"][home_a] <= -3.0 and info["q"].get(home_b, -7.0) <= -7.0
    finally:
        planner.close()

    pomcp = POMCP(POMCPSettings(shaping=False), Context(ward, sim, None, np.random.default_rng(0)),
                  Budget(iterations=1))
    state = ward.initial_state(0)
    step = sim.step(state, home_b)
    assert pomcp.reward(state, home_b, step.state, step.observation, 0, 0)[0] == -5.0

    corridor_only = load_problem(write_problem(tmp_path / "corridor", WARD_DOMAIN,
                                               WARD_PROBLEM.replace("(link home a) (link a home) ", ""),
                                               WARD_UNCERTAINTY))
    sim = Simulator(corridor_only)
    planner = FastDownward(corridor_only)
    try:
        portal = Portal(PortalSettings(), Context(corridor_only, sim, planner, np.random.default_rng(0)),
                        Budget(iterations=40))
        choice, _info = portal.act()
        assert corridor_only.task.actions[choice].name == "(move home b)"
        # pill at b: 5 + look + take = 7; at a: 5 + 1 + look + take = 8
        assert -8.0 - 1e-9 <= portal.root.children[choice].value <= -7.0 + 1e-9
    finally:
        planner.close()


@needs_fd
def test_a_disjunctive_and_existential_goal(tmp_path):
    """Goal: no alarm, and some lamp lit or a look done (Fast Downward makes the disjunction an
    axiom). With l1 broken: (switch-on l2) reaches it; (switch-on l1), look raises the alarm
    first, so only after switch-off l1 and reset."""
    goal = "(:goal (and (not (alarm)) (or (exists (?l - lamp) (and (on ?l) (not (broken ?l)))) (looked))))"
    problem = load_problem(write_problem(tmp_path / "or-goal", LAMPS_DOMAIN,
                                         LAMPS_PROBLEM.replace("(:goal (and (lit) (not (alarm))))", goal),
                                         LAMPS_UNCERTAINTY))
    sim = Simulator(problem)
    s0 = problem.initial_state(world_of(problem, {"(broken l1)"}))
    assert not sim.is_goal(s0)
    assert sim.is_goal(run(sim, s0, ["(switch-on l2)"])[-1].state)
    steps = run(sim, s0, ["(switch-on l1)", "(look)", "(switch-off l1)", "(reset)"])
    assert [sim.is_goal(s.state) for s in steps] == [False, False, False, True]
    fd = FastDownward(problem, "optimal")
    try:
        for w in range(problem.n_worlds):
            state = problem.initial_state(w)
            for result in (fd.plan_fast(state), fd.plan_driver(state)):
                assert result.status is PlanStatus.PLAN and result.cost == 1, result.detail
                final, ok = sim.run_plan(state, list(result.plan))
                assert ok and sim.is_goal(final)
        # from the alarm with the look done: switch-off l1, reset (2)
        result = fd.plan(steps[1].state)
        assert result.cost == 2 and sim.is_goal(sim.run_plan(steps[1].state, list(result.plan))[0])
    finally:
        fd.close()
