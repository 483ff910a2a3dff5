"""The limit under a noisy observation model: an interval [lower, upper] on the optimal expected cost.

With sensors that miss or false-alarm and actions that slip (:mod:`portal_service.model.observation`),
the belief is weighted: each world with the probability of the history in it, and the beliefs
reachable from the start are infinitely many (each miss leaves the same worlds with new weights).
The optimum is then bracketed.

**Lower end: the k-noise relaxation.** J_k(b) is the optimal expected cost of a robot whose
noise acts only on the first k noisy actions of every branch (an action is noisy in a belief
where some world has more than one outcome) and whose sensors and actions are exact after them;
once the world is known its slips still count:

    J_k(b) = W(b) d*_f(s)                   if b holds one world and k > 0 (slips repeated),
    J_k(b) = W(b) d*(s)                     if b holds one world and k = 0,
    J_0(b) = the noise-free optimum of b, with b's weights (the exact search's recursion),
    J_k(b) = min_a [ W(b) c(a) + sum_o J_k'(b_ao) ],   k' = k - 1 if a is noisy in b, else k,

where d*_f is the cheapest cost with each action's cost c(a) / (1 - fail(a)) (an action that
slips with probability f is repeated until it holds: expected cost c / (1 - f); where those
distances cannot be had, d* stands in, which is lower). Why J_k is at most the noisy optimum:
the budget is a function of the history, so J_k is the optimum of a model that is the noisy one
on some steps and exact on the others, and on an exact step a robot can do what the noisy robot
does at no more cost (draw a slip itself and skip the action, garble its own observation): every
noisy policy has a counterpart of no greater expected cost there. By the same argument every J_k
is at least J_0; the lower end is the largest J_k solved. Where the search never let the budget
run out, J_k is the noisy optimum itself (its policy is noisy on every step it takes).

J_k is computed by :class:`RelaxedSearch`, the A* search of :mod:`.exact` over *pseudo-worlds*
(a world with its weight and its noise budget), so that the levels, exits and bounds of that
search hold unchanged: a noisy action is an exit whose children have budget k - 1 and hold
every world once per observation it can give, with its weight times that outcome's
probability. Weights are exact integers rounded down (see the class), which keeps J_k a lower
bound. Deepening k = 0, 1, 2, ... raises the lower end as time allows.

**Upper end: a policy's exact value.** Each solved search's policy tree, followed while the
observations are the ones it expects and the posterior holds the worlds the tree's belief holds,
and otherwise replaced by the noise-free optimal tree of the rounded posterior (J_0 from there;
where that search hits its limit, the cheapest plan of the most likely world), is a
finite-state controller; its expected cost over every world and noise
outcome is solved exactly as a Markov chain (:mod:`.controller`), and the least of them is the
upper end. The ends meet where the policy of some J_k is worth J_k.

With every figure of the model 0 there is no noise and ``portal bounds`` runs the exact searches.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

from portal_service.limit.controller import Controller, TreeNode, expected_cost
from portal_service.limit.exact import ExactSearch, distance_figures, make_distances
from portal_service.limit.policy import Segment
from portal_service.limit.statespace import DEFAULT_MAX_STATES
from portal_service.limit.stopping import LimitReached
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator

log = logging.getLogger(__name__)
INFINITY = math.inf
# Budgets of noisy actions tried by the deepening (the lower end stops rising well before).
MAX_BUDGET = 32
# Relative gap under which the ends have met (the policy's value is a float linear solve).
CLOSE_TOLERANCE = 1e-9
# (memory, world) pairs of a policy's Markov chain beyond which its evaluation gives up.
MAX_CHAIN_STATES = 2_000_000
# Expansions of each search that replans a posterior the policy tree has left.
REPLAN_NODES = 200_000
# The share of the time left that an evaluation during the deepening may take.
EVALUATION_SHARE = 0.25
# Weights in units of 2^-WEIGHT_BITS, kept to multiples of 2^GRID_BITS units (so that beliefs
# reached by products taken in another order still merge); a raise of a bound is at least
# 2^-MARGIN_BITS of the root's weight.
WEIGHT_BITS = 128
GRID_BITS = 16
MARGIN_BITS = 48


def _rounded(weight: Fraction | int) -> int:
    """``weight`` rounded down to the grid of GRID_BITS units."""
    return (math.floor(weight) >> GRID_BITS) << GRID_BITS


def slip_costs(problem: Problem, model: ObservationModel) -> list[float]:
    """c(a) / (1 - fail(a)) per ground action: the expected cost of doing ``a`` until it works."""
    return [a.cost / (1.0 - f) for a, f in zip(problem.task.actions, model.noise.fail)]


class RelaxedSearch(ExactSearch):
    """J_k of the module docstring, by :class:`ExactSearch` over pseudo-worlds.

    Weights are integers in units of 2^-WEIGHT_BITS, each rounded down to a multiple of
    2^GRID_BITS units (a world's weight in a child is its weight in the parent times the
    outcome's probability, rounded down; one rounded down to 0 leaves the belief). Integers
    keep the search's ties exact (with floats, two ways to one value differ in the last bit and
    the search raises their bounds by that bit, without end); rounding down keeps J_k a lower
    bound, since J is nondecreasing in every weight (each policy's value is a sum over worlds
    with nonnegative coefficients). The priors, as floats, are dyadic rationals whose weights
    are exact, so without noise J_0 is the exact search's value to the last bit."""

    def __init__(self, problem: Problem, dist, model: ObservationModel, budget: int, max_nodes: int,
                 memory_limit: float, deadline: float, slip_dist=None, start=None):
        """``start``: the belief to search from, as (world, weight, state) triples (the prior's
        worlds by default)."""
        super().__init__(problem, dist, max_nodes, 0.0, memory_limit)
        self.deadline = deadline
        self.model = model
        self.slip_dist = slip_dist
        self.prior: list[int] = []
        self.origin: list[int] = []  # pseudo-world -> its world
        self.budget: list[int] = []
        self._ids: dict[tuple, int] = {}
        self.scale = 1 << WEIGHT_BITS
        self.margin = self.scale >> MARGIN_BITS
        # Whether the budget ran out somewhere (a noisy action left children of budget 0, or the
        # search ran noise-free from the start): if not, deeper budgets change nothing. Without
        # the slip-adjusted distances a known world's value is below the noisy one, so then the
        # deepening may not stop on that ground.
        self.ran_out = (budget == 0 and not model.deterministic) or (slip_dist is None and any(model.noise.fail))
        root = []
        for w, p, s in (start if start is not None else problem.iter_worlds()):
            weight = _rounded(Fraction(p) * self.scale)
            if weight:
                root.append((self.pseudo(w, weight, budget), s))
        self.root = tuple(sorted(root))

    @property
    def total(self) -> int:
        """The root's weight: the searches' values divided by it are expected costs."""
        return sum(self.prior[w] for w, _s in self.root)

    def pseudo(self, world: int, weight: int, budget: int) -> int:
        key = (world, weight, budget)
        index = self._ids.get(key)
        if index is None:
            index = self._ids[key] = len(self.prior)
            self.prior.append(weight)
            self.origin.append(world)
            self.budget.append(budget)
        return index

    def solve(self, belief, bound):
        # A raised lower bound can rise by ever smaller amounts (a slip repeated k times weighs
        # f^k): asking each child a little more than needed makes every raise at least
        # ``margin``. A child solved within the larger bound is exact all the same, and one
        # stopped above it returns a true lower bound.
        return super().solve(belief, bound + self.margin)

    def parent_states(self, worlds, states, child) -> list[int]:
        where = {self.origin[w]: i for i, w in enumerate(worlds)}
        return [states[where[self.origin[w]]] for w, _s in child]

    def step(self, worlds, states, action):
        """What ``action`` does in the belief: ("move", next states, the observation) if it keeps
        every world together, unfinished and unreweighed; else ("exit", {observation: child
        belief}) with the finished worlds left out (and children of budget k - 1 if it is noisy)."""
        sim, model = self.sim, self.model
        budget = self.budget[worlds[0]]
        per_world = []
        noisy = False
        for s in states:
            if budget == 0:
                step = sim.step(s, action)
                out = [(step.state, step.observation, 1.0)]
            else:
                out = model.outcomes(s, action)
                noisy = noisy or len(out) > 1
            per_world.append(out)
        observations = {o for out in per_world for _s, o, _p in out}
        finished = any(sim.is_goal(t) for out in per_world for t, _o, _p in out)
        if not noisy and not finished and len(observations) == 1:
            return "move", tuple(out[0][0] for out in per_world), next(iter(observations))
        groups: dict[int, list] = {}
        for w, out in zip(worlds, per_world):
            for t, o, p in out:
                group = groups.setdefault(o, [])
                if sim.is_goal(t):
                    continue
                if noisy:
                    num, den = p.as_integer_ratio()
                    weight = _rounded(Fraction(self.prior[w] * num, den))
                    if not weight:
                        continue
                    child = self.pseudo(self.origin[w], weight, budget - 1)
                else:
                    child = w
                group.append((child, t))
        if noisy and budget == 1:
            self.ran_out = True
        return "exit", {o: tuple(sorted(g)) for o, g in groups.items()}

    def outcomes(self, worlds, states):
        out = []
        for action in self.actions(states):
            kind, *rest = self.step(worlds, states, action)
            if kind == "move":
                if rest[0] != states:
                    out.append((action, False, rest[0]))
            else:
                out.append((action, True, tuple(g for g in rest[0].values() if g)))
        return out

    def expansion(self, worlds, states):
        key = (worlds, states)
        out = self._expansions.get(key)
        if out is None:
            out = [o for o in self.outcomes(worlds, states) if o[1] or not self._dominated(worlds, states, o[2])]
            self._expansions[key] = out
        return out

    def _dominated(self, worlds, states, nxt) -> bool:
        # With noise left to spend, an action is the same only if all its outcomes are.
        return self.dominated(states, nxt, None if self.budget[worlds[0]] == 0 else self.model.outcomes)

    def _solve_single(self, belief):
        (w, s), = belief
        slips = self.slip_dist if self.budget[w] > 0 and self.slip_dist is not None else self.dist
        d = slips(s)
        plan = self.dist.plan(s) if d < INFINITY else ()
        self.exact[belief] = Segment(plan, _rounded(self.prior[w] * Fraction(d)) if d < INFINITY else INFINITY)
        return self.exact[belief].cost, True


def relaxed_tree(search: RelaxedSearch) -> list[TreeNode]:
    """The solved part of the search as a tree: from the start, each belief's segment (its moves
    with the observation each gives, then its exit), a child per observation of the exit; a
    belief the search did not solve is a node without actions (the controller replans there)."""
    nodes: list[TreeNode] = []
    todo = [(search.root, None, None)]
    while todo:
        belief, parent, observation = todo.pop()
        index = len(nodes)
        if parent is not None:
            nodes[parent].branches[observation] = index
        segment = search.exact.get(belief)
        if not belief or segment is None or segment.cost == INFINITY or not segment.actions:
            nodes.append(TreeNode((), ()))
            continue
        worlds = tuple(w for w, _s in belief)
        states = tuple(s for _w, s in belief)
        expected, children = [], {}
        if len(worlds) == 1:  # a known world's plan, to its goal
            state = states[0]
            for action in segment.actions[:-1]:
                step = search.sim.step(state, action)
                state = step.state
                expected.append(step.observation)
        else:
            for i, action in enumerate(segment.actions):
                kind, *rest = search.step(worlds, states, action)
                if kind == "move" and i + 1 < len(segment.actions):
                    states = rest[0]
                    expected.append(rest[1])
                    continue
                children = rest[0] if kind == "exit" else {}
                break
        nodes.append(TreeNode(tuple(segment.actions), tuple(expected), {},
                              frozenset(search.origin[w] for w in worlds)))
        for o, child in sorted(children.items(), reverse=True):
            if child:
                todo.append((child, index, o))
    return nodes


def replanner(problem: Problem, dist, model: ObservationModel, deadline: float, max_nodes: int,
              memory_limit: float):
    """``replan(posterior)`` for :class:`Controller`: the noise-free optimal policy tree of the
    posterior with its weights (J_0 from there), or None where a limit stops its search."""

    def replan(posterior):
        search = RelaxedSearch(problem, dist, model, 0, max_nodes, memory_limit, deadline,
                               start=[(w, weight, s) for w, s, weight in posterior])
        if search.solve_root()[1] is not None:
            return None
        return relaxed_tree(search)

    return replan


@dataclass
class NoisyResult:
    """The interval on the optimal expected cost under the noisy model (see the module doc)."""

    lower: float
    upper: float
    clairvoyant: float  # sum_w P(w) d*_f(I_w): knowing the world, slips repeated
    budget: int  # the k of the largest J_k solved (-1: none)
    stopped_by: str | None  # the limit that ended the deepening ("budget": MAX_BUDGET; None: the ends met)
    seconds: float
    expansions: int
    distances: dict
    # Per budget tried: {"k", "lower" (J_k, None if a limit stopped it), "upper" (its policy's
    # value, None if not had), "seconds"}.
    deepening: list = field(default_factory=list)

    @property
    def width(self) -> float:
        """(upper - lower) / lower: the interval's width relative to its lower end."""
        return (self.upper - self.lower) / self.lower if self.lower > 0 else INFINITY

    @property
    def solved(self) -> bool:
        return self.stopped_by is None


def _closed(lower: float, upper: float) -> bool:
    """The ends met, up to the rounding of the linear solve (the lower end is exact)."""
    return upper <= lower * (1 + CLOSE_TOLERANCE)


def noisy_bounds(problem: Problem, time_limit: float = 120.0, max_nodes: int = 10_000_000,
                 memory_limit: float = 4096.0, on_clairvoyant=None, completion_grace: float = 2.0,
                 max_budget: int = MAX_BUDGET, max_states: int = DEFAULT_MAX_STATES) -> NoisyResult:
    """Deepen the relaxation within the limits, evaluating each solved search's policy exactly,
    until the ends meet, the budget changes nothing more or a limit stops it; where no policy
    was evaluated in time, the last solved one's (or replanning alone) is, within
    ``completion_grace`` seconds past the time limit. ``max_nodes`` bounds the expansions of
    all the searches together; an evaluation, like the completion of :mod:`.exact`, is bounded
    by the time (and by MAX_CHAIN_STATES, for memory)."""
    started = time.perf_counter()
    deadline = started + time_limit
    sim = Simulator(problem)
    model = ObservationModel(sim, problem.noise)
    try:
        dist = make_distances(problem, sim, max_states=max_states, deadline=deadline)
    except LimitReached as stop:
        if on_clairvoyant is not None:
            on_clairvoyant(0.0, 0)
        return NoisyResult(0.0, INFINITY, 0.0, -1, stop.which, time.perf_counter() - started, 0, {"method": "none"})
    slip_dist = None
    if any(model.noise.fail):
        try:
            slip_dist = make_distances(problem, sim, max_states=max_states, deadline=deadline,
                                       costs=slip_costs(problem, model))
        except LimitReached:
            log.info("no slip-adjusted distances within the time limit: the noise-free ones bound them")
        except Exception as why:  # no state space or table with these costs: d* is a lower bound too
            log.info("no slip-adjusted distances (%s): the noise-free ones bound them", why)
    worlds = list(problem.iter_worlds())
    total = sum(p for _w, p, _s in worlds)  # 1 up to rounding
    known = slip_dist if slip_dist is not None else dist
    clairvoyant, worlds_done = 0.0, 0
    try:
        for _w, p, s in sorted(worlds, key=lambda x: -x[1]):
            clairvoyant += p * known(s) / total
            worlds_done += 1
    except LimitReached:
        pass
    if on_clairvoyant is not None:
        on_clairvoyant(clairvoyant, worlds_done)

    def evaluate(tree, until: float, by_trees: bool = True) -> float:
        replan = replanner(problem, dist, model, until, REPLAN_NODES, memory_limit) if by_trees else None
        cost = expected_cost(Controller(model, dist.plan, tree, replan), worlds, until, MAX_CHAIN_STATES)
        return cost / total

    lower, upper, best, stopped, expansions, deepening = clairvoyant, INFINITY, None, None, 0, []
    evaluated = False  # whether the last solved search's policy was evaluated
    starved = False  # whether an evaluation ran out of its time
    for budget in range(max_budget + 1):
        search = RelaxedSearch(problem, dist, model, budget, max(0, max_nodes - expansions), memory_limit,
                               deadline, slip_dist)
        begun = time.perf_counter()
        value, stopped_now = search.solve_root()
        if stopped_now is not None:
            stopped = stopped_now
            lower = max(lower, search.proven_lower() / search.total)
            expansions += search.expansions
            deepening.append({"k": budget, "lower": None, "upper": None, "seconds": time.perf_counter() - begun})
            break
        expansions += search.expansions
        lower, best, evaluated = max(lower, value / search.total), search, False
        row = {"k": budget, "lower": value / search.total, "upper": None, "seconds": 0.0}
        deepening.append(row)
        if (_evaluated_at(budget) or not search.ran_out) and not starved:
            # A slice of the time left, so that an evaluation too large to finish leaves the
            # deepening its time; one that did not finish says the next would not either.
            now = time.perf_counter()
            try:
                row["upper"] = evaluate(relaxed_tree(search), min(deadline, now + EVALUATION_SHARE * (deadline - now)))
                upper, evaluated = min(upper, row["upper"]), True
            except LimitReached:
                starved = True
        row["seconds"] = time.perf_counter() - begun
        if _closed(lower, upper) or not search.ran_out:
            # The ends met; or the budget ran out nowhere, so J_k is the noisy optimum and deeper
            # budgets give it again (then the policy's value is the only gap left).
            break
    grace = max(deadline, time.perf_counter()) + completion_grace
    dist.deadline = grace
    # Without any upper end yet, the cheapest policy first (replanning by one world's plan, on
    # half the grace), then the last solved search's; with one, that search's if not evaluated.
    tries = [] if upper < INFINITY else [(None, False, (time.perf_counter() + grace) / 2)]
    if best is not None and not evaluated:
        tries.append((relaxed_tree(best), True, grace))
    for tree, by_trees, until in tries:
        try:
            upper = min(upper, evaluate(tree, until, by_trees))
        except LimitReached:
            continue
    if _closed(lower, upper):
        upper = max(upper, lower)
        stopped = None
    elif stopped is None:
        stopped = "budget"
    return NoisyResult(lower, upper, clairvoyant, -1 if best is None else best_budget(deepening), stopped,
                       time.perf_counter() - started, expansions, distance_figures(dist), deepening)


def _evaluated_at(budget: int) -> bool:
    """Whether the policy of J_budget is evaluated as the deepening goes: at k = 0, 1, 2, 4, 8, ...
    (each evaluation can cost more than its search; the last solved policy is evaluated anyway)."""
    return budget & (budget - 1) == 0


def best_budget(deepening: list) -> int:
    """The largest k whose J_k was solved."""
    return max((row["k"] for row in deepening if row["lower"] is not None), default=-1)
