"""Keys of the task interface (``task_messages.py``): serve's three queryables, and each
robot's feedback and result, under the robot's namespace so its recorder has them."""

from __future__ import annotations

from .keys import NAMESPACE, robot_prefix, validate_name

SUBMIT = f"{NAMESPACE}/tasks/submit"
CANCEL = f"{NAMESPACE}/tasks/cancel"
LIST = f"{NAMESPACE}/tasks/list"
ALL_ROBOT_STATES = f"{NAMESPACE}/*/robot/state"  # serve learns which robots are there
# Each client user's own submit and cancel keys, ``portal/tasks/submit/<user>``: the router's ACL
# lets only that user query them, so serve knows who asks (per-robot authority, transport/acl/).
SUBMIT_AS = f"{SUBMIT}/*"
CANCEL_AS = f"{CANCEL}/*"


def submit_key(user: str | None = None) -> str:
    """Where ``user`` submits (``portal/tasks/submit/<user>``); the shared key without one."""
    return SUBMIT if user is None else f"{SUBMIT}/{validate_name(user, 'user name')}"


def cancel_key(user: str | None = None) -> str:
    """Where ``user`` cancels (``portal/tasks/cancel/<user>``); the shared key without one."""
    return CANCEL if user is None else f"{CANCEL}/{validate_name(user, 'user name')}"


def requester(key: str) -> str | None:
    """The user a per-user submit or cancel key names; None for the shared keys."""
    for shared in (SUBMIT, CANCEL):
        if key.startswith(shared + "/"):
            return key[len(shared) + 1:]
    return None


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
