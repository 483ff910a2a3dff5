"""limit.values: J* and Q* at any belief, against a brute force over every belief the teaser can
reach, and the regret identity that bench/lost_steps.py relies on.

The brute force shares nothing with the exact search but the simulator: it enumerates every
belief reachable from the start under every applicable action, then runs value iteration
J(b) <- min_a [W(b) c(a) + sum_o J(b_ao)] from J = 0 to its fixed point (integer costs, so it
gets there; with positive costs the fixed point is J*).
"""

from __future__ import annotations

import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import pytest

from portal_service import scenarios
from portal_service.limit.values import ExactValues, ValueLimitReached
from portal_service.model.simulator import Simulator


@pytest.fixture(scope="module")
def teaser():
    return scenarios.load("teaser")


def reachable_values(problem):
    """Every reachable belief -> (J in probability units, {action: Q})."""
    sim = Simulator(problem)
    prior = [Fraction(p) for _w, p, _s in problem.iter_worlds()]
    start = tuple((w, s) for w, _p, s in problem.iter_worlds())
    edges, todo = {}, [start]
    while todo:
        belief = todo.pop()
        if not belief or belief in edges:
            continue
        weight = sum(prior[w] for w, _s in belief)
        out = {}
        for a in range(len(problem.task.actions)):
            if not any(sim.is_applicable(s, a) for _w, s in belief):
                continue
            groups: dict[int, list] = {}
            for w, s in belief:
                step = sim.step(s, a)
                group = groups.setdefault(step.observation, [])
                if not sim.is_goal(step.state):
                    group.append((w, step.state))
            children = [tuple(g) for g in groups.values() if g]
            out[a] = (weight * sim.cost(a), children)
            todo.extend(children)
        edges[belief] = out
    value = {b: Fraction(0) for b in edges}
    value[()] = Fraction(0)

    def q(belief, a):
        c, children = edges[belief][a]
        return c + sum(value[x] for x in children)

    changed = True
    while changed:
        changed = False
        for belief, out in edges.items():
            best = min(q(belief, a) for a in out)
            if best != value[belief]:
                value[belief], changed = best, True
    return {b: (value[b], {a: q(b, a) for a in edges[b]}) for b in edges}


def test_values_and_q_values_match_a_brute_force_at_every_reachable_belief(teaser):
    brute = reachable_values(teaser)
    assert len(brute) > 500  # the teaser's corridor gives hundreds of beliefs, not a handful
    values = ExactValues(teaser, time_limit=60)
    scale = values.scale  # the search's weights are the priors times this
    for belief, (j, qs) in brute.items():
        weight = values.weight(belief)
        assert values.weighted_value(belief) == j * scale, belief
        assert values.value(belief) == j * scale / weight
        got = values.q_values(belief)
        for a, q in qs.items():
            assert got[a] == q * scale / weight, (belief, teaser.task.actions[a].name)
    assert values.value(values.start) == Fraction(238, 10)  # the hand computation of test_bounds


def test_optimal_course_has_no_regret_and_regrets_telescope(teaser):
    """Desk first costs 25.6 against the optimum's 23.8: its regrets along the way sum to 1.8,
    and the optimal course's first action has none."""
    values = ExactValues(teaser, time_limit=60)
    start = values.start
    best = values.optimal_course(start)
    assert values.weighted_q(start, best[0]) == values.weighted_value(start)
    index = teaser.task.action_index
    to_desk = [index[a] for a in ["(move start hall)", "(move hall kitchen)", "(move kitchen corridor1)"]
               + [f"(move corridor{i} corridor{i + 1})" for i in range(1, 8)]
               + ["(move corridor8 office)", "(move office desk)", "(sense desk)"]]
    belief, regret = start, 0
    for a in to_desk:
        regret += values.weighted_q(belief, a) - values.weighted_value(belief)
        children = [c for c in values.successors(belief, a).values() if c]
        assert len(children) == (1 if a != to_desk[-1] else 2)
        belief = children[0]
    # After the sense the world is known and every world acts optimally: no more regret.
    assert Fraction(regret, values.total) == Fraction(18, 10)
    assert values.value(()) == 0


def test_the_time_limit_counts_only_the_seconds_spent_searching(teaser, monkeypatch):
    """Time that passes between two calls (a planner running, in bench/lost_steps.py) does not
    spend the limit; time spent inside them does."""
    clock = [1000.0]
    monkeypatch.setattr(time, "perf_counter", lambda: clock[0])  # the clock the search reads
    values = ExactValues(teaser, time_limit=60)
    clock[0] += 3600.0  # an hour outside the search
    assert values.value(values.start) == Fraction(238, 10)
    clock[0] += 3600.0
    real_solve = values._search.solve

    def slow_solve(belief, bound):
        clock[0] += 61.0  # this search alone runs past the limit
        return real_solve(belief, bound)

    monkeypatch.setattr(values._search, "solve", slow_solve)
    values._search.exact.clear()  # so the start is searched again, not read from the memo
    with pytest.raises(ValueLimitReached, match="time"):
        values.weighted_value(values.start)


def test_lost_steps_stopped_by_its_limit_says_so_in_one_line(tmp_path):
    """bench/lost_steps.py whose exact search runs out of time: exit 2 and one line naming the
    flag that raises the limit, not a traceback."""
    repo = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-m", "bench.lost_steps", "--setting", "elevator:2:low", "--variants", "0",
                           "--exact-seconds", "0", "--save-runs", str(tmp_path / "runs.jsonl")],
                          cwd=repo, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "time limit" in lines[0] and "--exact-seconds 0 raises it" in lines[0]
