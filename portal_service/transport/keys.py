"""Zenoh key expressions used by POrTAL.

A robot's traffic lives under ``portal/<robot>/...``; the workers are shared by every robot
and live under ``portal/workers/<worker_id>/...``; task definitions under ``portal/tasks/...``:

====================================================  ==========================  ===================
key                                                   direction                   message type
====================================================  ==========================  ===================
``portal/<robot>/robot/action``                       coordinator -> robot        ``Action``
``portal/<robot>/robot/observation``                  robot -> coordinator        ``Observation``
``portal/<robot>/robot/state``                        robot -> anyone             ``RobotState``
``portal/<robot>/coordinator/stats``                  coordinator -> anyone       ``Stats``
``portal/<robot>/coordinator/event``                  coordinator -> anyone       ``Event``
``portal/workers/<worker_id>/job``                    coordinator -> one worker   ``PlanJob``
``portal/workers/<worker_id>/result``                 worker -> coordinator       ``PlanResult``
``portal/workers/<worker_id>/alive``                  liveliness token of worker  (none)
``portal/tasks/<task>/definition``                    worker -> task owner        query, reply ``ProblemSource``
``portal/<robot>/viz/<name>``                         planner -> anyone           JSON picture (``VIZ_CHANNELS``)
``portal/tasks/status``                               anyone -> serve             query, reply ``ServiceStatus``
``portal/<robot>/**``                                 recorder subscription       a robot's own keys
``portal/workers/**``                                 recorder subscription       filtered by ``robot``
====================================================  ==========================  ===================

Robot names and worker ids are restricted to ``[A-Za-z0-9_-]{1,64}`` so that they can never
inject key-expression syntax (``/``, ``*``, ``$``...) into a key; ``workers`` and ``tasks``
are reserved and cannot be robot names. A task is named by its content hash (16 hex digits).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = [
    "NAMESPACE",
    "NAME_PATTERN",
    "KeyInfo",
    "validate_name",
    "validate_robot",
    "validate_worker",
    "robot_prefix",
    "action_key",
    "observation_key",
    "state_key",
    "TASK_PATTERN",
    "validate_task",
    "job_key",
    "result_key",
    "alive_key",
    "stats_key",
    "event_key",
    "all_keys",
    "results_pattern",
    "jobs_pattern",
    "alive_pattern",
    "workers_keys",
    "definition_key",
    "definitions_pattern",
    "parse_key",
    "message_type_for_key",
    "VIZ_CHANNELS",
    "viz_key",
    "viz_pattern",
    "parse_viz_key",
    "STATUS_KEY",
]

NAMESPACE = "portal"
NAME_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")
TASK_PATTERN = re.compile(r"[0-9a-f]{16}")
WORKERS = f"{NAMESPACE}/workers"
TASKS = f"{NAMESPACE}/tasks"
RESERVED = frozenset({"workers", "tasks"})  # second-level names that are not robots


def validate_name(name: object, what: str = "name") -> str:
    """Return ``name`` if it is 1..64 characters of ``[A-Za-z0-9_-]``.

    Raises ``ValueError`` otherwise (including for non-``str`` values).
    """
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        raise ValueError(
            f"invalid {what} {name!r}: expected 1..64 characters of [A-Za-z0-9_-]"
        )
    return name


def validate_robot(robot: object) -> str:
    """Validate a robot name (see :func:`validate_name`); ``workers`` and ``tasks`` are reserved."""
    name = validate_name(robot, "robot name")
    if name in RESERVED:
        raise ValueError(f"invalid robot name {name!r}: reserved for the shared keys")
    return name


def validate_worker(worker_id: object) -> str:
    """Validate a worker id (see :func:`validate_name`)."""
    return validate_name(worker_id, "worker id")


def robot_prefix(robot: str) -> str:
    """``portal/<robot>``."""
    return f"{NAMESPACE}/{validate_robot(robot)}"


def action_key(robot: str) -> str:
    """``portal/<robot>/robot/action`` (coordinator -> robot)."""
    return f"{robot_prefix(robot)}/robot/action"


def observation_key(robot: str) -> str:
    """``portal/<robot>/robot/observation`` (robot -> coordinator)."""
    return f"{robot_prefix(robot)}/robot/observation"


def state_key(robot: str) -> str:
    """``portal/<robot>/robot/state`` (robot -> anyone)."""
    return f"{robot_prefix(robot)}/robot/state"


def stats_key(robot: str) -> str:
    """``portal/<robot>/coordinator/stats``."""
    return f"{robot_prefix(robot)}/coordinator/stats"


def event_key(robot: str) -> str:
    """``portal/<robot>/coordinator/event``."""
    return f"{robot_prefix(robot)}/coordinator/event"


def all_keys(robot: str) -> str:
    """``portal/<robot>/**`` -- everything of one robot (the recorder's subscription)."""
    return f"{robot_prefix(robot)}/**"


def job_key(worker_id: str) -> str:
    """``portal/workers/<worker_id>/job`` (coordinator -> that worker)."""
    return f"{WORKERS}/{validate_worker(worker_id)}/job"


def result_key(worker_id: str) -> str:
    """``portal/workers/<worker_id>/result`` (worker -> coordinator)."""
    return f"{WORKERS}/{validate_worker(worker_id)}/result"


def alive_key(worker_id: str) -> str:
    """``portal/workers/<worker_id>/alive`` (liveliness token)."""
    return f"{WORKERS}/{validate_worker(worker_id)}/alive"


def results_pattern() -> str:
    """``portal/workers/*/result`` -- the coordinator's result subscription."""
    return f"{WORKERS}/*/result"


def jobs_pattern() -> str:
    """``portal/workers/*/job`` -- every worker's job key."""
    return f"{WORKERS}/*/job"


def alive_pattern() -> str:
    """``portal/workers/*/alive`` -- the coordinator's liveliness subscription."""
    return f"{WORKERS}/*/alive"


def workers_keys() -> str:
    """``portal/workers/**`` -- every job and result (a recorder filters them by robot)."""
    return f"{WORKERS}/**"


def validate_task(task: object) -> str:
    """A task's content hash: 16 lower-case hex digits. Raises ``ValueError`` otherwise."""
    if not isinstance(task, str) or TASK_PATTERN.fullmatch(task) is None:
        raise ValueError(f"invalid task hash {task!r}: expected 16 lower-case hex digits")
    return task


def definition_key(task: str) -> str:
    """``portal/tasks/<task>/definition`` -- query it for the task's ``ProblemSource``."""
    return f"{TASKS}/{validate_task(task)}/definition"


def definitions_pattern() -> str:
    """``portal/tasks/*/definition`` -- what a task owner's queryable answers."""
    return f"{TASKS}/*/definition"


@dataclass(frozen=True)
class KeyInfo:
    """What :func:`parse_key` found in a concrete key.

    ``kind`` is one of ``"action"``, ``"observation"``, ``"state"``, ``"job"``, ``"result"``,
    ``"alive"``, ``"stats"``, ``"event"``, ``"definition"``; ``robot`` is set for a robot's
    keys, ``worker_id`` for the three worker keys, ``task`` for a definition key;
    ``message_type`` is the name of the message type the key carries (``None`` for the
    liveliness key; a definition key carries a query, answered by a ``ProblemSource``).
    """

    robot: str | None
    kind: str
    worker_id: str | None
    message_type: str | None
    task: str | None = None


_FIXED = {
    ("robot", "action"): ("action", "Action"),
    ("robot", "observation"): ("observation", "Observation"),
    ("robot", "state"): ("state", "RobotState"),
    ("coordinator", "stats"): ("stats", "Stats"),
    ("coordinator", "event"): ("event", "Event"),
}
_WORKER = {
    "job": "PlanJob",
    "result": "PlanResult",
    "alive": None,
}


def parse_key(key: str) -> KeyInfo | None:
    """Classify a concrete key; ``None`` if it is not one of POrTAL's keys."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != NAMESPACE:
        return None
    if parts[1] == "workers":
        if parts[3] not in _WORKER or NAME_PATTERN.fullmatch(parts[2]) is None:
            return None
        return KeyInfo(None, parts[3], parts[2], _WORKER[parts[3]])
    if parts[1] == "tasks":
        if parts[3] != "definition" or TASK_PATTERN.fullmatch(parts[2]) is None:
            return None
        return KeyInfo(None, "definition", None, "ProblemSource", parts[2])
    robot = parts[1]
    if NAME_PATTERN.fullmatch(robot) is None:
        return None
    found = _FIXED.get((parts[2], parts[3]))
    if found is None:
        return None
    return KeyInfo(robot, found[0], None, found[1])


def message_type_for_key(key: str) -> str | None:
    """Name of the message type carried on ``key`` (``None`` if unknown)."""
    info = parse_key(key)
    return None if info is None else info.message_type


# ---- pictures and the service's status -----------------------------------------------------

# The picture channels under ``portal/<robot>/viz/<name>``: name -> the JSON schema its messages
# follow (Foxglove's well-known schemas, and two of this project's). The payload is the JSON
# text of one message; ``portal_service.viz.SCHEMAS`` builds the same names.
VIZ_CHANNELS: dict[str, str] = {
    "scene": "foxglove.SceneUpdate",
    "pose": "foxglove.FrameTransform",
    "log": "foxglove.Log",
    "belief": "portal.Belief",
    "stats": "portal.PlanningStats",
}
STATUS_KEY = f"{TASKS}/status"  # query it for serve's ServiceStatus


def viz_key(robot: str, name: str) -> str:
    """``portal/<robot>/viz/<name>`` -- one picture channel of a robot (``VIZ_CHANNELS``)."""
    if name not in VIZ_CHANNELS:
        raise ValueError(f"unknown picture channel {name!r} (one of {', '.join(VIZ_CHANNELS)})")
    return f"{robot_prefix(robot)}/viz/{name}"


def viz_pattern(robot: str | None = None) -> str:
    """``portal/*/viz/*`` (every robot's pictures), or one robot's ``portal/<robot>/viz/*``."""
    return f"{NAMESPACE}/*/viz/*" if robot is None else f"{robot_prefix(robot)}/viz/*"


def parse_viz_key(key: str) -> tuple[str, str] | None:
    """(robot, channel name) of a picture key, None for any other key."""
    parts = key.split("/")
    if (len(parts) != 4 or parts[0] != NAMESPACE or parts[2] != "viz" or parts[3] not in VIZ_CHANNELS
            or parts[1] in RESERVED or NAME_PATTERN.fullmatch(parts[1]) is None):
        return None
    return parts[1], parts[3]
