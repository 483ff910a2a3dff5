"""Every fast path agrees exactly with the simple one it stands in for (no timing here: bench/).

- Planning: a job fed to a ``downward`` process started ahead of it (the default) gives the same
  result as one started inside the job, survives that process being killed while it waits, and
  leaves nothing running after ``close()``; a forked child does not touch its parent's process.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys

import numpy as np
import pytest

from portal_service import scenarios
from portal_service.planning.fast_downward import FastDownward, PlanStatus, planner_available, wait_for_exit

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
                os.write(write, pickle.dumps(planner.plan_fast(state).plan))
            finally:
                os._exit(0)
        os.close(write)
        with os.fdopen(read, "rb") as got:
            child_plan = pickle.loads(got.read())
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
