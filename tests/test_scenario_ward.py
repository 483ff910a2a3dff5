"""The ward: a built-in written as a PDDL user writes a domain (sensing by conditional effects
under forall, a quantified effect, action costs), generated like the others and run by every
solver with real Fast Downward."""

from __future__ import annotations

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.model.simulator import Simulator
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget


@pytest.fixture(scope="module")
def ward(load_scenario):
    return load_scenario("ward", 2, "low", 0)


def test_the_domain_uses_conditional_and_quantified_effects_and_costs(ward):
    task = ward.task
    assert task.has_costs
    actions = {a.name: a for a in task.actions}
    spotted, met = (1 << task.atom_index["(spotted insulin)"]), (1 << task.atom_index["(met ada)"])
    # (forall (?m) (when (lies-at ?m ?p) (spotted ?m))): grounded where the condition can hold,
    # so a look at a candidate place has one conditional effect, a look elsewhere none.
    candidates = {f: e.name for e in ward.uncertainty.entities for c in e.candidates for f in c.facts}
    for action in task.actions:
        if action.schema != "look":
            continue
        place = action.args[0]
        expected = {(1 << task.atom_index[f], spotted if name == "insulin" else met)
                    for f, name in candidates.items() if f.endswith(f" {place})")}
        assert {(e.cond, e.add) for e in action.effects} == expected, action.name
        assert action.add == 1 << task.atom_index["(looked)"]
    # Every move forgets what was seen: a quantified delete over all medicines and patients.
    for name in ("(walk h0 h1)", "(pass-door h2 room2)"):
        assert actions[name].delete & spotted and actions[name].delete & met
    assert actions["(walk h0 h1)"].cost == 1 and actions["(pass-door h2 room2)"].cost == 3
    sim = Simulator(ward)
    door = task.action_index["(pass-door h0 pharmacy)"]
    assert sim.step(ward.initial_state(0), door).reward == -3


def test_look_sees_what_is_here_and_nothing_else(ward):
    sim = Simulator(ward)
    task = ward.task
    for world, _p, state in ward.iter_worlds():
        bed = next(f.split()[-1].rstrip(")") for f in ward.world_facts(world) if f.startswith("(waits-at"))
        for place in ("bed2a", "bed2b"):
            # Put the robot there directly: the observation depends only on what is at the place.
            here = (state & ~(1 << task.atom_index["(robot-at h0)"])) | (1 << task.atom_index[f"(robot-at {place})"])
            step = sim.step(here, task.action_index[f"(look {place})"])
            seen = sim.describe_observation(step.observation)
            assert ("(waits-at ada" in seen) == (place == bed), (world, place, seen)
            assert step.state >> task.atom_index["(met ada)"] & 1 == (place == bed)


@pytest.mark.parametrize("locations, variance", [(2, "low"), (6, "medium"), (10, "high")])
def test_generator_makes_the_papers_variants(locations, variance):
    problem = scenarios.load("ward", locations, variance, 3)
    assert problem.n_worlds == locations ** 2
    expected = scenarios.location_probabilities(locations, variance)
    for probs in problem.candidate_probs:
        assert np.allclose(probs, expected)
    places = [f.split()[-1].rstrip(")") for e in problem.uncertainty.entities for c in e.candidates for f in c.facts]
    assert len(set(places)) == 2 * locations  # the two pools are disjoint


def test_portal_check_of_the_ward(portal_cli):
    proc = portal_cli("check", "ward", "--locations", "3", "--strict")
    assert proc.returncode == 0, proc.stderr
    assert "possible worlds 9" in proc.stdout and "modelling warnings 0" in proc.stdout


SOLVERS = [
    ("portal", 25, None),
    ("ffreplan", 1, None),
    ("hindsight", 1, {"samples": 4}),
    ("pomcp", 50, {"rollout": "plan"}),
]


@pytest.mark.parametrize("algo, iterations, settings", SOLVERS,
                         ids=[f"{a}-{i}{'-' + str(s) if s else ''}" for a, i, s in SOLVERS])
def test_every_solver_reaches_the_goal_in_every_world(ward, algo, iterations, settings):
    sim = Simulator(ward)
    for world in range(ward.n_worlds):
        result = run_episode(ward, algo, Budget(iterations=iterations), 0, world=world, max_steps=150,
                             settings=settings)
        assert result.reached_goal, (algo, world, result.actions)
        # The insulin is picked up before Ada is treated, and a door is passed on the way.
        assert any(a.startswith("(pick-up") for a in result.actions)
        assert any(a.startswith("(pass-door") for a in result.actions)
        costs = [sim.cost(ward.task.action_index[a]) for a in result.actions]
        assert sum(costs) > len(costs)  # doors cost more than a step


def test_pomcp_with_random_rollouts_runs_on_the_ward(ward):
    """The paper's POMCP (random rollouts, shaping from [shaping]): as on office and elevator it
    does not reach the goal at small budgets (random walks rarely carry the insulin to Ada, and
    doors make them costly), so this checks that it plans every step with its whole budget."""
    result = run_episode(ward, "pomcp", Budget(iterations=50), 0, world=3, max_steps=15)
    assert len(result.actions) == 15 or result.reached_goal
    first, *rest = result.trace
    assert first.info["iterations"] == 5 * 50 and all(t.info["iterations"] == 50 for t in rest)
    assert all(name in ward.task.action_index for name in result.actions)
