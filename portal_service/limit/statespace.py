"""d*(s) by Dijkstra in the simulator's own state space, where that space is small enough.

A world's state space is every state reachable from one state by the ground actions. When the
reachable set of a queried state is closed within ``max_states`` states, one backward Dijkstra
over it (from the goal states, edge cost the action's cost) gives the exact d* of every one of
them at once, in the simulator's semantics (so conditional effects and costs hold by
construction), without a planner call. States whose d* is already known end the enumeration
(their value is exact), so the later enumerations of the same world are short.

Where the reachable set is too large (the office domain: millions of states, because items can
be put on any table), the first enumeration that overflows switches every later query to the
planner-based :class:`~portal_service.limit.bounds.OptimalDistances` (Fast Downward, A* with
LM-cut): an overflow says the domain is of that kind, and trying again would cost as much again.

``costs`` replaces the actions' costs (e.g. slip-adjusted ones, c / (1 - fail), floats): then d*
is the cheapest expected cost of a robot that knows its world and repeats each slipped action;
the planner fallback knows only the domain's own costs, so such a source refuses to overflow.
``deadline`` (a ``time.perf_counter`` value, or None) is checked as states are enumerated and
handed to the planner fallback; past it, :class:`~portal_service.limit.stopping.LimitReached`.
"""

from __future__ import annotations

import heapq
import math
import time

from portal_service.errors import PlannerError
from portal_service.limit.stopping import check_deadline
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

INFINITY = math.inf
DEFAULT_MAX_STATES = 150_000
# States enumerated between two looks at the deadline.
CHECK_EVERY = 2048


def action_costs(problem: Problem) -> list[int]:
    """Each ground action's integer cost (1 where the domain gives none)."""
    return [a.cost for a in problem.task.actions]


class StateSpaceDistances:
    """d*(s) for fully known states, cached, with the interface of ``OptimalDistances``.

    ``planner`` (optional, optimal) is used only after an overflow; without one, a new
    ``FastDownward(problem, "optimal")`` is made then.
    """

    def __init__(self, problem: Problem, simulator: Simulator | None = None, planner=None,
                 max_states: int = DEFAULT_MAX_STATES, costs=None):
        self.problem = problem
        self.sim = simulator if simulator is not None else Simulator(problem)
        self.own_costs = costs is None
        self.cost = action_costs(problem) if costs is None else list(costs)
        self.max_states = max_states
        self._deadline: float | None = None
        self._planner = planner
        self._fallback = None
        self._d: dict[int, int | float] = {}
        self._first: dict[int, int] = {}
        self.searches = 0  # state-space enumerations (the planner's, after an overflow: planner_searches)
        self.enumerated = 0  # states enumerated
        self.lookups = 0
        self.hits = 0  # lookups answered by a d* already known
        self.seconds = 0.0
        self.overflowed = False

    @property
    def method(self) -> str:
        return "fast-downward" if self.overflowed else "state-space"

    @property
    def deadline(self) -> float | None:
        return self._deadline

    @deadline.setter
    def deadline(self, value: float | None) -> None:
        self._deadline = value
        if self._fallback is not None:
            self._fallback.deadline = value

    def known(self, state: int):
        d = self._d.get(state)
        if d is None and self._fallback is not None:
            d = self._fallback.known(state)
        return d

    def __call__(self, state: int):
        self.lookups += 1
        d = self.known(state)
        if d is not None:
            self.hits += 1
            return d
        if self.sim.is_goal(state):
            self._d[state] = 0
            return 0
        if not self.overflowed:
            check_deadline(self._deadline)
            started = time.perf_counter()
            closed = self._enumerate(state)
            self.seconds += time.perf_counter() - started
            if closed:
                return self._d[state]
        return self._planner_distances()(state)

    def closes(self, state: int) -> bool:
        """Whether d*(state) comes from the state space (enumerating it now if it must), never
        from the planner: False once a space has overflowed."""
        if state in self._d or self.sim.is_goal(state):
            return True
        if self.overflowed:
            return False
        started = time.perf_counter()
        closed = self._enumerate(state)
        self.seconds += time.perf_counter() - started
        return closed

    def prefetch(self, states) -> None:
        for s in states:
            self(s)

    def plan(self, state: int) -> tuple[int, ...]:
        """A shortest (cheapest) plan from ``state``; raises PlannerError if none exists."""
        if self(state) == INFINITY:
            raise PlannerError("no plan exists from this state")
        if self._fallback is not None and state not in self._d:
            return self._fallback.plan(state)
        plan = []
        while not self.sim.is_goal(state):
            if state not in self._d and self._fallback is not None:
                return tuple(plan) + self._fallback.plan(state)
            action = self._first[state]
            plan.append(action)
            state = self.sim.step(state, action).state
        return tuple(plan)

    def _planner_distances(self):
        if self._fallback is None:
            if not self.own_costs:
                raise PlannerError(f"more than {self.max_states} states: a planner knows only the domain's costs")
            from portal_service.limit.bounds import OptimalDistances

            self._fallback = OptimalDistances(self.problem, self._planner, self.sim)
            self._fallback.deadline = self._deadline
        return self._fallback

    @property
    def planner_searches(self) -> int:
        return 0 if self._fallback is None else self._fallback.searches

    def close(self) -> None:
        """End the planner fallback's waiting search processes (see ``OptimalDistances.close``)."""
        if self._fallback is not None:
            self._fallback.close()

    def _enumerate(self, start: int) -> bool:
        """Enumerate the states reachable from ``start`` (stopping at states of known d*) and
        solve them by backward Dijkstra; False (nothing recorded) if more than ``max_states``."""
        sim, cost, known, deadline = self.sim, self.cost, self._d, self._deadline
        preds: dict[int, list[tuple[int, int]]] = {start: []}
        order = [start]
        goals = []
        i = 0
        while i < len(order):
            s = order[i]
            i += 1
            if i % CHECK_EVERY == 0:
                check_deadline(deadline)
            if s in known:
                continue
            if sim.is_goal(s):
                goals.append(s)
                continue
            for a, t in sim.successors(s):
                if t == s:
                    continue
                lst = preds.get(t)
                if lst is None:
                    if len(order) >= self.max_states:
                        self.overflowed = True
                        return False
                    preds[t] = lst = []
                    order.append(t)
                lst.append((s, a))
        self.searches += 1
        self.enumerated += len(order)
        dist: dict[int, int | float] = {}
        best: dict[int, tuple[int, int]] = {}  # state -> (tentative d*, first action), least first
        heap = [(0, g) for g in goals] + [(known[s], s) for s in order if s in known and known[s] < INFINITY]
        heapq.heapify(heap)
        popped = 0
        while heap:
            d, t = heapq.heappop(heap)
            popped += 1
            if popped % CHECK_EVERY == 0:
                check_deadline(deadline)
            if t in dist:
                continue
            dist[t] = d
            for s, a in preds[t]:
                if s in dist or s in known:
                    continue
                candidate = (d + cost[a], a)
                if s not in best or candidate < best[s]:
                    best[s] = candidate
                    heapq.heappush(heap, (candidate[0], s))
        for s in order:
            if s in known:
                continue
            known[s] = dist.get(s, INFINITY)
            if s in best and known[s] < INFINITY:
                self._first[s] = best[s][1]
        return True
