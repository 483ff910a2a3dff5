"""The limit under a noisy model: the interval [lower, upper] of :mod:`portal_service.limit.noisy`.

Worked out by hand:

- **Deliver** (inline below): the recipient is in r1 or r2 (p = 0.5 each); ``deliver ?r`` costs
  4 and finishes the task only where the recipient is (the robot sees it finish); ``look``
  costs 1 and reports the recipient in r1, missing it with p = 0.2 (no false alarm). Knowing
  the world: 4. Delivering blind: 4 + 0.5 * 4 = 6. Looking first: seen (p = 0.4), deliver to
  r1: 4; not seen (p = 0.6), r1 has posterior 0.1 / 0.6 = 1/6: deliver to r2 costs
  4 + 4/6 = 4.6667, and another look at least 1 + 4 = 5 (every course still delivers), so
  4.6667. The optimum: 1 + 0.4 * 4 + 0.6 * 4.6667 = 5.4 (noise-free, 1 + 4 = 5).
- **Teaser, grab slips with p = 0.1** (the teaser of test_bounds.py, optimum 23.8): sensing is
  exact, so the world is known where it was without slips; each grab is repeated until it holds,
  1 / 0.9 grabs on average, and each course has one grab: 23.8 + 1/0.9 - 1 = 23.9111.
- **Teaser, the sensor misses with p = 0.3**: grab is applicable only where the cup is, so a
  grab after a sense that saw nothing tells for sure (it fails where the cup is not). Kitchen
  table first: 3 moves and a sense; seen (0.14): grab, move, put: 7; not seen: grab, which
  holds where the cup was missed (0.06: 7 in all) and fails where it is on the desk (0.8: then
  11 moves, sense, grab, 10 moves, put: 29). 0.2 * 7 + 0.8 * 29 = 24.6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from portal_service.limit.controller import Controller, expected_cost
from portal_service.limit.exact import make_distances, optimum
from portal_service.limit.noisy import RelaxedSearch, noisy_bounds, relaxed_tree, replanner
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import Problem, ProblemFiles
from portal_service.model.simulator import Simulator
from portal_service.scenarios import Noise
from portal_service.scenarios.reference import ProblemRef
from conftest import write_problem

DELIVER_DOMAIN = """
(define (domain deliver)
  (:requirements :strips :typing :conditional-effects :action-costs)
  (:types room)
  (:predicates (recipient ?r - room) (lookable ?r - room) (room ?r - room) (looked) (delivered))
  (:functions (total-cost) - number)
  (:action look
    :parameters (?r - room)
    :precondition (lookable ?r)
    :effect (and (looked) (increase (total-cost) 1)))
  (:action deliver
    :parameters (?r - room)
    :precondition (room ?r)
    :effect (and (when (recipient ?r) (delivered)) (increase (total-cost) 4))))
"""
DELIVER_PROBLEM = """
(define (problem deliver-1) (:domain deliver)
  (:objects r1 r2 - room)
  (:init (lookable r1) (room r1) (room r2) (= (total-cost) 0))
  (:goal (delivered))
  (:metric minimize (total-cost)))
"""
DELIVER_UNCERTAINTY = """
[[entity]]
name = "recipient"
candidates = [{ facts = ["(recipient r1)"], p = 0.5 }, { facts = ["(recipient r2)"], p = 0.5 }]
[[observe]]
action = "look"
reveals = ["(recipient ?r)"]
miss = MISS
"""


def deliver(tmp_path, miss: float) -> Problem:
    folder = write_problem(tmp_path / f"deliver-{miss}", DELIVER_DOMAIN, DELIVER_PROBLEM,
                           DELIVER_UNCERTAINTY.replace("MISS", repr(miss)))
    return Problem(ProblemFiles.folder(folder))


def builtin(name: str, locations: int = 2, variance: str = "low", seed: int = 1, **noise) -> Problem:
    return ProblemRef.named(name, locations, variance, seed, noise=Noise(**noise)).load()


def test_without_noise_the_interval_is_the_exact_optimum(tmp_path):
    for problem in (builtin("teaser"), builtin("office"), deliver(tmp_path, 0.0)):
        exact = optimum(problem, time_limit=60)
        got = noisy_bounds(problem, time_limit=60)
        assert exact.solved and got.solved, problem.files.label
        assert got.lower == pytest.approx(exact.value, rel=1e-12) == got.upper
        assert got.budget == 0  # noise-free: J_0 is the optimum and deepening is pointless


def test_without_noise_a_stopped_search_still_brackets_the_optimum():
    problem = builtin("office")
    exact = optimum(problem, time_limit=60).value  # 37.6667, after 14737 expansions
    got = noisy_bounds(problem, time_limit=60, max_nodes=300)
    assert got.stopped_by == "nodes" and not got.solved
    assert got.clairvoyant <= got.lower <= exact <= got.upper < math.inf


@pytest.mark.parametrize("noise", [dict(miss=0.3, fail=0.1), dict(miss=0.1, false_alarm=0.05, fail=0.2)])
def test_under_noise_lower_is_at_most_upper_and_every_relaxation_between_them(noise):
    noise_free = optimum(builtin("teaser"), time_limit=60).value
    got = noisy_bounds(builtin("teaser", **noise), time_limit=20, max_budget=4)
    assert got.clairvoyant <= noise_free <= got.lower <= got.upper < math.inf
    solved = [row["lower"] for row in got.deepening if row["lower"] is not None]
    assert len(solved) == 5 and got.lower == max(solved)  # J_0 ... J_4, the largest the lower end
    assert solved[0] == pytest.approx(noise_free, rel=1e-12)  # J_0 is the noise-free optimum
    assert all(solved[0] <= j <= got.upper for j in solved)
    # Each policy's value is an upper end of its own; the interval keeps the least.
    assert got.upper == min(row["upper"] for row in got.deepening if row["upper"] is not None)


def test_a_node_limit_under_noise_keeps_a_valid_interval():
    problem = builtin("office", miss=0.1)
    got = noisy_bounds(problem, time_limit=30, max_nodes=2000)
    assert got.stopped_by == "nodes"
    exact = optimum(builtin("office"), time_limit=60).value
    # The noise-free optimum is below the noisy one (an exact sensor can pretend to miss).
    assert got.lower <= got.upper and exact <= got.upper


@pytest.mark.parametrize("miss, want", [(0.0, 5.0), (0.2, 5.4)])
def test_deliver_worked_by_hand_lies_in_the_interval(tmp_path, miss, want):
    got = noisy_bounds(deliver(tmp_path, miss), time_limit=20)
    assert got.lower <= want + 1e-9 and want - 1e-9 <= got.upper
    assert got.solved and got.upper == pytest.approx(want, rel=1e-9)
    assert got.clairvoyant == pytest.approx(4.0)


@pytest.mark.parametrize("noise, want", [(dict(fail=0.1), 23.8 + 1 / 0.9 - 1), (dict(miss=0.3), 24.6)])
def test_teaser_worked_by_hand_lies_in_the_interval(noise, want):
    got = noisy_bounds(builtin("teaser", **noise), time_limit=20)
    assert got.lower <= want * (1 + 1e-12) and want * (1 - 1e-12) <= got.upper
    assert got.solved and got.lower == pytest.approx(want, rel=1e-9)


def _monte_carlo(controller: Controller, problem: Problem, episodes: int, seed: int) -> tuple[float, float]:
    """Mean and standard error of the controller's cost over worlds drawn from the prior and
    noise drawn by the observation model, each episode run to its goal."""
    rng = np.random.default_rng(seed)
    model, sim = controller.model, controller.sim
    worlds = list(problem.iter_worlds())
    probabilities = np.array([p for _w, p, _s in worlds])
    costs = []
    for _ in range(episodes):
        w = int(rng.choice(len(worlds), p=probabilities / probabilities.sum()))
        state = worlds[w][2]
        memory = controller.start(worlds)
        cost = 0.0
        for _step in range(10_000):
            if sim.is_goal(state):
                break
            action = controller.action(memory)
            step = model.step(state, action, rng)
            cost += sim.cost(action)
            state = step.state
            if sim.is_goal(state):
                break
            memory = controller.update(memory, action, step.observation)
        else:
            raise AssertionError("an episode did not reach its goal in 10000 steps")
        costs.append(cost)
    return float(np.mean(costs)), float(np.std(costs, ddof=1) / math.sqrt(episodes))


# Replanning by one world's plan alone; the tree of J_1, then that; the tree of J_1, then trees of J_0.
@pytest.mark.parametrize("budget, trees", [(None, False), (1, False), (1, True)])
def test_the_upper_end_is_the_controllers_cost_which_monte_carlo_estimates(budget, trees):
    problem = builtin("teaser", miss=0.3, false_alarm=0.1, fail=0.2)
    sim = Simulator(problem)
    model = ObservationModel(sim, problem.noise)
    dist = make_distances(problem, sim)
    tree = None
    if budget is not None:
        search = RelaxedSearch(problem, dist, model, budget, 10**6, 4096.0, math.inf)
        search.solve(search.root, math.inf)
        tree = relaxed_tree(search)
    replan = replanner(problem, dist, model, math.inf, 10**6, 4096.0) if trees else None
    controller = Controller(model, dist.plan, tree, replan)
    worlds = list(problem.iter_worlds())
    exact = expected_cost(controller, worlds)
    assert not trees or controller._entries  # it did leave the tree and replan
    mean, se = _monte_carlo(controller, problem, 4000, seed=7)
    assert se > 0 and abs(mean - exact) < 4 * se, (mean, se, exact)


def test_portal_bounds_prints_the_interval_under_noise_and_what_it_printed_before_without(capsys):
    from portal_service.cli import main

    assert main(["bounds", "--scenario", "teaser"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "clairvoyant bound (expected optimal cost knowing the world): 21.4000"
    assert out[1].startswith("exact optimum (expected cost of the best policy): 23.8000 (closed by")

    assert main(["bounds", "--scenario", "teaser", "--miss", "0.3"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("optimal expected cost under the noisy model: 24.6000 (the ends met: lower: J_")

    assert main(["bounds", "--scenario", "teaser", "--miss", "0.3", "--fail", "0.1", "--false-alarm", "0.05",
                 "--time-limit", "0.5"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("clairvoyant bound (expected optimal cost knowing the world, a slipped action "
                             "repeated): 21.")
    line = out[1]
    assert line.startswith("optimal expected cost under the noisy model: in [") and "width" in line
    assert "lower: J_" in line and "upper: the exact value, over every world and noise outcome" in line
    assert "stopped by the time limit of 0.5 s; raise it with --time-limit" in line


@pytest.mark.parametrize("flags, says", [(["--search", "beliefs"], "--search beliefs: teaser has a noisy model"),
                                         (["--policy", "p.json"], "--policy p.json: teaser has a noisy model")])
def test_portal_bounds_refuses_what_has_no_meaning_under_noise_in_one_line(capsys, flags, says):
    from portal_service.cli import main

    assert main(["bounds", "--scenario", "teaser", "--miss", "0.1", *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]


def test_the_docs_noise_table_takes_each_problem_once_the_newest_and_says_which_did_not_close(tmp_path):
    import json

    from bench import limit_doc

    def row(variant, miss, lower, upper, solved, stopped_by=None, budget=3):
        return {"variant": variant, "miss": miss, "false_alarm": 0.0, "fail": 0.0, "worlds": 8, "solved": solved,
                "lower": lower, "upper": upper, "width": None if upper is None else (upper - lower) / lower,
                "stopped_by": stopped_by, "budget": budget, "noise_free": 30.0, "clairvoyant": 25.0,
                "seconds": 1.5, "time_limit": 60.0}

    older = [row("office:2:low:1", 0.1, 31.0, 33.0, False, "time")]
    newer = [row("office:2:low:1", 0.1, 32.0, 32.0, True), row("teaser", 0.3, 24.6, 24.6, True),
             row("elevator:2:low:1", 0.3, 40.0, None, False, "time", -1)]
    (tmp_path / "limit-noise-2026-01-01.jsonl").write_text("".join(json.dumps(r) + "\n" for r in older))
    (tmp_path / "limit-noise-2026-01-02.jsonl").write_text("".join(json.dumps(r) + "\n" for r in newer))
    block = limit_doc.blocks(tmp_path)["noise"]
    lines = block.splitlines()
    assert lines[0].startswith("2 of the 3 problems closed (lower = upper); the other 1 stopped, 1 of them with no "
                               "upper end; time limit 60 s")
    rows = [line for line in lines if line.startswith("| ") and "---" not in line][1:]
    assert [r.split(" | ")[0] for r in rows] == ["| teaser", "| office:2:low:1", "| elevator:2:low:1"]
    assert "| 32.0000 | 32.0000 | 0.00 % | closed at k = 3 |" in rows[1]
    assert "| 40.0000 | inf | - | open: stopped by the time limit before J_0 was solved |" in rows[2]
