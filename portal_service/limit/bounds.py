"""Reference values for evaluation: the clairvoyant lower bound and the exact POMDP optimum.

Both count action costs (1 per action where the domain gives none, so steps, the paper's
measure; no discount), and both rest on the optimal distance of a fully known state,

    d*(s) = cost of a cheapest plan from s to the goal      (Fast Downward, A* with LM-cut),

which :class:`OptimalDistances` computes and caches. A cheapest plan's suffixes are cheapest
plans, so one search from s also gives d*(s_i) for every state s_i on its plan.

**Clairvoyant bound.** A robot told the hidden world w needs d*(I_w) steps, so

    C = sum_w P(w) d*(I_w)

is a lower bound on the expected number of steps of any policy (:func:`clairvoyant_bound`).

The exact optimum, its policy and the interval around it when a limit stops the search are in
:mod:`portal_service.limit.exact`; it takes its distances from :mod:`.statespace` where a
world's state space is small, and from :class:`OptimalDistances` where it is not.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

from portal_service.errors import PlannerError
from portal_service.limit.stopping import LimitReached, check_deadline, seconds_left
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward, PlanStatus
from portal_service.planning.planner import Planner

INFINITY = math.inf
# Parallel planner searches of the exact optimum (each is a subprocess; threads only wait).
DEFAULT_WORKERS = max(1, min(4, os.cpu_count() or 1))


def is_optimal(planner: Planner) -> bool:
    """Whether a planner promises shortest plans: a Fast Downward configuration named
    ``optimal...`` (admissible A*), or a planner that declares no configuration."""
    return str(getattr(planner, "config", "optimal")).startswith("optimal")


def optimal_planner(problem: Problem, planner: Planner | None) -> Planner:
    """The given planner if it is optimal, else a new ``FastDownward(problem, "optimal")``.

    A planner that declares a non-optimal configuration is refused: its plan lengths are not
    distances, and a bound built on them would not be a bound.
    """
    if planner is None:
        return FastDownward(problem, "optimal")
    if not is_optimal(planner):
        raise ValueError(f"bounds need shortest plans: planner configuration is "
                         f"{getattr(planner, 'config', None)!r}, not an optimal one")
    return planner


class OptimalDistances:
    """d*(s), the length of a shortest plan from a fully known state s to the goal; cached.

    Distances are ints (``math.inf`` for an unsolvable state). Each search fills the cache for
    every state along its plan (d*(s_i) = d*(s) - i). A planner timeout or error raises
    :class:`PlannerError`: a distance that is not known cannot be bounded. :meth:`prefetch`
    runs the searches of a batch of states on up to ``workers`` planners at once (threads; each
    search is a subprocess, so the threads only wait).

    ``deadline`` (a ``time.perf_counter`` value, or None): a search is given no more seconds
    than are left before it, and one that the shortened limit stops, or one that would start
    after it, raises :class:`~portal_service.limit.stopping.LimitReached`.
    """

    def __init__(self, problem: Problem, planner: Planner | None = None, simulator: Simulator | None = None,
                 workers: int = 1):
        self.problem = problem
        self.planners: list[Planner] = [optimal_planner(problem, planner)]
        self.workers = max(1, workers)
        self.sim = simulator if simulator is not None else Simulator(problem)
        self._d: dict[int, int | float] = {}
        self._first: dict[int, int] = {}  # first action of a shortest plan
        self.deadline: float | None = None
        self._time_limits: dict[int, float] = {}  # each planner's own time limit, by id
        self.searches = 0  # planner calls not answered by any cache
        self.lookups = 0
        self.hits = 0  # lookups answered by this cache or the planner's

    def __call__(self, state: int) -> int | float:
        self.lookups += 1
        d = self._d.get(state)
        if d is not None:
            self.hits += 1
            return d
        if self.sim.is_goal(state):
            self._d[state] = 0
            return 0
        self._record(state, self._search(self.planners[0], state))
        return self._d[state]

    def _search(self, planner: Planner, state: int):
        """One planner search, within the deadline."""
        if self.deadline is None or not hasattr(planner, "time_limit"):
            return planner.plan(state)
        check_deadline(self.deadline)
        base = self._time_limits.setdefault(id(planner), planner.time_limit)
        left = seconds_left(self.deadline)
        planner.time_limit = max(0.05, min(base, left))
        try:
            result = planner.plan(state)
        finally:
            planner.time_limit = base
        if result.status is PlanStatus.TIMEOUT and left < base:
            raise LimitReached("time")
        return result

    @property
    def planner_searches(self) -> int:
        """The planner calls made (the name :class:`StateSpaceDistances` gives them too)."""
        return self.searches

    def close(self) -> None:
        """End the planners' waiting search processes (before a fork: a child must not share
        them; the next search starts its own)."""
        for planner in self.planners:
            if hasattr(planner, "close"):
                planner.close()

    def known(self, state: int) -> int | float | None:
        """d*(state) if already cached, without searching."""
        return self._d.get(state)

    def plan(self, state: int) -> tuple[int, ...]:
        """A shortest plan from ``state`` (empty at a goal; raises if none exists)."""
        if self(state) == INFINITY:
            raise PlannerError("no plan exists from this state")
        plan = []
        while not self.sim.is_goal(state):
            action = self._first[state]
            plan.append(action)
            state = self.sim.step(state, action).state
        return tuple(plan)

    def prefetch(self, states) -> None:
        """Make sure d* of every state is cached, searching in parallel when there are several."""
        missing = list(dict.fromkeys(s for s in states if s not in self._d and not self.sim.is_goal(s)))
        if len(missing) < 2 or self.workers == 1:
            for s in missing:
                if s not in self._d:  # an earlier plan's suffix may have covered it
                    self._record(s, self._search(self.planners[0], s))
            return
        while len(self.planners) < min(self.workers, len(missing)):
            planner = FastDownward(self.problem, getattr(self.planners[0], "config", "optimal"))
            planner.template  # translate here: Fast Downward's translator is not thread-safe
            self.planners.append(planner)
        if isinstance(self.planners[0], FastDownward):
            self.planners[0].template  # the caller's planner, too, translates in this thread
        lanes = [missing[i::len(self.planners)] for i in range(len(self.planners))]
        with ThreadPoolExecutor(max_workers=len(self.planners)) as pool:
            results = list(pool.map(lambda job: [self._search(job[0], s) for s in job[1]], zip(self.planners, lanes)))
        for lane, lane_results in zip(lanes, results):
            for s, result in zip(lane, lane_results):
                self._record(s, result)

    def _record(self, state: int, result) -> None:
        if result.cached:
            self.hits += 1
        else:
            self.searches += 1
        if result.status is PlanStatus.UNSOLVABLE:
            self._d[state] = INFINITY
            return
        if result.status is not PlanStatus.PLAN:
            raise PlannerError(f"optimal planner gave no answer ({result.status.value}: {result.detail})")
        costs = [self.sim.cost(a) for a in result.plan]
        left = sum(costs)
        current = state
        for action, cost in zip(result.plan, costs):
            if current not in self._d:
                self._d[current] = left
                self._first[current] = action
            left -= cost
            current = self.sim.step(current, action).state
        self._d.setdefault(current, 0)


def clairvoyant_bound(problem: Problem, planner: Planner | None = None) -> tuple[float, list[float]]:
    """(sum_w P(w) d*(I_w), [d*(I_w) for each world in index order]).

    A lower bound on the expected number of steps of every policy: the robot is told the world.
    """
    dist = OptimalDistances(problem, planner)
    costs = []
    mean = 0.0
    for _w, p, state in problem.iter_worlds():
        d = dist(state)
        costs.append(d)
        mean += p * d
    return mean, costs
