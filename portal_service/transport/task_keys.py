"""Keys of the task interface (``task_messages.py``): serve's three queryables, and each
robot's feedback and result, under the robot's namespace so its recorder has them."""

from __future__ import annotations

from .keys import NAMESPACE, robot_prefix

SUBMIT = f"{NAMESPACE}/tasks/submit"
CANCEL = f"{NAMESPACE}/tasks/cancel"
LIST = f"{NAMESPACE}/tasks/list"
ALL_ROBOT_STATES = f"{NAMESPACE}/*/robot/state"  # serve learns which robots are there


def feedback_key(robot: str) -> str:
    """``portal/<robot>/task/feedback`` (serve -> anyone): a TaskFeedback after every step."""
    return f"{robot_prefix(robot)}/task/feedback"


def result_key(robot: str) -> str:
    """``portal/<robot>/task/result`` (serve -> anyone): one TaskResult per task."""
    return f"{robot_prefix(robot)}/task/result"


def task_message_type(key: str) -> str | None:
    """``TaskFeedback`` or ``TaskResult`` for a robot's task key, else None."""
    parts = key.split("/")
    if len(parts) == 4 and parts[0] == NAMESPACE and parts[2] == "task":
        return {"feedback": "TaskFeedback", "result": "TaskResult"}.get(parts[3])
    return None
