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
  root, and a root with fewer than ``min_particles`` is refilled from the episode's belief (its
  old subtree is dropped: it was built on other particles). ``root_belief="proportional"``
  splits them among the belief's states in proportion instead of drawing them.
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
- ``pipeline`` and ``ponder``: whether jobs are pipelined on a worker pool
  (:mod:`.portal_pipeline`) and whether the tree grows while the robot acts; both off by
  default, since with either the actions depend on the clock.

**Under a noisy sensor or slipping actions** (the observation model,
:mod:`portal_service.model.observation`): a plan still assumes its particle's world and perfect
sensing (it is a classical plan), and the plan's own branch follows the observation its particle
gives without noise. Every other outcome becomes a child too: a new action node takes each
particle with each of its outcomes, weighted by the outcome's probability (a missed detection, a
false alarm, a slip), so B(hao) holds the particles weighted by P(o | s, a) and its share of
V(ha) is P(o | h, a); nothing is sampled there, so the tree stays exact in expectation. A child
is *meaningful* when its observation is not the plan's own: a missed cup is as surprising to the
plan as an empty table, and both get plans of their own by progressive widening. Traverse draws
a particle's observation from the model (the solver's RNG). Sensing again is whatever the plans
and the values make it: a plan from a world where the cup was missed goes back for it.

What these choices were measured to change is in the README ("POrTAL's choices where the
paper leaves one open") and ``docs/planners-table.md``.
"""

from __future__ import annotations

import math
import time

from portal_service.planning.planner import PipelinedPlanner
from portal_service.planning.result import PlanStatus
from portal_service.solvers.base import Budget, Context, argmax_random
from portal_service.solvers.portal_leaves import LeafValues
from portal_service.solvers.portal_pipeline import PlanPipeline
from portal_service.solvers.portal_settings import PAPER_SETTINGS, PortalSettings  # noqa: F401 (re-exported)
from portal_service.solvers.portal_splits import informative_actions
from portal_service.solvers.portal_tree import ActionNode, ObservationNode, best_value, principal_variation, share, \
    tree_size
from portal_service.solvers.state_space_plans import StateSpacePlans


class Portal:
    """The POrTAL planner: owns its tree and its RNG (from the context); reads the episode's belief."""

    name = "portal"
    FORK_SHARES = ("planner",)  # plans depend on the state alone (see base.fork)

    def __init__(self, settings: PortalSettings, ctx: Context, budget: Budget):
        if ctx.planner is None:
            raise ValueError("POrTAL needs a planner (Fast Downward)")
        self.settings = settings
        self.ctx = ctx
        self.sim = ctx.simulator
        self.model = ctx.model
        self.rng = ctx.rng
        self.budget = budget
        self.belief = ctx.belief  # the episode's; the loop updates it
        self.steps_taken = 0
        self.stats = {"planner_calls": 0, "plans_inserted": 0, "dead_ends": 0, "refills": 0, "approx_plans": 0,
                      "splits_offered": 0}
        self.planner = ctx.planner if settings.plans == "planner" else \
            StateSpacePlans(ctx.problem, self.sim, ctx.planner)
        pipelined = settings.pipeline and isinstance(self.planner, PipelinedPlanner)
        self.pipeline = PlanPipeline(self) if pipelined else None
        self.leaves = LeafValues(settings, self.sim, self.planner, self.rng, self.stats, self.pipeline)
        self.root = self._new_root()

    # ---- tree bookkeeping ------------------------------------------------------------------

    def _new_root(self) -> ObservationNode:
        root = ObservationNode(None, None, 0, meaningful=True)  # the root is meaningful
        n = self.settings.particles
        root.belief = self.belief.allocate(n) if self.settings.root_belief == "proportional" else \
            self.belief.sample(n, self.rng)
        self._mark_terminal(root)
        return root

    def _mark_terminal(self, node: ObservationNode) -> None:
        node.terminal = all(self.sim.is_goal(s) for s, _n in node.belief.items())
        if node.terminal:
            node.value, node.valued = 0.0, True

    def _share(self, parent: ObservationNode, child: ObservationNode) -> float:
        return share(parent, child, self.settings.gamma)

    def tree_size(self) -> int:
        return tree_size(self.root)

    def _pipelined(self) -> bool:
        return self.pipeline is not None

    def ponders_while_acting(self) -> bool:
        return self.settings.ponder

    # ---- Algorithm 1 ---------------------------------------------------------------------

    def expand(self, node: ObservationNode) -> bool:
        return node.n_sim < self.settings.k * node.n ** self.settings.alpha

    def act(self) -> tuple[int, dict]:
        """Search(h) at the root: traverse while the budget lasts, then choose the action."""
        clock = self.budget.start(first=self.steps_taken == 0, stop=self.ctx.stop)
        start = time.perf_counter()
        calls0 = self.stats["planner_calls"]
        planner_stats = getattr(self.planner, "stats", {})
        hits0 = planner_stats.get("cache_hits", 0)
        self._search(clock)
        if not self.root.children and not self.root.terminal and self.pipeline is not None:
            self.pipeline.wait_for_first_plan()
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
            "principal_variation": tuple(self.ctx.problem.task.actions[a].name
                                         for a in principal_variation(self.root, best)),
        }
        return best, info

    def _search(self, clock) -> None:
        if self.pipeline is not None:
            self.pipeline.search(clock)
            return
        while clock.more():
            self.traverse(self.root.belief.sample(self.rng), self.root)
            clock.tick()
            if not self.root.children and self.root.terminal:
                break

    def ponder(self, seconds: float) -> int:
        """Go on growing the tree (e.g. while the robot executes); returns iterations done."""
        clock = Budget(seconds=seconds, first_action_factor=1.0).start(first=False, stop=self.ctx.stop)
        if not self.root.terminal:
            self._search(clock)
        return clock.done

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
        if self.settings.widen:
            self._widen(h)
        a = self._ucb(h)
        ha = h.children[a]
        ha.n += 1
        step = self.model.step(s, a, self.rng)  # the observation drawn from the model
        hao = ha.children.get(step.observation)
        if hao is None:
            # Cannot happen for particles of B(h) (children hold all of B(h)'s outcomes); kept
            # as a guard so a foreign particle ends the iteration instead of the run.
            return
        old = hao.value
        self.traverse(step.state, hao)
        ha.value += self._share(h, hao) * (hao.value - old)
        h.value = best_value(h)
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
        planner = self.planner
        if self.pipeline is not None:
            result = planner.cached(s)
            if result is None:
                self.pipeline.wait_for_plan(s, h)
                return
        else:
            result = planner.plan(s)
        self.apply_plan(s, h, result)

    def apply_plan(self, s: int, h: ObservationNode, result) -> None:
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
        step = self.sim.step(s, a)  # the plan assumes its particle's world and perfect sensing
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
        if new:
            self.leaves.value_new_children(h, ha, step.observation)
        h.value = best_value(h)
        h.valued = True

    def _insert_action_node(self, h: ObservationNode, a: int, planned: int | None) -> ActionNode:
        """The new action node ha: every particle of B(h) with each of its outcomes under a
        joins B(hao), weighted by the outcome's probability (one outcome each, without noise).

        A child is meaningful when its observation is not ``planned`` (the plan's own); V(ha)
        gets each particle's reward share. Without noise the particles go through the
        simulator's one-call loop, in belief order (bench/rollout.py measures the ways). Every
        particle's step costs the action's cost, applicable or not.
        """
        ha = ActionNode(h, a)
        h.children[a] = ha
        total = h.belief.total
        counts = h.belief.counts
        reward = -float(self.sim.cost(a))
        if self.model.deterministic:
            successors, observations = self.sim.step_all(list(counts), a)
            for s_alt, o_alt, count in zip(successors, observations, counts.values()):
                self._child(h, ha, o_alt, planned).belief.add(s_alt, count)
                ha.value += count * reward / total
        else:
            outcomes = self.model.outcomes
            for s, weight in counts.items():
                for s_alt, o_alt, p in outcomes(s, a):
                    self._child(h, ha, o_alt, planned).belief.add(s_alt, weight * p)
                ha.value += weight * reward / total
        for child in ha.children.values():
            self._mark_terminal(child)  # new children start at value 0 (Approx comes after)
        return ha

    @staticmethod
    def _child(h: ObservationNode, ha: ActionNode, observation: int, planned: int | None) -> ObservationNode:
        child = ha.children.get(observation)
        if child is None:
            child = ObservationNode(ha, observation, h.depth + 1, meaningful=observation != planned)
            ha.children[observation] = child
        return child

    def _offer_splits(self, h: ObservationNode) -> None:
        """inform="splits": give h an action node for each informative action it lacks, valued
        as a new plan step's is (rewards, then Approx for every child); every child is
        meaningful, since no plan runs through it, so a visit there inserts its particle's plan."""
        h.splits = informative_actions(self.sim, h)
        added = False
        for a in h.splits:
            if a in h.children:
                continue
            ha = self._insert_action_node(h, a, planned=None)
            self.leaves.value_new_children(h, ha, None)
            added = True
        if added:
            self.stats["splits_offered"] += 1
            h.value = best_value(h)

    def _widen(self, h: ObservationNode) -> None:
        """widen > 0: offer h its next untried actions, up to floor(widen * (N(h) - after)^alpha)
        of them (see :class:`PortalSettings`); each child is meaningful, as no plan runs through it."""
        settings = self.settings
        if h.n <= settings.widen_after:
            return
        allowed = int(settings.widen * (h.n - settings.widen_after) ** settings.widen_alpha)
        if h.widened >= allowed:
            return
        if h.untried is None:
            informative = informative_actions(self.sim, h)
            others = sorted(set(self.sim.applicable_actions(next(iter(h.belief.counts)))) - set(informative))
            h.untried = [a for a in (*informative, *others)]
        added = False
        while h.widened < allowed and h.untried:
            a = h.untried.pop(0)
            if a in h.children:
                continue
            ha = self._insert_action_node(h, a, planned=None)
            # Valued as "a, then as h is now": no better than h until a visit plans through it.
            # (A plan from one particle per child would make every new action look as good as
            # its likeliest world, and a budget spent on those looks is not spent on the plan.)
            for child in ha.children.values():
                if not child.valued:
                    ha.value += self._share(h, child) * (h.value - child.value)
                    child.value = h.value
            h.widened += 1
            added = True
        if added:
            h.value = best_value(h)

    # ---- the real step ---------------------------------------------------------------------

    def update(self, action: int, observation: int) -> None:
        """T(h a o) becomes the root; a root with too few particles is refilled from the belief."""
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
