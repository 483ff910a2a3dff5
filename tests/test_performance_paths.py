"""Every fast path agrees exactly with the simple one it stands in for (no timing here: bench/).

- Planning: a job fed to a ``downward`` process started ahead of it (the default) gives the same
  result as one started inside the job, survives that process being killed while it waits, and
  leaves nothing running after ``close()``; a forked child does not touch its parent's process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from conftest import write_problem

from portal_service.episode import Episode
from portal_service import scenarios
from portal_service.planning.fast_downward import FastDownward, PlanStatus, planner_available, wait_for_exit
from portal_service.testing.reference import plain_expand

needs_fd = pytest.mark.skipif(not planner_available(), reason="Fast Downward is not installed")


@pytest.fixture(scope="module", params=["office", "elevator"])
def problem(request):
    return scenarios.load(request.param, 4, "high", 0)


def sampled_states(problem, n, seed=0):
    rng = np.random.default_rng(seed)
    return [problem.initial_state(problem.sample_world(rng)) for _ in range(n)]


@needs_fd
def test_started_ahead_and_fresh_processes_give_the_same_plans(problem):
    ahead = FastDownward(problem)
    fresh = FastDownward(problem, standby=False)
    fresh._template = ahead.template
    try:
        for state in sampled_states(problem, 6):
            a, b = ahead.plan_fast(state), fresh.plan_fast(state)
            assert a.status is b.status is PlanStatus.PLAN
            assert a.plan == b.plan
        assert len(ahead._next) == 1 and ahead._next[0].waiting()  # the next job's process waits
        assert not fresh._next
    finally:
        ahead.close()
        fresh.close()


@needs_fd
def test_a_waiting_process_killed_from_outside_is_replaced(problem):
    planner = FastDownward(problem)
    state, other = sampled_states(problem, 2, seed=1)
    try:
        expected = planner.plan_fast(state).plan
        waiting = planner._next[0].proc
        os.kill(waiting.pid, signal.SIGKILL)
        waiting.wait()
        assert planner.plan_fast(state).plan == expected
        # killed between the check that it waits and the feeding of its task
        planner._next[0].waiting = lambda: True
        os.kill(planner._next[0].proc.pid, signal.SIGKILL)
        planner._next[0].proc.wait()
        assert planner.plan_fast(other).status is PlanStatus.PLAN
    finally:
        planner.close()


@needs_fd
def test_close_ends_the_waiting_process(problem):
    planner = FastDownward(problem)
    planner.plan_fast(sampled_states(problem, 1)[0])
    proc = planner._next[0].proc
    assert proc.poll() is None
    planner.close()
    assert proc.poll() is not None and not planner._next


@needs_fd
def test_the_time_limit_holds_for_a_process_started_ahead(problem):
    planner = FastDownward(problem, "optimal", time_limit=0.001)
    try:
        planner.plan_fast(sampled_states(problem, 1)[0])  # leaves a process waiting
        assert planner.plan_fast(sampled_states(problem, 1, seed=2)[0]).status is PlanStatus.TIMEOUT
    finally:
        planner.close()


@needs_fd
def test_a_forked_child_plans_without_touching_its_parents_process(problem):
    planner = FastDownward(problem)
    state = sampled_states(problem, 1, seed=3)[0]
    try:
        expected = planner.plan_fast(state).plan
        parents = planner._next[0].proc
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: plan with the inherited planner, report, leave at once
            try:
                os.write(write, json.dumps(list(planner.plan_fast(state).plan)).encode())
            finally:
                os._exit(0)
        os.close(write)
        with os.fdopen(read, "rb") as got:
            child_plan = tuple(json.loads(got.read()))
        os.waitpid(pid, 0)
        assert child_plan == expected
        assert parents.poll() is None and planner._next[0].proc is parents  # still the parent's, waiting
        assert planner.plan_fast(state).plan == expected
    finally:
        planner.close()


def test_wait_for_exit_returns_at_the_timeout_and_at_the_exit():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert wait_for_exit(proc, 0.05) is False
        assert proc.poll() is None
    finally:
        proc.kill()
    assert wait_for_exit(proc, 30) is True
    assert proc.returncode == -signal.SIGKILL


# ---- simulation: every particle under one action --------------------------------------------

@pytest.fixture(scope="module", params=[("office", 2), ("office", 10), ("elevator", 2), ("elevator", 10),
                                        ("ward", 0), ("lamps", 0)],
                ids=lambda p: f"{p[0]}-{p[1]}")
def model(request, tmp_path_factory):
    """The built-ins, and the tiny domains of test_pddl_features: conditional effects under forall
    and action costs (ward), alternative preconditions and derived predicates (lamps)."""
    from portal_service.model.problem import load_problem
    from portal_service.model.simulator import Simulator
    name, locations = request.param
    if name in ("ward", "lamps"):
        import test_pddl_features as features
        texts = {"ward": (features.WARD_DOMAIN, features.WARD_PROBLEM, features.WARD_UNCERTAINTY),
                 "lamps": (features.LAMPS_DOMAIN, features.LAMPS_PROBLEM, features.LAMPS_UNCERTAINTY)}[name]
        problem = load_problem(write_problem(tmp_path_factory.mktemp(name) / name, *texts))
    else:
        problem = scenarios.load(name, locations, "high", 0)
    return problem, Simulator(problem)


def random_states(problem, sim, n, seed):
    """States of random walks from sampled worlds: hidden facts found, items held, robot moved."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        state = problem.initial_state(problem.sample_world(rng))
        for _ in range(int(rng.integers(0, 40))):
            actions = sim.applicable_actions(state)
            state = sim.step(state, actions[int(rng.integers(len(actions)))]).state
        out.append(state)
    return out


def some_actions(problem, sim, states, rng, n):
    """Actions applicable in some of the states and not in others, and some applicable in none."""
    pool = sorted({a for s in states[:20] for a in sim.applicable_actions(s)})
    picks = [pool[int(i)] for i in rng.integers(len(pool), size=n // 2)]
    return picks + [int(a) for a in rng.integers(len(problem.task.actions), size=n - len(picks))]


def test_step_all_is_step_particle_by_particle(model):
    problem, sim = model
    rng = np.random.default_rng(1)
    states = random_states(problem, sim, 300, 1)
    for a in some_actions(problem, sim, states, rng, 60):
        steps = [sim.step(s, a) for s in states]
        assert sim.step_all(states, a) == ([t.state for t in steps], [t.observation for t in steps])


def test_successors_are_applicable_actions_and_step(model):
    problem, sim = model
    for s in random_states(problem, sim, 300, 4):
        assert sim.successors(s) == [(a, sim.step(s, a).state) for a in sim.applicable_actions(s)]


def test_slicing_round_trips(model):
    problem, sim = model
    states = random_states(problem, sim, 77, 2)
    columns = sim.slices(states)
    assert len(columns) == problem.task.n_atoms
    assert sim.unslice(columns, len(states)) == states
    members = int("".join(np.random.default_rng(2).choice(["0", "1"], size=77)), 2)
    assert sim.unslice(columns, 77, members) == [s for i, s in enumerate(states) if members >> i & 1]
    assert sim.unslice(sim.slices([]), 0) == []


def test_step_slices_is_step_particle_by_particle(model):
    problem, sim = model
    rng = np.random.default_rng(3)
    states = random_states(problem, sim, 200, 3)
    n = len(states)
    columns = sim.slices(states)
    active = int.from_bytes(rng.bytes((n + 7) // 8), "little") & ((1 << n) - 1)  # about half of them
    for a in some_actions(problem, sim, states, rng, 60):
        nxt, observations = sim.step_slices(columns, active, a)
        after = sim.unslice(nxt, n)
        seen = {}
        for observation, mask in observations.items():
            assert mask and not mask & ~active
            for i in range(n):
                if mask >> i & 1:
                    assert i not in seen
                    seen[i] = observation
        for i, s in enumerate(states):
            if active >> i & 1:
                step = sim.step(s, a)
                assert (after[i], seen[i]) == (step.state, step.observation)
            else:
                assert after[i] == s and i not in seen  # carried along unchanged
    # kept over several steps, as along a plan: the same as stepping the ints each time
    plan = some_actions(problem, sim, states, rng, 12)
    kept, ints = columns, list(states)
    for a in plan:
        kept, _ = sim.step_slices(kept, (1 << n) - 1, a)
        ints = [sim.step(s, a).state for s in ints]
    assert sim.unslice(kept, n) == ints


# ---- POrTAL's Rollout: the one-call expansion against the per-particle loop it replaced -------

def tree_signature(node):
    """Every node's observation/action, visits, value (exactly) and belief, depth first in order."""
    out = [(node.observation, node.n, node.value, tuple(node.belief.items()))]
    for a, act in node.children.items():
        out.append((a, act.n, act.value))
        for child in act.children.values():
            out.extend(tree_signature(child))
    return out


@needs_fd
@pytest.mark.parametrize("name,locations", [("office", 2), ("office", 10), ("elevator", 4)])
def test_portal_with_the_one_call_expansion_chooses_and_values_as_before(name, locations):
    from portal_service.model.simulator import Simulator
    from portal_service.solvers.base import Budget, Context
    from portal_service.solvers.portal import Portal, PortalSettings

    class PlainPortal(Portal):
        _insert_action_node = plain_expand

    problem = scenarios.load(name, locations, "high", 1)
    planner = FastDownward(problem)  # one plan cache for both: the same plans, searched once
    runs = []
    try:
        for cls in (Portal, PlainPortal):
            sim = Simulator(problem)
            solver = cls(PortalSettings(), Context(problem, sim, planner, np.random.default_rng(5)),
                         Budget(iterations=8))
            state = problem.initial_state(problem.sample_world(np.random.default_rng(9)))
            trace = []
            episode = Episode(solver)
            for _ in range(6):
                action, info = solver.act()
                trace.append((action, info["value"], info["tree_nodes"], tree_signature(solver.root)))
                step = sim.step(state, action)
                episode.advance(action, step.observation)
                state = step.state
                if sim.is_goal(state):
                    break
            runs.append(trace)
    finally:
        planner.close()
    assert runs[0] == runs[1]
