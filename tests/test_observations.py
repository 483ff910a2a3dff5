"""The observation rule, property-based on the office scenario.

A ``(sense c)`` with the robot at ``c`` reveals the items at ``c``; so two worlds give the same
observation exactly when they agree on which uncertain items are at ``c``. An inapplicable action
fails: observation FAILED, state unchanged. Every step costs -1.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from portal_service.model.grounding import parse_atom
from portal_service.model.simulator import FAILED, STEP_REWARD, Simulator

SEEDS = (0, 1, 2, 3)
HYPOTHESIS = settings(max_examples=150, deadline=None)


@pytest.fixture(scope="module")
def office(load_scenario):
    """seed -> (problem, simulator), office with 4 uniformly likely candidate cells per entity."""
    out = {}
    for seed in SEEDS:
        problem = load_scenario("office", 4, "high", seed)
        out[seed] = (problem, Simulator(problem))
    return out


def cells(problem) -> list[str]:
    return sorted(o for o, t in problem.task.objects.items() if t == "cell")


def candidate_cells(problem) -> list[str]:
    return sorted({parse_atom(f)[1][1] for e in problem.uncertainty.entities for c in e.candidates
                   for f in c.facts})


def uncertain_items_at(problem, world: int, cell: str) -> frozenset[str]:
    """From the uncertainty file alone: which entities' chosen candidate puts them at ``cell``."""
    out = set()
    for fact in problem.world_facts(world):
        pred, args = parse_atom(fact)
        if pred == "at" and args[1] == cell:
            out.add(args[0])
    return frozenset(out)


def robot_at(problem, state: int, cell: str) -> int:
    """``state`` with its robot-at atom replaced by ``(robot-at cell)``."""
    task = problem.task
    robot = [i for i, a in enumerate(task.atoms) if a.startswith("(robot-at ")]
    assert sum(state >> i & 1 for i in robot) == 1
    for i in robot:
        state &= ~(1 << i)
    return state | 1 << task.atom_index[f"(robot-at {cell})"]


@st.composite
def two_worlds_and_a_cell(draw, office):
    seed = draw(st.sampled_from(SEEDS))
    problem, sim = office[seed]
    w1 = draw(st.integers(0, problem.n_worlds - 1))
    # Half the time the second world differs from the first in one entity only: the close calls.
    if draw(st.booleans()):
        choice = list(problem.world_choice(w1))
        entity = draw(st.integers(0, len(choice) - 1))
        choice[entity] = draw(st.integers(0, problem.radix[entity] - 1))
        w2 = problem.world_index(choice)
    else:
        w2 = draw(st.integers(0, problem.n_worlds - 1))
    # Mostly candidate cells (where worlds can differ); sometimes any cell.
    cell = draw(st.one_of(st.sampled_from(candidate_cells(problem)), st.sampled_from(cells(problem))))
    return problem, sim, w1, w2, cell


@HYPOTHESIS
@given(data=st.data())
def test_sense_observations_agree_exactly_when_worlds_agree_at_the_cell(office, data):
    problem, sim, w1, w2, cell = data.draw(two_worlds_and_a_cell(office))
    sense = problem.task.action_index[f"(sense {cell})"]
    steps = [sim.step(robot_at(problem, problem.initial_state(w), cell), sense) for w in (w1, w2)]
    for step in steps:
        assert step.observation != FAILED
        assert step.reward == STEP_REWARD
    items1, items2 = uncertain_items_at(problem, w1, cell), uncertain_items_at(problem, w2, cell)
    assert (steps[0].observation == steps[1].observation) == (items1 == items2)
    # And what is revealed is exactly the items at the cell (office places no item for sure).
    assert sim.observation_facts(steps[0].observation) == sorted(f"(at {i} {cell})" for i in items1)


@HYPOTHESIS
@given(data=st.data())
def test_a_failed_action_changes_nothing_and_every_step_costs_one(office, data):
    seed = data.draw(st.sampled_from(SEEDS))
    problem, sim = office[seed]
    n_actions = len(problem.task.actions)
    state = problem.initial_state(data.draw(st.integers(0, problem.n_worlds - 1)))
    for _ in range(data.draw(st.integers(1, 25))):
        applicable = sim.applicable_actions(state)
        if applicable and data.draw(st.booleans()):
            action = data.draw(st.sampled_from(applicable))
        else:
            action = data.draw(st.integers(0, n_actions - 1))
        step = sim.step(state, action)
        assert step.reward == STEP_REWARD == -1.0
        ground = problem.task.actions[action]
        if ground.applicable(state):
            assert action in applicable
            assert step.observation != FAILED and not step.observation & FAILED
            assert step.state == ground.apply(state)
        else:
            assert action not in applicable
            assert step.observation == FAILED
            assert step.state == state
        state = step.state


def test_sensing_an_empty_cell_observes_nothing_not_failure(office):
    """The boundary case worked out by hand: a hallway cell holds no item in any world."""
    problem, sim = office[0]
    assert "h0" not in candidate_cells(problem)
    sense = problem.task.action_index["(sense h0)"]
    step = sim.step(problem.initial_state(0), sense)  # the robot starts at h0
    assert step.observation == 0
    assert sim.describe_observation(step.observation) == "{}"
    again = sim.step(step.state, sense)  # sensed-here is now true: sense is inapplicable
    assert again.observation == FAILED and again.state == step.state
