"""Zenoh key expressions used by POrTAL.

Every key lives under one namespace per robot, ``portal/<robot>/...``:

====================================================  ==========================  ===============
key                                                   direction                   message type
====================================================  ==========================  ===============
``portal/<robot>/robot/action``                       coordinator -> robot        ``Action``
``portal/<robot>/robot/observation``                  robot -> coordinator        ``Observation``
``portal/<robot>/robot/state``                        robot -> anyone             ``RobotState``
``portal/<robot>/worker/<worker_id>/job``             coordinator -> one worker   ``PlanJob``
``portal/<robot>/worker/<worker_id>/result``          worker -> coordinator       ``PlanResult``
``portal/<robot>/worker/<worker_id>/alive``           liveliness token of worker  (none)
``portal/<robot>/coordinator/stats``                  coordinator -> anyone       ``Stats``
``portal/<robot>/coordinator/event``                  coordinator -> anyone       ``Event``
``portal/<robot>/**``                                 recorder subscription       (all of the above)
====================================================  ==========================  ===============

Robot names and worker ids are restricted to ``[A-Za-z0-9_-]{1,64}`` so that
they can never inject key-expression syntax (``/``, ``*``, ``$``...) into a key.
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
    "job_key",
    "result_key",
    "alive_key",
    "stats_key",
    "event_key",
    "all_keys",
    "results_pattern",
    "jobs_pattern",
    "alive_pattern",
    "parse_key",
    "message_type_for_key",
]

NAMESPACE = "portal"
NAME_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")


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
    """Validate a robot name (see :func:`validate_name`)."""
    return validate_name(robot, "robot name")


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


def job_key(robot: str, worker_id: str) -> str:
    """``portal/<robot>/worker/<worker_id>/job`` (coordinator -> that worker)."""
    return f"{robot_prefix(robot)}/worker/{validate_worker(worker_id)}/job"


def result_key(robot: str, worker_id: str) -> str:
    """``portal/<robot>/worker/<worker_id>/result`` (worker -> coordinator)."""
    return f"{robot_prefix(robot)}/worker/{validate_worker(worker_id)}/result"


def alive_key(robot: str, worker_id: str) -> str:
    """``portal/<robot>/worker/<worker_id>/alive`` (liveliness token)."""
    return f"{robot_prefix(robot)}/worker/{validate_worker(worker_id)}/alive"


def stats_key(robot: str) -> str:
    """``portal/<robot>/coordinator/stats``."""
    return f"{robot_prefix(robot)}/coordinator/stats"


def event_key(robot: str) -> str:
    """``portal/<robot>/coordinator/event``."""
    return f"{robot_prefix(robot)}/coordinator/event"


def all_keys(robot: str) -> str:
    """``portal/<robot>/**`` -- everything of one robot (the recorder's subscription)."""
    return f"{robot_prefix(robot)}/**"


def results_pattern(robot: str) -> str:
    """``portal/<robot>/worker/*/result`` -- the coordinator's result subscription."""
    return f"{robot_prefix(robot)}/worker/*/result"


def jobs_pattern(robot: str) -> str:
    """``portal/<robot>/worker/*/job`` -- every worker's job key."""
    return f"{robot_prefix(robot)}/worker/*/job"


def alive_pattern(robot: str) -> str:
    """``portal/<robot>/worker/*/alive`` -- the coordinator's liveliness subscription."""
    return f"{robot_prefix(robot)}/worker/*/alive"


@dataclass(frozen=True)
class KeyInfo:
    """What :func:`parse_key` found in a concrete key.

    ``kind`` is one of ``"action"``, ``"observation"``, ``"state"``, ``"job"``,
    ``"result"``, ``"alive"``, ``"stats"``, ``"event"``; ``worker_id`` is set for
    the three worker keys; ``message_type`` is the name of the message type the
    key carries (``None`` for the liveliness key).
    """

    robot: str
    kind: str
    worker_id: str | None
    message_type: str | None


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
    if len(parts) < 4 or parts[0] != NAMESPACE:
        return None
    robot = parts[1]
    if NAME_PATTERN.fullmatch(robot) is None:
        return None
    if len(parts) == 4:
        found = _FIXED.get((parts[2], parts[3]))
        if found is None:
            return None
        return KeyInfo(robot, found[0], None, found[1])
    if len(parts) == 5 and parts[2] == "worker" and parts[4] in _WORKER:
        worker_id = parts[3]
        if NAME_PATTERN.fullmatch(worker_id) is None:
            return None
        return KeyInfo(robot, parts[4], worker_id, _WORKER[parts[4]])
    return None


def message_type_for_key(key: str) -> str | None:
    """Name of the message type carried on ``key`` (``None`` if unknown)."""
    info = parse_key(key)
    return None if info is None else info.message_type
