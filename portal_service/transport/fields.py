"""The field rules of the wire messages: their limits, how each kind of field is declared
(:func:`declare` and the kinds after it), checked and normalised (:class:`FieldSpec`,
:func:`check_field`), and described (:attr:`FieldSpec.rule_text`).
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, Field
from typing import Any, Mapping

from .errors import MessageError
from .keys import NAME_PATTERN, TASK_PATTERN


SCHEMA_VERSION = 3  # 2: shared workers (task and robot on jobs and results), ProblemSource; 3: its noise
READABLE_VERSIONS = (2, 3)  # a reader takes these; a field added since gets its default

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
MAX_SOURCE_TEXT = 256 * 1024  # each of a ProblemSource's three files, inline
MAX_INIT_LITERALS = 1024  # a ProblemSource's :init overrides

INT64_MIN = -(2**63)
INT64_MAX = 2**63 - 1

PLAN_STATUSES = ("plan", "unsolvable", "timeout", "error")
SOURCE_KINDS = ("builtin", "inline")
VARIANCES = ("low", "medium", "high")  # the generator's (scenarios.VARIANCES; a test keeps them equal)

ENVELOPE = ("v", "type")


@dataclass(frozen=True)
class FieldSpec:
    """How one field is checked, normalised and described in JSON Schema."""

    kind: str  # int | float | bool | str | task | strlist | scalarmap | detailmap | enum | message
    minimum: float | None = None
    exclusive_minimum: bool = False
    min_len: int = 1
    max_len: int = MAX_ID_LEN
    max_items: int = 0
    choices: tuple[str, ...] = ()
    name_pattern: bool = False
    doc: str = ""
    message: Any = field(default=None, repr=False)  # kind "message": the message class whose fields it holds
    since: int = field(default=0, repr=False)  # the schema version that added it (with a default for older ones)

    @property
    def rule_text(self) -> str:
        """The kind and bounds as the field tables show them (``id``, ``int >= 0``, ...)."""
        if self.kind == "int":
            return "int" if self.minimum is None else f"int >= {self.minimum:g}"
        if self.kind == "float":
            if self.minimum is None:
                return "float"
            return f"float {'>' if self.exclusive_minimum else '>='} {self.minimum:g}"
        if self.kind == "str":
            if self.name_pattern:
                return "name"
            if self.min_len == 1 and self.max_len in (MAX_ID_LEN, MAX_ATOM_LEN):
                return "id" if self.max_len == MAX_ID_LEN else "atom"
            return f"str ({self.min_len}..{self.max_len})"
        if self.kind == "task":
            return "task (16 hex)"
        if self.kind == "enum":
            return "one of " + ", ".join(self.choices)
        if self.kind == "strlist":
            return f"list[atom] <= {self.max_items}"
        if self.kind in ("scalarmap", "detailmap"):
            return f"map <= {MAX_MAP_ENTRIES} entries"
        if self.kind == "message":
            return f"{self.message.TYPE} (its fields)"
        return self.kind


SPEC_KEY = "portal.spec"  # where a message field's FieldSpec sits in its dataclass metadata


def declare(spec: FieldSpec, default: Any = MISSING) -> Any:
    """A message field declared by its rule: a dataclass field carrying ``spec`` (the field's one
    declaration; ``SPECS``, the JSON Schema and the field tables come from it), without default
    unless the field was added by a later schema version (``spec.since``): a message of an
    earlier version, which lacks it, then reads as having ``default``."""
    if spec.since and default is MISSING:
        raise TypeError("a field added by a later schema version needs a default for the earlier ones")
    return field(default=default, metadata={SPEC_KEY: spec})


def declared_spec(f: Field) -> FieldSpec | None:
    """The FieldSpec a dataclass field was declared with, or None if it was not."""
    spec = f.metadata.get(SPEC_KEY)
    return spec if isinstance(spec, FieldSpec) else None


# The kinds of field the messages declare; each returns a field for a dataclass body.

def ident(doc: str) -> Any:
    """An id: a str of 1..MAX_ID_LEN characters."""
    return declare(FieldSpec("str", max_len=MAX_ID_LEN, doc=doc))


def atom(doc: str) -> Any:
    """A ground atom or action: a str of 1..MAX_ATOM_LEN characters."""
    return declare(FieldSpec("str", max_len=MAX_ATOM_LEN, doc=doc))


def atoms(max_items: int, doc: str) -> Any:
    """A list of at most ``max_items`` atoms (a tuple once built)."""
    return declare(FieldSpec("strlist", max_len=MAX_ATOM_LEN, max_items=max_items, doc=doc))


def text(max_len: int, doc: str) -> Any:
    """A str of 0..``max_len`` characters (may be empty)."""
    return declare(FieldSpec("str", min_len=0, max_len=max_len, doc=doc))


def key_name(doc: str) -> Any:
    """A robot name or worker id, as it goes into a key: 1..64 characters of [A-Za-z0-9_-]."""
    return declare(FieldSpec("str", max_len=64, name_pattern=True, doc=doc))


def content_hash(doc: str) -> Any:
    """A task's content hash: 16 lower-case hex digits."""
    return declare(FieldSpec("task", min_len=16, max_len=16, doc=doc))


def one_of(choices: tuple[str, ...], doc: str) -> Any:
    """A str that is one of ``choices``."""
    return declare(FieldSpec("enum", choices=choices, doc=doc))


def flag(doc: str) -> Any:
    """A bool (never an int)."""
    return declare(FieldSpec("bool", doc=doc))


def integer(doc: str, minimum: int | None = None) -> Any:
    """A signed 64-bit int, at least ``minimum`` if given."""
    return declare(FieldSpec("int", minimum=minimum, doc=doc))


def number(doc: str, minimum: float | None = None, exclusive: bool = False, since: int = 0,
           default: Any = MISSING) -> Any:
    """A finite float (an int is taken), at least (``exclusive``: above) ``minimum`` if given;
    ``since``, ``default``: see :func:`declare`."""
    return declare(FieldSpec("float", minimum=minimum, exclusive_minimum=exclusive, doc=doc, since=since), default)


def seq_number(doc: str) -> Any:
    """A sequence number: an int >= 0."""
    return integer(doc, minimum=0)


def wall_time(doc: str = "sender wall-clock time, seconds") -> Any:
    """A ``stamp``: the sender's wall clock, float seconds >= 0."""
    return number(doc, minimum=0.0)


def scalar_map(doc: str) -> Any:
    """A map of at most MAX_MAP_ENTRIES names to int | float | str | bool."""
    return declare(FieldSpec("scalarmap", doc=doc))


def detail_map(doc: str) -> Any:
    """A map like :func:`scalar_map` whose values may also be lists of str."""
    return declare(FieldSpec("detailmap", doc=doc))


def nested(message: Any, doc: str) -> Any:
    """Another message type's fields, as a map (without its envelope): one shape, declared once."""
    return declare(FieldSpec("message", doc=doc, message=message))


def _fail(where: str, problem: str) -> MessageError:
    return MessageError(f"{where}: {problem}")


def describe_type(value: object) -> str:
    return type(value).__name__


def _check_int(where: str, value: object, lo: float | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(where, f"expected int, got {describe_type(value)}")
    value = int(value)
    if value < INT64_MIN or value > INT64_MAX:
        raise _fail(where, "int out of signed 64-bit range")
    if lo is not None and value < lo:
        raise _fail(where, f"must be >= {lo:g}, got {value}")
    return value


def _check_float(where: str, value: object, lo: float | None, exclusive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, f"expected float, got {describe_type(value)}")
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
        raise _fail(where, f"expected str, got {describe_type(value)}")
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
        raise _fail(where, f"expected list of str, got {describe_type(value)}")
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
    raise _fail(where, f"expected int, float, str or bool, got {describe_type(value)}")


def _check_map(where: str, value: object, allow_lists: bool) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(where, f"expected map, got {describe_type(value)}")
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


def check_field(where: str, spec: FieldSpec, value: object) -> Any:
    kind = spec.kind
    if kind == "int":
        return _check_int(where, value, spec.minimum)
    if kind == "float":
        return _check_float(where, value, spec.minimum, spec.exclusive_minimum)
    if kind == "bool":
        if type(value) is not bool:
            raise _fail(where, f"expected bool, got {describe_type(value)}")
        return value
    if kind == "str":
        text = _check_str(where, value, spec.min_len, spec.max_len)
        if spec.name_pattern and NAME_PATTERN.fullmatch(text) is None:
            raise _fail(where, "must be 1..64 characters of [A-Za-z0-9_-]")
        return text
    if kind == "task":
        text = _check_str(where, value, 16, 16)
        if TASK_PATTERN.fullmatch(text) is None:
            raise _fail(where, "must be 16 lower-case hex digits (a task's content hash)")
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
    if kind == "message":
        cls = spec.message
        if isinstance(value, cls):
            return value
        if not isinstance(value, Mapping):
            raise _fail(where, f"expected a map of {cls.TYPE} fields, got {describe_type(value)}")
        unknown = set(value) - set(cls.SPECS)
        missing = [name for name, s in cls.SPECS.items() if name not in value and not s.since]
        if unknown or missing:
            which = sorted(map(repr, unknown)) or [repr(missing[0])]
            raise _fail(where, f"{'unknown' if unknown else 'missing'} field {', '.join(which)[:200]}")
        try:
            return cls(**value)
        except MessageError as exc:
            raise _fail(where, str(exc)) from None
    raise AssertionError(f"unknown field kind {kind}")  # pragma: no cover
