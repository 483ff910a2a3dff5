"""The task interface's messages (schema version 4): a task is a ROS 2 action over Zenoh.

Goal, feedback, result and cancel, as ROS 2 actions have them: a robot program sends a
:class:`TaskSubmit` as a query on ``portal/tasks/submit`` and gets a :class:`TaskReply`
(accepted with a task id, or refused with a reason); while the task runs, serve publishes a
:class:`TaskFeedback` after every step on ``portal/<robot>/task/feedback`` and, once, a
:class:`TaskResult` on ``portal/<robot>/task/result``; a :class:`TaskCancel` query on
``portal/tasks/cancel`` stops it (reply: a :class:`TaskReply`); a query on
``portal/tasks/list`` is answered with a :class:`TaskList`.

These types are declared as the other messages are (:func:`.message_types.wire_message`, each
field once with its rule from :mod:`.fields`); they are decoded apart (:func:`decode_task`) so
that a refusal says its kind, and carry a version of their own: 2 added them, 3 added
``TaskSubmit.request``, 4 made ``TaskSubmit.problem`` a ``ProblemSource`` (the one shape a
problem travels in; the robot and worker messages stay at 2: a change to the fields is a new
version, and only this interface changed). A request of another version, a malformed or
an oversized one is refused with a reason (see ``PROTOCOL.md``) and counted by serve.
"""

from __future__ import annotations

import hashlib
from typing import ClassVar

import msgpack

from .decoding import unpack_payload
from .errors import MessageError
from .fields import (atom, atoms, describe_type, detail_map, ENVELOPE, flag, ident, integer, key_name,
                     LARGE_MAX_PAYLOAD, MAX_DETAIL_LIST, MAX_FACTS, MAX_ID_LEN, nested, number, one_of, scalar_map,
                     seq_number, text, wall_time)
from .message_types import Message, ProblemSource, wire_message

TASK_SCHEMA_VERSION = 4  # 2 added the task interface, 3 TaskSubmit.request, 4 TaskSubmit.problem as a ProblemSource
MAX_REQUEST_LEN = 64
MAX_SETTINGS_TEXT = 4096
OUTCOMES = ("goal", "cancelled", "failed", "preempted", "not_reached")


class TaskMessage(Message):
    """A message of the task interface: version 4 on the wire."""

    VERSION: ClassVar[int] = TASK_SCHEMA_VERSION


@wire_message
class TaskSubmit(TaskMessage):
    """A goal for one robot: the problem (built-in or inline), init overrides, solver, budget."""

    TYPE: ClassVar[str] = "TaskSubmit"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD

    robot: str = key_name("the robot that executes the task")
    problem: ProblemSource = nested(ProblemSource, "the problem: a built-in with its generator options, or the "
                                                   "three files inline, with its :init overrides")
    algo: str = ident('solver, e.g. "portal"')
    settings: str = text(MAX_SETTINGS_TEXT, 'the solver\'s settings record as JSON ({} or "": defaults)')
    iterations: int = integer("iterations per action (0: use seconds)", minimum=0)
    seconds: float = number("planning seconds per action (with iterations 0)", minimum=0.0)
    seed: int = integer("the solver's random seed", minimum=0)
    max_steps: int = integer("give up after this many actions", minimum=1)
    preempt: bool = flag("cancel the robot's running task instead of being refused")
    request: str = text(MAX_REQUEST_LEN, 'client-chosen id of this submit, the same on every retry ("": none)')
    stamp: float = wall_time()

    def fingerprint(self) -> str:
        """The request without its stamp: a retry has the same one, another submit reusing
        the request id has not."""
        wire = self.wire_dict()
        del wire["stamp"]
        return hashlib.sha256(msgpack.packb(wire, use_bin_type=True)).hexdigest()


@wire_message
class TaskReply(TaskMessage):
    """The answer to a submit or a cancel: accepted with a task id, or refused with a reason."""

    TYPE: ClassVar[str] = "TaskReply"

    accepted: bool = flag("true if the task was accepted (or cancelled)")
    task: str = text(MAX_ID_LEN, 'the task id ("" when refused before one was given)')
    reason: str = text(4096, 'why it was refused ("" when accepted)')
    stamp: float = wall_time()


@wire_message
class TaskFeedback(TaskMessage):
    """After every step: the action, its observation, planning statistics and the belief."""

    TYPE: ClassVar[str] = "TaskFeedback"

    task: str = ident("task id")
    seq: int = seq_number("seq of the Action of this step")
    action: str = atom("the action executed")
    failed: bool = flag("true if the action failed")
    facts: tuple[str, ...] = atoms(MAX_FACTS, "atoms the observation revealed true")
    stats: dict[str, int | float | str | bool] = scalar_map("planning statistics of the decision")
    belief: dict[str, tuple[str, ...]] = detail_map('entity -> list of "<probability> <candidate facts>"')
    stamp: float = wall_time()


@wire_message
class TaskResult(TaskMessage):
    """How a task ended (published once)."""

    TYPE: ClassVar[str] = "TaskResult"

    task: str = ident("task id")
    outcome: str = one_of(OUTCOMES, "how the task ended")
    reason: str = text(4096, 'why it failed ("" otherwise)')
    steps: int = integer("actions executed", minimum=0)
    cost: float = number("the executed actions' cost", minimum=0.0)
    seconds: float = number("wall time from acceptance to the end", minimum=0.0)
    stamp: float = wall_time()


@wire_message
class TaskCancel(TaskMessage):
    """Cancel a robot's task: the robot gets no further action of it."""

    TYPE: ClassVar[str] = "TaskCancel"

    robot: str = key_name("the task's robot")
    task: str = ident("task id")
    stamp: float = wall_time()


@wire_message
class TaskList(TaskMessage):
    """serve's tasks and its refusal counts (the answer to a query on ``portal/tasks/list``)."""

    TYPE: ClassVar[str] = "TaskList"

    tasks: dict[str, tuple[str, ...]] = detail_map("task id -> [robot, status, steps, outcome]")
    refused: dict[str, int | float | str | bool] = scalar_map(
        "refusals by reason kind (malformed, version, oversized...)")
    stamp: float = wall_time()


TASK_MESSAGE_TYPES: dict[str, type[TaskMessage]] = {
    cls.TYPE: cls for cls in (TaskSubmit, TaskReply, TaskFeedback, TaskResult, TaskCancel, TaskList)
}


class TaskMessageError(MessageError):
    """A refused task message, with the kind of refusal serve counts."""

    def __init__(self, kind: str, reason: str):
        super().__init__(reason)
        self.kind = kind


def decode_task(payload: object, expected: type[TaskMessage]) -> TaskMessage:
    """Decode a task message; raises :class:`TaskMessageError` with kind ``oversized``,
    ``version`` or ``malformed`` (and nothing else) for anything that is not one."""
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise TaskMessageError("malformed", f"payload must be bytes, got {describe_type(payload)}")
    payload = bytes(payload)
    if len(payload) > expected.MAX_PAYLOAD:
        raise TaskMessageError("oversized", f"{expected.TYPE} payload of {len(payload)} bytes exceeds the "
                                            f"{expected.MAX_PAYLOAD} byte limit")
    if not payload:
        raise TaskMessageError("malformed", "empty payload")
    try:
        obj = unpack_payload(payload, expected.MAX_PAYLOAD, max([MAX_DETAIL_LIST, MAX_FACTS]))
    except MessageError as exc:
        raise TaskMessageError("malformed", exc.reason) from None
    if not isinstance(obj, dict):
        raise TaskMessageError("malformed", f"top level must be a map, got {describe_type(obj)}")
    version = obj.get("v")
    if isinstance(version, bool) or not isinstance(version, int):
        raise TaskMessageError("malformed", "missing or non-int schema version field 'v'")
    if version != TASK_SCHEMA_VERSION:
        raise TaskMessageError("version", f"unsupported schema version {version} (the task interface speaks "
                                          f"{TASK_SCHEMA_VERSION})")
    if obj.get("type") != expected.TYPE:
        raise TaskMessageError("malformed", f"expected a {expected.TYPE} message, got {str(obj.get('type'))[:64]!r}")
    unknown = set(obj) - set(expected.SPECS) - set(ENVELOPE)
    missing = [name for name in expected.SPECS if name not in obj]
    if unknown or missing:
        raise TaskMessageError("malformed", f"{expected.TYPE}: unknown field(s) {sorted(map(str, unknown))[:8]}, "
                                            f"missing field(s) {missing}")
    try:
        return expected(**{name: obj[name] for name in expected.SPECS})
    except MessageError as exc:
        raise TaskMessageError("malformed", exc.reason) from None


def encode_raw(obj: dict) -> bytes:
    """msgpack of any map (tests and tools that must send what no type would build)."""
    return msgpack.packb(obj, use_bin_type=True)
