"""POrTAL wire format: msgpack maps, one frozen dataclass per message type.

Every message is a msgpack map with two envelope fields, ``"v"`` (the schema
version, an int, currently ``SCHEMA_VERSION == 1``) and ``"type"`` (the
message type name below), plus exactly the fields of its type: no field may be
missing and no unknown field is accepted.  A change to any field is a new
schema version.  The robot-facing part of the protocol (keys, seq rules) is
documented in ``PROTOCOL.md`` next to this file; this table is the reference
for every field.

Keys (``<robot>`` and ``<worker_id>``: 1..64 chars of ``[A-Za-z0-9_-]``):

=================================================  ===============  ==========================
key                                                message type     direction
=================================================  ===============  ==========================
``portal/<robot>/robot/action``                    ``Action``       coordinator -> robot
``portal/<robot>/robot/observation``               ``Observation``  robot -> coordinator
``portal/<robot>/robot/state``                     ``RobotState``   robot -> anyone
``portal/<robot>/worker/<worker_id>/job``          ``PlanJob``      coordinator -> one worker
``portal/<robot>/worker/<worker_id>/result``       ``PlanResult``   worker -> coordinator
``portal/<robot>/worker/<worker_id>/alive``        (liveliness)     worker token
``portal/<robot>/coordinator/stats``               ``Stats``        coordinator -> anyone
``portal/<robot>/coordinator/event``               ``Event``        coordinator -> anyone
``portal/<robot>/**``                              (all)            recorder subscription
=================================================  ===============  ==========================

Fields (``id`` = str of 1..128 chars; ``atom`` = str of 1..512 chars;
``stamp`` = float seconds of the sender's wall clock, finite, >= 0; every
int is within signed 64 bits; every float is finite and an int is accepted
where a float is expected, because some msgpack encoders write 1.0 as 1;
bool is never accepted as an int nor an int as a bool):

===========  ================  =====================  ================================================
type         field             type                   meaning / constraint
===========  ================  =====================  ================================================
(all)        v                 int                    schema version, == 1
(all)        type              str                    message type name, e.g. "Action"
Action       seq               int >= 0               action number, strictly increasing per episode
Action       episode           id                     episode id
Action       action            atom                   ground action, e.g. "move c1 c2"
Action       stamp             stamp                  when the coordinator sent it
Observation  seq               int >= 0               seq of the Action it answers
Observation  episode           id                     episode id of that Action
Observation  action            atom                   the action executed (echo of Action.action)
Observation  failed            bool                   true if the action failed
Observation  facts             list[atom] <= 4096     atoms revealed true, e.g. "at cup t1"
Observation  reached_goal      bool                   true if the robot believes the goal holds
Observation  stamp             stamp                  when the robot sent it
RobotState   seq               int >= 0               per-episode counter of RobotState messages
RobotState   episode           id                     episode id
RobotState   position          id                     cell name, e.g. "c3"
RobotState   x                 float                  position for plotting (any unit, finite)
RobotState   y                 float                  position for plotting (any unit, finite)
RobotState   holding           list[atom] <= 64       objects held
RobotState   stamp             stamp                  when the robot sent it
PlanJob      job_id            id                     unique per job; echoed by the PlanResult
PlanJob      episode           id                     episode id
PlanJob      state             list[atom] <= 65536    true atoms of the determinized world
PlanJob      config            id                     Fast Downward configuration name, e.g. "optimal"
PlanJob      time_limit        float > 0              seconds the worker may search
PlanJob      problem_id        id                     content hash naming the problem the job is for
PlanJob      stamp             stamp                  when the coordinator sent it
PlanResult   job_id            id                     job_id of the PlanJob answered
PlanResult   worker            name                   worker id ([A-Za-z0-9_-]{1,64})
PlanResult   status            str                    one of "plan", "unsolvable", "timeout", "error"
PlanResult   plan              list[atom] <= 65536    ground actions; must be empty unless "plan"
PlanResult   cost              int >= 0               plan cost (0 when there is no plan)
PlanResult   search_time       float >= 0             seconds spent searching
PlanResult   cached            bool                   true if served from the worker's cache
PlanResult   stamp             stamp                  when the worker sent it
Stats        seq               int >= 0               seq of the Action this decision produced
Stats        episode           id                     episode id
Stats        payload           map <= 64 entries      str (1..64) -> int | float | str | bool
Event        episode           id                     episode id ("" is not allowed; use "none")
Event        kind              id                     e.g. "episode_start", "worker_joined"
Event        detail            map <= 64 entries      str (1..64) -> int|float|str|bool|list[str]
Event        stamp             stamp                  when the coordinator sent it
===========  ================  =====================  ================================================

Map string values are at most 4096 chars; Event list values at most 256
strings of at most 4096 chars.  Payload size limits: 1 MiB for ``PlanJob``
and ``PlanResult``, 64 KiB for every other type.  :meth:`Message.encode`
refuses to produce a payload over its limit, and :func:`decode` refuses to
read one.

:func:`decode` raises :class:`MessageError` (a ``ValueError``) and nothing
else for any input that is not a valid message: wrong size, not msgpack,
trailing bytes, not a map, non-str or duplicate map keys, unknown version or
type, missing/unknown fields, wrong value types, out-of-bound lengths or
numbers, non-finite floats, extension types.  No pickle, no eval.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, fields
from enum import Enum
from typing import Any, ClassVar, Iterable, Mapping

import msgpack

from .errors import MessageError
from .keys import NAME_PATTERN

__all__ = [
    "SCHEMA_VERSION",
    "DEFAULT_MAX_PAYLOAD",
    "LARGE_MAX_PAYLOAD",
    "MessageError",
    "Message",
    "Action",
    "Observation",
    "RobotState",
    "PlanJob",
    "PlanResult",
    "Stats",
    "Event",
    "PLAN_STATUSES",
    "MESSAGE_TYPES",
    "decode",
    "decode_any",
    "decode_or_drop",
    "to_json_dict",
    "json_schema",
    "DropCounter",
    "SeqTracker",
    "SeqVerdict",
]

log = logging.getLogger(__name__)

SCHEMA_VERSION = 1

DEFAULT_MAX_PAYLOAD = 64 * 1024
LARGE_MAX_PAYLOAD = 1024 * 1024

MAX_ID_LEN = 128
MAX_ATOM_LEN = 512
MAX_TEXT_LEN = 4096
MAX_MAP_ENTRIES = 64
MAX_MAP_KEY_LEN = 64
MAX_DETAIL_LIST = 256
MAX_FACTS = 4096
MAX_HOLDING = 64
MAX_STATE_ATOMS = 65536
MAX_PLAN_STEPS = 65536

INT64_MIN = -(2**63)
INT64_MAX = 2**63 - 1

PLAN_STATUSES = ("plan", "unsolvable", "timeout", "error")

_ENVELOPE = ("v", "type")


# --------------------------------------------------------------------------
# field specifications
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Spec:
    """How one field is checked, normalised and described in JSON Schema."""

    kind: str  # int | float | bool | str | strlist | scalarmap | detailmap | enum
    minimum: float | None = None
    exclusive_minimum: bool = False
    min_len: int = 1
    max_len: int = MAX_ID_LEN
    max_items: int = 0
    choices: tuple[str, ...] = ()
    name_pattern: bool = False
    doc: str = ""


def _id(doc: str) -> _Spec:
    return _Spec("str", max_len=MAX_ID_LEN, doc=doc)


def _atom(doc: str) -> _Spec:
    return _Spec("str", max_len=MAX_ATOM_LEN, doc=doc)


def _atoms(max_items: int, doc: str) -> _Spec:
    return _Spec("strlist", max_len=MAX_ATOM_LEN, max_items=max_items, doc=doc)


def _seq(doc: str) -> _Spec:
    return _Spec("int", minimum=0, doc=doc)


def _stamp(doc: str) -> _Spec:
    return _Spec("float", minimum=0.0, doc=doc)


def _fail(where: str, problem: str) -> MessageError:
    return MessageError(f"{where}: {problem}")


def _type_name(value: object) -> str:
    return type(value).__name__


def _check_int(where: str, value: object, lo: float | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(where, f"expected int, got {_type_name(value)}")
    value = int(value)
    if value < INT64_MIN or value > INT64_MAX:
        raise _fail(where, "int out of signed 64-bit range")
    if lo is not None and value < lo:
        raise _fail(where, f"must be >= {lo:g}, got {value}")
    return value


def _check_float(where: str, value: object, lo: float | None, exclusive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, f"expected float, got {_type_name(value)}")
    if isinstance(value, int) and (value < INT64_MIN or value > INT64_MAX):
        raise _fail(where, "number out of range")
    result = float(value)
    if not math.isfinite(result):
        raise _fail(where, "float must be finite")
    if lo is not None:
        if exclusive and not result > lo:
            raise _fail(where, f"must be > {lo:g}, got {result!r}")
        if not exclusive and result < lo:
            raise _fail(where, f"must be >= {lo:g}, got {result!r}")
    return result


def _check_str(where: str, value: object, min_len: int, max_len: int) -> str:
    if not isinstance(value, str):
        raise _fail(where, f"expected str, got {_type_name(value)}")
    if len(value) < min_len:
        raise _fail(where, "string is empty" if min_len == 1 else f"shorter than {min_len}")
    if len(value) > max_len:
        raise _fail(where, f"string longer than {max_len} characters ({len(value)})")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise _fail(where, "string is not valid unicode (lone surrogate)") from None
    return str(value)


def _check_strlist(where: str, value: object, max_items: int, max_len: int,
                   min_len: int = 1) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)):
        raise _fail(where, f"expected list of str, got {_type_name(value)}")
    if len(value) > max_items:
        raise _fail(where, f"list longer than {max_items} items ({len(value)})")
    return tuple(_check_str(f"{where}[{i}]", item, min_len, max_len) for i, item in enumerate(value))


def _check_scalar(where: str, value: object) -> int | float | str | bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return _check_int(where, value, None)
    if isinstance(value, float):
        return _check_float(where, value, None, False)
    if isinstance(value, str):
        return _check_str(where, value, 0, MAX_TEXT_LEN)
    raise _fail(where, f"expected int, float, str or bool, got {_type_name(value)}")


def _check_map(where: str, value: object, allow_lists: bool) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(where, f"expected map, got {_type_name(value)}")
    if len(value) > MAX_MAP_ENTRIES:
        raise _fail(where, f"map has more than {MAX_MAP_ENTRIES} entries ({len(value)})")
    out: dict[str, Any] = {}
    for key, item in value.items():
        key = _check_str(f"{where} key", key, 1, MAX_MAP_KEY_LEN)
        sub = f"{where}[{key!r}]"
        if allow_lists and isinstance(item, (list, tuple)):
            out[key] = _check_strlist(sub, item, MAX_DETAIL_LIST, MAX_TEXT_LEN, min_len=0)
        else:
            out[key] = _check_scalar(sub, item)
    return out


def _check_field(where: str, spec: _Spec, value: object) -> Any:
    kind = spec.kind
    if kind == "int":
        return _check_int(where, value, spec.minimum)
    if kind == "float":
        return _check_float(where, value, spec.minimum, spec.exclusive_minimum)
    if kind == "bool":
        if type(value) is not bool:
            raise _fail(where, f"expected bool, got {_type_name(value)}")
        return value
    if kind == "str":
        text = _check_str(where, value, spec.min_len, spec.max_len)
        if spec.name_pattern and NAME_PATTERN.fullmatch(text) is None:
            raise _fail(where, "must be 1..64 characters of [A-Za-z0-9_-]")
        return text
    if kind == "enum":
        text = _check_str(where, value, 1, MAX_ID_LEN)
        if text not in spec.choices:
            raise _fail(where, f"must be one of {', '.join(spec.choices)}; got {text!r}")
        return text
    if kind == "strlist":
        return _check_strlist(where, value, spec.max_items, spec.max_len)
    if kind == "scalarmap":
        return _check_map(where, value, allow_lists=False)
    if kind == "detailmap":
        return _check_map(where, value, allow_lists=True)
    raise AssertionError(f"unknown field kind {kind}")  # pragma: no cover


# --------------------------------------------------------------------------
# message classes
# --------------------------------------------------------------------------


class Message:
    """Base class of the message dataclasses.

    Subclasses are frozen dataclasses; constructing one validates and
    normalises every field (lists become tuples, maps are copied), raising
    :class:`MessageError` on the first problem, so an invalid message can
    never be built, sent or decoded.
    """

    TYPE: ClassVar[str] = ""
    MAX_PAYLOAD: ClassVar[int] = DEFAULT_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, _Spec]] = {}

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            where = f"{self.TYPE}.{f.name}"
            spec = self.SPECS[f.name]
            object.__setattr__(self, f.name, _check_field(where, spec, getattr(self, f.name)))
        self._check_consistency()

    def _check_consistency(self) -> None:
        """Cross-field rules; overridden where a type has some."""

    def wire_dict(self) -> dict[str, Any]:
        """The map that is packed on the wire (envelope included)."""
        out: dict[str, Any] = {"v": SCHEMA_VERSION, "type": self.TYPE}
        for f in fields(self):  # type: ignore[arg-type]
            out[f.name] = _plain(getattr(self, f.name))
        return out

    def encode(self) -> bytes:
        """msgpack bytes of this message; raises MessageError past the size limit."""
        payload = msgpack.packb(self.wire_dict(), use_bin_type=True)
        if len(payload) > self.MAX_PAYLOAD:
            raise MessageError(
                f"{self.TYPE}: encoded size {len(payload)} bytes exceeds the "
                f"{self.MAX_PAYLOAD} byte limit"
            )
        return payload

    @property
    def stamp_ns(self) -> int | None:
        """The message's own ``stamp`` in integer nanoseconds (None if it has none)."""
        stamp = getattr(self, "stamp", None)
        if stamp is None:
            return None
        seconds = math.floor(stamp)  # split first: stamp * 1e9 loses the nanoseconds
        ns = int(seconds) * 1_000_000_000 + round((stamp - seconds) * 1e9)
        return ns if 0 <= ns < 2**64 else None


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class Action(Message):
    """An action for the robot to execute (coordinator -> robot)."""

    TYPE: ClassVar[str] = "Action"
    SPECS: ClassVar[dict[str, _Spec]] = {
        "seq": _seq("action number, strictly increasing within an episode"),
        "episode": _id("episode id"),
        "action": _atom('ground action, e.g. "move c1 c2"'),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    seq: int
    episode: str
    action: str
    stamp: float


@dataclass(frozen=True)
class Observation(Message):
    """The robot's answer to one Action, with the same seq (robot -> coordinator)."""

    TYPE: ClassVar[str] = "Observation"
    SPECS: ClassVar[dict[str, _Spec]] = {
        "seq": _seq("seq of the Action this observation answers"),
        "episode": _id("episode id of that Action"),
        "action": _atom("the action that was executed"),
        "failed": _Spec("bool", doc="true if the action failed"),
        "facts": _atoms(MAX_FACTS, 'atoms revealed true, e.g. "at cup t1"'),
        "reached_goal": _Spec("bool", doc="true if the robot believes the goal holds"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    seq: int
    episode: str
    action: str
    failed: bool
    facts: tuple[str, ...]
    reached_goal: bool
    stamp: float


@dataclass(frozen=True)
class RobotState(Message):
    """Where the robot is and what it holds (robot -> anyone; x/y for plotting)."""

    TYPE: ClassVar[str] = "RobotState"
    SPECS: ClassVar[dict[str, _Spec]] = {
        "seq": _seq("per-episode counter of RobotState messages"),
        "episode": _id("episode id"),
        "position": _id('cell name, e.g. "c3"'),
        "x": _Spec("float", doc="x coordinate for plotting"),
        "y": _Spec("float", doc="y coordinate for plotting"),
        "holding": _atoms(MAX_HOLDING, "objects held"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    seq: int
    episode: str
    position: str
    x: float
    y: float
    holding: tuple[str, ...]
    stamp: float


@dataclass(frozen=True)
class PlanJob(Message):
    """A Fast Downward planning job for one worker (coordinator -> worker)."""

    TYPE: ClassVar[str] = "PlanJob"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, _Spec]] = {
        "job_id": _id("unique job id, echoed by the PlanResult"),
        "episode": _id("episode id"),
        "state": _atoms(MAX_STATE_ATOMS, "true atoms of the determinized world"),
        "config": _id('Fast Downward configuration name, e.g. "optimal"'),
        "time_limit": _Spec("float", minimum=0.0, exclusive_minimum=True, doc="seconds"),
        "problem_id": _id("content hash of the problem this job belongs to"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    job_id: str
    episode: str
    state: tuple[str, ...]
    config: str
    time_limit: float
    problem_id: str
    stamp: float


@dataclass(frozen=True)
class PlanResult(Message):
    """A worker's answer to one PlanJob (worker -> coordinator)."""

    TYPE: ClassVar[str] = "PlanResult"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, _Spec]] = {
        "job_id": _id("job_id of the PlanJob answered"),
        "worker": _Spec("str", max_len=64, name_pattern=True, doc="worker id"),
        "status": _Spec("enum", choices=PLAN_STATUSES, doc="outcome of the search"),
        "plan": _atoms(MAX_PLAN_STEPS, 'ground actions; empty unless status is "plan"'),
        "cost": _Spec("int", minimum=0, doc="plan cost"),
        "search_time": _Spec("float", minimum=0.0, doc="seconds spent searching"),
        "cached": _Spec("bool", doc="true if served from the worker's cache"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    job_id: str
    worker: str
    status: str
    plan: tuple[str, ...]
    cost: int
    search_time: float
    cached: bool
    stamp: float

    def _check_consistency(self) -> None:
        if self.status != "plan" and self.plan:
            raise MessageError(f"PlanResult.plan: must be empty when status is {self.status!r}")


@dataclass(frozen=True)
class Stats(Message):
    """Planning statistics after one decision (coordinator -> anyone)."""

    TYPE: ClassVar[str] = "Stats"
    SPECS: ClassVar[dict[str, _Spec]] = {
        "seq": _seq("seq of the Action this decision produced"),
        "episode": _id("episode id"),
        "payload": _Spec("scalarmap", doc="statistic name -> int | float | str | bool"),
    }

    seq: int
    episode: str
    payload: dict[str, int | float | str | bool]


@dataclass(frozen=True)
class Event(Message):
    """Something that happened (episode start/end, worker joined/left, job re-sent, warning)."""

    TYPE: ClassVar[str] = "Event"
    SPECS: ClassVar[dict[str, _Spec]] = {
        "episode": _id("episode id"),
        "kind": _id('what happened, e.g. "worker_joined"'),
        "detail": _Spec("detailmap", doc="name -> int | float | str | bool | list[str]"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    episode: str
    kind: str
    detail: dict[str, int | float | str | bool | tuple[str, ...]]
    stamp: float


MESSAGE_TYPES: dict[str, type[Message]] = {
    cls.TYPE: cls
    for cls in (Action, Observation, RobotState, PlanJob, PlanResult, Stats, Event)
}


# --------------------------------------------------------------------------
# decoding
# --------------------------------------------------------------------------


def _reject_ext(code: int, data: bytes) -> Any:
    raise MessageError(f"msgpack extension type {code} is not allowed")


def _pairs_to_dict(pairs: list[tuple[Any, Any]]) -> dict[Any, Any]:
    out: dict[Any, Any] = {}
    for key, value in pairs:
        if key in out:
            raise MessageError(f"duplicate map key {key!r}")
        out[key] = value
    return out


def _max_items(cls: type[Message] | None) -> int:
    if cls is None:
        return max(_max_items(c) for c in MESSAGE_TYPES.values())
    return max([MAX_DETAIL_LIST] + [s.max_items for s in cls.SPECS.values()])


def _unpack(payload: bytes, limit: int, max_items: int) -> Any:
    try:
        return msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            use_list=True,
            object_pairs_hook=_pairs_to_dict,
            ext_hook=_reject_ext,
            max_str_len=limit,
            max_bin_len=limit,
            max_ext_len=0,
            max_array_len=max_items,
            max_map_len=MAX_MAP_ENTRIES + 16,
        )
    except MessageError:
        raise
    except Exception as exc:  # msgpack is a pure parser: any failure means malformed input
        raise MessageError(f"not valid msgpack: {type(exc).__name__}: {exc}"[:300]) from None


def _resolve_type(expected: type[Message] | str) -> type[Message]:
    if isinstance(expected, str):
        cls = MESSAGE_TYPES.get(expected)
        if cls is None:
            raise ValueError(f"unknown message type name {expected!r}")
        return cls
    if isinstance(expected, type) and issubclass(expected, Message) \
            and MESSAGE_TYPES.get(expected.TYPE) is expected:
        return expected
    raise TypeError(f"expected a message class or type name, got {expected!r}")


def _decode(payload: object, expected: type[Message] | None) -> Message:
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise MessageError(f"payload must be bytes, got {_type_name(payload)}")
    payload = bytes(payload)
    limit = expected.MAX_PAYLOAD if expected is not None else LARGE_MAX_PAYLOAD
    what = expected.TYPE if expected is not None else "message"
    if len(payload) > limit:
        raise MessageError(f"{what} payload of {len(payload)} bytes exceeds the {limit} byte limit")
    if not payload:
        raise MessageError("empty payload")
    obj = _unpack(payload, limit, _max_items(expected))
    if not isinstance(obj, dict):
        raise MessageError(f"top level must be a map, got {_type_name(obj)}")
    for key in obj:
        if not isinstance(key, str):
            raise MessageError(f"map keys must be str, got {_type_name(key)}")
    if "v" not in obj:
        raise MessageError("missing schema version field 'v'")
    version = obj["v"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise MessageError(f"schema version must be an int, got {_type_name(version)}")
    if version != SCHEMA_VERSION:
        raise MessageError(f"unsupported schema version {version} (this side speaks {SCHEMA_VERSION})")
    type_name = obj.get("type")
    if not isinstance(type_name, str):
        raise MessageError(f"message type must be a str, got {_type_name(type_name)}")
    cls = MESSAGE_TYPES.get(type_name)
    if cls is None:
        raise MessageError(f"unknown message type {type_name[:64]!r}")
    if expected is not None and cls is not expected:
        raise MessageError(f"expected a {expected.TYPE} message, got {type_name}")
    if len(payload) > cls.MAX_PAYLOAD:
        raise MessageError(
            f"{cls.TYPE} payload of {len(payload)} bytes exceeds the {cls.MAX_PAYLOAD} byte limit"
        )
    names = set(cls.SPECS)
    unknown = set(obj) - names - set(_ENVELOPE)
    if unknown:
        raise MessageError(f"{cls.TYPE}: unknown field(s) {', '.join(sorted(map(repr, unknown)))[:200]}")
    missing = [name for name in cls.SPECS if name not in obj]
    if missing:
        raise MessageError(f"{cls.TYPE}: missing field(s) {', '.join(missing)}")
    return cls(**{name: obj[name] for name in cls.SPECS})


def decode(payload: bytes, expected_type: type[Message] | str) -> Message:
    """Decode and validate ``payload`` as a message of ``expected_type``.

    ``expected_type`` is a message class (``Action``...) or its name.
    Raises :class:`MessageError` for any invalid payload (and only for that;
    an ``expected_type`` that is not a message type is a programming error and
    raises ``TypeError``/``ValueError``).
    """
    return _decode(payload, _resolve_type(expected_type))


def decode_any(payload: bytes) -> Message:
    """Decode a payload of whichever type its ``"type"`` field names."""
    return _decode(payload, None)


def decode_or_drop(
    payload: bytes,
    expected_type: type[Message] | str,
    key: str,
    drops: "DropCounter",
) -> Message | None:
    """Decode, or count and log the drop and return ``None`` (never raises MessageError)."""
    try:
        return decode(payload, expected_type)
    except MessageError as exc:
        drops.record(key, "malformed", exc.reason)
        return None


# --------------------------------------------------------------------------
# JSON twins
# --------------------------------------------------------------------------


def to_json_dict(msg: Message) -> dict[str, Any]:
    """A JSON-ready dict of ``msg`` (the wire map; tuples become lists)."""
    if not isinstance(msg, Message):
        raise TypeError(f"expected a message, got {_type_name(msg)}")
    return msg.wire_dict()


_SCALAR_JSON = {"type": ["number", "string", "boolean"]}


def _spec_schema(spec: _Spec) -> dict[str, Any]:
    kind = spec.kind
    if kind == "int":
        out: dict[str, Any] = {"type": "integer", "maximum": INT64_MAX}
        out["minimum"] = INT64_MIN if spec.minimum is None else int(spec.minimum)
    elif kind == "float":
        out = {"type": "number"}
        if spec.minimum is not None:
            out["exclusiveMinimum" if spec.exclusive_minimum else "minimum"] = spec.minimum
    elif kind == "bool":
        out = {"type": "boolean"}
    elif kind == "str":
        out = {"type": "string", "minLength": spec.min_len, "maxLength": spec.max_len}
        if spec.name_pattern:
            out["pattern"] = "^[A-Za-z0-9_-]{1,64}$"
    elif kind == "enum":
        out = {"type": "string", "enum": list(spec.choices)}
    elif kind == "strlist":
        out = {
            "type": "array",
            "maxItems": spec.max_items,
            "items": {"type": "string", "minLength": 1, "maxLength": spec.max_len},
        }
    elif kind in ("scalarmap", "detailmap"):
        value: dict[str, Any] = dict(_SCALAR_JSON)
        if kind == "detailmap":
            value = {
                "anyOf": [
                    dict(_SCALAR_JSON),
                    {
                        "type": "array",
                        "maxItems": MAX_DETAIL_LIST,
                        "items": {"type": "string", "maxLength": MAX_TEXT_LEN},
                    },
                ]
            }
        out = {
            "type": "object",
            "maxProperties": MAX_MAP_ENTRIES,
            "propertyNames": {"minLength": 1, "maxLength": MAX_MAP_KEY_LEN},
            "additionalProperties": value,
        }
    else:  # pragma: no cover
        raise AssertionError(kind)
    if spec.doc:
        out["description"] = spec.doc
    return out


def json_schema(cls: type[Message] | str) -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of the JSON twin of message type ``cls``."""
    cls = _resolve_type(cls)
    properties: dict[str, Any] = {
        "v": {"const": SCHEMA_VERSION, "description": "schema version"},
        "type": {"const": cls.TYPE, "description": "message type name"},
    }
    for name, spec in cls.SPECS.items():
        properties[name] = _spec_schema(spec)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"urn:portal:message:{cls.TYPE}:v{SCHEMA_VERSION}",
        "title": f"portal.{cls.TYPE}",
        "description": (cls.__doc__ or "").strip().splitlines()[0],
        "type": "object",
        "properties": properties,
        "required": list(_ENVELOPE) + list(cls.SPECS),
        "additionalProperties": False,
    }


# --------------------------------------------------------------------------
# receiver helpers
# --------------------------------------------------------------------------


class DropCounter:
    """Thread-safe counts of dropped messages by (key, reason).

    :meth:`record` logs a warning for the first drop of each (key, reason)
    and then at most one summary warning per ``log_interval`` seconds, so a
    flood of garbage cannot flood the log.  It never raises and never blocks
    for long, so it may be called from Zenoh callbacks.
    """

    def __init__(self, name: str = "transport", log_interval: float = 5.0,
                 logger: logging.Logger | None = None) -> None:
        self.name = name
        self.log_interval = float(log_interval)
        self._log = logger or log
        self._lock = threading.Lock()
        self._counts: dict[tuple[str, str], int] = {}
        self._last_log: dict[tuple[str, str], float] = {}
        self._unlogged: dict[tuple[str, str], int] = {}

    def record(self, key: str, reason: str, detail: str = "") -> int:
        """Count one drop; returns the new count for (key, reason)."""
        now = time.monotonic()
        ident = (key, reason)
        with self._lock:
            count = self._counts.get(ident, 0) + 1
            self._counts[ident] = count
            last = self._last_log.get(ident)
            if last is not None and now - last < self.log_interval:
                self._unlogged[ident] = self._unlogged.get(ident, 0) + 1
                return count
            suppressed = self._unlogged.pop(ident, 0)
            self._last_log[ident] = now
        more = f" (+{suppressed} similar drops not logged)" if suppressed else ""
        self._log.warning("%s: dropped message on %s (%s): %s; %d so far%s",
                          self.name, key, reason, detail or "-", count, more)
        return count

    def counts(self) -> dict[tuple[str, str], int]:
        """Snapshot of counts by (key, reason)."""
        with self._lock:
            return dict(self._counts)

    def by_key(self) -> dict[str, int]:
        """Snapshot of counts summed by key."""
        out: dict[str, int] = {}
        for (key, _reason), count in self.counts().items():
            out[key] = out.get(key, 0) + count
        return out

    def by_reason(self) -> dict[str, int]:
        """Snapshot of counts summed by reason."""
        out: dict[str, int] = {}
        for (_key, reason), count in self.counts().items():
            out[reason] = out.get(reason, 0) + count
        return out

    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())


class SeqVerdict(str, Enum):
    """What :meth:`SeqTracker.check` decided about one (episode, seq)."""

    NEW = "new"                    # first seq seen of a new (or the first) episode
    NEXT = "next"                  # seq == last + 1
    GAP = "gap"                    # seq > last + 1 (accepted; some seqs never arrived)
    DUPLICATE = "duplicate"        # seq == last (rejected)
    OUT_OF_ORDER = "out_of_order"  # seq < last (rejected)
    STALE_EPISODE = "stale_episode"  # an episode that was already left (rejected)

    @property
    def accepted(self) -> bool:
        return self in (SeqVerdict.NEW, SeqVerdict.NEXT, SeqVerdict.GAP)


class SeqTracker:
    """Detect duplicate and out-of-order seqs of one stream, per episode.

    A new episode id resets the expectation; the last ``remember`` episode
    ids that were left are rejected as stale if a late message arrives.
    """

    def __init__(self, remember: int = 16) -> None:
        self._lock = threading.Lock()
        self._episode: str | None = None
        self._last: int | None = None
        self._old: deque[str] = deque(maxlen=remember)

    def check(self, episode: str, seq: int) -> SeqVerdict:
        """Classify (episode, seq) and, when accepted, remember it as the last."""
        with self._lock:
            if episode != self._episode:
                if episode in self._old:
                    return SeqVerdict.STALE_EPISODE
                if self._episode is not None:
                    self._old.append(self._episode)
                self._episode, self._last = episode, seq
                return SeqVerdict.NEW
            assert self._last is not None
            if seq == self._last:
                return SeqVerdict.DUPLICATE
            if seq < self._last:
                return SeqVerdict.OUT_OF_ORDER
            verdict = SeqVerdict.NEXT if seq == self._last + 1 else SeqVerdict.GAP
            self._last = seq
            return verdict

    @property
    def episode(self) -> str | None:
        with self._lock:
            return self._episode

    @property
    def last_seq(self) -> int | None:
        with self._lock:
            return self._last


def iter_message_types() -> Iterable[type[Message]]:
    """Every message class, in the order of :data:`MESSAGE_TYPES`."""
    return tuple(MESSAGE_TYPES.values())
