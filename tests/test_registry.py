"""The solver registry: one builder, declared abilities, settings as a record, one budget rule."""

from __future__ import annotations

import json

import numpy as np
import pytest

from portal_service.episode import Episode
from portal_service.errors import ProblemError

from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward
from portal_service.solvers import registry
from portal_service.solvers.base import Budget, Context, OnlineSolver, PipelinedPlanner, Planner, Ponders
from portal_service.solvers.portal import Portal, PortalSettings
from portal_service.testing.planners import JobQueue


def test_every_budget_option_a_solver_does_not_use_is_refused_in_one_line(portal_cli):
    for algo, entry in registry.SOLVERS.items():
        for option, flag, value in ((registry.ITERATIONS, "--iterations", "10"),
                                    (registry.SECONDS, "--time-per-action", "0.5")):
            why = registry.refused_budget(algo, option)
            assert (why is None) == (option in entry.budgets), (algo, option)
            if why is None:
                continue
            out = portal_cli("run", "--scenario", "teaser", "--algo", algo, flag, value, "--quiet")
            lines = out.stderr.strip().splitlines()
            assert out.returncode == 2 and len(lines) == 1, (algo, flag, out.stderr)
            assert flag in lines[0] and algo in lines[0] and entry.no_budget in lines[0]
    assert registry.refused_budget("hindsight", registry.ITERATIONS) is not None
    assert "samples" in registry.refused_budget("hindsight", registry.ITERATIONS)
    assert registry.refused_budget("ffreplan", registry.SECONDS) is not None
    assert registry.refused_budget("portal", registry.ITERATIONS) is None


def test_a_budgetless_solver_runs_without_a_budget_option(portal_cli):
    out = portal_cli("run", "--scenario", "teaser", "--algo", "ffreplan", "--quiet")
    assert out.returncode == 0, out.stderr
    assert "ffreplan: reached the goal" in out.stdout


def test_the_settings_record_travels_as_json_of_its_fields_and_comes_back_equal():
    for algo in registry.ALGORITHMS:
        record = registry.settings_record(algo)
        assert registry.settings_from_json(algo, registry.settings_json(record)) == record
    record = registry.settings_record("portal", {"c": 5.0, "choose": "value", "pipeline": True})
    fields = json.loads(registry.settings_json(record))
    assert fields["c"] == 5.0 and fields["pipeline"] is True and fields["particles"] == 1000
    with pytest.raises(ValueError, match="no setting 'nope'"):
        registry.settings_from_json("portal", json.dumps({**fields, "nope": 1}))


def test_settings_are_read_back_from_new_and_old_recordings_by_one_function():
    record = registry.settings_record("portal", {"c": 7.0})
    assert registry.settings_from_recording("portal", {"solver_settings": registry.settings_json(record)}) == record
    # Before the record was recorded: the --setting texts over today's defaults, or the defaults.
    assert registry.settings_from_recording("portal", {"settings": ["c=7"]}) == record
    assert registry.settings_from_recording("portal", {}) == PortalSettings()


def test_portal_settings_check_c_gamma_and_the_new_choices():
    for bad in ({"c": -1.0}, {"gamma": 0.0}, {"gamma": 1.5}, {"pipeline": "sometimes"}, {"ponder": "yes"}):
        with pytest.raises(ValueError):
            PortalSettings(**bad)


def test_abilities_are_declared_protocols_and_pipelining_and_pondering_are_settings(load_scenario):
    problem = load_scenario("teaser")
    fd, pool = FastDownward(problem), JobQueue(problem)
    assert isinstance(fd, Planner) and not isinstance(fd, PipelinedPlanner)
    assert isinstance(pool, Planner) and isinstance(pool, PipelinedPlanner)

    def portal(planner, budget, **settings):
        return registry.build_solver("portal", problem, planner, 0, PortalSettings(**settings), budget)

    timed, counted = Budget(seconds=0.5), Budget(iterations=5)
    assert isinstance(portal(fd, timed), OnlineSolver) and isinstance(portal(fd, timed), Ponders)
    # A budget is only a budget: pipelining and pondering are the settings', whatever the budget.
    for budget in (timed, counted):
        assert not portal(pool, budget)._pipelined() and not portal(fd, budget).ponders_while_acting()
        assert portal(pool, budget, pipeline=True)._pipelined()
        assert portal(fd, budget, ponder=True).ponders_while_acting()
    assert not portal(fd, timed, pipeline=True)._pipelined()  # in-process Fast Downward takes one job at a time
    assert not isinstance(registry.build_solver("pomcp", problem, None, 0, None, counted), Ponders)


def test_the_builder_says_what_a_solver_needs(load_scenario, monkeypatch):
    problem = load_scenario("teaser")
    with pytest.raises(ValueError, match="portal needs a planner"):
        registry.build_solver("portal", problem, None, 0, None, Budget(iterations=1))
    assert registry.needs_planner("pomcp") is False
    assert registry.needs_planner("pomcp", {"rollout": "plan"}) is True
    with pytest.raises(ValueError, match="pomcp needs a planner"):
        registry.build_solver("pomcp", problem, None, 0, {"rollout": "plan"}, Budget(iterations=1))
    # The optimal solver's policy file is one of its settings (recorded, so replay finds it).
    with pytest.raises(ProblemError, match="no-such-policy.json"):
        registry.build_solver("optimal", problem, None, 0, {"policy": "no-such-policy.json"})


def test_the_builder_gives_the_seeded_solver_every_caller_gets(load_scenario):
    """The same problem, planner, seed, record and budget give the same first actions."""
    problem = load_scenario("teaser")
    planner = FastDownward(problem)

    def first_actions(solver, n=3):
        sim, state, out = Simulator(problem), problem.initial_state(0), []
        episode = Episode(solver)
        for _ in range(n):
            action, _info = solver.act()
            step = sim.step(state, action)
            episode.advance(action, step.observation)
            state = step.state
            out.append(action)
        return out

    built = registry.build_solver("portal", problem, planner, 4, {"particles": 50}, Budget(iterations=6))
    by_hand = Portal(PortalSettings(particles=50),
                     Context(problem, Simulator(problem), planner, np.random.default_rng([4, 2])), Budget(iterations=6))
    assert first_actions(built) == first_actions(by_hand)
