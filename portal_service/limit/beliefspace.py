"""The exact optimum by value iteration over the reachable belief graph, equal beliefs merged.

The beliefs, actions and values are :mod:`.exact`'s: a belief is the worlds still possible with
their states, J(b) = min_a [W(b) c(a) + sum_o J(b_ao)] in integer weights, a *move* keeps every
world of b together and unfinished (an edge within b's *level*, its world set), an *exit* splits
the worlds by observation or finishes one (every child has fewer worlds). Where :mod:`.exact`
solves each level by A* and re-searches a level each time a parent raises its bound, this module
builds the graph once and solves every belief once:

1. **Enumeration**, best first under f = g + h, where h is the clairvoyant bound of the belief
   (admissible and consistent) and g the least weighted cost of reaching it, an exit's edge to a
   child counting its siblings' h as well (a policy through the child pays for them too). A
   belief is the same node however it is reached (same worlds, same states). A belief whose f
   exceeds the value U of a known policy (the rule-completed policy of :mod:`.policy`) is not
   expanded: every policy through it costs more than U, so no optimal one passes there. Beliefs
   of one world are leaves, solved by that world's cheapest plan.
2. **Solution**, level by level in increasing world count (an exit's children are solved before
   it): within a level the values are shortest paths to the exits, Dijkstra backwards along the
   moves from each belief's best exit.

If the enumeration closes (nothing left under U), the root's value is the optimum. If a limit
stops it, the same solution with every unexpanded belief valued at its h is a lower bound, and
the policy that follows the solution's choices (completed by the rules of :mod:`.policy` where it
reaches unexpanded beliefs) is evaluated exactly over every world: the upper bound.

Both phases look at the deadline, the node limit and the memory limit of :class:`BeliefSpace`.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass

from portal_service.limit.exact import ExactSearch
from portal_service.limit.policy import Belief, PolicyTree, Segment, complete_policy
from portal_service.limit.stopping import LimitReached, peak_mb

INFINITY = math.inf
# Expansions between two looks at the memory limit.
MEMORY_EVERY = 256


@dataclass
class _Node:
    worlds: int  # the level: an index into BeliefSpace.levels
    states: tuple[int, ...]
    g: int | float
    h: int | float
    expanded: bool = False
    # Edges once expanded: (action, weighted cost with single-world children included, [child nodes]).
    edges: tuple = ()


class BeliefSpace:
    """One enumeration and solution of a problem's belief graph (see the module docstring).

    ``search`` lends its weights, distances, action costs and its expansion of a belief (the
    outcomes of every action, dominated moves left out); ``upper`` is the value of a known
    policy in the same weight units (INFINITY: none, nothing is pruned).
    """

    def __init__(self, search: ExactSearch, upper: int | float = INFINITY):
        self.search = search
        self.prior = search.prior
        self.cost = search.cost
        self.dist = search.dist
        self.upper = upper
        self.levels: list[tuple[int, ...]] = []  # world sets
        self._level_index: dict[tuple[int, ...], int] = {}
        self.nodes: list[_Node] = []
        self._index: dict[tuple[int, tuple[int, ...]], int] = {}
        self.expansions = 0
        self.closed = False
        self.value: list[int | float] = []
        self.choice: list[int] = []  # per node: the edge its value takes (-1: none)

    # ---- enumeration ---------------------------------------------------------------------

    def _level(self, worlds: tuple[int, ...]) -> int:
        index = self._level_index.get(worlds)
        if index is None:
            index = self._level_index[worlds] = len(self.levels)
            self.levels.append(worlds)
        return index

    def _h(self, worlds, states) -> int | float:
        prior, dist = self.prior, self.dist
        return sum(prior[w] * dist(s) for w, s in zip(worlds, states))

    def _node(self, worlds: tuple[int, ...], states: tuple[int, ...], g, heap) -> int:
        """The node of this belief (made, and put on the open list, if new; its g lowered, and
        put on again, if this way to it is cheaper)."""
        level = self._level(worlds)
        key = (level, states)
        index = self._index.get(key)
        if index is None:
            index = self._index[key] = len(self.nodes)
            node = _Node(level, states, g, self._h(worlds, states))
            self.nodes.append(node)
            heapq.heappush(heap, (g + node.h, -g, index))
            return index
        node = self.nodes[index]
        if g < node.g and not node.expanded:
            node.g = g
            heapq.heappush(heap, (g + node.h, -g, index))
        return index

    def enumerate(self) -> None:
        """Expand every belief with f <= upper (or until a limit raises :class:`LimitReached`)."""
        search = self.search
        heap: list = []
        root_worlds = tuple(w for w, _s in search.root)
        self._node(root_worlds, tuple(s for _w, s in search.root), 0, heap)
        while heap:
            f, _g, index = heapq.heappop(heap)
            node = self.nodes[index]
            if node.expanded or f > node.g + node.h:
                continue  # already expanded, or an entry made before its g was lowered
            if f > self.upper:
                break
            self._expand(index, heap)
        self.closed = True

    def _check(self) -> None:
        search = self.search
        if self.expansions > search.max_nodes:
            raise LimitReached("nodes")
        if time.perf_counter() > search.deadline:
            raise LimitReached("time")
        if self.expansions % MEMORY_EVERY == 0 and peak_mb() > search.memory_limit:
            raise LimitReached("memory")

    def _expand(self, index: int, heap) -> None:
        self.expansions += 1
        self._check()
        node = self.nodes[index]
        worlds = self.levels[node.worlds]
        prior, cost, dist = self.prior, self.cost, self.dist
        total = sum(prior[w] for w in worlds)
        edges = []
        search = self.search
        for action, is_exit, result in search.outcomes(worlds, node.states):
            if not is_exit and search.dominated(node.states, result):
                continue
            step = total * cost[action]
            if not is_exit:
                child = self._node(worlds, result, node.g + step, heap)
                edges.append((action, step, (child,)))
                continue
            fixed = step
            groups = []
            for child in result:
                if len(child) == 1:
                    (w, s), = child
                    fixed += prior[w] * dist(s)
                else:
                    groups.append(child)
            if fixed == INFINITY:
                continue
            hs = [self._h(tuple(w for w, _s in c), tuple(s for _w, s in c)) for c in groups]
            if INFINITY in hs:
                continue
            spent = node.g + fixed + sum(hs)
            children = tuple(self._node(tuple(w for w, _s in c), tuple(s for _w, s in c), spent - hc, heap)
                             for c, hc in zip(groups, hs))
            edges.append((action, fixed, children))
        node.edges = tuple(edges)
        node.expanded = True

    # ---- solution ------------------------------------------------------------------------

    def solve(self) -> int | float:
        """The value of every node, level by level (unexpanded nodes: INFINITY when the
        enumeration closed, else their h, so the root's value is then a lower bound); returns
        the root's."""
        nodes = self.nodes
        frontier = INFINITY if self.closed else None
        value = [INFINITY] * len(nodes)
        choice = [-1] * len(nodes)
        by_level: dict[int, list[int]] = {}
        for i, node in enumerate(nodes):
            by_level.setdefault(node.worlds, []).append(i)
        for level in sorted(by_level, key=lambda lv: len(self.levels[lv])):
            members = by_level[level]
            back: dict[int, list[tuple[int, int | float]]] = {}  # node -> [(predecessor, move cost)]
            tentative = []
            for i in members:
                node = nodes[i]
                if not node.expanded:
                    value[i] = node.h if frontier is None else frontier
                    tentative.append((value[i], i))
                    continue
                best, arg = INFINITY, -1
                for e, (_action, fixed, children) in enumerate(node.edges):
                    if len(children) == 1 and nodes[children[0]].worlds == level:
                        back.setdefault(children[0], []).append((i, fixed, e))
                        continue
                    through = fixed + sum(value[c] for c in children)
                    if through < best:
                        best, arg = through, e
                value[i], choice[i] = best, arg
                tentative.append((best, i))
            heapq.heapify(tentative)
            done = set()
            while tentative:
                v, i = heapq.heappop(tentative)
                if i in done or v > value[i]:
                    continue
                done.add(i)
                for p, fixed, e in back.get(i, ()):
                    if p not in done and v + fixed < value[p]:
                        value[p], choice[p] = v + fixed, e
                        heapq.heappush(tentative, (value[p], p))
        self.value, self.choice = value, choice
        return value[0]

    # ---- the policy ------------------------------------------------------------------------

    def segments(self) -> dict[Belief, Segment]:
        """The solution's choices as :mod:`.policy` segments: for each belief the policy enters
        (the root, and every child of a chosen exit), its moves and the exit that ends them;
        beliefs whose choice runs into an unexpanded belief are left out (the completion's rules
        take over there)."""
        out: dict[Belief, Segment] = {}
        todo = [0]
        seen = set()
        while todo:
            start = todo.pop()
            if start in seen:
                continue
            seen.add(start)
            actions, i = [], start
            while True:
                node = self.nodes[i]
                e = self.choice[i]
                if not node.expanded or e < 0:
                    actions = None
                    break
                action, _fixed, children = node.edges[e]
                actions.append(action)
                if len(children) == 1 and self.nodes[children[0]].worlds == node.worlds:
                    i = children[0]
                    if len(actions) > len(self.nodes):
                        actions = None  # a loop of moves (not a solution)
                        break
                    continue
                todo.extend(children)
                break
            if actions:
                node = self.nodes[start]
                belief = tuple(zip(self.levels[node.worlds], node.states))
                out[belief] = Segment(tuple(actions), self.value[start])
        return out


def belief_space_optimum(search: ExactSearch, problem, sim, upper_tree: PolicyTree | None,
                         completion_deadline: float | None):
    """Enumerate and solve; returns (solved, lower, upper, policy tree, the BeliefSpace) in the
    search's weight units. ``upper_tree`` (a policy already evaluated) prunes the enumeration;
    the returned tree is the solution's policy completed by the rules, or ``upper_tree`` where
    that is better (or the completion did not finish by ``completion_deadline``)."""
    upper = upper_tree.value if upper_tree is not None else INFINITY
    space = BeliefSpace(search, upper)
    stopped = None
    try:
        space.enumerate()
    except LimitReached as stop:
        stopped = stop.which
    lower = space.solve()
    search.dist.deadline = completion_deadline
    tree = upper_tree
    try:
        own = complete_policy(problem, sim, search.dist, space.segments(), search.prior, search.cost, search.scale,
                              completion_deadline)
        if tree is None or own.value < tree.value:
            tree = own
    except LimitReached:
        pass
    value = tree.value if tree is not None else INFINITY
    return stopped, lower, value, tree, space
