"""Decoding: msgpack bytes to a validated message, or :class:`MessageError` and nothing else.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import msgpack

from .errors import MessageError
from .fields import (describe_type, ENVELOPE, LARGE_MAX_PAYLOAD, MAX_DETAIL_LIST, MAX_MAP_ENTRIES,
                     READABLE_VERSIONS)
from .message_types import MESSAGE_TYPES, Message

if TYPE_CHECKING:  # receiving imports the decoders; the counter is only named here
    from .receiving import DropCounter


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
    return max([MAX_DETAIL_LIST] + [_max_items(s.message) if s.kind == "message" else s.max_items
                                    for s in cls.SPECS.values()])


def unpack_payload(payload: bytes, limit: int, max_items: int) -> Any:
    """msgpack of an untrusted payload under the message limits; raises MessageError and nothing else."""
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


def resolve_type(expected: type[Message] | str) -> type[Message]:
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
        raise MessageError(f"payload must be bytes, got {describe_type(payload)}")
    payload = bytes(payload)
    limit = expected.MAX_PAYLOAD if expected is not None else LARGE_MAX_PAYLOAD
    what = expected.TYPE if expected is not None else "message"
    if len(payload) > limit:
        raise MessageError(f"{what} payload of {len(payload)} bytes exceeds the {limit} byte limit")
    if not payload:
        raise MessageError("empty payload")
    obj = unpack_payload(payload, limit, _max_items(expected))
    if not isinstance(obj, dict):
        raise MessageError(f"top level must be a map, got {describe_type(obj)}")
    for key in obj:
        if not isinstance(key, str):
            raise MessageError(f"map keys must be str, got {describe_type(key)}")
    if "v" not in obj:
        raise MessageError("missing schema version field 'v'")
    version = obj["v"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise MessageError(f"schema version must be an int, got {describe_type(version)}")
    if version not in READABLE_VERSIONS:
        raise MessageError(f"unsupported schema version {version} (this side reads "
                           f"{', '.join(map(str, READABLE_VERSIONS))})")
    type_name = obj.get("type")
    if not isinstance(type_name, str):
        raise MessageError(f"message type must be a str, got {describe_type(type_name)}")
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
    unknown = set(obj) - names - set(ENVELOPE)
    if unknown:
        raise MessageError(f"{cls.TYPE}: unknown field(s) {', '.join(sorted(map(repr, unknown)))[:200]}")
    # A field added after the message's version is absent from it: it takes its default.
    missing = [name for name, spec in cls.SPECS.items() if name not in obj and spec.since <= version]
    if missing:
        raise MessageError(f"{cls.TYPE}: missing field(s) {', '.join(missing)}")
    return cls(**{name: obj[name] for name in cls.SPECS if name in obj})


def decode(payload: bytes, expected_type: type[Message] | str) -> Message:
    """Decode and validate ``payload`` as a message of ``expected_type``.

    ``expected_type`` is a message class (``Action``...) or its name.
    Raises :class:`MessageError` for any invalid payload (and only for that;
    an ``expected_type`` that is not a message type is a programming error and
    raises ``TypeError``/``ValueError``).
    """
    return _decode(payload, resolve_type(expected_type))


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
