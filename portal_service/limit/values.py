"""Exact values at any belief: the optimal expected cost-to-go J*(b) and the action values
Q*(b, a), for measuring another planner's choices against the optimum at the beliefs *it*
reaches (which the optimal policy may never visit).

A belief is the tuple of (world, state) pairs consistent with a history, in world order, with
the worlds that reached their goal left out (as in :mod:`.exact`). In the search's integer
weights (each prior times a common power of two, ``scale``),

    J(b) = min_a Q(b, a),    Q(b, a) = W(b) c(a) + sum_o J(b_ao),    W(b) = sum_{w in b} P(w),

so J(b) is already weighted by the probability of reaching b: for a deterministic policy the
regrets Q(b, a_pi(b)) - J(b) summed over the beliefs it meets telescope to its expected cost
minus the optimum (times the total weight). :meth:`ExactValues.value` and :meth:`q_values`
divide by W(b) (the expected cost-to-go given b); the ``weighted_*`` methods do not.

J of a belief is :class:`.exact.ExactSearch`'s ``solve`` from that belief as the root of its
own level, memoised across calls, so the beliefs of one trajectory share most of their work.
"""

from __future__ import annotations

import math
import time
from fractions import Fraction

from portal_service.limit.exact import ExactSearch, LimitReached, make_distances
from portal_service.limit.policy import Belief
from portal_service.model.problem import Problem

INFINITY = math.inf


class ValueLimitReached(RuntimeError):
    """A limit (``which``: time, nodes or memory) stopped the search for an exact value."""

    def __init__(self, which: str):
        super().__init__(f"the exact search was stopped by its {which} limit")
        self.which = which


class ExactValues:
    """J* and Q* at any belief of ``problem``; ``time_limit`` and ``max_nodes`` cover every
    call together (a call that runs past them raises :class:`ValueLimitReached`). The time is
    the seconds spent searching only: a caller that runs a planner between two calls (as
    bench/lost_steps.py does, for many minutes) does not spend the search's limit."""

    def __init__(self, problem: Problem, distances=None, time_limit: float = 3600.0,
                 max_nodes: int = 50_000_000, memory_limit: float = 8192.0):
        self.problem = problem
        self.dist = distances if distances is not None else make_distances(problem)
        self.sim = self.dist.sim
        self._search = ExactSearch(problem, self.dist, max_nodes, time_limit, memory_limit)
        self._seconds_left = time_limit
        self.scale = self._search.scale
        self.prior = self._search.prior  # integer weights, one per world
        self.total = sum(self.prior)

    @property
    def start(self) -> Belief:
        """The belief before any action: every world in its initial state."""
        return self._search.root

    def weight(self, belief: Belief) -> int:
        return sum(self.prior[w] for w, _s in belief)

    def probability(self, belief: Belief) -> Fraction:
        """The prior probability of reaching ``belief`` (of the worlds it holds)."""
        return Fraction(self.weight(belief), self.total)

    def successors(self, belief: Belief, action: int) -> dict[int, Belief]:
        """Observation -> the belief after ``action`` (worlds that reach their goal leave it; an
        observation seen only by such worlds maps to the empty belief)."""
        sim = self.sim
        out: dict[int, list] = {}
        for w, s in belief:
            step = sim.step(s, action)
            group = out.setdefault(step.observation, [])
            if not sim.is_goal(step.state):
                group.append((w, step.state))
        return {o: tuple(g) for o, g in out.items()}

    def weighted_value(self, belief: Belief) -> int | float:
        """J*(b) in weight units (inf if some world of b cannot reach its goal)."""
        started = time.perf_counter()
        self._search.deadline = started + self._seconds_left
        try:
            value, solved = self._search.solve(tuple(belief), INFINITY)
        except LimitReached as stop:
            raise ValueLimitReached(stop.which) from None
        finally:
            self._seconds_left -= time.perf_counter() - started
        assert solved
        return value

    def weighted_q(self, belief: Belief, action: int) -> int | float:
        """Q*(b, a) in weight units: a's cost for every world of b, then the optimum onwards."""
        return (self.weight(belief) * self._search.cost[action]
                + sum(self.weighted_value(child) for child in self.successors(belief, action).values()))

    def weighted_clairvoyant(self, belief: Belief) -> int | float:
        """The clairvoyant bound of b in weight units: sum_{w in b} P(w) d*(s_w)."""
        return self._search.h([self.prior[w] for w, _s in belief], [s for _w, s in belief])

    def optimal_course(self, belief: Belief) -> tuple[int, ...]:
        """An optimal course from ``belief``: the actions that keep its worlds together, then the
        one that splits them by observation or finishes one (the whole plan for one world)."""
        if not belief:
            return ()
        self.weighted_value(belief)
        return self._search.exact[tuple(belief)].actions

    def actions(self, belief: Belief) -> tuple[int, ...]:
        """The actions the exact search considers at ``belief``: those some state can apply."""
        return self._search.actions(tuple(s for _w, s in belief))

    def weighted_q_values(self, belief: Belief) -> dict[int, int | float]:
        return {a: self.weighted_q(belief, a) for a in self.actions(belief)}

    def value(self, belief: Belief) -> Fraction | float:
        """The optimal expected cost-to-go given ``belief`` (0 for the empty belief)."""
        return _per_weight(self.weighted_value(belief), self.weight(belief))

    def q_values(self, belief: Belief) -> dict[int, Fraction | float]:
        """Action -> the expected cost of taking it at ``belief`` and acting optimally after."""
        w = self.weight(belief)
        return {a: _per_weight(q, w) for a, q in self.weighted_q_values(belief).items()}


def _per_weight(value, weight: int):
    if weight == 0:
        return Fraction(0)
    return Fraction(value, weight) if value < INFINITY else INFINITY
