"""FF-Replan (Yoon et al. 2007) for this POMDP: determinize to the most likely world and replan.

The belief is the exact set of worlds consistent with the history. The solver plans (Fast
Downward) for the current state of the most likely consistent world, executes the plan while
each real observation matches what that world predicts, and replans from the updated belief as
soon as one does not.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from portal_service.planning.fast_downward import PlanStatus
from portal_service.solvers.base import Budget, Context


@dataclass(frozen=True)
class FFReplanSettings:
    """FF-Replan has no hyperparameters beyond the planner configuration it is given."""


class FFReplan:
    name = "ffreplan"

    def __init__(self, settings: FFReplanSettings, ctx: Context, budget: Budget | None = None):
        if ctx.planner is None:
            raise ValueError("FF-Replan needs a planner (Fast Downward)")
        self.settings = settings
        self.ctx = ctx
        self.sim = ctx.simulator
        self.belief = ctx.belief  # the episode's; the loop updates it
        self.plan: list[int] = []
        self.expected: list[int] = []  # the observation the assumed world predicts at each step
        self.replans = 0

    def _replan(self) -> None:
        world, state = self.belief.most_likely()
        result = self.ctx.planner.plan(state)
        if result.status is not PlanStatus.PLAN or not result.plan:
            raise RuntimeError(f"FF-Replan: no plan for the most likely world {world} ({result.status.value})")
        self.replans += 1
        self.plan, self.expected = [], []
        for a in result.plan:
            step = self.sim.step(state, a)
            self.plan.append(a)
            self.expected.append(step.observation)
            state = step.state

    def act(self) -> tuple[int, dict]:
        start = time.perf_counter()
        replanned = not self.plan
        if replanned:
            self._replan()
        info = {"replanned": replanned, "replans": self.replans, "plan_left": len(self.plan),
                "seconds": round(time.perf_counter() - start, 4)}
        return self.plan[0], info

    def update(self, action: int, observation: int) -> None:
        if self.plan and self.plan[0] == action and self.expected[0] == observation:
            self.plan.pop(0)
            self.expected.pop(0)
        else:
            self.plan, self.expected = [], []
