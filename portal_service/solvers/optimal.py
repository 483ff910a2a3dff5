"""The exact optimum as an online solver: it executes a policy tree of the exact search.

The tree comes from a file written by ``portal bounds --policy FILE`` or, without one, from the
exact search run when the solver is built (for problems small enough to solve in
``time_limit`` seconds). Each ``act`` returns the next action of the current node; ``update``
follows the branch of the observation at a node's last action. The budget is not consulted: the
policy was computed beforehand.
"""

from __future__ import annotations

from dataclasses import dataclass

from portal_service.solvers.base import Budget, Context


@dataclass(frozen=True)
class OptimalSettings:
    """policy: a policy file of ``portal bounds --policy`` ('' = compute it when built);
    time_limit, max_nodes: the exact search's limits when it is computed here (a search stopped
    by them executes the best policy it found, which is then not the optimum)."""

    policy: str = ""
    time_limit: float = 120.0
    max_nodes: int = 10_000_000

    def __post_init__(self):
        if self.time_limit <= 0 or self.max_nodes < 1:
            raise ValueError("time_limit must be positive and max_nodes at least 1")


class Optimal:
    name = "optimal"
    FORK_SHARES = ("tree",)  # the policy is read, never changed (see base.fork)

    def __init__(self, settings: OptimalSettings, ctx: Context, budget: Budget | None = None):
        from portal_service.limit.exact import optimum
        from portal_service.limit.policy import read_policy

        self.settings = settings
        self.ctx = ctx
        if settings.policy:
            self.tree = read_policy(settings.policy, ctx.problem, ctx.simulator)
            self.solved = self.tree.solved
        else:
            result = optimum(ctx.problem, max_nodes=settings.max_nodes, time_limit=settings.time_limit)
            self.tree = result.policy
            self.solved = result.solved
        self.node_id = self.tree.root
        self.node = self.tree.nodes[self.node_id]
        self.position = 0

    def act(self) -> tuple[int, dict]:
        if self.position >= len(self.node.actions):
            raise RuntimeError("optimal: the policy has no action for this history")
        return self.node.actions[self.position], {"node": self.node_id, "proven": self.solved}

    def update(self, action: int, observation: int) -> None:
        if self.position >= len(self.node.actions) or action != self.node.actions[self.position]:
            raise RuntimeError("optimal: an action other than the policy's was executed")
        self.position += 1
        if self.position == len(self.node.actions):
            child = self.node.branches.get(observation)
            if child is not None:  # none: the world has finished (or left the tree)
                self.node_id, self.node = child, self.tree.nodes[child]
                self.position = 0
