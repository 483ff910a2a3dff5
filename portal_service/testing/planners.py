"""Planners for tests that must decide when a plan comes back."""

from __future__ import annotations

from portal_service.model.problem import Problem
from portal_service.planning.fast_downward import FastDownward


class JobQueue:
    """A planner that answers jobs only when collected (the worker pool's interface, minus the
    network), so the test decides when each plan comes back. The plans are Fast Downward's."""

    def __init__(self, problem: Problem):
        self.fd = FastDownward(problem)
        self.pending: list[int] = []
        self.done: dict[int, object] = {}
        self.stats: dict[str, int] = {}

    def plan(self, state):
        return self.fd.plan(state)

    def cached(self, state):
        return self.done.get(state)

    def submit(self, state):
        self.pending.append(state)

    def in_flight(self):
        return len(self.pending)

    def capacity(self):
        return 2

    def collect(self, timeout=0.0):
        out = [(s, self.fd.plan(s)) for s in self.pending]
        self.pending = []
        self.done.update(out)
        return out
