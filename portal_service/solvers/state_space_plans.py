"""Plans from a world's own state space, where it closes: POrTAL's ``plans="state-space"``.

A particle is a whole world. Where the states reachable from it close within a bound (the
elevator's do, a few thousand per world; the office's do not, since items can go on any table),
one backward Dijkstra in the simulator's own semantics gives every state of that space its
cheapest plan (:class:`~portal_service.limit.statespace.StateSpaceDistances`), so later requests
are lookups: no Fast Downward job at all. The first space that does not close switches every
later request to the given planner (Fast Downward, or the worker pool), as trying again would
cost as much again. The plans are cheapest plans, where the planner's (satisficing) need not be.
"""

from __future__ import annotations

from portal_service.limit.statespace import DEFAULT_MAX_STATES, INFINITY, StateSpaceDistances
from portal_service.planning.result import PlanStatus, SearchResult


class StateSpacePlans:
    """A :class:`~portal_service.planning.planner.Planner` that answers from state spaces where
    they close and asks ``planner`` where they do not."""

    def __init__(self, problem, simulator, planner, max_states: int = DEFAULT_MAX_STATES):
        self.space = StateSpaceDistances(problem, simulator, max_states=max_states)
        self.sim = simulator
        self.planner = planner
        self.stats = {"calls": 0, "state_space": 0, "planner": 0, "cache_hits": 0}

    def plan(self, state: int) -> SearchResult:
        self.stats["calls"] += 1
        if not self.space.closes(state):
            self.stats["planner"] += 1
            return self.planner.plan(state)
        self.stats["state_space"] += 1
        if self.space(state) == INFINITY:
            return SearchResult(PlanStatus.UNSOLVABLE, path="state-space")
        plan = self.space.plan(state)
        return SearchResult(PlanStatus.PLAN, plan, path="state-space", cost=self.sim.plan_cost(plan))
