"""The eight wire message types, one frozen dataclass each, validated when built.

Each field is declared once, in its class body, with its rule (``seq: int = seq_number("...")``,
the kinds are in :mod:`.fields`); :func:`wire_message` makes the class a frozen dataclass and
derives its ``SPECS`` from those declarations, and the JSON Schema (:mod:`.json_twins`) and the
field tables (:func:`field_table`, :func:`markdown_field_table`) are made from ``SPECS``. The
field order of the class is the order on the wire.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any, ClassVar, Iterable, Mapping, TypeVar, dataclass_transform

import msgpack

from .errors import MessageError
from .fields import (atom, atoms, check_field, content_hash, declare, declared_spec, DEFAULT_MAX_PAYLOAD, detail_map,
                     FieldSpec, flag, ident, integer, key_name, LARGE_MAX_PAYLOAD, MAX_FACTS, MAX_HOLDING, MAX_ID_LEN,
                     MAX_INIT_LITERALS, MAX_PLAN_STEPS, MAX_SOURCE_TEXT, MAX_STATE_ATOMS, number, one_of,
                     PLAN_STATUSES, scalar_map, SCHEMA_VERSION, seq_number, SOURCE_KINDS, text, VARIANCES, wall_time)


class Message:
    """Base class of the message dataclasses.

    Subclasses are frozen dataclasses; constructing one validates and
    normalises every field (lists become tuples, maps are copied), raising
    :class:`MessageError` on the first problem, so an invalid message can
    never be built, sent or decoded.
    """

    TYPE: ClassVar[str] = ""
    MAX_PAYLOAD: ClassVar[int] = DEFAULT_MAX_PAYLOAD
    SPECS: ClassVar[Mapping[str, FieldSpec]] = MappingProxyType({})  # derived by @wire_message
    VERSION: ClassVar[int] = SCHEMA_VERSION  # the "v" this type carries on the wire

    def __post_init__(self) -> None:
        for name, spec in self.SPECS.items():
            object.__setattr__(self, name, check_field(f"{self.TYPE}.{name}", spec, getattr(self, name)))
        self._check_consistency()

    def _check_consistency(self) -> None:
        """Cross-field rules; overridden where a type has some."""

    def wire_dict(self) -> dict[str, Any]:
        """The map that is packed on the wire (envelope included)."""
        out: dict[str, Any] = {"v": self.VERSION, "type": self.TYPE}
        for name in self.SPECS:
            out[name] = _plain(getattr(self, name))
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
    if isinstance(value, Message):  # a nested message: its fields, without its envelope
        return {name: _plain(getattr(value, name)) for name in value.SPECS}
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


MessageClass = TypeVar("MessageClass", bound=type[Message])


@dataclass_transform(frozen_default=True, field_specifiers=(declare,))
def wire_message(cls: MessageClass) -> MessageClass:
    """Make ``cls`` a frozen dataclass of the fields it declares and derive its ``SPECS`` (field
    name -> :class:`FieldSpec`, in field order) from them. Raises ``TypeError`` for a class without
    its own ``TYPE`` or a field declared without its rule."""
    if not cls.__dict__.get("TYPE"):
        raise TypeError(f"{cls.__name__}: a message type names its TYPE")
    cls = dataclass(frozen=True)(cls)
    specs: dict[str, FieldSpec] = {}
    for f in fields(cls):
        spec = declared_spec(f)
        if spec is None:
            raise TypeError(f"{cls.__name__}.{f.name}: a message field is declared with its rule "
                            "(transport.fields.declare or one of its kinds)")
        specs[f.name] = spec
    cls.SPECS = MappingProxyType(specs)
    return cls


@wire_message
class Action(Message):
    """An action for the robot to execute (coordinator -> robot)."""

    TYPE: ClassVar[str] = "Action"

    seq: int = seq_number("action number: 0, 1, 2, ... strictly increasing within an episode")
    episode: str = ident("episode id; a new id starts a new episode")
    action: str = atom('a ground action, e.g. "move c1 c2"')
    stamp: float = wall_time()


@wire_message
class Observation(Message):
    """The robot's answer to one Action, with the same seq (robot -> coordinator)."""

    TYPE: ClassVar[str] = "Observation"

    seq: int = seq_number("the seq of the Action it answers")
    episode: str = ident("the episode of that Action")
    action: str = atom("the action executed (echo of Action.action)")
    failed: bool = flag("true if the action failed (the world may not have changed as planned)")
    facts: tuple[str, ...] = atoms(MAX_FACTS, 'the atoms the robot observed to be true, e.g. "at cup t1"')
    reached_goal: bool = flag("true if the robot believes the goal holds")
    stamp: float = wall_time()


@wire_message
class RobotState(Message):
    """Where the robot is and what it holds (robot -> anyone; x/y for plotting)."""

    TYPE: ClassVar[str] = "RobotState"

    seq: int = seq_number("per-episode counter of RobotState messages: 0, 1, 2, ...")
    episode: str = ident('episode id (the last Action\'s, or e.g. "idle" before any)')
    position: str = ident('the cell the robot is in, e.g. "c3"')
    x: float = number("x coordinate of the robot, for plotting")
    y: float = number("y coordinate of the robot, for plotting")
    holding: tuple[str, ...] = atoms(MAX_HOLDING, "objects held")
    stamp: float = wall_time()


@wire_message
class PlanJob(Message):
    """A Fast Downward planning job for one worker (coordinator -> worker)."""

    TYPE: ClassVar[str] = "PlanJob"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD

    job_id: str = ident("unique job id; the PlanResult echoes it")
    episode: str = ident("episode id")
    state: tuple[str, ...] = atoms(MAX_STATE_ATOMS, "the true atoms of the determinized world")
    config: str = ident('Fast Downward configuration name, e.g. "optimal"')
    time_limit: float = number("seconds the worker may search", minimum=0.0, exclusive=True)
    task: str = content_hash("content hash of the task the job belongs to; its ProblemSource is at "
                             "portal/tasks/<task>/definition")
    robot: str = key_name("the robot whose task it is (its recorder keeps the job)")
    stamp: float = wall_time()


@wire_message
class PlanResult(Message):
    """A worker's answer to one PlanJob (worker -> coordinator)."""

    TYPE: ClassVar[str] = "PlanResult"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD

    job_id: str = ident("the job_id of the PlanJob answered")
    worker: str = key_name("the worker id (the same as in the key)")
    status: str = one_of(PLAN_STATUSES, "outcome of the search")
    plan: tuple[str, ...] = atoms(MAX_PLAN_STEPS, 'ground actions; empty unless status is "plan"')
    cost: int = integer("plan cost (0 without a plan)", minimum=0)
    search_time: float = number("seconds spent searching", minimum=0.0)
    cached: bool = flag("true if the worker answered from its cache")
    task: str = content_hash("the task of the PlanJob answered")
    robot: str = key_name("the robot of the PlanJob answered")
    stamp: float = wall_time()

    def _check_consistency(self) -> None:
        if self.status != "plan" and self.plan:
            raise MessageError(f"PlanResult.plan: must be empty when status is {self.status!r}")


@wire_message
class Stats(Message):
    """Planning statistics after one decision (coordinator -> anyone)."""

    TYPE: ClassVar[str] = "Stats"

    seq: int = seq_number("the seq of the Action this decision produced")
    episode: str = ident("episode id")
    payload: dict[str, int | float | str | bool] = scalar_map(
        "statistic name (1..64 characters) -> int, float, str (<= 4096 characters) or bool")


@wire_message
class Event(Message):
    """Something that happened (episode start/end, worker joined/left, job re-sent, warning)."""

    TYPE: ClassVar[str] = "Event"

    episode: str = ident('episode id ("none" outside an episode)')
    kind: str = ident('what happened, e.g. "episode_start", "episode_end", "worker_joined", "worker_left", '
                      '"job_resent", "warning"')
    detail: dict[str, int | float | str | bool | tuple[str, ...]] = detail_map(
        "name (1..64 characters) -> int, float, str (<= 4096 characters), bool or list of <= 256 str")
    stamp: float = wall_time()


@wire_message
class ProblemSource(Message):
    """A problem as it travels: a built-in by its generator settings, or the three files inline,
    plus literals that override its ``:init`` (the reply to a task-definition query)."""

    TYPE: ClassVar[str] = "ProblemSource"
    MAX_PAYLOAD: ClassVar[int] = LARGE_MAX_PAYLOAD

    kind: str = one_of(SOURCE_KINDS, '"builtin": the name and generator settings; "inline": the three texts')
    name: str = text(MAX_ID_LEN, 'the built-in\'s name ("office", ...); inline: a label, may be empty')
    locations: int = integer("generator: candidate locations per entity (inline: 0)", minimum=0)
    variance: str = one_of(VARIANCES, "generator: probability spread (inline: ignored)")
    seed: int = integer("generator seed (inline: 0)", minimum=0)
    domain: str = text(MAX_SOURCE_TEXT, "domain.pddl text; empty for a built-in")
    problem: str = text(MAX_SOURCE_TEXT, "problem.pddl text; empty for a built-in")
    uncertainty: str = text(MAX_SOURCE_TEXT, "uncertainty.toml text; empty for a built-in")
    init: tuple[str, ...] = atoms(MAX_INIT_LITERALS, '"robot-at c3" replaces the :init facts of its mutex groups '
                                                     '(the robot\'s other cells) and is added; "not robot-at h0" '
                                                     'removes a fact :init has (section 8)')
    miss: float = number("generator: every sensor's probability of missing an atom that holds (inline: 0, its "
                         "uncertainty.toml says)", minimum=0.0, since=3, default=0.0)
    false_alarm: float = number("generator: every sensor's probability of reporting an atom that does not hold "
                                "(inline: 0)", minimum=0.0, since=3, default=0.0)
    fail: float = number("generator: the probability that a manipulation has no effect (inline: 0)", minimum=0.0,
                         since=3, default=0.0)

    def _check_consistency(self) -> None:
        texts = (self.domain, self.problem, self.uncertainty)
        noise = (self.miss, self.false_alarm, self.fail)
        if any(p >= 1.0 for p in noise):
            raise MessageError("ProblemSource: miss, false_alarm and fail must be below 1")
        if self.kind == "builtin":
            if not self.name:
                raise MessageError("ProblemSource.name: a built-in source needs its name")
            if any(texts):
                raise MessageError("ProblemSource: a built-in source carries no file texts")
        elif not all(texts):
            raise MessageError("ProblemSource: an inline source needs domain, problem and uncertainty texts")
        elif any(noise):
            raise MessageError("ProblemSource: an inline source's noise is in its uncertainty text")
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


def field_table() -> str:
    """Every field of every type, as a reStructuredText table: generated from ``SPECS``."""
    rows = [("(all)", "v", "int", f"schema version, == {SCHEMA_VERSION}"),
            ("(all)", "type", "str", "message type name")]
    for cls in MESSAGE_TYPES.values():
        rows += [(cls.TYPE, name, spec.rule_text, spec.doc) for name, spec in cls.SPECS.items()]
    widths = [max(len(row[i]) for row in rows + [("type", "field", "type", "meaning / constraint")])
              for i in range(4)]
    rule = "  ".join("=" * w for w in widths)

    def line(row) -> str:
        return "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip()

    return "\n".join([rule, line(("type", "field", "type", "meaning / constraint")), rule,
                      *map(line, rows), rule])


def markdown_field_table(cls: type[Message]) -> str:
    """The fields of one type as PROTOCOL.md's Markdown table shows them: generated from ``SPECS``."""

    def cell(value: str) -> str:
        return value.replace("|", "\\|")

    rows = [f"| `{name}` | {cell(spec.rule_text)} | {cell(spec.doc)} |" for name, spec in cls.SPECS.items()]
    return "\n".join(["| field | type | meaning |", "| --- | --- | --- |", *rows])
