"""An episode is reported by its cost (the sum of its executed actions' costs, failed ones
included) beside its steps: the runner, `portal run`, the evaluation records, the store, the
report and bench.expected_steps, on a problem small enough to work out by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import write_problem

from portal_service.evaluation import report, store
from portal_service.evaluation.grid import Cell
from portal_service.model.problem import load_problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward, planner_available
from portal_service.runner import run_episode
from portal_service.solvers.base import Budget

pytestmark = pytest.mark.skipif(not planner_available(), reason="Fast Downward (up-fast-downward) not installed")

# Two doors into a room, one of them unlocked (the front one with P = 0.75); a door costs 3, the
# walk to the desk inside 1. Nothing is sensed: a door that does not open tells the robot.
DOORS_DOMAIN = """
(define (domain doors)
  (:requirements :typing :action-costs)
  (:types door)
  (:predicates (unlocked ?d - door) (inside) (at-desk))
  (:functions (total-cost) - number)
  (:action go-through
    :parameters (?d - door)
    :precondition (unlocked ?d)
    :effect (and (inside) (increase (total-cost) 3)))
  (:action walk
    :parameters ()
    :precondition (inside)
    :effect (and (at-desk) (increase (total-cost) 1))))
"""

DOORS_PROBLEM = """
(define (problem doors-1)
  (:domain doors)
  (:objects front back - door)
  (:init (= (total-cost) 0))
  (:goal (at-desk))
  (:metric minimize (total-cost)))
"""

DOORS_UNCERTAINTY = """
[[entity]]
name = "lock"
candidates = [{ facts = ["(unlocked front)"], p = 0.75 }, { facts = ["(unlocked back)"], p = 0.25 }]
"""

# By hand. FF-Replan assumes the likelier world (front unlocked): in it, (go-through front)
# (walk): 2 steps, cost 3 + 1 = 4. In the other world the front door fails (charged 3), then
# (go-through back) (walk): 3 steps, cost 3 + 3 + 1 = 7. Over the prior: cost 0.75 * 4 +
# 0.25 * 7 = 4.75, steps 0.75 * 2 + 0.25 * 3 = 2.25. Trying the front door first is optimal
# (the back first: 0.25 * 4 + 0.75 * 7 = 6.25), and a robot told the world pays 4 in either.
EXPECTED_COST, EXPECTED_STEPS, CLAIRVOYANT = 4.75, 2.25, 4.0


@pytest.fixture(scope="module")
def doors_folder(tmp_path_factory) -> Path:
    return write_problem(tmp_path_factory.mktemp("doors") / "doors", DOORS_DOMAIN, DOORS_PROBLEM, DOORS_UNCERTAINTY)


@pytest.fixture(scope="module")
def doors(doors_folder):
    return load_problem(doors_folder)


def world_of(problem, fact: str) -> int:
    return next(w for w, _p, _s in problem.iter_worlds() if fact in problem.world_facts(w))


def test_an_episode_costs_its_actions_failed_ones_included(doors):
    back = world_of(doors, "(unlocked back)")
    result = run_episode(doors, "ffreplan", Budget(iterations=1), seed=0, world=back, max_steps=20)
    assert result.reached_goal
    assert result.actions == ["(go-through front)", "(go-through back)", "(walk)"]
    assert result.trace[0].observation == "failed"  # the front door, charged all the same
    assert (result.steps, result.cost) == (3, 7)
    summary = result.summary()
    assert (summary["steps"], summary["cost"]) == (3, 7)
    json.dumps(summary)  # the --json summary is JSON as it stands
    front = run_episode(doors, "ffreplan", Budget(iterations=1), seed=0, world=world_of(doors, "(unlocked front)"))
    assert (front.steps, front.cost) == (2, 4)


def test_portal_run_says_and_writes_the_cost(doors, doors_folder, portal_cli, tmp_path):
    out = tmp_path / "summary.json"
    back = world_of(doors, "(unlocked back)")
    proc = portal_cli("run", str(doors_folder), "--algo", "ffreplan", "--world", str(back), "--quiet",
                      "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "reached the goal in 3 steps, cost 7 " in proc.stdout
    summary = json.loads(out.read_text())
    assert (summary["steps"], summary["cost"]) == (3, 7)


def test_portal_up_says_and_writes_the_cost(doors_folder, portal_cli, tmp_path):
    """The distributed episode (coordinator, worker, robot, recorder as processes) charges the
    same: in the back-door world the failed front door costs 3 as well."""
    out = tmp_path / "up.json"
    proc = portal_cli("up", str(doors_folder), "--algo", "portal", "--iterations", "5", "--workers", "1",
                      "--world", "1", "--out-dir", str(tmp_path / "logs"), "--json", str(out), timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads(out.read_text())
    problem = load_problem(doors_folder)
    sim = Simulator(problem)
    index = problem.task.action_index
    assert summary["cost"] == sum(sim.cost(index[a]) for a in summary["actions"]) > summary["steps"]
    assert f"in {summary['steps']} steps, cost {summary['cost']} " in proc.stdout


def test_an_evaluation_record_has_the_cost_the_simulator_charges(load_scenario):
    from portal_service.evaluation.episodes import run_cell_episode

    ward = load_scenario("ward", 2, "low", 1)
    record = run_cell_episode(Cell("ward", 2, "low", "ffreplan", max_steps=100), 1, "test")
    costs = {a.name: a.cost for a in ward.task.actions}
    assert record["cost"] == sum(costs[name] for name in record["actions"])
    assert record["steps"] == len(record["actions"])
    assert record["cost"] > record["steps"]  # it went through a door (3 each)


def test_old_records_without_a_cost_read_as_cost_equal_to_steps(tmp_path):
    (tmp_path / store.RESULTS).write_text(
        json.dumps({"cell": "old", "episode": 0, "steps": 12, "reached_goal": True}) + "\n"
        + json.dumps({"cell": "new", "episode": 0, "steps": 12, "cost": 20, "reached_goal": True}) + "\n")
    (tmp_path / store.BOUNDS).write_text(
        json.dumps({"setting": "s", "seed": 0, "exact_status": "solved", "exact_policy_steps": 9}) + "\n")
    results = store.results_file(tmp_path)
    assert results.records["old#0"]["cost"] == 12 and results.records["new#0"]["cost"] == 20
    assert store.bounds_file(tmp_path).records["s#0"]["exact_policy_cost"] == 9


def test_the_report_measures_cost():
    cell = Cell("ward", 2, "low", "ffreplan")
    cr = report.CellResult(cell, [{"episode": 0, "steps": 10, "cost": 16, "reached_goal": True},
                                  {"episode": 1, "steps": 12, "cost": 20, "reached_goal": True}])
    assert (cr.cost.mean, cr.steps.mean) == (18.0, 11.0)
    assert report.summary_cell(cr, 2).startswith("18.0 ± 2.0")


def test_expected_cost_over_every_world_by_hand(doors):
    from bench.expected_steps import exact_value, expected_cost, parse_contender, prior_weighted

    planner = FastDownward(doors)
    try:
        got = expected_cost(doors, parse_contender("ffreplan"), 0, planner, 20)
    finally:
        planner.close()
    assert got["expected"] == pytest.approx(EXPECTED_COST)
    assert got["expected_steps"] == pytest.approx(EXPECTED_STEPS)
    assert (got["goals"], got["worlds"]) == (2, 2)
    # Like with like: the optimum and the clairvoyant bound it is set beside are in cost.
    exact = exact_value(doors, 60)
    assert exact["value"] == pytest.approx(EXPECTED_COST)
    assert exact["clairvoyant"] == pytest.approx(CLAIRVOYANT)

    class Episode:  # what prior_weighted reads of an EpisodeResult
        def __init__(self, steps, cost, reached_goal=True):
            self.steps, self.cost, self.reached_goal = steps, cost, reached_goal

    scored = prior_weighted([(0.5, Episode(2, 6)), (0.25, Episode(4, 4)), (0.25, Episode(30, 30, False))])
    assert scored == {"expected": pytest.approx(11.5), "expected_steps": pytest.approx(9.5), "goals": 2, "worlds": 3}
