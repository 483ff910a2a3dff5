"""The task interface's messages (schema version 3): a task is a ROS 2 action over Zenoh.

Goal, feedback, result and cancel, as ROS 2 actions have them: a robot program sends a
:class:`TaskSubmit` as a query on ``portal/tasks/submit`` and gets a :class:`TaskReply`
(accepted with a task id, or refused with a reason); while the task runs, serve publishes a
:class:`TaskFeedback` after every step on ``portal/<robot>/task/feedback`` and, once, a
:class:`TaskResult` on ``portal/<robot>/task/result``; a :class:`TaskCancel` query on
``portal/tasks/cancel`` stops it (reply: a :class:`TaskReply`); a query on
``portal/tasks/list`` is answered with a :class:`TaskList`.

These types share the field rules of the other messages (:mod:`.fields`); they are decoded
apart (:func:`decode_task`) so that a refusal says its kind, and carry a version of their
own: 2 added them, 3 added ``TaskSubmit.request`` (the robot and worker messages stay at
2: a change to the fields is a new version, and only this interface changed). A request of another version, a malformed or an oversized one is refused with
a reason (see ``PROTOCOL.md``) and counted by serve.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import ClassVar

import msgpack

from .decoding import _unpack
from .errors import MessageError
from .fields import (ENVELOPE, FieldSpec, LARGE_MAX_PAYLOAD, MAX_DETAIL_LIST, MAX_FACTS, MAX_ID_LEN, _atom, _atoms,
                     _id, _seq, _stamp, describe_type)
from .message_types import Message

TASK_SCHEMA_VERSION = 3  # 2 added the task interface, 3 TaskSubmit.request; the robot and worker messages stay at 2
MAX_REQUEST_LEN = 64
MAX_FILE_TEXT = 256 * 1024  # one inline PDDL or TOML file
MAX_SETTINGS_TEXT = 4096
OUTCOMES = ("goal", "cancelled", "failed", "preempted", "not_reached")


def _text(max_len: int, doc: str) -> FieldSpec:
    return FieldSpec("str", min_len=0, max_len=max_len, doc=doc)


class TaskMessage(Message):
    """A message of the task interface: version 3 on the wire."""

    VERSION: ClassVar[int] = TASK_SCHEMA_VERSION


@dataclass(frozen=True)
class TaskSubmit(TaskMessage):
    """A goal for one robot: the problem (built-in or inline), init overrides, solver, budget."""

    TYPE: ClassVar[str] = "TaskSubmit"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "robot": FieldSpec("str", max_len=64, name_pattern=True, doc="the robot that executes the task"),
        "problem": _text(MAX_ID_LEN, 'a built-in scenario name, or "" with the three files inline'),
        "locations": FieldSpec("int", minimum=0, doc="built-in generator: candidates per entity (0: default 4)"),
        "variance": _text(16, 'built-in generator: low|medium|high ("": low)'),
        "problem_seed": FieldSpec("int", minimum=0, doc="built-in generator seed"),
        "domain": _text(MAX_FILE_TEXT, "inline domain.pddl text (with problem \"\")"),
        "problem_text": _text(MAX_FILE_TEXT, "inline problem.pddl text"),
        "uncertainty": _text(MAX_FILE_TEXT, "inline uncertainty.toml text"),
        "init": _atoms(MAX_FACTS, "facts overriding :init: each replaces the :init facts of its mutex groups; \"not FACT\" removes one (section 8)"),
        "algo": _id('solver, e.g. "portal"'),
        "settings": _text(MAX_SETTINGS_TEXT, "the solver's settings record as JSON ({} or \"\": defaults)"),
        "iterations": FieldSpec("int", minimum=0, doc="iterations per action (0: use seconds)"),
        "seconds": FieldSpec("float", minimum=0.0, doc="planning seconds per action (with iterations 0)"),
        "seed": FieldSpec("int", minimum=0, doc="the solver's random seed"),
        "max_steps": FieldSpec("int", minimum=1, doc="give up after this many actions"),
        "preempt": FieldSpec("bool", doc="cancel the robot's running task instead of being refused"),
        "request": _text(MAX_REQUEST_LEN, 'client-chosen id of this submit, the same on every retry ("": none)'),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    robot: str
    problem: str
    locations: int
    variance: str
    problem_seed: int
    domain: str
    problem_text: str
    uncertainty: str
    init: tuple[str, ...]
    algo: str
    settings: str
    iterations: int
    seconds: float
    seed: int
    max_steps: int
    preempt: bool
    request: str
    stamp: float

    def fingerprint(self) -> str:
        """The request without its stamp: a retry has the same one, another submit reusing
        the request id has not."""
        wire = self.wire_dict()
        del wire["stamp"]
        return hashlib.sha256(msgpack.packb(wire, use_bin_type=True)).hexdigest()

    def _check_consistency(self) -> None:
        inline = (self.domain, self.problem_text, self.uncertainty)
        if self.problem and any(inline):
            raise MessageError("TaskSubmit: a built-in problem name and inline files together")
        if not self.problem and not all(inline):
            raise MessageError("TaskSubmit: no problem name and not all three files inline")


@dataclass(frozen=True)
class TaskReply(TaskMessage):
    """The answer to a submit or a cancel: accepted with a task id, or refused with a reason."""

    TYPE: ClassVar[str] = "TaskReply"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "accepted": FieldSpec("bool", doc="true if the task was accepted (or cancelled)"),
        "task": _text(MAX_ID_LEN, 'the task id ("" when refused before one was given)'),
        "reason": _text(4096, 'why it was refused ("" when accepted)'),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    accepted: bool
    task: str
    reason: str
    stamp: float


@dataclass(frozen=True)
class TaskFeedback(TaskMessage):
    """After every step: the action, its observation, planning statistics and the belief."""

    TYPE: ClassVar[str] = "TaskFeedback"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "task": _id("task id"),
        "seq": _seq("seq of the Action of this step"),
        "action": _atom("the action executed"),
        "failed": FieldSpec("bool", doc="true if the action failed"),
        "facts": _atoms(MAX_FACTS, "atoms the observation revealed true"),
        "stats": FieldSpec("scalarmap", doc="planning statistics of the decision"),
        "belief": FieldSpec("detailmap", doc='entity -> list of "<probability> <candidate facts>"'),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    task: str
    seq: int
    action: str
    failed: bool
    facts: tuple[str, ...]
    stats: dict[str, int | float | str | bool]
    belief: dict[str, tuple[str, ...]]
    stamp: float


@dataclass(frozen=True)
class TaskResult(TaskMessage):
    """How a task ended (published once)."""

    TYPE: ClassVar[str] = "TaskResult"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "task": _id("task id"),
        "outcome": FieldSpec("enum", choices=OUTCOMES, doc="how the task ended"),
        "reason": _text(4096, 'why it failed ("" otherwise)'),
        "steps": FieldSpec("int", minimum=0, doc="actions executed"),
        "cost": FieldSpec("float", minimum=0.0, doc="the executed actions' cost"),
        "seconds": FieldSpec("float", minimum=0.0, doc="wall time from acceptance to the end"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    task: str
    outcome: str
    reason: str
    steps: int
    cost: float
    seconds: float
    stamp: float


@dataclass(frozen=True)
class TaskCancel(TaskMessage):
    """Cancel a robot's task: the robot gets no further action of it."""

    TYPE: ClassVar[str] = "TaskCancel"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "robot": FieldSpec("str", max_len=64, name_pattern=True, doc="the task's robot"),
        "task": _id("task id"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    robot: str
    task: str
    stamp: float


@dataclass(frozen=True)
class TaskList(TaskMessage):
    """serve's tasks and its refusal counts (the answer to a query on ``portal/tasks/list``)."""

    TYPE: ClassVar[str] = "TaskList"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "tasks": FieldSpec("detailmap", doc='task id -> [robot, status, steps, outcome]'),
        "refused": FieldSpec("scalarmap", doc="refusals by reason kind (malformed, version, oversized...)"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    tasks: dict[str, tuple[str, ...]]
    refused: dict[str, int | float | str | bool]
    stamp: float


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
        obj = _unpack(payload, expected.MAX_PAYLOAD, max([MAX_DETAIL_LIST, MAX_FACTS]))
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
