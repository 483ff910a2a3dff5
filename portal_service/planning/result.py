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
class PlanResult:
    status: PlanStatus
    plan: tuple[int, ...] = ()  # ground action indices
    search_time: float = 0.0  # wall seconds of the planner call (0 when cached)
    cached: bool = False
    path: str = "fast"  # "fast" (search only), "driver" (full fast-downward.py), "cache"
    detail: str = ""
    cost: int = -1  # the sum of the plan's action costs; -1: not given, taken as its length

    def __post_init__(self):
        # A caller that does not know the costs (a unit-cost reader of a message) gets the length.
        if self.cost < 0:
            object.__setattr__(self, "cost", len(self.plan))
