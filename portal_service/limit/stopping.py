"""When the limit's searches stop: a wall-clock deadline, a node count and a memory ceiling.

Every part of ``portal bounds`` that can take long checks the same deadline: the searches per
expansion, the distance sources per enumerated state or planner call (a Fast Downward search is
given no more seconds than are left), the policy completion per node. A part that finds the
deadline passed raises :class:`LimitReached`, and the caller reports what it had proved so far.
"""

from __future__ import annotations

import math
import resource
import time

# The flag of `portal bounds` that raises each limit (a stopped search names it).
LIMIT_FLAGS = {"time": "--time-limit", "nodes": "--max-nodes", "memory": "--memory-limit"}


class LimitReached(Exception):
    """A limit (``which``: "time", "nodes" or "memory") stopped a search."""

    def __init__(self, which: str):
        super().__init__(which)
        self.which = which


def peak_mb() -> float:
    """Peak resident memory of this process, in MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def check_deadline(deadline: float | None) -> None:
    """Raise :class:`LimitReached` ("time") if ``deadline`` (a ``time.perf_counter`` value) passed."""
    if deadline is not None and time.perf_counter() > deadline:
        raise LimitReached("time")


def seconds_left(deadline: float | None) -> float:
    """Seconds until ``deadline`` (infinite without one)."""
    return math.inf if deadline is None else deadline - time.perf_counter()
