"""The eight wire message types, one frozen dataclass each, validated when built; the field
table (:func:`field_table`) is generated from their ``SPECS``, the one place it is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Iterable

import msgpack

from .errors import MessageError
from .fields import (_atom, _atoms, _id, _name, _seq, _stamp, _task, check_field, DEFAULT_MAX_PAYLOAD, FieldSpec,
                     LARGE_MAX_PAYLOAD, MAX_ATOM_LEN, MAX_FACTS, MAX_HOLDING, MAX_ID_LEN, MAX_INIT_LITERALS,
                     MAX_MAP_ENTRIES, MAX_PLAN_STEPS, MAX_SOURCE_TEXT, MAX_STATE_ATOMS, PLAN_STATUSES,
                     SCHEMA_VERSION, SOURCE_KINDS, VARIANCES)


class Message:
    """Base class of the message dataclasses.

    Subclasses are frozen dataclasses; constructing one validates and
    normalises every field (lists become tuples, maps are copied), raising
    :class:`MessageError` on the first problem, so an invalid message can
    never be built, sent or decoded.
    """

    TYPE: ClassVar[str] = ""
    MAX_PAYLOAD: ClassVar[int] = DEFAULT_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, FieldSpec]] = {}
    VERSION: ClassVar[int] = SCHEMA_VERSION  # the "v" this type carries on the wire

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            where = f"{self.TYPE}.{f.name}"
            spec = self.SPECS[f.name]
            object.__setattr__(self, f.name, check_field(where, spec, getattr(self, f.name)))
        self._check_consistency()

    def _check_consistency(self) -> None:
        """Cross-field rules; overridden where a type has some."""

    def wire_dict(self) -> dict[str, Any]:
        """The map that is packed on the wire (envelope included)."""
        out: dict[str, Any] = {"v": self.VERSION, "type": self.TYPE}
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
    SPECS: ClassVar[dict[str, FieldSpec]] = {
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
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "seq": _seq("seq of the Action this observation answers"),
        "episode": _id("episode id of that Action"),
        "action": _atom("the action that was executed"),
        "failed": FieldSpec("bool", doc="true if the action failed"),
        "facts": _atoms(MAX_FACTS, 'atoms revealed true, e.g. "at cup t1"'),
        "reached_goal": FieldSpec("bool", doc="true if the robot believes the goal holds"),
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
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "seq": _seq("per-episode counter of RobotState messages"),
        "episode": _id("episode id"),
        "position": _id('cell name, e.g. "c3"'),
        "x": FieldSpec("float", doc="x coordinate for plotting"),
        "y": FieldSpec("float", doc="y coordinate for plotting"),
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
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "job_id": _id("unique job id, echoed by the PlanResult"),
        "episode": _id("episode id"),
        "state": _atoms(MAX_STATE_ATOMS, "true atoms of the determinized world"),
        "config": _id('Fast Downward configuration name, e.g. "optimal"'),
        "time_limit": FieldSpec("float", minimum=0.0, exclusive_minimum=True, doc="seconds"),
        "task": _task("content hash of the task; its ProblemSource is at portal/tasks/<task>/definition"),
        "robot": _name("the robot whose task this is (the recorder of that robot keeps the job)"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    job_id: str
    episode: str
    state: tuple[str, ...]
    config: str
    time_limit: float
    task: str
    robot: str
    stamp: float


@dataclass(frozen=True)
class PlanResult(Message):
    """A worker's answer to one PlanJob (worker -> coordinator)."""

    TYPE: ClassVar[str] = "PlanResult"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "job_id": _id("job_id of the PlanJob answered"),
        "worker": FieldSpec("str", max_len=64, name_pattern=True, doc="worker id"),
        "status": FieldSpec("enum", choices=PLAN_STATUSES, doc="outcome of the search"),
        "plan": _atoms(MAX_PLAN_STEPS, 'ground actions; empty unless status is "plan"'),
        "cost": FieldSpec("int", minimum=0, doc="plan cost"),
        "search_time": FieldSpec("float", minimum=0.0, doc="seconds spent searching"),
        "cached": FieldSpec("bool", doc="true if served from the worker's cache"),
        "task": _task("task of the PlanJob answered"),
        "robot": _name("robot of the PlanJob answered"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    job_id: str
    worker: str
    status: str
    plan: tuple[str, ...]
    cost: int
    search_time: float
    cached: bool
    task: str
    robot: str
    stamp: float

    def _check_consistency(self) -> None:
        if self.status != "plan" and self.plan:
            raise MessageError(f"PlanResult.plan: must be empty when status is {self.status!r}")


@dataclass(frozen=True)
class Stats(Message):
    """Planning statistics after one decision (coordinator -> anyone)."""

    TYPE: ClassVar[str] = "Stats"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "seq": _seq("seq of the Action this decision produced"),
        "episode": _id("episode id"),
        "payload": FieldSpec("scalarmap", doc="statistic name -> int | float | str | bool"),
    }

    seq: int
    episode: str
    payload: dict[str, int | float | str | bool]


@dataclass(frozen=True)
class Event(Message):
    """Something that happened (episode start/end, worker joined/left, job re-sent, warning)."""

    TYPE: ClassVar[str] = "Event"
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "episode": _id("episode id"),
        "kind": _id('what happened, e.g. "worker_joined"'),
        "detail": FieldSpec("detailmap", doc="name -> int | float | str | bool | list[str]"),
        "stamp": _stamp("sender wall-clock time, seconds"),
    }

    episode: str
    kind: str
    detail: dict[str, int | float | str | bool | tuple[str, ...]]
    stamp: float


@dataclass(frozen=True)
class ProblemSource(Message):
    """A problem as it travels: a built-in by its generator settings, or the three files inline,
    plus literals that override its ``:init`` (the reply to a task-definition query)."""

    TYPE: ClassVar[str] = "ProblemSource"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD
    SPECS: ClassVar[dict[str, FieldSpec]] = {
        "kind": FieldSpec("enum", choices=SOURCE_KINDS, doc='"builtin": name and generator settings; "inline": the three texts'),
        "name": FieldSpec("str", min_len=0, max_len=MAX_ID_LEN, doc="built-in scenario name (inline: a label, may be empty)"),
        "locations": FieldSpec("int", minimum=0, doc="generator: candidate locations per entity (inline: 0)"),
        "variance": FieldSpec("enum", choices=VARIANCES, doc="generator: probability spread (inline: ignored)"),
        "seed": FieldSpec("int", minimum=0, doc="generator seed (inline: 0)"),
        "domain": FieldSpec("str", min_len=0, max_len=MAX_SOURCE_TEXT, doc="domain.pddl text (builtin: empty)"),
        "problem": FieldSpec("str", min_len=0, max_len=MAX_SOURCE_TEXT, doc="problem.pddl text (builtin: empty)"),
        "uncertainty": FieldSpec("str", min_len=0, max_len=MAX_SOURCE_TEXT, doc="uncertainty.toml text (builtin: empty)"),
        "init": _atoms(MAX_INIT_LITERALS, '":init" overrides: "robot-at c3" adds a fact, "not robot-at h0" removes one'),
    }

    kind: str
    name: str
    locations: int
    variance: str
    seed: int
    domain: str
    problem: str
    uncertainty: str
    init: tuple[str, ...]

    def _check_consistency(self) -> None:
        texts = (self.domain, self.problem, self.uncertainty)
        if self.kind == "builtin":
            if not self.name:
                raise MessageError("ProblemSource.name: a built-in source needs its name")
            if any(texts):
                raise MessageError("ProblemSource: a built-in source carries no file texts")
        elif not all(texts):
            raise MessageError("ProblemSource: an inline source needs domain, problem and uncertainty texts")
        for literal in self.init:
            words = literal.split()
            if not words or (words[0] == "not" and len(words) < 2):
                raise MessageError(f"ProblemSource.init: {literal!r} is not a literal")


MESSAGE_TYPES: dict[str, type[Message]] = {
    cls.TYPE: cls
    for cls in (Action, Observation, RobotState, PlanJob, PlanResult, Stats, Event, ProblemSource)
}




def iter_message_types() -> Iterable[type[Message]]:
    """Every message class, in the order of :data:`MESSAGE_TYPES`."""
    return tuple(MESSAGE_TYPES.values())


def _type_text(spec: FieldSpec) -> str:
    """A field's type and bounds as the field table shows them."""
    if spec.kind == "int":
        return "int" if spec.minimum is None else f"int >= {spec.minimum:g}"
    if spec.kind == "float":
        if spec.minimum is None:
            return "float"
        return f"float {'>' if spec.exclusive_minimum else '>='} {spec.minimum:g}"
    if spec.kind == "str":
        if spec.name_pattern:
            return "name"
        if spec.min_len == 1 and spec.max_len in (MAX_ID_LEN, MAX_ATOM_LEN):
            return "id" if spec.max_len == MAX_ID_LEN else "atom"
        return f"str ({spec.min_len}..{spec.max_len})"
    if spec.kind == "task":
        return "task (16 hex)"
    if spec.kind == "enum":
        return "one of " + "|".join(spec.choices)
    if spec.kind == "strlist":
        return f"list[atom] <= {spec.max_items}"
    if spec.kind in ("scalarmap", "detailmap"):
        return f"map <= {MAX_MAP_ENTRIES} entries"
    return spec.kind


def field_table() -> str:
    """Every field of every type, as a reStructuredText table: generated from ``SPECS``."""
    rows = [("(all)", "v", "int", f"schema version, == {SCHEMA_VERSION}"),
            ("(all)", "type", "str", "message type name")]
    for cls in MESSAGE_TYPES.values():
        rows += [(cls.TYPE, name, _type_text(spec), spec.doc) for name, spec in cls.SPECS.items()]
    widths = [max(len(row[i]) for row in rows + [("type", "field", "type", "meaning / constraint")])
              for i in range(4)]
    rule = "  ".join("=" * w for w in widths)

    def line(row) -> str:
        return "  ".join(text.ljust(w) for text, w in zip(row, widths)).rstrip()

    return "\n".join([rule, line(("type", "field", "type", "meaning / constraint")), rule,
                      *map(line, rows), rule])
