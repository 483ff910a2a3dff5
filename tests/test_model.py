"""The model layer against values worked out by hand: grounding counts, the exact world filter,
seeded particle sampling, and export -> check round trip."""

from __future__ import annotations

from collections import Counter, deque

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.model.belief import ParticleBelief, WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.grounding import parse_atom
from portal_service.model.simulator import FAILED, Simulator

# ---- grounding the teaser, counted from its map ----------------------------------------------

TEASER_CELLS = ["start", "hall", "kitchen", *(f"corridor{i}" for i in range(1, 9)), "office", "ktable", "desk"]
# The map is a path start-hall-kitchen-corridor1-..-corridor8-office with two spurs:
# kitchen-ktable and office-desk.
TEASER_EDGES = [("start", "hall"), ("hall", "kitchen"), ("kitchen", "corridor1"),
                *((f"corridor{i}", f"corridor{i + 1}") for i in range(1, 8)),
                ("corridor8", "office"), ("kitchen", "ktable"), ("office", "desk")]


def test_teaser_grounding_counts_by_hand(load_scenario):
    problem = load_scenario("teaser")
    task = problem.task
    assert len(TEASER_CELLS) == 14 and len(TEASER_EDGES) == 13
    assert task.objects == {**{c: "cell" for c in TEASER_CELLS}, "cup": "item"}  # 15 objects
    by_schema = Counter(a.schema for a in task.actions)
    # move: both directions of every edge; sense: every cell; grab and put: the cup in every cell
    # (put can leave it anywhere); put-in: needs a container, and there is none.
    assert by_schema == {"move": 2 * 13, "sense": 14, "grab": 14, "put": 14}
    assert len(task.actions) == 68
    moves = {a.args for a in task.actions if a.schema == "move"}
    assert moves == {e for a, b in TEASER_EDGES for e in ((a, b), (b, a))}
    # Fluent: robot-at and at-cup per cell, holding cup, hand-empty, sensed-here.
    assert task.n_atoms == 14 + 14 + 3 == 31
    assert task.static_facts == {f"(connected {a} {b})" for a, b in moves}
    assert task.atoms_of(task.known_init) == ["(hand-empty)", "(robot-at start)"]
    assert task.atoms_of(task.goal_pos) == ["(at cup kitchen)"] and task.goal_neg == 0
    assert problem.n_worlds == 2 and problem.radix == (2,)
    assert problem.world_probability(0) == pytest.approx(0.2) and problem.world_probability(1) == pytest.approx(0.8)
    # (sense c) reveals (at x c) for the only item x = cup; other actions reveal nothing.
    for action in task.actions:
        revealed = task.atoms_of(problem.observation_masks[action.index])
        assert revealed == ([f"(at cup {action.args[0]})"] if action.schema == "sense" else [])


# ---- the exact world filter -------------------------------------------------------------------

def items_at(problem, world: int, cell: str) -> frozenset[str]:
    return frozenset(parse_atom(f)[1][0] for f in problem.world_facts(world) if parse_atom(f)[1][1:] == (cell,))


def path_to(problem, sim: Simulator, state: int, cell: str) -> list[int]:
    """Shortest list of move actions from the robot's cell in ``state`` to ``cell`` (BFS)."""
    task = problem.task
    start = next(parse_atom(a)[1][0] for a in task.atoms_of(state) if a.startswith("(robot-at "))
    moves = {}
    for a in task.actions:
        if a.schema == "move":
            moves.setdefault(a.args[0], []).append(a)
    came = {start: None}
    queue = deque([start])
    while queue:
        here = queue.popleft()
        for a in moves.get(here, ()):
            if a.args[1] not in came:
                came[a.args[1]] = (here, a.index)
                queue.append(a.args[1])
    assert cell in came, f"{cell} unreachable"
    plan = []
    while came[cell] is not None:
        cell, action = came[cell]
        plan.append(action)
    return plan[::-1]


def act(problem, sim, wf: WorldBelief, state: int, action: int) -> int:
    step = sim.step(state, action)
    assert step.observation != FAILED
    wf.update(action, step.observation)
    return step.state


@pytest.mark.parametrize("seed, true_world", [(0, 0), (0, 37), (1, 63), (2, 21)])
def test_world_filter_keeps_exactly_the_worlds_consistent_with_a_sense(load_scenario, seed, true_world):
    problem = load_scenario("office", 4, "high", seed)
    sim = Simulator(problem)
    wf = WorldBelief(problem, ObservationModel(sim))
    assert wf.exact and list(wf.worlds) == list(range(problem.n_worlds))
    cells = sorted({parse_atom(f)[1][1] for e in problem.uncertainty.entities for c in e.candidates for f in c.facts})
    state = problem.initial_state(true_world)
    consistent = set(range(problem.n_worlds))
    for cell in cells[:3]:
        for move in path_to(problem, sim, state, cell):
            state = act(problem, sim, wf, state, move)
        assert set(wf.worlds.tolist()) == consistent  # moving reveals nothing
        state = act(problem, sim, wf, state, problem.task.action_index[f"(sense {cell})"])
        seen = items_at(problem, true_world, cell)
        consistent = {w for w in consistent if items_at(problem, w, cell) == seen}
        assert set(wf.worlds.tolist()) == consistent
        assert true_world in consistent
        prior = np.array([problem.world_probability(int(w)) for w in wf.worlds])
        assert wf.posterior() == pytest.approx(prior / prior.sum())
        # Every kept world has moved along with the real one: same robot cell, same sensed flag.
        for s in wf.states:
            assert s & ~problem.uncertain_mask == state & ~problem.uncertain_mask
    assert len(consistent) < problem.n_worlds  # three senses taught us something


def test_world_filter_in_the_teaser(load_scenario):
    """Sensing ktable and seeing no cup leaves world 1 (cup on the desk). A failed grab there is
    consistent with it; a 'failed' move, which succeeds in every world, is consistent with none."""
    problem = load_scenario("teaser")
    sim = Simulator(problem)
    wf = WorldBelief(problem, ObservationModel(sim))
    state = problem.initial_state(1)
    index = problem.task.action_index
    for name in ("(move start hall)", "(move hall kitchen)", "(move kitchen ktable)"):
        state = act(problem, sim, wf, state, index[name])
    assert wf.worlds.tolist() == [0, 1]
    assert wf.most_likely()[0] == 1  # 0.8 > 0.2
    state = act(problem, sim, wf, state, index["(sense ktable)"])
    assert wf.worlds.tolist() == [1]
    assert wf.most_likely() == (1, state)
    assert wf.distribution() == {state: pytest.approx(1.0)}
    wf.update(index["(grab cup ktable)"], FAILED)
    assert wf.worlds.tolist() == [1]
    # A "failed" move, which succeeds in every world, is explained by none: the belief recovers
    # (keeps the world that disagrees least, the move read as having had no effect) and says so.
    surprise = wf.update(index["(move ktable kitchen)"], FAILED)
    assert surprise is not None and surprise.disagreement == 1 and surprise.kept == 1
    assert wf.worlds.tolist() == [1] and wf.states == [state] and wf.surprises == 1


# ---- particles ------------------------------------------------------------------------------

def test_particle_sampling_is_seeded_and_follows_the_counts():
    belief = ParticleBelief()
    for state, n in ((0b001, 1), (0b010, 3), (0b100, 6)):
        belief.add(state, n)
    assert len(belief) == 10 and belief.distinct() == 3
    draws = [belief.sample(np.random.default_rng(4)) for _ in range(5)]
    assert len(set(draws)) == 1  # one seed, one draw
    rng_a, rng_b = np.random.default_rng(2024), np.random.default_rng(2024)
    a = [belief.sample(rng_a) for _ in range(3000)]
    b = [belief.sample(rng_b) for _ in range(3000)]
    assert a == b
    assert a != [belief.sample(np.random.default_rng(7)) for _ in range(3000)]
    freq = Counter(a)
    assert set(freq) == {0b001, 0b010, 0b100}
    for state, share in ((0b001, 0.1), (0b010, 0.3), (0b100, 0.6)):
        assert freq[state] / 3000 == pytest.approx(share, abs=0.03)
    states, probs = belief.probabilities()
    assert states == [0b001, 0b010, 0b100] and probs.tolist() == pytest.approx([0.1, 0.3, 0.6])


def test_world_filter_sample_is_seeded(load_scenario):
    problem = load_scenario("office", 4, "low", 0)
    wf = WorldBelief(problem, ObservationModel(Simulator(problem)))
    a = wf.sample(200, np.random.default_rng(11))
    b = wf.sample(200, np.random.default_rng(11))
    assert len(a) == 200 and list(a.items()) == list(b.items())
    assert set(a.counts) <= set(wf.states)


@pytest.mark.parametrize("n", [1, 7, 1000])
def test_a_proportional_root_holds_the_belief_to_within_one_particle(load_scenario, n):
    problem = load_scenario("office", 2, "high", 1)
    wf = WorldBelief(problem, ObservationModel(Simulator(problem)))
    belief = wf.allocate(n)
    assert belief.total == n and all(isinstance(c, int) and c > 0 for _s, c in belief.items())
    distribution = wf.distribution()
    assert set(belief.counts) <= set(distribution)
    for state, p in distribution.items():
        assert abs(belief.counts.get(state, 0) - n * p) < 1.0
    assert list(wf.allocate(n).items()) == list(belief.items())  # no draw: the same every time


# ---- export -> check -------------------------------------------------------------------------

@pytest.mark.parametrize("args, worlds", [([], 64), (["--locations", "3", "--variance", "medium", "--seed", "2"], 27)])
def test_exported_office_is_accepted_by_check(portal_cli, tmp_path, args, worlds):
    out = tmp_path / "office"
    exported = portal_cli("export", "office", *args, "--out", str(out))
    assert exported.returncode == 0, exported.stderr
    assert sorted(p.name for p in out.iterdir()) == ["domain.pddl", "problem.pddl", "scenario.toml",
                                                      "uncertainty.toml"]
    locations = int(args[1]) if args else 4
    variance = args[3] if args else "low"
    seed = int(args[5]) if args else 0
    assert (out / "uncertainty.toml").read_text() == scenarios.generate_uncertainty("office", locations, variance, seed)
    checked = portal_cli("check", str(out), "--worlds")
    assert checked.returncode == 0, checked.stderr
    assert f"possible worlds {worlds}" in checked.stdout
    builtin = portal_cli("check", "office", *args, "--worlds")
    # Same problem, same summary and worlds; only the label line differs.
    assert checked.stdout.splitlines()[1:] == builtin.stdout.splitlines()[1:]


@pytest.mark.parametrize("name", ["office", "elevator", "teaser"])
def test_strips_domains_keep_the_four_mask_path(load_scenario, name):
    """No action of a STRIPS domain goes the general path (conditional effects, alternative
    preconditions, derived atoms), and every cost is 1, as every reward is -1."""
    problem = load_scenario(name)
    sim = Simulator(problem)
    assert all(a.plain and a.cost == 1 for a in problem.task.actions)
    assert not problem.task.axiom_strata and not problem.task.has_costs
    assert sim.general_actions == ()
    state = problem.initial_state(0)
    assert {sim.step(state, a.index).reward for a in problem.task.actions} == {-1.0}
