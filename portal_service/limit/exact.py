"""The exact POMDP optimum, and an interval [lower, upper] around it when a limit stops the search.

Costs are action costs (1 each where the domain gives none: then cost = steps), undiscounted.
Transitions are deterministic and the hidden part is the world, so a belief is the set of
(world, current state) pairs consistent with the history; a world whose state satisfies the goal
has finished and leaves the belief. With unnormalised weights P(w),

    J(b) = 0                                                     if b is empty,
    J(b) = min_a [ W(b) c(a) + sum_o J(b_ao) ],    W(b) = sum_{w in b} P(w),

over the actions applicable in b (an action some state cannot apply fails there: state
unchanged, observation FAILED). The expected cost of the best policy is J(b0) / W(b0).

An action either keeps every world of b together with none finished (a move *within the level*
of b's world set, an OR edge of cost W(b) c(a)), or splits b by observation or finishes a world
(an *exit*: every child has strictly fewer worlds). Levels are ordered by their world sets, so
the recursion between levels is acyclic, and within a level J is a shortest-path problem to a
virtual target reached through the exits. Each level is solved by A* under

    h(b) = sum_{w in b} P(w) d*(s_w)      (the clairvoyant bound of b: admissible, consistent),

d* being the cost of a cheapest plan of the fully known state (:mod:`.statespace`, or Fast
Downward where the state space is too large). An exit enters the open list with the lower bound
W c + sum_o h(b_ao); when it is the smallest entry its children are solved (recursively,
memoised by belief) only as far as the exit could still beat the next entry: a child's search
stops once its f exceeds the slack left and returns that f as a raised lower bound, and the exit
re-enters with it. The first exit popped with all children exact is optimal.

Exact cuts: a belief with one world is solved by that world's cheapest plan; an action that
returns the same belief is pruned (a loop of positive cost is never optimal), and so is a move
within the level to a belief in which every action does exactly what it does in the parent.
Heuristic values are lazy: a new belief enters with d*(parent) - c(a) for each world whose d*
is not known yet, and its distances are computed only when it reaches the top of the open list.
Weights are exact integers (each prior, a float and so a dyadic rational, times a common power
of two); only the final division rounds.

**Limits.** ``max_nodes`` (A* expansions over all levels), ``time_limit`` (wall seconds) and
``memory_limit`` (MB of peak resident memory) each stop the search. Then the result is an
interval: the lower bound is the largest f the root's open list had reached (never below the
clairvoyant bound), and the upper bound is the exact value, over every world, of the policy that
follows the search's solved beliefs where it has them and otherwise the cheapest plan of one
world (the best of three rules for choosing it) until the worlds' observations part
(:func:`policy.complete_policy`).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

from portal_service.limit.policy import Belief, PolicyTree, Segment, complete_policy
from portal_service.limit.relevance import project, projected
from portal_service.limit.statespace import DEFAULT_MAX_STATES, StateSpaceDistances, action_costs
from portal_service.limit.stopping import LIMIT_FLAGS, LimitReached, peak_mb
from portal_service.limit.tabular import DEFAULT_MAX_CELLS, TableUnavailable, TabularDistances
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

__all__ = ["ExactSearch", "LimitResult", "LimitReached", "LIMIT_FLAGS", "make_distances", "optimum",
           "exact_optimum"]

INFINITY = math.inf
log = logging.getLogger(__name__)


@dataclass
class LimitResult:
    """What the search proved: ``lower <= optimum <= upper`` (equal when ``solved``), in expected
    cost from the start; ``stopped_by`` names the limit that ended an unsolved search."""

    solved: bool
    lower: float
    upper: float
    clairvoyant: float
    stopped_by: str | None
    expansions: int
    beliefs_solved: int
    seconds: float
    distances: dict
    policy: PolicyTree | None = field(repr=False)  # None: the completion did not finish in time
    clairvoyant_worlds: int | None = None  # worlds in the clairvoyant sum (fewer: cut by the time limit)
    method: str = "exact"  # the search whose result this is (:data:`.interval.METHODS`)
    runs: list = field(default_factory=list)  # each search's own result, where several ran (:class:`.interval.Run`)

    @property
    def value(self) -> float | None:
        return self.lower if self.solved else None

    @property
    def flag(self) -> str | None:
        return LIMIT_FLAGS.get(self.stopped_by)

    def first_segment(self, problem: Problem) -> Segment:
        return self.policy.segments[self.policy.root]

    def steps_in_world(self, problem: Problem, simulator: Simulator, world: int) -> int:
        """Steps (actions) the policy takes in ``world`` until its goal."""
        return len(self.policy.run(simulator, problem, world))


class ExactSearch:
    """One run of the search: solved beliefs, lower bounds of unsolved ones, distances, limits.

    ``solve(b, bound)`` returns ``(J(b), True)`` when J(b) <= bound, else ``(L, False)`` with a
    lower bound ``bound < L <= J(b)``.
    """

    def __init__(self, problem: Problem, dist, max_nodes: int, time_limit: float, memory_limit: float):
        self.problem = problem
        self.sim = dist.sim
        self.dist = dist
        self.cost = action_costs(problem)
        priors = [Fraction(p) for _w, p, _s in problem.iter_worlds()]
        self.scale = max(p.denominator for p in priors)
        self.prior = [int(p * self.scale) for p in priors]
        self.max_nodes = max_nodes
        self.deadline = time.perf_counter() + time_limit
        self.memory_limit = memory_limit
        self.expansions = 0
        self.exact: dict[Belief, Segment] = {}
        self.lower: dict[Belief, int] = {}
        self.root: Belief = tuple((w, project(self.sim, s)) for w, _p, s in problem.iter_worlds())
        self.root_lower = 0
        self._counter = itertools.count()
        self._expansions: dict[tuple, list] = {}

    @property
    def deadline(self) -> float:
        return self._deadline

    @deadline.setter
    def deadline(self, value: float) -> None:
        """The search's deadline is its distances' too (a distance computed past it stops it)."""
        self._deadline = value
        self.dist.deadline = value

    def _check(self) -> None:
        if self.expansions > self.max_nodes:
            raise LimitReached("nodes")
        if time.perf_counter() > self._deadline:
            raise LimitReached("time")
        if self.expansions % 512 == 0 and peak_mb() > self.memory_limit:
            raise LimitReached("memory")

    def h(self, weights, states):
        return sum(p * self.dist(s) for p, s in zip(weights, states))

    def h_lazy(self, weights, states, parents, cost: int):
        """A lower bound of h without computing: d*(s_w), else d*(parent_w) - c(a)."""
        known = self.dist.known
        total = 0
        for p, s, q in zip(weights, states, parents):
            d = known(s)
            if d is None:
                dq = known(q)
                d = 0 if dq is None else max(0, dq - cost)
            total += p * d
        return total

    def refine(self, weights, states) -> bool:
        """Compute the distance of the heaviest world still unknown; False if none was."""
        known = self.dist.known
        missing = [i for i, s in enumerate(states) if known(s) is None]
        if not missing:
            return False
        self.dist(states[max(missing, key=lambda i: weights[i])])
        return True

    def parent_states(self, worlds, states, child) -> list[int]:
        """The state each world of an exit's ``child`` had in the belief (``worlds``, ``states``)
        the exit left."""
        return [states[worlds.index(w)] for w, _s in child]

    def actions(self, states):
        first = self.sim.applicable_actions(states[0])
        if all(self.sim.applicable_actions(s) == first for s in states[1:]):
            return first
        merged: set[int] = set()
        for s in states:
            merged.update(self.sim.applicable_actions(s))
        return tuple(sorted(merged))

    def outcomes(self, worlds, states):
        """Per action, in action order: (action, False, next states) for a move within the
        level, (action, True, children beliefs) for an exit."""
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
                if nxt != states:
                    out.append((action, False, nxt))
            else:
                out.append((action, True, tuple(tuple(g) for g in groups.values() if g)))
        return out

    def expansion(self, worlds, states):
        """:meth:`outcomes` without the dominated moves, kept: a level is searched again each
        time its bound is raised, and these depend on the states alone."""
        key = (worlds, states)
        out = self._expansions.get(key)
        if out is None:
            out = [o for o in self.outcomes(worlds, states) if o[1] or not self.dominated(states, o[2])]
            self._expansions[key] = out
        return out

    def dominated(self, states, nxt, effect=None) -> bool:
        """Whether every action at ``nxt`` does exactly what it does at ``states`` (then ``nxt``,
        reached by a move that taught nothing, offers nothing ``states`` does not offer earlier).
        What an action does is ``effect(state, action)``: by default the deterministic step."""
        step = effect or self.sim.step
        for action in self.actions(nxt):
            for s, t in zip(states, nxt):
                if step(s, action) != step(t, action):
                    return False
        return True

    def _solve_single(self, belief):
        (w, s), = belief
        d = self.dist(s)
        plan = self.dist.plan(s) if d < INFINITY else ()
        self.exact[belief] = Segment(plan, self.prior[w] * d)
        return self.exact[belief].cost, True

    def solve_root(self) -> tuple[float | None, str | None]:
        """The root's exact value and None, or None and the limit that stopped the search."""
        try:
            value, solved = self.solve(self.root, INFINITY)
        except LimitReached as stop:
            return None, stop.which
        assert solved
        return value, None

    def proven_lower(self) -> float:
        """What a search stopped by a limit has proved the root's value to be at least (in the
        prior's units): the best of the root's own bound and its stored lower bound."""
        return max(self.root_lower, self.lower.get(self.root, 0))

    def completed(self, problem: Problem, value: float | None, stopped_by: str | None,
                  completion_deadline: float | None, floor: float = 0) -> tuple[float, float, PolicyTree | None]:
        """After :meth:`solve_root` gave ``value`` (or ``stopped_by``): its policy completed by the
        rules before ``completion_deadline``, as (lower, upper, the policy or None), the ends per
        unit of prior. A stopped search's lower end is the best of its own bounds and ``floor``
        (in the prior's units: the weighted clairvoyant); a policy not completed in time leaves
        the upper end infinite."""
        total = sum(self.prior)
        self.dist.deadline = completion_deadline
        try:
            tree = complete_policy(problem, self.sim, self.dist, self.exact, self.prior, self.cost, self.scale,
                                   completion_deadline)
            upper = tree.value / total
        except LimitReached:
            tree, upper = None, INFINITY
        if stopped_by is None:
            lower = upper = value / total
        else:
            lower = max(floor, self.proven_lower()) / total
        return lower, upper, tree

    def solve(self, belief: Belief, bound):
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
        self._check()
        is_root = belief == self.root
        worlds = tuple(w for w, _s in belief)
        weights = [self.prior[w] for w in worlds]
        total = sum(weights)
        start = tuple(s for _w, s in belief)
        self.dist.prefetch(start)
        h0 = self.h(weights, start)
        if h0 == INFINITY:
            self.exact[belief] = Segment((), INFINITY)
            return INFINITY, True
        cost = self.cost
        # Entries: (f, -g, tie, kind, states, g, payload); among equal f the deeper first.
        # kind 0: a belief of this level (payload: parent states, action); kind 1: an exit with
        # lower bounds of its children (payload: action, children, bounds); kind 2: an exit with
        # its exact cost (payload: action).
        open_list = [(max(h0, known), 0, next(self._counter), 0, start, 0, (None, -1))]
        parent: dict[tuple[int, ...], tuple] = {}
        while open_list:
            entry = heapq.heappop(open_list)
            f, _deeper, _tie, kind, states, g, payload = entry
            if is_root and f > self.root_lower:
                self.root_lower = f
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
                self._check()  # an exit may be raised many times between two expansions
                action, children, bounds = payload
                next_f = min(open_list[0][0] if open_list else INFINITY, bound)
                slack = next_f - g - total * cost[action]
                bounds = list(bounds)
                for i, child in enumerate(children):
                    value, solved = self.solve(child, slack - (sum(bounds) - bounds[i]))
                    bounds[i] = value
                    if not solved or sum(bounds) > slack:
                        break  # this exit cannot win now; it re-enters with raised bounds
                exact = all(child in self.exact for child in children)
                through = g + total * cost[action] + sum(bounds)
                if through < INFINITY:
                    tail = (2, states, g, action) if exact else (1, states, g, (action, children, tuple(bounds)))
                    heapq.heappush(open_list, (through, -g, next(self._counter)) + tail)
                continue
            if states in parent:
                continue
            prev_states, via = payload
            if prev_states is not None and self.refine(weights, states):
                heapq.heappush(open_list, (g + self.h_lazy(weights, states, prev_states, cost[via]),) + entry[1:])
                continue
            parent[states] = payload
            self.expansions += 1
            self._check()
            for action, is_exit, result in self.expansion(worlds, states):
                step = total * cost[action]
                if not is_exit:
                    if result in parent:
                        continue
                    hn = self.h_lazy(weights, result, states, cost[action])
                    heapq.heappush(open_list, (g + step + hn, -g - step, next(self._counter), 0, result,
                                               g + step, (states, action)))
                    continue
                bounds = []
                for child in result:
                    if child in self.exact:
                        bounds.append(self.exact[child].cost)
                        continue
                    parents = self.parent_states(worlds, states, child)
                    lazy = self.h_lazy([self.prior[w] for w, _s in child], tuple(s for _w, s in child), parents,
                                       cost[action])
                    bounds.append(max(lazy, self.lower.get(child, 0)))
                through = g + step + sum(bounds)
                if through < INFINITY:
                    heapq.heappush(open_list, (through, -g, next(self._counter), 1, states, g,
                                               (action, result, tuple(bounds))))
        self.exact[belief] = Segment((), INFINITY)
        return INFINITY, True


def make_distances(problem: Problem, simulator: Simulator | None = None, planner=None,
                   max_states: int = DEFAULT_MAX_STATES, max_cells: int = DEFAULT_MAX_CELLS,
                   deadline: float | None = None, costs=None, relevant_only: bool = False):
    """The fastest exact d* that fits the problem: the table over the translator's variables
    (:mod:`.tabular`), else Dijkstra in each world's state space, which falls back to Fast
    Downward where that space is too large (:mod:`.statespace`). ``deadline`` bounds the
    table's sweeps and every later distance; ``costs`` replaces the actions' costs.

    ``relevant_only``: where there is no table, the state spaces are those of the atoms
    something reads (:mod:`.relevance`); the source's ``sim`` is then a projection, and the
    searches take their states from it."""
    sim = simulator if simulator is not None else Simulator(problem)
    try:
        return TabularDistances(problem, sim, max_cells, deadline=deadline, costs=costs)
    except TableUnavailable as why:
        log.info("distances by state space, not a table: %s", why)
    if relevant_only:
        sim = projected(sim)
    dist = StateSpaceDistances(problem, sim, planner, max_states, costs=costs)
    dist.deadline = deadline
    return dist


def distance_figures(dist) -> dict:
    """What a distance source did, for reports: its method, enumerations, states, planner calls."""
    return {"method": dist.method, "enumerations": dist.searches, "states": dist.enumerated,
            "planner_searches": dist.planner_searches, "lookups": dist.lookups}


def weighted_clairvoyant(search: "ExactSearch", deadline: float | None = None) -> tuple[int | float, int]:
    """(sum_w P(w) d*(I_w) in the search's weight units over the worlds whose d* was had before
    ``deadline``, those worlds' count). The likeliest worlds go first, so a sum cut short by
    the deadline is a lower bound of the clairvoyant bound that holds most of the weight."""
    order = sorted(range(len(search.root)), key=lambda i: (-search.prior[search.root[i][0]], i))
    total, done = 0, 0
    saved = search.dist.deadline
    search.dist.deadline = deadline
    try:
        for i in order:
            w, s = search.root[i]
            total += search.prior[w] * search.dist(s)
            done += 1
    except LimitReached:
        pass
    finally:
        search.dist.deadline = saved
    return total, done


def optimum(problem: Problem, max_nodes: int = 10_000_000, time_limit: float = 600.0,
            memory_limit: float = 4096.0, planner=None, max_states: int = DEFAULT_MAX_STATES,
            max_cells: int = DEFAULT_MAX_CELLS, distances=None, on_clairvoyant=None,
            completion_grace: float | None = None) -> LimitResult:
    """The exact optimum with its policy, or, when a limit stops the search, an interval around
    it with the best policy found (see the module docstring). ``planner`` (optimal) serves the
    distances where the state space is too large for :mod:`.statespace`.

    ``time_limit`` bounds the search, the distances it computes included; the distances of the
    start and the clairvoyant bound (reported to ``on_clairvoyant(value, worlds)`` before the
    search) are had first, whatever the limit. ``completion_grace`` (seconds past the time
    limit, or None for no bound) bounds the completion of the policy; one that does not finish
    leaves the upper end infinite and no policy. ``portal bounds`` bounds all of it, and runs
    the belief-space value iteration beside this search (:func:`.interval.bounds`)."""
    started = time.perf_counter()
    deadline = started + time_limit
    sim = Simulator(problem) if distances is None else distances.sim
    dist = distances if distances is not None else make_distances(problem, sim, planner, max_states, max_cells)
    search = ExactSearch(problem, dist, max_nodes, time_limit, memory_limit)
    total = sum(search.prior)
    search.dist.deadline = None
    clairvoyant, worlds_done = weighted_clairvoyant(search, None)
    if on_clairvoyant is not None:
        on_clairvoyant(clairvoyant / total, worlds_done)
    search.deadline = deadline
    value, stopped_by = search.solve_root()
    grace = None if completion_grace is None else max(deadline, time.perf_counter()) + completion_grace
    lower, upper, tree = search.completed(problem, value, stopped_by, grace, clairvoyant)
    return LimitResult(solved=stopped_by is None, lower=lower, upper=upper, clairvoyant=clairvoyant / total,
                       stopped_by=stopped_by, expansions=search.expansions, beliefs_solved=len(search.exact),
                       seconds=time.perf_counter() - started, distances=distance_figures(dist), policy=tree,
                       clairvoyant_worlds=worlds_done)


def exact_optimum(problem: Problem, planner=None, max_nodes: int = 10_000_000, time_limit: float = 600.0,
                  **kwargs) -> LimitResult | None:
    """The proven optimum (a :class:`LimitResult` with ``solved``), or None if a limit stopped it."""
    kwargs.pop("workers", None)  # the planner-parallel workers of the earlier search
    result = optimum(problem, max_nodes=max_nodes, time_limit=time_limit, planner=planner, **kwargs)
    return result if result.solved else None
