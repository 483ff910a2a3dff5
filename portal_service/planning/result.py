"""What a planning job returns. "No plan exists" is a status, not an exception."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class PlanStatus(enum.Enum):
    PLAN = "plan"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    ERROR = "error"


@dataclass(frozen=True)
class SearchResult:
    """The outcome of one determinized Fast Downward search for one state (the worker answers
    with the wire message ``PlanResult``, which the pool turns into one of these)."""
    status: PlanStatus
    plan: tuple[int, ...] = ()  # ground action indices
    search_time: float = 0.0  # wall seconds of the planner call (0 when cached)
    cached: bool = False
    path: str = "fast"  # "fast" (search only), "driver" (full fast-downward.py), "cache"
    detail: str = ""
    cost: int | None = None  # the sum of the plan's action costs (0 when there is no plan)

    def __post_init__(self):
        # A plan's cost comes from the model (Simulator.plan_cost), never from its length: in a
        # domain with action costs the two differ, and a message from the network carries none.
        if self.cost is None:
            if self.plan:
                raise ValueError("a SearchResult with a plan needs its cost")
            object.__setattr__(self, "cost", 0)
