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
An exit enters the open list with the lower bound W + sum_o h(b_ao). When it is the smallest
entry its children are solved (recursively, memoised by belief), but only as far as the exit
could still beat the next entry: a child's search stops once its f exceeds the slack left and
returns that f as a raised lower bound, and the exit re-enters with it. An exit whose children
are all solved re-enters with its exact cost; the first exact exit popped is optimal, since every
other entry's f is a lower bound on the cost through it. A level searched with a bound B
therefore returns either J(b) <= B, proven, or a lower bound L > B.

Three more cuts, each exact: a belief with one world is solved by that world's shortest plan
(J = P(w) d*(s_w)); an action that returns the same belief is pruned (a loop of positive cost
is never optimal), and so is a move within the level to a belief in which every action does
exactly what it does in the parent (sensing where all worlds agree that nothing is there, when
every next action clears "sensed here" again); and heuristic values are computed lazily (see
:class:`_ExactSearch`).

Costs are computed in exact integer arithmetic (each prior, a float and so a dyadic rational,
times a common power of two); only the final division to expected steps rounds.

Limits: ``max_nodes`` counts A* expansions over all levels, ``time_limit`` is wall seconds;
when either is hit :func:`exact_optimum` returns None (no unproven value is ever returned).

Measured on a 2-core machine, fresh caches, "optimal" = A* with LM-cut (``tests/test_bounds.py``;
almost all of the time is planner searches):

- teaser (2 worlds): 23.8 in 0.1 s (10 searches);
- elevator, 2 locations (8 worlds): low variance 54.33 in 18-22 s (567 searches), high
  variance 55.5 in 31 s (564 searches);
- office, 2 locations (8 worlds): low variance 34.74 in 87 s (816 searches), high variance
  38.0 in 200 s (1559 searches);
- 4 locations (64 worlds): out of reach; elevator, low variance, was not solved in 20 minutes
  (the clairvoyant bound, 38.5, takes 7 s).

With A* on h_max instead of LM-cut (2-3x faster searches on these domains, not a configuration
of the planning layer at the time of writing) the 2-location cases took 12 s and 24 s.
"""

from __future__ import annotations

import heapq
import itertools
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from fractions import Fraction

from portal_service.errors import PlannerError
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import FastDownward, PlanStatus
from portal_service.solvers.base import PlanFn

INFINITY = math.inf
# Parallel planner searches of the exact optimum (each is a subprocess; threads only wait).
DEFAULT_WORKERS = max(1, min(4, os.cpu_count() or 1))


def is_optimal(planner: PlanFn) -> bool:
    """Whether a planner promises shortest plans: a Fast Downward configuration named
    ``optimal...`` (admissible A*), or a planner that declares no configuration."""
    return str(getattr(planner, "config", "optimal")).startswith("optimal")


def optimal_planner(problem: Problem, planner: PlanFn | None) -> PlanFn:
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
    """

    def __init__(self, problem: Problem, planner: PlanFn | None = None, simulator: Simulator | None = None,
                 workers: int = 1):
        self.problem = problem
        self.planners: list[PlanFn] = [optimal_planner(problem, planner)]
        self.workers = max(1, workers)
        self.sim = simulator if simulator is not None else Simulator(problem)
        self._d: dict[int, int | float] = {}
        self._first: dict[int, int] = {}  # first action of a shortest plan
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
        self._record(state, self.planners[0].plan(state))
        return self._d[state]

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
                    self._record(s, self.planners[0].plan(s))
            return
        while len(self.planners) < min(self.workers, len(missing)):
            planner = FastDownward(self.problem, getattr(self.planners[0], "config", "optimal"))
            planner.template  # translate here: Fast Downward's translator is not thread-safe
            self.planners.append(planner)
        if isinstance(self.planners[0], FastDownward):
            self.planners[0].template  # the caller's planner, too, translates in this thread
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
        costs = [int(getattr(self.sim.actions[a], "cost", 1)) for a in result.plan]
        left = sum(costs)
        current = state
        for action, cost in zip(result.plan, costs):
            if current not in self._d:
                self._d[current] = left
                self._first[current] = action
            left -= cost
            current = self.sim.step(current, action).state
        self._d.setdefault(current, 0)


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
    cost: int | float  # J of the belief, in the search's integer weight units (inf: unsolvable)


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
            segment = self.policy[belief]
            if not segment.actions:
                raise ValueError(f"world {world}: the goal is unreachable under the optimal policy")
            for action in segment.actions:
                if simulator.is_goal(state):
                    break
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

    Heuristic values are computed lazily: a new belief enters the open list with the bound
    d*(s'_w) >= d*(s_w) - 1 (its parent's distances, one action earlier) for each world whose
    distance is not yet known, and its distances are searched, heaviest world first, only when
    it reaches the top of the open list (it re-enters after each batch of searches). Each such
    bound is a lower bound of the consistent h, so A* still closes every belief at its optimal g
    (and beliefs that never reach the top cost no search).

    A belief with a single world is solved outright: J = P(w) d*(s_w), by the world's shortest plan.
    A move within a level to a belief that is :meth:`dominated` by its parent is pruned.
    """

    def __init__(self, problem: Problem, planner: PlanFn | None, max_nodes: int, time_limit: float,
                 workers: int):
        self.problem = problem
        self.sim = Simulator(problem)
        self.dist = OptimalDistances(problem, planner, self.sim, workers=workers)
        self.workers = max(1, workers)
        # Exact integer weights: each prior (a float, hence a dyadic rational) times a common
        # power of two. Costs are then integers, compared without rounding, so every raised
        # lower bound is strictly larger and the search terminates.
        priors = [Fraction(p) for _w, p, _s in problem.iter_worlds()]
        self.scale = max(p.denominator for p in priors)
        self.prior = [int(p * self.scale) for p in priors]
        self.max_nodes = max_nodes
        self.deadline = time.perf_counter() + time_limit
        self.expansions = 0
        self.exact: dict[tuple[tuple[int, int], ...], Segment] = {}
        self.lower: dict[tuple[tuple[int, int], ...], int] = {}
        self._counter = itertools.count()

    # ---- heuristic ------------------------------------------------------------------------

    def h(self, weights: list[int], states: tuple[int, ...]) -> int | float:
        """sum_w P(w) d*(s_w), searching for any distance not yet known."""
        return sum(p * self.dist(s) for p, s in zip(weights, states))

    def h_lazy(self, weights, states, parents) -> int | float:
        """A lower bound of h without searching: d*(s_w), else d*(parent_w) - 1."""
        known = self.dist.known
        total = 0
        for p, s, q in zip(weights, states, parents):
            d = known(s)
            total += p * (d if d is not None else max(0, known(q) - 1))
        return total

    def refine(self, weights, states) -> bool:
        """Search the distances of the heaviest worlds still unknown; False if none were."""
        known = self.dist.known
        missing = sorted((i for i, s in enumerate(states) if known(s) is None), key=lambda i: -weights[i])
        if not missing:
            return False
        self.dist.prefetch([states[i] for i in missing[:self.workers]])
        return True

    # ---- search ---------------------------------------------------------------------------

    def actions(self, states: tuple[int, ...]) -> tuple[int, ...]:
        first = self.sim.applicable_actions(states[0])
        if all(self.sim.applicable_actions(s) == first for s in states[1:]):
            return first
        merged: set[int] = set()
        for s in states:
            merged.update(self.sim.applicable_actions(s))
        return tuple(sorted(merged))

    def outcomes(self, worlds: tuple[int, ...], states: tuple[int, ...]):
        """Per action, in action order: (action, False, next states) for a move within the level,
        (action, True, children beliefs) for an exit."""
        sim = self.sim
        out = []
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
            else:
                out.append((action, True, tuple(tuple(group) for group in groups.values() if group)))
        return out

    def dominated(self, states: tuple[int, ...], nxt: tuple[int, ...]) -> bool:
        """Whether every action at ``nxt`` does exactly what it does at ``states``.

        Then ``nxt`` (reached from ``states`` by an action that kept the level, so it taught
        nothing) offers nothing that ``states`` does not offer one step earlier, and no optimal
        policy goes through it. Typical case: sensing where every world agrees there is nothing,
        when every next action clears the "sensed here" flag again.
        """
        step = self.sim.step
        for action in self.actions(nxt):
            for s, t in zip(states, nxt):
                if step(s, action) != step(t, action):
                    return False
        return True

    def _solve_single(self, belief) -> tuple[int | float, bool]:
        (w, s), = belief
        d = self.dist(s)
        plan = self.dist.plan(s) if d < INFINITY else ()
        self.exact[belief] = Segment(plan, self.prior[w] * d)
        return self.exact[belief].cost, True

    def solve(self, belief: tuple[tuple[int, int], ...], bound: int | float) -> tuple[int | float, bool]:
        if not belief:
            return 0, True
        done = self.exact.get(belief)
        if done is not None:
            return done.cost, True
        if len(belief) == 1:
            return self._solve_single(belief)
        known = self.lower.get(belief, 0)
        if known > bound:
            return known, False
        if time.perf_counter() > self.deadline:
            raise _LimitReached
        worlds = tuple(w for w, _s in belief)
        weights = [self.prior[w] for w in worlds]
        total = sum(weights)
        start = tuple(s for _w, s in belief)
        self.dist.prefetch(start)
        h0 = self.h(weights, start)
        if h0 == INFINITY:
            self.exact[belief] = Segment((), INFINITY)
            return INFINITY, True
        # Open list entries: (f, -g, tie, kind, states, g, payload); among equal f the deeper
        # entry first. kind 0: a belief of this level (payload: parent states, action);
        # kind 1: an exit with lower bounds of its children (payload: action, children,
        # bounds); kind 2: an exit with its exact cost (payload: action).
        open_list = [(max(h0, known), 0, next(self._counter), 0, start, 0, (None, -1))]
        parent: dict[tuple[int, ...], tuple[tuple[int, ...] | None, int]] = {}
        while open_list:
            entry = heapq.heappop(open_list)
            f, _deeper, _tie, kind, states, g, payload = entry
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
                    tail = (2, states, g, action) if exact else (1, states, g, (action, children, tuple(bounds)))
                    heapq.heappush(open_list, (cost, -g, next(self._counter)) + tail)
                continue
            if states in parent:
                continue
            prev_states = payload[0]
            if prev_states is not None and self.refine(weights, states):
                heapq.heappush(open_list, (g + self.h_lazy(weights, states, prev_states),) + entry[1:])
                continue
            parent[states] = payload
            self.expansions += 1
            if self.expansions > self.max_nodes or time.perf_counter() > self.deadline:
                raise _LimitReached
            for action, is_exit, result in self.outcomes(worlds, states):
                if not is_exit:
                    if result in parent or self.dominated(states, result):
                        continue
                    hn = self.h_lazy(weights, result, states)
                    heapq.heappush(open_list, (g + total + hn, -g - total, next(self._counter), 0, result,
                                               g + total, (states, action)))
                    continue
                bounds = []
                for child in result:
                    if child in self.exact:
                        bounds.append(self.exact[child].cost)
                        continue
                    parents = [states[worlds.index(w)] for w, _s in child]
                    lazy = self.h_lazy([self.prior[w] for w, _s in child], tuple(s for _w, s in child), parents)
                    bounds.append(max(lazy, self.lower.get(child, 0)))
                cost = g + total + sum(bounds)
                if cost < INFINITY:
                    heapq.heappush(open_list, (cost, -g, next(self._counter), 1, states, g,
                                               (action, result, tuple(bounds))))
        self.exact[belief] = Segment((), INFINITY)
        return INFINITY, True


def exact_optimum(problem: Problem, planner: PlanFn | None = None, max_nodes: int = 200_000,
                  time_limit: float = 600.0, workers: int = DEFAULT_WORKERS) -> ExactResult | None:
    """The expected number of steps of the best policy, proven optimal; None if a limit is hit.

    ``planner`` must be optimal (None: a new ``FastDownward(problem, "optimal")``); with
    ``workers`` > 1, batches of distance searches also run on that many - 1 further planners of
    the same configuration. The belief graph is exponential in the number of worlds: see the
    module docstring for the recursion, the search and the instance sizes it solves.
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
    total = sum(search.prior)
    return ExactResult(value=value / total, clairvoyant=clairvoyant / total, expansions=search.expansions,
                       beliefs_solved=len(search.exact), seconds=time.perf_counter() - started,
                       planner_searches=search.dist.searches, distance_lookups=search.dist.lookups,
                       policy=search.exact)
