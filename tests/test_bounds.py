"""The limit: the clairvoyant bound, the exact optimum, its interval when stopped, its policy.

Teaser (Figure 1), worked out by hand from ``scenarios/teaser/problem.pddl``: the corridor is
start - hall - kitchen - corridor1..8 - office, with ktable off the kitchen and desk off the
office; the goal is (at cup kitchen); grab needs a sense in the same cell (every move clears
``sensed-here``); put does not.

- cup on the ktable (p = 0.2): move hall, kitchen, ktable, sense, grab, move kitchen, put = 7;
- cup on the desk (p = 0.8): 2 moves to the kitchen, 9 to the office, 1 to the desk, sense,
  grab, 10 moves back to the kitchen, put = 25;
- clairvoyant bound: 0.2 * 7 + 0.8 * 25 = 21.4;
- check the ktable first: 7 if the cup is there, else 4 + 1 (back to the kitchen) + 10 (to the
  desk) + 2 (sense, grab) + 10 (back) + 1 (put) = 28: 0.2 * 7 + 0.8 * 28 = 23.8, the optimum;
- check the desk first: 25 if the cup is there, else 13 (to the desk and sense) + 10 (back to
  the kitchen) + 1 (ktable) + 2 (sense, grab) + 1 (kitchen) + 1 (put) = 28:
  0.8 * 25 + 0.2 * 28 = 25.6.

Star (inline below): cells t1, t2, t3 each one move from s; the cup is at t1, t2 or t3 with
p = 0.5, 0.3, 0.2; goal: hold it (grab needs a sense in the same cell). Knowing the world, 3
steps (move, sense, grab): clairvoyant 3. Visiting in the order t1, t2, t3: t1 costs 3; t2 costs
2 + 2 (back, over) + 2 (sense, grab) = 6; t3 costs 4 + 2 + 1 (sense t2 gave nothing) ... that is
move s t1, sense, move t1 s, move s t2, sense, move t2 s, move s t3, sense, grab = 9 (the last
world still needs its sense: knowability). 0.5 * 3 + 0.3 * 6 + 0.2 * 9 = 5.1; t1, t3, t2 gives
5.4 and every order starting elsewhere more, so 5.1 is the optimum.
"""

from __future__ import annotations

import json

import pytest

from portal_service import scenarios
from portal_service.errors import ProblemError
from portal_service.limit.bounds import OptimalDistances, clairvoyant_bound
from portal_service.limit.exact import exact_optimum, optimum
from portal_service.limit.policy import read_policy
from portal_service.limit.statespace import StateSpaceDistances
from portal_service.limit.tabular import TableUnavailable, TabularDistances
from portal_service.model.problem import Problem, ProblemFiles
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget
from conftest import sense_grab_domain, write_problem

STAR_DOMAIN = sense_grab_domain("star")
STAR_PROBLEM = """
(define (problem star) (:domain star)
  (:objects s t1 t2 t3 - cell cup - item)
  (:init (robot-at s) (hand-empty) (connected s t1) (connected t1 s) (connected s t2) (connected t2 s)
         (connected s t3) (connected t3 s))
  (:goal (holding cup)))
"""
STAR_UNCERTAINTY = """
[[entity]]
name = "cup"
candidates = [{ facts = ["(at cup t1)"], p = 0.5 }, { facts = ["(at cup t2)"], p = 0.3 },
              { facts = ["(at cup t3)"], p = 0.2 }]
[[observe]]
action = "sense"
reveals = ["(at ?x ?c)"]
"""


@pytest.fixture(scope="module")
def star(tmp_path_factory):
    folder = write_problem(tmp_path_factory.mktemp("star"), STAR_DOMAIN, STAR_PROBLEM, STAR_UNCERTAINTY)
    return Problem(ProblemFiles.folder(folder))


@pytest.fixture(scope="module")
def teaser():
    return scenarios.load("teaser")


def names(problem, actions):
    return [problem.task.actions[a].name for a in actions]


def world_steps(problem, result):
    sim = Simulator(problem)
    return [len(result.policy.run(sim, problem, w)) for w in range(problem.n_worlds)]


def expectation(problem, per_world):
    return sum(problem.world_probability(w) * x for w, x in enumerate(per_world))


def test_star_optimum_by_hand(star):
    result = optimum(star, time_limit=30)
    assert result.solved and result.stopped_by is None
    assert result.clairvoyant == pytest.approx(3.0)
    assert result.value == pytest.approx(5.1)
    assert world_steps(star, result) == [3, 6, 9]
    assert names(star, result.first_segment(star).actions) == ["(move s t1)", "(sense t1)"]


def test_teaser_clairvoyant_bound(teaser):
    mean, costs = clairvoyant_bound(teaser, FastDownward(teaser, "optimal"))
    assert costs == [7, 25]
    assert mean == pytest.approx(0.2 * 7 + 0.8 * 25) == pytest.approx(21.4)


def test_teaser_exact_optimum_checks_the_kitchen_table_first(teaser):
    result = exact_optimum(teaser, time_limit=60)
    assert result is not None
    assert result.value == pytest.approx(0.2 * 7 + 0.8 * 28) == pytest.approx(23.8)
    assert result.clairvoyant == pytest.approx(21.4)
    assert names(teaser, result.first_segment(teaser).actions) == [
        "(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)"]
    assert world_steps(teaser, result) == [7, 28]


def test_teaser_desk_first_costs_25_6(teaser):
    """The other policy of the hand computation, run in the simulator."""
    sim = Simulator(teaser)
    dist = OptimalDistances(teaser, FastDownward(teaser, "optimal"), sim)
    to_desk = [teaser.task.action_index[a] for a in
               ["(move start hall)", "(move hall kitchen)", "(move kitchen corridor1)"]
               + [f"(move corridor{i} corridor{i + 1})" for i in range(1, 8)]
               + ["(move corridor8 office)", "(move office desk)", "(sense desk)"]]
    steps = []
    for w in range(teaser.n_worlds):
        state = teaser.initial_state(w)
        for a in to_desk:
            state = sim.step(state, a).state
        steps.append(len(to_desk) + dist(state))  # the world is known after the sense
    assert steps == [28, 25]
    assert 0.2 * steps[0] + 0.8 * steps[1] == pytest.approx(25.6)


def test_distances_fill_the_plan_suffix(teaser):
    sim = Simulator(teaser)
    dist = OptimalDistances(teaser, FastDownward(teaser, "optimal"), sim)
    state = teaser.initial_state(1)
    assert dist(state) == 25
    searches = dist.searches
    plan = dist.plan(state)
    assert len(plan) == 25
    for i, a in enumerate(plan):
        assert dist.known(state) == 25 - i
        state = sim.step(state, a).state
    assert sim.is_goal(state)
    assert dist.searches == searches  # the suffix came with the first search


@pytest.mark.parametrize("name", ["teaser", "elevator"])
def test_state_space_distances_agree_with_fast_downward(name):
    problem = scenarios.load("teaser") if name == "teaser" else scenarios.load("elevator", 2, "low", 0)
    sim = Simulator(problem)
    mine, fd = StateSpaceDistances(problem, sim), OptimalDistances(problem, FastDownward(problem, "optimal"), sim)
    for w in range(problem.n_worlds):
        state = problem.initial_state(w)
        for a in list(mine.plan(state))[:3]:  # a few states along the way, too
            assert mine(state) == fd(state)
            state = sim.step(state, a).state
        assert mine.method == "state-space"


@pytest.mark.parametrize("name", ["star", "teaser"])
def test_search_agrees_over_every_distance_source(name, star, teaser):
    """The same search with distances from the table, from Dijkstra in the state space, and from
    Fast Downward (the state space capped at one state, so it overflows at once): one optimum."""
    problem = star if name == "star" else teaser
    sim = Simulator(problem)
    sources = [("state-space", StateSpaceDistances(problem, sim)),
               ("fast-downward", StateSpaceDistances(problem, sim, max_states=1))]
    if name == "teaser":  # in the star the cup is never put down: its place is static, no table
        sources.append(("table", TabularDistances(problem, sim)))
    results = {}
    for label, dist in sources:
        result = optimum(problem, time_limit=60, distances=dist)
        assert result.solved and result.distances["method"] == label
        results[label] = result.value
    assert len(set(round(v, 9) for v in results.values())) == 1, results


def test_table_distances_agree_with_fast_downward():
    problem = scenarios.load("office", 2, "low", 1)
    sim = Simulator(problem)
    table, fd = TabularDistances(problem, sim), OptimalDistances(problem, FastDownward(problem, "optimal"), sim)
    for w in (0, 5):
        state = problem.initial_state(w)
        plan = table.plan(state)
        assert len(plan) == table(state) == fd(state)
        for a in plan[:4]:
            state = sim.step(state, a).state
            assert table(state) == fd(state)


def test_table_declines_hidden_facts_no_action_changes():
    """The elevator's recipient never moves: in one world's translation its place is static."""
    with pytest.raises(TableUnavailable, match="static"):
        TabularDistances(scenarios.load("elevator", 2, "low", 0))


def test_node_limit_gives_an_interval(star):
    result = optimum(star, max_nodes=1, time_limit=30)
    assert not result.solved and result.value is None
    assert result.stopped_by == "nodes" and result.flag == "--max-nodes"
    assert result.clairvoyant == pytest.approx(3.0)
    assert result.clairvoyant <= result.lower <= 5.1 + 1e-9 <= result.upper + 2e-9
    # The upper end is the best-found policy's value, evaluated over every world.
    assert expectation(star, world_steps(star, result)) == pytest.approx(result.upper)
    assert exact_optimum(star, max_nodes=1) is None


def test_elevator_two_locations_optimum_with_its_policy():
    problem = scenarios.load("elevator", 2, "low", 0)
    result = optimum(problem, time_limit=60)
    assert result.solved and result.lower == result.upper
    assert result.value == pytest.approx(54 + 1 / 3)
    assert result.value >= result.clairvoyant
    assert expectation(problem, world_steps(problem, result)) == pytest.approx(result.value)
    stopped = optimum(problem, max_nodes=5, time_limit=60)
    assert stopped.lower <= result.value <= stopped.upper and stopped.lower < stopped.upper


def test_policy_file_round_trip_and_execution(teaser, tmp_path):
    result = optimum(teaser, time_limit=30)
    path = tmp_path / "policy.json"
    sim = Simulator(teaser)
    result.policy.write(path, teaser, sim)
    data = json.loads(path.read_text())
    assert data["solved"] and data["value"] == pytest.approx(23.8)
    assert data["nodes"][0]["actions"][-1] == "(sense ktable)"
    again = read_policy(path, teaser, sim)
    assert [len(again.run(sim, teaser, w)) for w in range(teaser.n_worlds)] == [7, 28]
    # Executed as an online solver, world by world: prior-weighted, its steps are the optimum.
    steps = []
    for w in range(teaser.n_worlds):
        episode = run_episode(teaser, "optimal", Budget(iterations=1), seed=0, world=w,
                              settings={"policy": str(path)})
        assert episode.reached_goal
        steps.append(episode.steps)
    assert expectation(teaser, steps) == pytest.approx(result.value)


def test_optimal_solver_computes_its_policy_when_given_no_file(star):
    steps = [run_episode(star, "optimal", Budget(iterations=1), seed=0, world=w).steps for w in range(3)]
    assert steps == [3, 6, 9]


def test_policy_of_another_problem_is_refused(teaser, star, tmp_path):
    path = tmp_path / "teaser.json"
    optimum(teaser, time_limit=30).policy.write(path, teaser, Simulator(teaser))
    with pytest.raises(ProblemError, match="another problem"):
        read_policy(path, star, Simulator(star))


def test_satisficing_planner_is_refused(teaser):
    with pytest.raises(ValueError):
        clairvoyant_bound(teaser, FastDownward(teaser, "satisficing"))


def _two_location_optimum(problem):
    result = optimum(problem, time_limit=900)
    assert result.solved, f"stopped by {result.stopped_by}"
    assert result.value >= result.clairvoyant - 1e-9
    assert expectation(problem, world_steps(problem, result)) == pytest.approx(result.value)
    return result


@pytest.mark.slow
def test_office_two_locations_optimum():
    result = _two_location_optimum(scenarios.load("office", 2, "low", 0))
    assert result.value == pytest.approx(34.74074074074074)  # the earlier search's value, by 2026-12-15


@pytest.mark.slow
@pytest.mark.parametrize("name", ["office", "elevator"])
def test_two_locations_high_variance(name):
    _two_location_optimum(scenarios.load(name, 2, "high", 0))


def test_costs_in_place_of_steps_with_conditional_sensing(tmp_path):
    """The ward of test_pddl_features: home -- a -- b (1 each) and a corridor home -- b costing 5;
    look spots by a conditional effect; the pill is at a or b, 50/50. Knowing the world: a costs
    3 (move, look, take), b costs 4 (round by a; the corridor, 1 step, costs 5 + 2): clairvoyant
    3.5 (by steps it would be 3). Best: to a and look (2); there, take (3); else on to b, look,
    take (5): 0.5 * 3 + 0.5 * 5 = 4.0; b first costs 0.5 * 4 + 0.5 * 7 = 5.5."""
    from test_pddl_features import WARD_DOMAIN, WARD_PROBLEM, WARD_UNCERTAINTY

    from portal_service.model.problem import load_problem

    ward = load_problem(write_problem(tmp_path / "ward", WARD_DOMAIN, WARD_PROBLEM, WARD_UNCERTAINTY))
    sim = Simulator(ward)
    with pytest.raises(TableUnavailable, match="four masks"):
        TabularDistances(ward, sim)
    result = optimum(ward, time_limit=30)
    assert result.solved and result.distances["method"] == "state-space"
    assert result.clairvoyant == pytest.approx(3.5)
    assert result.value == pytest.approx(4.0)
    costs = [sim.plan_cost(result.policy.run(sim, ward, w)) for w in range(ward.n_worlds)]
    assert expectation(ward, costs) == pytest.approx(4.0)
    by_fd = optimum(ward, time_limit=30, distances=StateSpaceDistances(ward, sim, max_states=1))
    assert by_fd.distances["method"] == "fast-downward" and by_fd.value == pytest.approx(4.0)
