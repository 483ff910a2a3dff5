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

    @property
    def cost(self) -> int:
        return len(self.plan)
