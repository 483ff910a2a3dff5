"""Reference values for evaluation: the clairvoyant lower bound and the exact POMDP optimum.

Both count steps (every action costs 1, no discount), the paper's measure of performance, and
both rest on the optimal distance of a fully known state,

    d*(s) = length of a shortest plan from s to the goal      (Fast Downward, A* with LM-cut),

which :class:`OptimalDistances` computes and caches. A shortest plan's suffixes are shortest
plans, so one search from s also gives d*(s_i) = d*(s) - i for every state s_i on its plan.

**Clairvoyant bound.** A robot told the hidden world w needs d*(I_w) steps, so

    C = sum_w P(w) d*(I_w)

is a lower bound on the expected number of steps of any policy (:func:`clairvoyant_bound`).

**Exact optimum.** Transitions are deterministic and the hidden part is the world, so a belief
is the set of (world, current state) pairs still consistent with the history. A world whose
state satisfies the goal has finished (the episode of that world stops there) and leaves the
belief. Written with unnormalised weights P(w), the optimal expected cost is

    J(b) = 0                                                     if b is empty,
    J(b) = min_a [ W(b) + sum_o J(b_ao) ],    W(b) = sum_{w in b} P(w),

over the actions applicable in b (by the knowability rule all states of b agree; an action
that some state cannot apply fails there: state unchanged, observation FAILED). b_ao keeps the
worlds whose observation under a is o, with their successor states, minus the worlds that
reached the goal. The expected number of steps of the best policy is J(b0) / W(b0) = J(b0).

:func:`exact_optimum` computes J(b0) by a best-first AND/OR search that exploits the structure
of the belief graph. An action either

- keeps every world of b and gives a single observation: the belief moves *within its level*
  (same worlds, new states), an OR edge of cost W(b); or
- splits b (two or more observations) or finishes a world: every child has strictly fewer
  worlds, an AND exit of cost W(b) + sum_o J(b_ao).

Levels are therefore ordered by their world sets, the recursion between levels is acyclic, and
within one level J is a shortest-path problem (uniform edge cost W) to a virtual target reached
through the exits. Each level is solved by A* with

    h(b) = sum_{w in b} P(w) d*(s_w)      (the clairvoyant bound of b: admissible),

which is consistent (one action changes each d*(s_w) by at most 1, so h(b) <= W(b) + h(b')).
An exit enters the open list first with the lower bound W + sum_o h(b_ao) and is solved exactly
(recursively, memoised by belief) only when that bound is the smallest on the list; it then
re-enters with its exact cost. The first exact exit popped is optimal: every other entry's f is
a lower bound on the cost through it. An action that returns the same belief is pruned (a loop
of positive cost is never optimal). Exact up to floating-point rounding of the probabilities.

Limits: ``max_nodes`` counts A* expansions over all levels, ``time_limit`` is wall seconds;
when either is hit :func:`exact_optimum` returns None (no unproven value is ever returned).

Measured (this machine, 2 cores, fresh planner cache; see ``tests/test_bounds.py``):

- teaser (2 worlds): 23.8 steps, well under a second;
- office, 2 locations, low and high variance (8 worlds): MEASURED-OFFICE;
- elevator, 2 locations, low and high variance (8 worlds): MEASURED-ELEVATOR;
- 4 locations (64 worlds): MEASURED-FOUR.
"""

from __future__ import annotations

import heapq
import itertools
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from portal_service.errors import PlannerError
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward, PlanStatus
from portal_service.solvers.base import PlanFn

INFINITY = math.inf
# Parallel planner searches of the exact optimum (each is a subprocess; threads only wait).
DEFAULT_WORKERS = max(1, min(4, os.cpu_count() or 1))


def optimal_planner(problem: Problem, planner: PlanFn | None) -> PlanFn:
    """The given planner if it is optimal, else a new ``FastDownward(problem, "optimal")``.

    A planner that declares a non-optimal configuration is refused: its plan lengths are not
    distances, and a bound built on them would not be a bound.
    """
    if planner is None:
        return FastDownward(problem, "optimal")
    config = getattr(planner, "config", "optimal")
    if config != "optimal":
        raise ValueError(f"bounds need shortest plans: planner configuration is {config!r}, not 'optimal'")
    return planner


class OptimalDistances:
    """d*(s), the length of a shortest plan from a fully known state s to the goal; cached.

    Each search fills the cache for every state along its plan (d*(s_i) = d*(s) - i). An
    unsolvable state has d* = inf. A planner timeout or error raises :class:`PlannerError`:
    a distance that is not known cannot be bounded. :meth:`prefetch` runs the searches for a
    batch of states on ``workers`` planners at once (threads; each search is a subprocess).
    """

    def __init__(self, problem: Problem, planner: PlanFn | None = None, simulator: Simulator | None = None,
                 workers: int = 1):
        self.problem = problem
        self.planners: list[PlanFn] = [optimal_planner(problem, planner)]
        self.workers = max(1, workers)
        self.sim = simulator if simulator is not None else Simulator(problem)
        self._d: dict[int, float] = {}
        self.searches = 0  # planner searches actually run (not answered by any cache)
        self.lookups = 0
        self.hits = 0  # lookups answered by this cache or the planner's

    def __call__(self, state: int) -> float:
        self.lookups += 1
        d = self._d.get(state)
        if d is not None:
            self.hits += 1
            return d
        if self.sim.is_goal(state):
            self._d[state] = 0.0
            return 0.0
        self._record(state, self.planners[0].plan(state))
        return self._d[state]

    def known(self, state: int) -> float | None:
        """d*(state) if already cached, without searching."""
        return self._d.get(state)

    def prefetch(self, states) -> None:
        """Make sure d* of every state is cached, searching in parallel when it pays."""
        missing = list(dict.fromkeys(s for s in states if s not in self._d and not self.sim.is_goal(s)))
        if len(missing) < 2 or self.workers == 1:
            for s in missing:
                if s not in self._d:  # an earlier plan's suffix may have covered it
                    self._record(s, self.planners[0].plan(s))
            return
        while len(self.planners) < min(self.workers, len(missing)):
            self.planners.append(FastDownward(self.problem, "optimal"))
        lanes = [missing[i::len(self.planners)] for i in range(len(self.planners))]
        with ThreadPoolExecutor(max_workers=len(self.planners)) as pool:
            results = list(pool.map(lambda job: [job[0].plan(s) for s in job[1]], zip(self.planners, lanes)))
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
        n = len(result.plan)
        current = state
        for i, action in enumerate(result.plan):
            self._d.setdefault(current, float(n - i))
            current = self.sim.step(current, action).state
        self._d.setdefault(current, 0.0)


def clairvoyant_bound(problem: Problem, planner: PlanFn | None = None) -> tuple[float, list[float]]:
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


@dataclass(frozen=True)
class Segment:
    """What the optimal policy does in one belief: in-level actions, then the exit action."""

    actions: tuple[int, ...]  # the last one is the exit (splits the belief or finishes a world)
    cost: float  # J of the belief (unnormalised)


@dataclass
class ExactResult:
    """The optimum of the POMDP, proven by the search: ``value`` expected steps from the start."""

    value: float
    clairvoyant: float  # h(b0), for comparison
    expansions: int
    beliefs_solved: int
    seconds: float
    planner_searches: int
    distance_lookups: int
    policy: dict[tuple[tuple[int, int], ...], Segment] = field(repr=False, default_factory=dict)

    def first_segment(self, problem: Problem) -> Segment:
        """The start of the optimal policy: actions until the first split (or finished world)."""
        return self.policy[_root_belief(problem)]

    def steps_in_world(self, problem: Problem, simulator: Simulator, world: int) -> int:
        """Run the optimal policy in one world; the number of steps until that world's goal."""
        belief = _root_belief(problem)
        state = problem.initial_state(world)
        steps = 0
        while not simulator.is_goal(state):
            for action in self.policy[belief].actions:
                step = simulator.step(state, action)
                state = step.state
                steps += 1
                kept = []
                for w, s in belief:
                    other = simulator.step(s, action)
                    if other.observation == step.observation and not simulator.is_goal(other.state):
                        kept.append((w, other.state))
                belief = tuple(kept)
        return steps


def _root_belief(problem: Problem) -> tuple[tuple[int, int], ...]:
    return tuple((w, s) for w, _p, s in problem.iter_worlds())


class _LimitReached(Exception):
    pass


class _ExactSearch:
    """One run of the search: solved beliefs, lower bounds of unsolved ones, distances, limits.

    ``solve(b, bound)`` returns ``(J(b), True)`` when J(b) <= bound, else ``(L, False)`` with a
    lower bound ``bound < L <= J(b)``. A level's A* stops as soon as its smallest f exceeds the
    bound; an exit is solved only as far as it could still beat the next entry of the open list
    (its children in turn get the slack that is left), and re-enters with its raised lower bound
    otherwise. Distances are cached, so re-running a level with a larger bound repeats only cheap
    Python work, never a planner search.
    """

    def __init__(self, problem: Problem, planner: PlanFn | None, max_nodes: int, time_limit: float,
                 workers: int):
        self.problem = problem
        self.sim = Simulator(problem)
        self.dist = OptimalDistances(problem, planner, self.sim, workers=workers)
        self.prior = [p for _w, p, _s in problem.iter_worlds()]
        self.max_nodes = max_nodes
        self.deadline = time.perf_counter() + time_limit
        self.expansions = 0
        self.exact: dict[tuple[tuple[int, int], ...], Segment] = {}
        self.lower: dict[tuple[tuple[int, int], ...], float] = {}
        self._counter = itertools.count()

    def h(self, weights: list[float], states: tuple[int, ...]) -> float:
        return sum(p * self.dist(s) for p, s in zip(weights, states))

    def actions(self, states: tuple[int, ...]) -> tuple[int, ...]:
        first = self.sim.applicable_actions(states[0])
        if all(self.sim.applicable_actions(s) == first for s in states[1:]):
            return first
        merged: set[int] = set()
        for s in states:
            merged.update(self.sim.applicable_actions(s))
        return tuple(sorted(merged))

    def _expand(self, worlds: tuple[int, ...], states: tuple[int, ...]):
        """Per action: ("level", next states) or ("exit", children beliefs), in action order."""
        sim = self.sim
        out = []
        wanted = []
        for action in self.actions(states):
            groups: dict[int, list[tuple[int, int]]] = {}
            finished = False
            successors = []
            for w, s in zip(worlds, states):
                step = sim.step(s, action)
                successors.append(step.state)
                if sim.is_goal(step.state):
                    finished = True
                    groups.setdefault(step.observation, [])
                else:
                    groups.setdefault(step.observation, []).append((w, step.state))
            if len(groups) == 1 and not finished:
                nxt = tuple(successors)
                if nxt != states:  # same belief back: no progress, never optimal
                    out.append((action, False, nxt))
                    wanted.extend(nxt)
            else:
                children = tuple(tuple(group) for group in groups.values() if group)
                out.append((action, True, children))
                wanted.extend(s for child in children for _w, s in child)
        self.dist.prefetch(wanted)
        return out

    def solve(self, belief: tuple[tuple[int, int], ...], bound: float) -> tuple[float, bool]:
        if not belief:
            return 0.0, True
        done = self.exact.get(belief)
        if done is not None:
            return done.cost, True
        known = self.lower.get(belief, 0.0)
        if known > bound:
            return known, False
        worlds = tuple(w for w, _s in belief)
        weights = [self.prior[w] for w in worlds]
        total = sum(weights)
        start = tuple(s for _w, s in belief)
        self.dist.prefetch(start)
        h0 = self.h(weights, start)
        if h0 == INFINITY:
            self.exact[belief] = Segment((), INFINITY)
            return INFINITY, True
        # Open list entries: (f, tie, kind, states, g, payload). kind 0: a belief of this level
        # (payload: parent states, action); kind 1: an exit with lower bounds of its children
        # (payload: action, children, bounds); kind 2: an exit with its exact cost (payload: action).
        open_list = [(max(h0, known), next(self._counter), 0, start, 0.0, (None, -1))]
        parent: dict[tuple[int, ...], tuple[tuple[int, ...] | None, int]] = {}
        while open_list:
            f, _tie, kind, states, g, payload = heapq.heappop(open_list)
            if f > bound:
                self.lower[belief] = max(known, f)
                return self.lower[belief], False
            if kind == 2:
                path = [payload]
                node = states
                while True:
                    prev, action = parent[node]
                    if prev is None:
                        break
                    path.append(action)
                    node = prev
                self.exact[belief] = Segment(tuple(reversed(path)), f)
                self.lower.pop(belief, None)
                return f, True
            if kind == 1:
                action, children, bounds = payload
                next_f = min(open_list[0][0] if open_list else INFINITY, bound)
                slack = next_f - g - total
                bounds = list(bounds)
                for i, child in enumerate(children):
                    value, solved = self.solve(child, slack - (sum(bounds) - bounds[i]))
                    bounds[i] = value
                    if not solved or sum(bounds) > slack:
                        break  # this exit cannot win now; it re-enters with raised bounds
                exact = all(child in self.exact for child in children)
                cost = g + total + sum(bounds)
                if cost < INFINITY:
                    entry = (2, states, g, action) if exact else (1, states, g, (action, children, tuple(bounds)))
                    heapq.heappush(open_list, (cost, next(self._counter)) + entry)
                continue
            if states in parent:
                continue
            parent[states] = payload
            self.expansions += 1
            if self.expansions > self.max_nodes or time.perf_counter() > self.deadline:
                raise _LimitReached
            for action, is_exit, result in self._expand(worlds, states):
                if not is_exit:
                    if result in parent:
                        continue
                    hn = self.h(weights, result)
                    if hn < INFINITY:
                        heapq.heappush(open_list, (g + total + hn, next(self._counter), 0, result, g + total,
                                                   (states, action)))
                    continue
                bounds = tuple(max(self.h([self.prior[w] for w, _s in child], tuple(s for _w, s in child)),
                                   self.exact[child].cost if child in self.exact else self.lower.get(child, 0.0))
                               for child in result)
                cost = g + total + sum(bounds)
                if cost < INFINITY:
                    heapq.heappush(open_list, (cost, next(self._counter), 1, states, g, (action, result, bounds)))
        self.exact[belief] = Segment((), INFINITY)
        return INFINITY, True


def exact_optimum(problem: Problem, planner: PlanFn | None = None, max_nodes: int = 200_000,
                  time_limit: float = 600.0, workers: int = DEFAULT_WORKERS) -> ExactResult | None:
    """The expected number of steps of the best policy, proven optimal; None if a limit is hit.

    See the module docstring for the recursion, the search and the measured instance sizes.
    """
    started = time.perf_counter()
    search = _ExactSearch(problem, planner, max_nodes, time_limit, workers)
    root = _root_belief(problem)
    try:
        search.dist.prefetch([s for _w, s in root])
        clairvoyant = search.h(search.prior, tuple(s for _w, s in root))
        value, solved = search.solve(root, INFINITY)
    except _LimitReached:
        return None
    assert solved
    return ExactResult(value=value, clairvoyant=clairvoyant, expansions=search.expansions,
                       beliefs_solved=len(search.exact), seconds=time.perf_counter() - started,
                       planner_searches=search.dist.searches, distance_lookups=search.dist.lookups,
                       policy=search.exact)
