"""Imperfect sensing and imperfect actions: the observation model's figures, worked by hand on
the teaser (the cup on the kitchen table, 0.2, or on the desk, 0.8), the belief that weighs by
them, the uncertainty file that states them, and every solver reaching the goal under them."""

from __future__ import annotations

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.errors import ProblemError
from portal_service.model.belief import EXACT_WORLD_LIMIT, WorldBelief
from portal_service.model.observation import FAILED, ObservationModel
from portal_service.model.simulator import Simulator
from portal_service.runner import run_episode
from portal_service.scenarios import Noise
from portal_service.scenarios.reference import ProblemRef
from portal_service.solvers.base import Budget

from conftest import write_problem

TEASER_WALK = ("(move start hall)", "(move hall kitchen)", "(move kitchen ktable)")


def teaser(miss=0.0, false_alarm=0.0, fail=0.0):
    return ProblemRef.builtin("teaser", noise=Noise(miss, false_alarm, fail)).load()


def at_ktable(problem, world_cup_at: str) -> int:
    """The state at the kitchen table (after the walk) of the world with the cup at ``world_cup_at``."""
    sim = Simulator(problem)
    world = next(w for w, _p, s in problem.iter_worlds() if f"(at cup {world_cup_at})" in problem.task.atoms_of(s))
    state = problem.initial_state(world)
    for name in TEASER_WALK:
        state = sim.step(state, problem.task.action_index[name]).state
    return state


def test_a_sense_reports_by_the_figures_worked_by_hand():
    problem = teaser(miss=0.1, false_alarm=0.05)
    model = ObservationModel(Simulator(problem), problem.noise)
    sense = problem.task.action_index["(sense ktable)"]
    seen = model.sim.encode_observation(False, ["(at cup ktable)"])
    nothing = model.sim.encode_observation(False, [])
    there, away = at_ktable(problem, "ktable"), at_ktable(problem, "desk")
    assert model.outcome(there, sense, seen)[1] == pytest.approx(0.9)  # 1 - miss
    assert model.outcome(there, sense, nothing)[1] == pytest.approx(0.1)  # miss
    assert model.outcome(away, sense, seen)[1] == pytest.approx(0.05)  # false alarm
    assert model.outcome(away, sense, nothing)[1] == pytest.approx(0.95)
    # An atom the sense cannot reveal is no observation of it; "failed" only if it slips (it cannot).
    assert model.outcome(away, sense, model.sim.encode_observation(False, ["(at cup desk)"]))[1] == 0.0
    assert model.outcome(there, sense, FAILED)[1] == 0.0
    for state in (there, away):
        outcomes = model.outcomes(state, sense)
        assert sum(p for _s, _o, p in outcomes) == pytest.approx(1.0)
        assert {o for _s, o, _p in outcomes} == {seen, nothing}


def test_the_drawn_outcomes_follow_their_probabilities():
    problem = teaser(miss=0.3, fail=0.2)
    model = ObservationModel(Simulator(problem), problem.noise)
    grab = problem.task.action_index["(grab cup ktable)"]
    sense = problem.task.action_index["(sense ktable)"]
    there = at_ktable(problem, "ktable")
    sensed = model.sim.step(there, sense).state
    rng = np.random.default_rng(7)
    slipped = sum(model.step(sensed, grab, rng).observation == FAILED for _ in range(4000))
    assert slipped / 4000 == pytest.approx(0.2, abs=0.02)
    step = model.step(sensed, grab, np.random.default_rng(1))
    failed = step.observation == FAILED
    assert (step.state == sensed) == failed  # a slip has no effect; a grasp that holds, its effect
    missed = sum(model.step(there, sense, rng).observation == model.sim.encode_observation(False, [])
                 for _ in range(4000))
    assert missed / 4000 == pytest.approx(0.3, abs=0.025)


def test_without_noise_the_model_draws_nothing_and_is_the_simulator():
    problem = teaser()
    assert problem.noise is None
    sim = Simulator(problem)
    model = ObservationModel(sim, problem.noise)
    assert model.deterministic
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    state = problem.initial_state(0)
    for a in range(len(problem.task.actions)):
        assert model.step(state, a, rng) == sim.step(state, a)
    assert rng.bit_generator.state == before  # not one draw


def test_the_belief_weighs_by_bayes_worked_by_hand():
    """Prior 0.2 (kitchen table) / 0.8 (desk); at the kitchen table a sense sees nothing. With a
    10% miss the kitchen table keeps 0.2 * 0.1 / (0.02 + 0.8), not 0."""
    problem = teaser(miss=0.1)
    sim = Simulator(problem)
    belief = WorldBelief(problem, ObservationModel(sim, problem.noise))
    index = problem.task.action_index
    state = problem.initial_state(0)
    for name in TEASER_WALK:
        step = sim.step(state, index[name])
        belief.update(index[name], step.observation)
        state = step.state
    assert belief.update(index["(sense ktable)"], sim.encode_observation(False, [])) is None
    cup = dict((facts, p) for facts, p in belief.by_entity()[0][1])
    assert cup[("(at cup ktable)",)] == pytest.approx(0.02 / 0.82)
    assert cup[("(at cup desk)",)] == pytest.approx(0.80 / 0.82)
    # The same sense again (the domain lets it only after a move away and back): 0.002 / 0.802.
    for name in ("(move ktable kitchen)", "(move kitchen ktable)"):
        belief.update(index[name], sim.encode_observation(False, []))
    belief.update(index["(sense ktable)"], sim.encode_observation(False, []))
    cup = dict((facts, p) for facts, p in belief.by_entity()[0][1])
    assert cup[("(at cup ktable)",)] == pytest.approx(0.002 / 0.802)


def test_a_slipped_grasp_no_longer_proves_the_cup_is_not_there():
    problem = teaser(fail=0.25)
    sim = Simulator(problem)
    belief = WorldBelief(problem, ObservationModel(sim, problem.noise))
    index = problem.task.action_index
    state = problem.initial_state(0)
    for name in (*TEASER_WALK, "(sense ktable)"):
        belief.update(index[name], sim.step(state, index[name]).observation)
        state = sim.step(state, index[name]).state
    # The sense saw nothing (no miss): only the desk is left; a sense that saw the cup then a slip:
    belief2 = WorldBelief(problem, ObservationModel(sim, problem.noise))
    there = problem.initial_state(next(w for w, _p, s in problem.iter_worlds()
                                       if "(at cup ktable)" in problem.task.atoms_of(s)))
    for name in (*TEASER_WALK, "(sense ktable)"):
        step = sim.step(there, index[name])
        belief2.update(index[name], step.observation)
        there = step.state
    belief2.update(index["(grab cup ktable)"], FAILED)
    assert len(belief2) == 1 and belief2.surprises == 0  # the slip explains it: the cup is still there
    assert "(at cup ktable)" in problem.task.atoms_of(belief2.states[0])


def test_weighted_particles_follow_the_exact_posterior_beyond_the_exact_limit():
    """The same noisy history weighed exactly and by 4,096 weighted particles (the exact limit
    set to 0): the entities' marginals agree within sampling error."""
    problem = scenarios.load("office", 2, "high", 3)
    noisy = ProblemRef.builtin("office", 2, "high", 3, noise=Noise(miss=0.2, false_alarm=0.05)).load()
    sim = Simulator(noisy)
    model = ObservationModel(sim, noisy.noise)
    exact = WorldBelief(noisy, model)
    particles = WorldBelief(noisy, model, exact_limit=0, rng=np.random.default_rng(11))
    assert exact.exact and not particles.exact and problem.n_worlds <= EXACT_WORLD_LIMIT
    rng = np.random.default_rng(5)
    state = noisy.initial_state(2)
    for _ in range(40):
        actions = sim.applicable_actions(state)
        a = actions[int(rng.integers(len(actions)))]
        step = model.step(state, a, rng)
        exact.update(a, step.observation)
        particles.update(a, step.observation)
        state = step.state
    for (name, want), (_n, got) in zip(exact.by_entity(), particles.by_entity()):
        for (_f, p), (_g, q) in zip(want, got):
            assert q == pytest.approx(p, abs=0.06), name


def test_the_uncertainty_file_states_the_figures_and_refuses_what_is_no_probability(tmp_path):
    base = (scenarios.HERE / "teaser")
    text = (base / "uncertainty.toml").read_text()
    folder = write_problem(tmp_path / "ok", (base / "domain.pddl").read_text(), (base / "problem.pddl").read_text(),
                           text.replace('reveals = ["(at ?x ?c)"]', 'reveals = ["(at ?x ?c)"]\nmiss = 0.25')
                           + '\n[[action]]\nname = "grab"\nfail = 0.1\n')
    problem = scenarios.load(str(folder))
    sense = problem.task.action_index["(sense ktable)"]
    grab = problem.task.action_index["(grab cup ktable)"]
    assert [(a.miss, a.false_alarm) for a in problem.noise.atoms[sense]] == [(0.25, 0.0)]
    assert problem.noise.fail[grab] == 0.1 and problem.noise.fail[sense] == 0.0
    for bad, words in (("miss = 1.0", "not a probability"), ("miss = -0.1", "not a probability"),
                       ('miss = "often"', "expected a finite number")):
        folder = write_problem(tmp_path / f"bad{len(words)}{bad[7:9]}", (base / "domain.pddl").read_text(),
                               (base / "problem.pddl").read_text(),
                               text.replace('reveals = ["(at ?x ?c)"]', f'reveals = ["(at ?x ?c)"]\n{bad}'))
        with pytest.raises(ProblemError, match=words) as caught:
            scenarios.load(str(folder))
        assert caught.value.path.endswith("uncertainty.toml")
    unknown = write_problem(tmp_path / "unknown", (base / "domain.pddl").read_text(), (base / "problem.pddl").read_text(),
                            text + '\n[[action]]\nname = "fly"\nfail = 0.1\n')
    with pytest.raises(ProblemError, match="unknown action schema"):
        scenarios.load(str(unknown))


def test_noise_options_change_a_built_in_only_when_given(portal_cli, tmp_path):
    plain = scenarios.builtin_files("office", 2, "low", 1)
    assert ProblemRef.builtin("office", 2, "low", 1).given_files(tmp_path).uncertainty_text == plain.uncertainty_text
    noisy = ProblemRef.builtin("office", 2, "low", 1, noise=Noise(0.1, 0.0, 0.2))
    assert noisy.content_hash() != ProblemRef.builtin("office", 2, "low", 1).content_hash()
    assert ProblemRef.from_record(noisy.record()) == noisy
    folder = tmp_path / "mine"
    assert portal_cli("export", "teaser", "--out", str(folder)).returncode == 0
    refused = portal_cli("run", str(folder), "--miss", "0.1", "--iterations", "5")
    assert refused.returncode == 2 and "--miss" in refused.stderr and "built-in" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("algo, budget, settings", [
    ("portal", Budget(iterations=25), {}),
    # The paper's POMCP (random rollouts) needs about 120 steps in the teaser's desk world even
    # without noise; with plan rollouts its noisy simulations are what is tested here.
    ("pomcp", Budget(iterations=300), {"rollout": "plan"}),
    ("ffreplan", None, {}),
    ("hindsight", None, {"distances": "state-space"}),
])
def test_every_solver_reaches_the_goal_with_a_sensor_that_misses(algo, budget, settings):
    """The teaser with a sensor that misses 30% of the time and slipping grasps (10%), the robot
    noisier than the model (40% against 30%): every solver gets the cup to the kitchen."""
    problem = teaser(miss=0.3, fail=0.1)
    robot = problem.ground_noise(miss=0.4)
    for world in range(problem.n_worlds):
        result = run_episode(problem, algo, budget or Budget(iterations=1), 0, world=world, max_steps=120,
                             world_noise=robot, settings=settings)
        assert result.reached_goal, (algo, world, result.actions)


def test_a_noisy_episode_repeats_to_the_action_from_its_seed():
    problem = teaser(miss=0.3, false_alarm=0.1, fail=0.2)
    runs = [run_episode(problem, "portal", Budget(iterations=10), 4, world=0).actions for _ in range(2)]
    assert runs[0] == runs[1]


def test_a_noisy_episode_over_zenoh_replays_and_verifies(portal_cli, tmp_path):
    """portal up with a sensor that misses and a grasp that slips, the robot noisier than the
    model: the recording names the noisy variant, and replay --verify chooses every action again."""
    import json

    out = tmp_path / "logs"
    up = portal_cli("up", "teaser", "--miss", "0.2", "--fail", "0.2", "--robot-miss", "0.4", "--iterations", "10",
                    "--workers", "1", "--seed", "3", "--out-dir", str(out), "--json", str(tmp_path / "up.json"),
                    timeout=300)
    assert up.returncode == 0, up.stdout + up.stderr
    result = json.loads((tmp_path / "up.json").read_text())
    verify = portal_cli("replay", result["recording"], "--verify", timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "verified: all" in verify.stdout
