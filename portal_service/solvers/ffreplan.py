"""FF-Replan (Yoon et al. 2007) for this POMDP: determinize to the most likely world and replan.

The solver plans (Fast Downward) for the current state of the episode belief's most likely world
and executes the plan while that world stays what the plan assumed: with every observation exact,
while each real observation matches what the world predicts (it is then still the most likely);
under a noisy sensor or slipping actions, while it is still the most likely world and in the state
the plan expected (a missed detection only lowers its weight; a slip leaves it where it was). It
replans from the updated belief as soon as it is not.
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
        self.states: list[int] = []  # the state the assumed world is in after each step
        self.assumed: int | None = None  # the world the plan was made for
        self.replans = 0

    def _replan(self) -> None:
        world, state = self.belief.most_likely()
        result = self.ctx.planner.plan(state)
        if result.status is not PlanStatus.PLAN or not result.plan:
            raise RuntimeError(f"FF-Replan: no plan for the most likely world {world} ({result.status.value})")
        self.replans += 1
        self.plan, self.expected, self.states, self.assumed = [], [], [], world
        for a in result.plan:
            step = self.sim.step(state, a)
            self.plan.append(a)
            self.expected.append(step.observation)
            self.states.append(step.state)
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
        if not self.plan or self.plan[0] != action:
            self.plan = []
            return
        expected, state = self.expected.pop(0), self.states.pop(0)
        self.plan.pop(0)
        if self.ctx.model.deterministic:
            keep = observation == expected
        else:
            keep = self.belief.most_likely() == (self.assumed, state)
        if not keep:
            self.plan, self.expected, self.states = [], [], []
