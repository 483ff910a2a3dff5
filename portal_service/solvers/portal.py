"""POrTAL: Plan-Orchestrated Tree Assembly for Lookahead (Algorithm 1 of the paper).

The tree alternates observation nodes (histories h, holding their particles B(h)) and action
nodes (ha). Values are expected returns with reward -1 per action and no discounting, so
-V(h) estimates the expected number of steps to the goal.

``Search(h)``: while budget remains, sample s ~ B(h) and ``Traverse(s, h)``; return
argmax_b V(hb) (the paper's; by default here the most visited b, see ``choose`` below).

``Traverse(s, h)``: N(h) += 1. If h is meaningful and Expand(N(h), N_sim(h)), i.e.
N_sim(h) < k * N(h)^alpha, then N_sim(h) += 1, plan for s with Fast Downward and ``Rollout``
the plan from h. Otherwise pick a = argmax_b V(hb) + c sqrt(log N(h) / N(hb)), N(ha) += 1,
simulate (s', o) = Sim(s, a), and around ``Traverse(s', hao)`` replace hao's share of V(ha):
V(ha) -= g |B(hao)|/|B(h)| V(hao) before, += after; then V(h) = max_b V(hb).

``Rollout(s, h, (a_k..a_n))``: simulate s under a_k to (s', o). If ha_k is new, simulate every
particle s_alt of B(h) under a_k: its successor joins B(ha_k o_alt) (a new child is meaningful
when o_alt != o, the plan's own observation), and V(ha_k) += r_alt / |B(h)|. Then around
``Rollout(s', ha_k o, rest)`` replace ha_k o's share of V(ha_k) as in Traverse; V(h) = max.

Where the paper leaves a choice open, the choice is a setting (see :class:`PortalSettings`):

- ``approx``: with ``"siblings"``, Approx(hao) for a new leaf is the mean value of its *neighbours*, the sibling
  observation nodes under the same action node that have a value of their own (children, or
  terminal); it is computed once the plan's own branch has been inserted (before that no
  sibling has a value), and is 0 where there is none. ``"zero"`` uses 0 throughout.
  ``"plan"`` (the default) values each new leaf off the plan's branch by a determinized plan from its most
  frequent particle (-cost, discounted; ``dead_end_value`` if there is none), without inserting
  that plan: the siblings' mean is the value of worlds where the plan's observation came true,
  while the leaf is the world where it did not. (With a pool under a time budget a plan not yet
  cached is sent to the pool like any other job; the leaf holds the siblings' mean until it
  comes back, and then gets the plan's value, carried up to the root.) "siblings" made a sense
  whose likely outcome is "nothing here" look as good as finding the item.
- Every new child's Approx value is counted in V(ha) when the child is created, so V(ha) is the
  belief-weighted expectation E[r] + g sum_o |B(hao)|/|B(h)| V(hao) at all times. The paper's
  replace-around-the-call updates assume this (they subtract a child's old share); as printed,
  Algorithm 1 never adds a sibling's initial share.
- ``leaf``: at a non-terminal leaf that is not (or not yet) expandable, the iteration plans
  from it as if it were meaningful (``"plan"``), since a leaf's value is only a guess; ``"stop"``
  ends the iteration there instead.
- ``particles``: the root holds this many particles; after the real step the child becomes the
  root, and a root with fewer than ``min_particles`` is refilled from the exact set of worlds
  consistent with the history (its old subtree is dropped: it was built on other particles).
- A planner call that finds no plan (a dead end for that particle) gives the leaf the value
  ``dead_end_value`` if it has no children.
- ``choose``: the action executed. ``"value"`` is Algorithm 1's argmax_b V(hb). It can pick a
  root action UCT never tried (N(hb) = 0), valued only by the last plan inserted, and the robot
  then walks back: values near the root differ by a step or two, and a branch valued by one
  determinized plan looks better than one explored further. ``"visits"`` (the default) takes
  the most visited action, ties by value: the usual final choice of MCTS, since the visits are
  what UCT concluded over all iterations. ``approx="siblings", choose="value"`` is Algorithm 1
  as printed (:data:`PAPER_SETTINGS`).
- ``inform``: Algorithm 1 offers at an observation node only the actions of the plans inserted
  through it (``"plans"``, the default). ``"splits"`` also offers, once per node (the first time
  UCT chooses there), the actions that split its particles by their observation; such an
  action node is valued and visited like a plan's (see :class:`PortalSettings`).
- ``pipeline`` and ``ponder``: whether jobs are pipelined on a worker pool and whether the
  tree grows while the robot acts (both by default under a time budget only).

What these choices were measured to change is in the README ("POrTAL's choices where the
paper leaves one open") and ``docs/planners-table.md``.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass

from portal_service.planning.fast_downward import PlanStatus
from portal_service.solvers.base import Budget, Context, PipelinedPlanner, argmax_random
from portal_service.solvers.portal_tree import (ActionNode, ObservationNode, best_value, propagate, root_of, share,
                                                tree_size)

log = logging.getLogger(__name__)

# The choices of PortalSettings.pipeline and .ponder: under which budget to do it.
WHEN = ("time", "always", "never")

# inform="splits" looks for informative actions among this many distinct particles of a node
# (the first in belief order, which is the order they were sampled in): enough to see a split
# any entity's candidate shows in a few percent of the worlds, and cheap (one step_all each).
SPLIT_STATES = 64

# How long an action may wait, past its budget, for the first plan of a root that has none.
PLAN_WAIT_SECONDS = 120.0


@dataclass(frozen=True)
class PortalSettings:
    c: float = 20.0
    """UCT exploration constant (paper: 20)."""
    gamma: float = 1.0
    """Discount (paper: none)."""
    k: float = 0.5
    """Expand: N_sim(h) < k * N(h)^alpha (paper: k = 1/2)."""
    alpha: float = 1.0
    """Expand's exponent (paper: alpha = 1)."""
    particles: int = 1000
    """Particles at the root."""
    min_particles: int = 20
    """A new root holding fewer is refilled from the exact posterior."""
    approx: str = "plan"
    """A new leaf's value: "plan" (a plan from the leaf), "siblings" (mean of valued neighbours) or "zero"."""
    approx_particle: str = "mode"
    """With approx="plan", whose plan values a new leaf: "mode" (its most frequent particle) or
    "sample" (a particle drawn from the leaf's belief with the solver's RNG). The mode of a leaf
    holding many worlds is the world with every entity at its likeliest place, whose plan is
    shorter than the leaf's mean where those places are near: an optimistic value, and the
    more worlds a leaf holds the larger the bias; a sampled particle's plan is an unbiased
    estimate of the mean, with its noise."""
    approx_samples: int = 1
    """With approx_particle="sample": how many particles are drawn (with replacement) and their
    plans' returns averaged; the same unbiased estimate with less noise, at one plan each."""
    leaf: str = "plan"
    """At a non-expandable leaf: "plan" from it, or "stop"."""
    dead_end_value: float = -1000.0
    """Value of a leaf no plan leaves."""
    choose: str = "visits"
    """The real action: "visits" (most N(hb)) or "value" (argmax V(hb), the paper's)."""
    pipeline: str = "time"
    """When to keep several planning jobs in flight and go on traversing (a planner that takes
    several jobs, i.e. a worker pool): "time" under a time budget (under an iteration budget each
    job is awaited, so runs repeat), "always" or "never"."""
    ponder: str = "time"
    """When to go on planning while the robot executes an action: "time" under a time budget,
    "always" or "never"."""
    inform: str = "plans"
    """Which actions an observation node offers: "plans" (Algorithm 1) only those of the plans
    inserted through it; "splits" also, once UCT first chooses there, every action applicable in
    all its particles (the first ``SPLIT_STATES`` distinct ones) whose observation differs
    between two of them. A plan for one known world senses only where it then acts, so a sense
    the optimum makes for a later subgoal (on elevator, standing on a candidate cell of the
    recipient while still looking for the package) is in no plan and Algorithm 1 can never pick
    it: most of POrTAL's gap to the exact optimum on elevator N = 4 (docs/limit.md). "root"
    offers them at the root only (each node as it becomes the root), so the real decision can
    be a sense while the tree below stays Algorithm 1's."""

    def __post_init__(self):
        if self.approx not in ("siblings", "plan", "zero"):
            raise ValueError("approx must be 'siblings', 'plan' or 'zero'")
        if self.approx_particle not in ("mode", "sample"):
            raise ValueError("approx_particle must be 'mode' or 'sample'")
        if self.approx_samples < 1 or (self.approx_samples > 1 and self.approx_particle != "sample"):
            raise ValueError("approx_samples must be at least 1, and more than 1 only with approx_particle='sample'")
        if self.leaf not in ("plan", "stop"):
            raise ValueError("leaf must be 'plan' or 'stop'")
        if self.choose not in ("value", "visits"):
            raise ValueError("choose must be 'value' or 'visits'")
        if self.particles < 1 or self.min_particles < 0:
            raise ValueError("particles must be >= 1 and min_particles >= 0")
        if not self.c >= 0:
            raise ValueError("c must be non-negative")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError("gamma must be in (0, 1]")
        if self.inform not in ("plans", "splits", "root"):
            raise ValueError("inform must be 'plans', 'splits' or 'root'")
        for name in ("pipeline", "ponder"):
            if getattr(self, name) not in WHEN:
                raise ValueError(f"{name} must be one of {', '.join(WHEN)}")


# Algorithm 1 as the paper prints it, where the defaults above differ (see the module docstring).
PAPER_SETTINGS = {"approx": "siblings", "choose": "value"}


class _LeafEstimate:
    """A new leaf's Approx: the returns of the plans back so far and how many are still out
    (pipelined). A plan that said nothing (timeout, error) is left out of the mean."""

    __slots__ = ("node", "returns", "pending")

    def __init__(self, node: ObservationNode):
        self.node = node
        self.returns: list[float] = []
        self.pending = 0

    def add(self, value: float | None, returned: bool = False) -> None:
        if returned:
            self.pending -= 1
        if value is not None:
            self.returns.append(value)

    def value(self) -> float | None:
        return sum(self.returns) / len(self.returns) if self.returns else None


class Portal:
    """The POrTAL planner: owns its tree and its RNG (from the context); reads the episode's belief."""

    name = "portal"

    def __init__(self, settings: PortalSettings, ctx: Context, budget: Budget):
        if ctx.planner is None:
            raise ValueError("POrTAL needs a planner (Fast Downward)")
        self.settings = settings
        self.ctx = ctx
        self.sim = ctx.simulator
        self.rng = ctx.rng
        self.budget = budget
        self.belief = ctx.belief  # the episode's; the loop updates it
        self.steps_taken = 0
        self.stats = {"planner_calls": 0, "plans_inserted": 0, "dead_ends": 0, "refills": 0, "approx_plans": 0,
                      "splits_offered": 0}
        self._waiting: dict[int, list[ObservationNode]] = {}  # state -> nodes awaiting its plan
        self._approx_waiting: dict[int, list[_LeafEstimate]] = {}  # state -> leaf values awaiting its plan's cost
        self.root = self._new_root()

    # ---- tree bookkeeping ------------------------------------------------------------------

    def _new_root(self) -> ObservationNode:
        root = ObservationNode(None, None, 0, meaningful=True)  # the root is meaningful
        root.belief = self.belief.sample(self.settings.particles, self.rng)
        self._mark_terminal(root)
        return root

    def _mark_terminal(self, node: ObservationNode) -> None:
        node.terminal = all(self.sim.is_goal(s) for s, _n in node.belief.items())
        if node.terminal:
            node.value, node.valued = 0.0, True

    def _share(self, parent: ObservationNode, child: ObservationNode) -> float:
        return share(parent, child, self.settings.gamma)

    _best_value = staticmethod(best_value)

    def tree_size(self) -> int:
        return tree_size(self.root)

    # ---- Algorithm 1 ---------------------------------------------------------------------

    def expand(self, node: ObservationNode) -> bool:
        return node.n_sim < self.settings.k * node.n ** self.settings.alpha

    def act(self) -> tuple[int, dict]:
        """Search(h) at the root: traverse while the budget lasts, then choose the action."""
        clock = self.budget.start(first=self.steps_taken == 0)
        start = time.perf_counter()
        calls0 = self.stats["planner_calls"]
        planner_stats = getattr(self.ctx.planner, "stats", {})
        hits0 = planner_stats.get("cache_hits", 0)
        if self._pipelined():
            self._search_pipelined(clock)
        else:
            while clock.more():
                s = self.root.belief.sample(self.rng)
                self.traverse(s, self.root)
                clock.tick()
                if not self.root.children and self.root.terminal:
                    break
        if not self.root.children and not self.root.terminal and self._pipelined():
            # The budget ran out before any plan came back (e.g. every worker died mid-job):
            # wait for a plan (the pool plans in-process when no worker is left) rather than
            # leave the robot without an action.
            log.warning("no action at the root after the budget (%d states awaiting plans); waiting",
                        len(self._waiting))
            deadline = time.perf_counter() + PLAN_WAIT_SECONDS
            while not self.root.children and time.perf_counter() < deadline:
                if not self._waiting:
                    self.plan_and_rollout(self.root.belief.sample(self.rng), self.root)
                self._collect(self.ctx.planner.collect(timeout=0.05))
        if not self.root.children:
            raise RuntimeError("POrTAL has no action at the root (no plan found from any particle)")
        best = self._choose()
        info = {
            "iterations": clock.done,
            "seconds": round(time.perf_counter() - start, 4),
            "tree_nodes": self.tree_size(),
            "root_visits": self.root.n,
            "root_particles": self.root.belief.total,
            "planner_calls": self.stats["planner_calls"] - calls0,
            "cache_hits": planner_stats.get("cache_hits", 0) - hits0,
            "value": round(self.root.children[best].value, 4),
        }
        return best, info

    def _choose(self) -> int:
        """The action to execute: argmax V(hb) (ties by the RNG), or with ``choose="visits"``
        the most visited, ties by value then by the RNG."""
        actions = list(self.root.children)
        nodes = [self.root.children[a] for a in actions]
        if self.settings.choose == "visits":
            most = max(n.n for n in nodes)
            actions = [a for a, n in zip(actions, nodes) if n.n == most]
            nodes = [self.root.children[a] for a in actions]
        return actions[argmax_random([n.value for n in nodes], self.rng)]

    # ---- pipelined planning: several jobs in flight (a worker pool) ----------------------
    #
    # With a planner that takes several jobs (a PipelinedPlanner) and ``pipeline`` on (by default
    # under a time budget), a planning step does not wait:
    # the particle and node are remembered, the job goes out, and traversal goes on with other
    # particles. When a plan returns it is rolled out from its node, and the change of that
    # node's value is carried up to the root with the same replace-a-share updates Traverse
    # makes on its way back. With an iteration budget every job is awaited, so a run is
    # reproducible to the action whatever the workers' timing.

    def _when(self, choice: str) -> bool:
        return choice == "always" or (choice == "time" and self.budget.seconds is not None)

    def _pipelined(self) -> bool:
        return isinstance(self.ctx.planner, PipelinedPlanner) and self._when(self.settings.pipeline)

    def ponders_while_acting(self) -> bool:
        return self._when(self.settings.ponder)

    def _search_pipelined(self, clock) -> None:
        planner = self.ctx.planner
        while clock.more() or (not self.root.children and self._waiting and planner.in_flight()):
            self._collect(planner.collect(timeout=0.0))
            if planner.in_flight() >= planner.capacity() or (not clock.more()):
                self._collect(planner.collect(timeout=0.01))
                continue
            s = self.root.belief.sample(self.rng)
            self.traverse(s, self.root)
            clock.tick()
            if not self.root.children and self.root.terminal:
                break

    def ponder(self, seconds: float) -> int:
        """Go on growing the tree (e.g. while the robot executes); returns iterations done."""
        clock = Budget(seconds=seconds, first_action_factor=1.0).start(first=False)
        if self._pipelined():
            self._search_pipelined(clock)
        else:
            while clock.more() and not self.root.terminal:
                self.traverse(self.root.belief.sample(self.rng), self.root)
                clock.tick()
        return clock.done

    def _collect(self, results) -> None:
        for state, result in results:
            for node in self._waiting.pop(state, []):
                if self._in_tree(node):
                    old = node.value
                    self._apply_plan(state, node, result)
                    self._propagate(node, old)
            # After the rollouts: a leaf that has meanwhile grown children has a value of its own.
            for estimate in self._approx_waiting.pop(state, []):
                estimate.add(self._plan_value(result), returned=True)
                node, value = estimate.node, estimate.value()
                if estimate.pending or value is None:
                    continue
                if not node.valued and not node.children and self._in_tree(node):
                    old, node.value = node.value, value
                    self.stats["approx_plans"] += 1
                    self._propagate(node, old)

    def _submit(self, state: int) -> None:
        """Send a job for ``state`` unless one is out already (for a rollout or an Approx)."""
        if state not in self._waiting and state not in self._approx_waiting:
            self.ctx.planner.submit(state)

    def _in_tree(self, node: ObservationNode) -> bool:
        return root_of(node) is self.root

    def _propagate(self, node: ObservationNode, old: float) -> None:
        propagate(node, old, self.settings.gamma)

    def traverse(self, s: int, h: ObservationNode) -> None:
        h.n += 1
        if h.terminal:
            return
        if (h.meaningful and self.expand(h)) or (not h.children and self.settings.leaf == "plan"):
            h.n_sim += 1
            self.plan_and_rollout(s, h)
            return
        if not h.children:
            return  # leaf == "stop"
        if h.splits is None and (self.settings.inform == "splits"
                                 or (self.settings.inform == "root" and h is self.root)):
            self._offer_splits(h)
        a = self._ucb(h)
        ha = h.children[a]
        ha.n += 1
        step = self.sim.step(s, a)
        hao = ha.children.get(step.observation)
        if hao is None:
            # Cannot happen for particles of B(h) (children hold all of B(h)'s successors);
            # kept as a guard so a foreign particle ends the iteration instead of the run.
            return
        old = hao.value
        self.traverse(step.state, hao)
        ha.value += self._share(h, hao) * (hao.value - old)
        h.value = self._best_value(h)
        h.valued = True

    def _ucb(self, h: ObservationNode) -> int:
        actions = list(h.children)
        log_n = math.log(h.n) if h.n > 1 else 0.0
        scores = []
        for a in actions:
            child = h.children[a]
            if child.n == 0:
                scores.append(math.inf)
            else:
                scores.append(child.value + self.settings.c * math.sqrt(log_n / child.n))
        return actions[argmax_random(scores, self.rng)]

    def plan_and_rollout(self, s: int, h: ObservationNode) -> None:
        self.stats["planner_calls"] += 1
        planner = self.ctx.planner
        if self._pipelined():
            result = planner.cached(s)
            if result is None:
                self._submit(s)
                self._waiting.setdefault(s, []).append(h)
                return
        else:
            result = planner.plan(s)
        self._apply_plan(s, h, result)

    def _apply_plan(self, s: int, h: ObservationNode, result) -> None:
        if result.status is PlanStatus.PLAN:
            if result.plan:
                self.stats["plans_inserted"] += 1
                self.rollout(s, h, result.plan, 0)
            return
        if result.status is PlanStatus.UNSOLVABLE:
            self.stats["dead_ends"] += 1
            if not h.children:
                h.value, h.valued = self.settings.dead_end_value, True
        # A timeout or error inserts nothing; the iteration simply ends.

    def rollout(self, s: int, h: ObservationNode, plan: tuple[int, ...], k: int) -> None:
        if k == len(plan) or h.terminal:
            return
        a = plan[k]
        step = self.sim.step(s, a)
        ha = h.children.get(a)
        new = ha is None
        if new:
            ha = self._insert_action_node(h, a, step.observation)
        o_child = ha.children.get(step.observation)
        if o_child is None:
            return  # s was not among B(h)'s particles (see traverse)
        old = o_child.value
        self.rollout(step.state, o_child, plan, k + 1)
        ha.value += self._share(h, o_child) * (o_child.value - old)
        if new and self.settings.approx != "zero":
            by_plan = self._approx_plans(h, ha, step.observation) if self.settings.approx == "plan" else ()
            self._approx_siblings(h, ha, skip=by_plan)
        h.value = self._best_value(h)
        h.valued = True

    def _insert_action_node(self, h: ObservationNode, a: int, planned: int) -> ActionNode:
        """The new action node ha: every particle of B(h) simulated under a joins B(hao).

        A child is meaningful when its observation is not ``planned`` (the plan's own); V(ha)
        gets each particle's reward share. The particles go through the simulator's one-call
        loop, in belief order (about 3x faster than step() per particle in bench/rollout.py;
        its bit-sliced path wins only with slices kept over steps, and each child needs ints).
        Every particle's step costs the action's cost, applicable or not, as step() says.
        """
        ha = ActionNode(h, a)
        h.children[a] = ha
        total = h.belief.total
        counts = h.belief.counts
        successors, observations = self.sim.step_all(list(counts), a)
        reward = -float(self.sim.cost(a))
        for s_alt, o_alt, count in zip(successors, observations, counts.values()):
            child = ha.children.get(o_alt)
            if child is None:
                child = ObservationNode(ha, o_alt, h.depth + 1, meaningful=o_alt != planned)
                ha.children[o_alt] = child
            child.belief.add(s_alt, count)
            ha.value += count * reward / total
        for child in ha.children.values():
            self._mark_terminal(child)  # new children start at value 0 (Approx comes below)
        return ha

    def _offer_splits(self, h: ObservationNode) -> None:
        """inform="splits": give h an action node for each informative action it lacks, valued
        as a new plan step's is (rewards, then Approx for every child); every child is
        meaningful, since no plan runs through it, so a visit there inserts its particle's plan."""
        h.splits = self._informative(h)
        added = False
        for a in h.splits:
            if a in h.children:
                continue
            ha = self._insert_action_node(h, a, planned=None)
            if self.settings.approx != "zero":
                by_plan = self._approx_plans(h, ha, None) if self.settings.approx == "plan" else ()
                self._approx_siblings(h, ha, skip=by_plan)
            added = True
        if added:
            self.stats["splits_offered"] += 1
            h.value = self._best_value(h)

    def _informative(self, h: ObservationNode) -> tuple[int, ...]:
        """The actions applicable in each of h's first SPLIT_STATES distinct particles under
        which two of them observe differently (a failing action would split them on its
        failure, not on what it reveals, so it is left out), in index order."""
        states = list(itertools.islice(h.belief.counts, SPLIT_STATES))
        if len(states) < 2:
            return ()
        applicable = set(self.sim.applicable_actions(states[0]))
        for s in states[1:]:
            applicable.intersection_update(self.sim.applicable_actions(s))
            if not applicable:
                return ()
        found = []
        for a in sorted(applicable):
            _successors, observations = self.sim.step_all(states, a)
            if any(o != observations[0] for o in observations):
                found.append(a)
        return tuple(found)

    def _approx_siblings(self, h: ObservationNode, ha: ActionNode, skip=()) -> None:
        """Give each still-unvalued new leaf the mean value of its valued neighbours."""
        valued = [c.value for c in ha.children.values() if c.valued]
        if not valued:
            return
        mean = sum(valued) / len(valued)
        for child in ha.children.values():
            if not child.valued and not child.children and child.observation not in skip:
                ha.value += self._share(h, child) * (mean - child.value)
                child.value = mean

    def _approx_plans(self, h: ObservationNode, ha: ActionNode, planned: int) -> set[int]:
        """approx="plan": value each new leaf off the plan's branch by a plan from its most
        frequent particle (ties: the first added, so runs repeat), or with
        ``approx_particle="sample"`` by the mean return of the plans of ``approx_samples``
        particles drawn by the RNG; returns their observations. Pipelined, plans not in the
        cache are submitted and the leaf is left to the siblings' mean until they all return
        (see ``_collect``)."""
        planner = self.ctx.planner
        done: set[int] = set()
        for observation, child in ha.children.items():
            if observation == planned or child.valued or child.children:
                continue
            if self.settings.approx_particle == "sample":
                states = [child.belief.sample(self.rng) for _ in range(self.settings.approx_samples)]
            else:
                states = [max(child.belief.items(), key=lambda item: item[1])[0]]
            estimate = _LeafEstimate(child)
            for s in states:
                if self._pipelined():
                    result = planner.cached(s)
                    if result is None:
                        self._submit(s)
                        self._approx_waiting.setdefault(s, []).append(estimate)
                        estimate.pending += 1
                        continue
                else:
                    result = planner.plan(s)
                estimate.add(self._plan_value(result))
            value = estimate.value()
            if estimate.pending or value is None:
                continue
            self.stats["approx_plans"] += 1
            ha.value += self._share(h, child) * (value - child.value)
            child.value = value
            done.add(observation)
        return done

    def _plan_value(self, result) -> float | None:
        """The return of following a plan: -cost (discounted), ``dead_end_value`` if there is
        none, None if the search said nothing (timeout, error)."""
        if result.status is PlanStatus.PLAN:
            g, cost = self.settings.gamma, self.sim.cost
            if g == 1.0:
                return -float(self.sim.plan_cost(result.plan))
            return -sum(g ** k * cost(a) for k, a in enumerate(result.plan))
        if result.status is PlanStatus.UNSOLVABLE:
            return self.settings.dead_end_value
        return None

    # ---- the real step ---------------------------------------------------------------------

    def update(self, action: int, observation: int) -> None:
        """T(h a o) becomes the root; a root with too few particles is refilled exactly."""
        self.steps_taken += 1
        ha = self.root.children.get(action)
        child = ha.children.get(observation) if ha is not None else None
        if child is not None and child.belief.total >= self.settings.min_particles:
            child.parent = None
            child.meaningful = True  # a new root must be able to plan
            self.root = child
            return
        self.stats["refills"] += 1
        self.root = self._new_root()
