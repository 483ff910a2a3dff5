"""Fast Downward's exit codes, by the names of its ``driver/returncodes.py``, and what each means
for a planning job.

The search component and the driver share the contract: 0-9 a plan was found, 10-19 none exists
(or none was found), 20-29 a resource ran out, 30-39 an error that no retry mends.
"""

from __future__ import annotations

import enum

from portal_service.planning.result import PlanStatus


class ExitCode(enum.IntEnum):
    SUCCESS = 0
    SEARCH_PLAN_FOUND_AND_OUT_OF_MEMORY = 1
    SEARCH_PLAN_FOUND_AND_OUT_OF_TIME = 2
    SEARCH_PLAN_FOUND_AND_OUT_OF_MEMORY_AND_TIME = 3

    TRANSLATE_UNSOLVABLE = 10
    SEARCH_UNSOLVABLE = 11
    SEARCH_UNSOLVED_INCOMPLETE = 12
    SEARCH_UNSOLVABLE_WITHIN_BOUND = 13

    TRANSLATE_OUT_OF_MEMORY = 20
    TRANSLATE_OUT_OF_TIME = 21
    SEARCH_OUT_OF_MEMORY = 22
    SEARCH_OUT_OF_TIME = 23
    SEARCH_OUT_OF_MEMORY_AND_TIME = 24

    TRANSLATE_CRITICAL_ERROR = 30
    TRANSLATE_INPUT_ERROR = 31
    SEARCH_CRITICAL_ERROR = 32
    SEARCH_INPUT_ERROR = 33
    SEARCH_UNSUPPORTED = 34
    DRIVER_CRITICAL_ERROR = 35
    DRIVER_INPUT_ERROR = 36
    DRIVER_UNSUPPORTED = 37


# The exit codes a job reads as an outcome; every other one (a memory limit hit, a critical or
# input error, a code outside the contract such as a signal's) is an error. The codes 1-3 are a
# portfolio's, which no configuration here is; an incomplete search that gave up counts as no plan.
STATUS_OF_EXIT: dict[int, PlanStatus] = {
    ExitCode.SUCCESS: PlanStatus.PLAN,
    ExitCode.TRANSLATE_UNSOLVABLE: PlanStatus.UNSOLVABLE,
    ExitCode.SEARCH_UNSOLVABLE: PlanStatus.UNSOLVABLE,
    ExitCode.SEARCH_UNSOLVED_INCOMPLETE: PlanStatus.UNSOLVABLE,
    ExitCode.SEARCH_OUT_OF_TIME: PlanStatus.TIMEOUT,
    ExitCode.SEARCH_OUT_OF_MEMORY_AND_TIME: PlanStatus.TIMEOUT,
    ExitCode.TRANSLATE_OUT_OF_TIME: PlanStatus.TIMEOUT,
}


def status_of(exit_code: int) -> PlanStatus:
    """What a planner process's exit code says of its job."""
    return STATUS_OF_EXIT.get(exit_code, PlanStatus.ERROR)
