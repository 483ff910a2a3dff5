"""The exact expected cost of a finite-memory policy under a noisy observation model.

A policy that remembers only finitely many things (here: a position in a policy tree, and the
posterior over worlds with each weight rounded) is a finite-state controller. Run in one world,
the controller's memory and that world's state form a finite Markov chain whose transitions are
the observation model's outcomes (:meth:`ObservationModel.outcomes`: every next state,
observation and probability) and whose costs are the actions'. Its expected cost to the goal
solves a linear system, one unknown per reachable (memory, world), solved per strongly
connected component (sparse); summed over the worlds with
their priors it is the policy's exact expected cost, over every world and every noise outcome,
and so an upper bound on the optimum. No truncation: a loop (a grasp that slips and is tried
again, a look repeated after a miss) is solved as a loop.

:class:`Controller` follows a tree of the relaxed search (:mod:`.noisy`) while every observation
is one the tree expects and its posterior holds the worlds the tree's belief holds, and
otherwise replans: a new tree for the posterior where it is given a way to make one (each
posterior replanned once), else the cheapest plan of the most likely world of its posterior,
one action at a time. Its posterior is exact Bayes over the worlds, each weight
divided by the largest and rounded to a power of :data:`WEIGHT_STEP` (and at least
:data:`WEIGHT_FLOOR`, so no world the observations allow is ever dropped): beliefs equal up to
that rounding are one memory state. The rounding defines the controller; its cost is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import warnings

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sparse_linalg

from portal_service.limit.stopping import LimitReached, check_deadline
from portal_service.model.observation import ObservationModel

INFINITY = math.inf
WEIGHT_STEP = 1.5
WEIGHT_FLOOR = 1e-6
LOG_STEP = math.log(WEIGHT_STEP)
FLOOR_LEVEL = round(math.log(1 / WEIGHT_FLOOR) / LOG_STEP)
# Chain states between two looks at the deadline.
CHECK_EVERY = 1024


@dataclass
class TreeNode:
    """One node of a policy tree: its actions, the observation each action but the last must
    give (anything else leaves the tree), and the node after each observation of the last."""

    actions: tuple[int, ...]
    expected: tuple[int, ...]
    branches: dict[int, int] = field(default_factory=dict)
    # The worlds the tree's belief holds here (empty: not said). Noise keeps worlds alive that a
    # tree made for exact sensing has crossed off; where they differ the tree is left.
    worlds: frozenset = frozenset()


Posterior = tuple[tuple[int, int, float], ...]  # ((world, state, weight), ...) in world order


def rounded(entries) -> Posterior:
    """Weights divided by the largest and rounded to the nearest power of WEIGHT_STEP, at least
    WEIGHT_FLOOR: a coarse grid, so that posteriors reached by many Bayes updates fall on few
    points (rounded to digits instead, they drift apart by their rounding errors, without end)."""
    top = max(weight for _w, _s, weight in entries)
    out = []
    for w, s, weight in entries:
        level = min(FLOOR_LEVEL, round(math.log(top / weight) / LOG_STEP)) if weight < top else 0
        out.append((w, s, WEIGHT_STEP ** -level))
    return tuple(out)


class Controller:
    """Tree first, replanning after (see the module docstring). ``plans(state)`` gives the
    cheapest plan of a fully known state (a distance source's ``plan``); ``replan(posterior)``,
    if given, a policy tree for a posterior the tree has left (its root first; empty or None
    where it has none), followed like the first until it too is left: each posterior is
    replanned once, so the controller stays finite."""

    def __init__(self, model: ObservationModel, plans, tree: list[TreeNode] | None = None, replan=None):
        self.model = model
        self.sim = model.sim
        self.plans = plans
        self.tree = list(tree or [])
        self.replan = replan
        self._plan: dict[int, tuple[int, ...]] = {}
        self._update: dict[tuple, tuple] = {}
        self._entries: dict[Posterior, int | None] = {}

    def start(self, worlds) -> tuple:
        """The memory before any action: (tree node, position) or None, and the posterior."""
        posterior = rounded([(w, s, p) for w, p, s in worlds])
        node = 0 if self.tree and self.tree[0].actions else self._enter(posterior)
        return (node, 0, posterior)

    def _enter(self, posterior: Posterior) -> int | None:
        """The node of ``posterior``'s replanned tree (None: replanning by one world's plan)."""
        if self.replan is None:
            return None
        if posterior in self._entries:
            return self._entries[posterior]
        nodes = self.replan(posterior)
        node = None
        if nodes and nodes[0].actions:
            node = offset = len(self.tree)
            self.tree.extend(TreeNode(n.actions, n.expected, {o: i + offset for o, i in n.branches.items()},
                                      n.worlds) for n in nodes)
        self._entries[posterior] = node
        return node

    def action(self, memory) -> int:
        node, position, posterior = memory
        if node is not None:
            return self.tree[node].actions[position]
        _weight, _minus, state = max((weight, -w, s) for w, s, weight in posterior)
        plan = self._plan.get(state)
        if plan is None:
            plan = self._plan[state] = tuple(self.plans(state))
        return plan[0]

    def update(self, memory, action: int, observation: int):
        """The memory after ``action`` gave ``observation`` (None: no world of the posterior
        explains it, or every world that does has reached its goal)."""
        key = (memory, action, observation)
        out = self._update.get(key, key)
        if out is not key:
            return out
        node, position, posterior = memory
        entries = []
        outcome, is_goal = self.model.outcome, self.sim.is_goal
        for w, s, weight in posterior:
            nxt, p = outcome(s, action, observation)
            if p > 0.0 and not is_goal(nxt):
                entries.append((w, nxt, weight * p))
        if not entries:
            out = None
        else:
            after = rounded(entries)
            if node is not None:
                tree = self.tree[node]
                if position + 1 < len(tree.actions):
                    node, position = (node, position + 1) if observation == tree.expected[position] else (None, 0)
                else:
                    child = tree.branches.get(observation)
                    node, position = (child, 0) if child is not None and self.tree[child].actions else (None, 0)
                    if node is not None and self.tree[node].worlds and \
                            self.tree[node].worlds != frozenset(w for w, _s, _weight in after):
                        node = None
                if node is None:
                    node = self._enter(after)
            out = (node, position, after)
        self._update[key] = out
        return out


def expected_cost(controller: Controller, worlds, deadline: float | None = None,
                  max_states: int = 2_000_000) -> float:
    """sum_w P(w) E[cost to the goal | world w] of ``controller`` (``worlds``: (index,
    probability, initial state) of each world), exactly; INFINITY where some world, with
    positive probability, never reaches its goal. :class:`LimitReached` past ``deadline`` or
    beyond ``max_states`` reachable (memory, world) pairs."""
    model, sim = controller.model, controller.sim
    index: dict[tuple, int] = {}
    edges: list[tuple[float, list[tuple[float, int]]]] = []  # per chain state: (cost, [(p, next or -1)])
    start = controller.start(worlds)
    roots = []
    todo = []
    for w, p, s in worlds:
        if sim.is_goal(s):
            continue
        key = (start, w)
        if key not in index:
            index[key] = len(edges)
            edges.append(None)
            todo.append(key)
        roots.append((p, index[key]))
    while todo:
        if len(index) > max_states:
            raise LimitReached("nodes")
        if len(edges) % CHECK_EVERY == 0:
            check_deadline(deadline)
        memory, w = key = todo.pop()
        state = next(s for v, s, _weight in memory[2] if v == w)
        action = controller.action(memory)
        out = []
        for nxt, observation, p in model.outcomes(state, action):
            if sim.is_goal(nxt):
                out.append((p, -1))
                continue
            after = controller.update(memory, action, observation)
            following = (after, w)
            j = index.get(following)
            if j is None:
                j = index[following] = len(edges)
                edges.append(None)
                todo.append(following)
            out.append((p, j))
        edges[index[key]] = (float(sim.cost(action)), out)
    values = _solve_chain(edges, deadline)
    return sum(p * values[i] for p, i in roots)


def _solve_chain(edges, deadline) -> list[float]:
    """V(x) = c(x) + sum_y P(x, y) V(y) (a next of -1 is the goal, value 0), by strongly connected
    components in reverse topological order: a component of one state is solved in closed form
    (with its self-loop), a larger one as a linear system; no way out of a component is INFINITY."""
    n = len(edges)
    value = [INFINITY] * n
    for component in _components(edges, deadline):
        members = set(component)
        if len(component) == 1:
            (x,) = component
            cost, out = edges[x]
            stay = sum(p for p, y in out if y == x)
            rest = cost + sum(p * (0.0 if y < 0 else value[y]) for p, y in out if y != x)
            value[x] = INFINITY if stay >= 1.0 - 1e-15 or rest == INFINITY else rest / (1.0 - stay)
            continue
        if not any(y < 0 or y not in members for x in component for _p, y in edges[x][1]):
            for x in component:  # a closed loop: the goal is never reached from it
                value[x] = INFINITY
            continue
        order = {x: i for i, x in enumerate(component)}
        size = len(component)
        rows, cols, entries = list(range(size)), list(range(size)), [1.0] * size
        b = np.zeros(size)
        for x in component:
            cost, out = edges[x]
            i = order[x]
            b[i] += cost
            for p, y in out:
                if y in members:
                    rows.append(i)
                    cols.append(order[y])
                    entries.append(-p)
                else:
                    b[i] += p * (0.0 if y < 0 else value[y])
        check_deadline(deadline)
        solution = _solve_linear(rows, cols, entries, b)
        for x in component:
            value[x] = float(solution[order[x]])
    return value


def _solve_linear(rows, cols, entries, b) -> np.ndarray:
    """x with (I - P) x = b (the matrix given by its entries, duplicates summed), sparse: a
    component can hold many thousands of states; INFINITY wherever the system is singular or
    its solution is not a cost."""
    size = len(b)
    if not np.all(np.isfinite(b)):
        return np.full(size, INFINITY)
    matrix = sparse.csc_matrix((entries, (rows, cols)), shape=(size, size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sparse_linalg.MatrixRankWarning)
        solution = np.atleast_1d(sparse_linalg.spsolve(matrix, b))
    if not np.all(np.isfinite(solution)) or np.any(solution < -1e-9):
        return np.full(size, INFINITY)
    return solution


def _components(edges, deadline):
    """Tarjan's strongly connected components, iteratively, each after every component it
    reaches (so in the order the values can be solved)."""
    n = len(edges)
    number = [-1] * n
    low = [0] * n
    on_stack = [False] * n
    stack: list[int] = []
    counter = 0
    for root in range(n):
        if number[root] >= 0:
            continue
        work = [(root, 0)]
        while work:
            x, i = work.pop()
            if i == 0:
                if counter % CHECK_EVERY == 0:
                    check_deadline(deadline)
                number[x] = low[x] = counter
                counter += 1
                stack.append(x)
                on_stack[x] = True
            out = edges[x][1]
            while i < len(out):
                y = out[i][1]
                i += 1
                if y < 0:
                    continue
                if number[y] < 0:
                    work.append((x, i))
                    work.append((y, 0))
                    break
                if on_stack[y]:
                    low[x] = min(low[x], number[y])
            else:
                if low[x] == number[x]:
                    component = []
                    while True:
                        y = stack.pop()
                        on_stack[y] = False
                        component.append(y)
                        if y == x:
                            break
                    yield component
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[x])
