"""Approx(hao): the value POrTAL gives a new leaf off the inserted plan's branch (setting ``approx``).

- ``"siblings"``: the mean value of its valued neighbours (sibling observation nodes under the
  same action node with a value of their own), 0 where there is none: the paper's reading.
- ``"plan"`` (the default): the return of a determinized plan from its most frequent particle
  (``approx_particle="mode"``), or the mean return of the plans of ``approx_samples`` particles
  drawn from it (``"sample"``), ``dead_end_value`` where there is no plan. With a pipelined
  planner a plan not yet cached is sent to the pool like any other job; the leaf holds the
  siblings' mean until every plan of it is back, then gets their mean, carried up to the root.
- ``"zero"``: 0 throughout.

Every new child's value is counted in V(ha) when it is given one, so V(ha) stays the
belief-weighted expectation E[r] + g sum_o |B(hao)|/|B(h)| V(hao).
"""

from __future__ import annotations

from portal_service.planning.result import PlanStatus
from portal_service.solvers.portal_tree import ActionNode, ObservationNode, share


class LeafEstimate:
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


class LeafValues:
    """Approx for POrTAL's new leaves (see the module doc); ``pipeline`` is the search's
    :class:`~.portal_pipeline.PlanPipeline` when jobs are pipelined, else None."""

    def __init__(self, settings, simulator, planner, rng, stats: dict, pipeline=None):
        self.settings = settings
        self.sim = simulator
        self.planner = planner
        self.rng = rng
        self.stats = stats
        self.pipeline = pipeline

    def value_new_children(self, h: ObservationNode, ha: ActionNode, planned: int | None) -> None:
        """Give the new children of ``ha`` their Approx (the plan's own branch, ``planned``,
        has a value of its own)."""
        if self.settings.approx == "zero":
            return
        by_plan = self.plans(h, ha, planned) if self.settings.approx == "plan" else ()
        self.siblings(h, ha, skip=by_plan)

    def siblings(self, h: ObservationNode, ha: ActionNode, skip=()) -> None:
        """Give each still-unvalued new leaf the mean value of its valued neighbours."""
        valued = [c.value for c in ha.children.values() if c.valued]
        if not valued:
            return
        mean = sum(valued) / len(valued)
        gamma = self.settings.gamma
        for child in ha.children.values():
            if not child.valued and not child.children and child.observation not in skip:
                ha.value += share(h, child, gamma) * (mean - child.value)
                child.value = mean

    def plans(self, h: ObservationNode, ha: ActionNode, planned: int | None) -> set[int]:
        """Value each new leaf off the plan's branch by its particles' plans (ties of the mode:
        the first added, so runs repeat); returns their observations. Pipelined, plans not in
        the cache are submitted and the leaf is left to the siblings' mean until they return."""
        settings = self.settings
        done: set[int] = set()
        for observation, child in ha.children.items():
            if observation == planned or child.valued or child.children:
                continue
            if settings.approx_particle == "sample":
                states = [child.belief.sample(self.rng) for _ in range(settings.approx_samples)]
            else:
                states = [max(child.belief.items(), key=lambda item: item[1])[0]]
            estimate = LeafEstimate(child)
            for s in states:
                if self.pipeline is not None:
                    result = self.planner.cached(s)
                    if result is None:
                        self.pipeline.wait_for_leaf(s, estimate)
                        estimate.pending += 1
                        continue
                else:
                    result = self.planner.plan(s)
                estimate.add(self.plan_value(result))
            value = estimate.value()
            if estimate.pending or value is None:
                continue
            self.stats["approx_plans"] += 1
            ha.value += share(h, child, settings.gamma) * (value - child.value)
            child.value = value
            done.add(observation)
        return done

    def plan_value(self, result) -> float | None:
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
