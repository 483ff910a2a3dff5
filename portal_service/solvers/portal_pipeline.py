"""POrTAL's pipelined planning (setting ``pipeline``): several jobs in flight on a worker pool.

With a planner that takes several jobs (a :class:`~portal_service.planning.planner.PipelinedPlanner`)
a planning step does not wait: the particle and its node are remembered, the job goes out, and
traversal goes on with other particles. When a plan returns it is rolled out from its node, and
the change of that node's value is carried up to the root with the replace-a-share updates
Traverse makes on its way back (:func:`~.portal_tree.propagate`); a leaf whose Approx plans were
out gets their value the same way. The actions then depend on when the jobs return: a run with
``pipeline`` on does not repeat.
"""

from __future__ import annotations

import logging
import time

from portal_service.solvers.portal_leaves import LeafEstimate
from portal_service.solvers.portal_tree import ObservationNode, propagate, root_of

log = logging.getLogger(__name__)

# How long an action may wait, past its budget, for the first plan of a root that has none.
PLAN_WAIT_SECONDS = 120.0


class PlanPipeline:
    """The jobs a POrTAL search has out: which nodes await which state's plan."""

    def __init__(self, portal):
        self.portal = portal
        self.planner = portal.planner
        self.waiting: dict[int, list[ObservationNode]] = {}  # state -> nodes awaiting its plan
        self.leaf_waiting: dict[int, list[LeafEstimate]] = {}  # state -> leaf values awaiting its plan's cost

    def _submit(self, state: int) -> None:
        """Send a job for ``state`` unless one is out already (for a rollout or an Approx)."""
        if state not in self.waiting and state not in self.leaf_waiting:
            self.planner.submit(state)

    def wait_for_plan(self, state: int, node: ObservationNode) -> None:
        self._submit(state)
        self.waiting.setdefault(state, []).append(node)

    def wait_for_leaf(self, state: int, estimate: LeafEstimate) -> None:
        self._submit(state)
        self.leaf_waiting.setdefault(state, []).append(estimate)

    def search(self, clock) -> None:
        """Traverse while the budget lasts (and, with no action at the root yet, while plans are
        out), taking in the plans as they return."""
        portal, planner = self.portal, self.planner
        while clock.more() or (not portal.root.children and self.waiting and planner.in_flight()):
            self.collect(planner.collect(timeout=0.0))
            if planner.in_flight() >= planner.capacity() or (not clock.more()):
                self.collect(planner.collect(timeout=0.01))
                continue
            portal.traverse(portal.root.belief.sample(portal.rng), portal.root)
            clock.tick()
            if not portal.root.children and portal.root.terminal:
                break

    def wait_for_first_plan(self) -> None:
        """The budget ran out before any plan came back (e.g. every worker died mid-job): wait
        for a plan (the pool plans in-process when no worker is left) rather than leave the robot
        without an action."""
        portal = self.portal
        log.warning("no action at the root after the budget (%d states awaiting plans); waiting", len(self.waiting))
        deadline = time.perf_counter() + PLAN_WAIT_SECONDS
        while not portal.root.children and time.perf_counter() < deadline:
            if not self.waiting:
                portal.plan_and_rollout(portal.root.belief.sample(portal.rng), portal.root)
            self.collect(self.planner.collect(timeout=0.05))

    def collect(self, results) -> None:
        portal = self.portal
        gamma = portal.settings.gamma
        for state, result in results:
            for node in self.waiting.pop(state, []):
                if root_of(node) is portal.root:
                    old = node.value
                    portal.apply_plan(state, node, result)
                    propagate(node, old, gamma)
            # After the rollouts: a leaf that has meanwhile grown children has a value of its own.
            for estimate in self.leaf_waiting.pop(state, []):
                estimate.add(portal.leaves.plan_value(result), returned=True)
                node, value = estimate.node, estimate.value()
                if estimate.pending or value is None:
                    continue
                if not node.valued and not node.children and root_of(node) is portal.root:
                    old, node.value = node.value, value
                    portal.stats["approx_plans"] += 1
                    propagate(node, old, gamma)
