"""JSON twins of the messages (for Foxglove) and their JSON Schema, derived from each type's
declared fields (its ``SPECS``).
"""

from __future__ import annotations

from typing import Any

from .fields import (describe_type, ENVELOPE, FieldSpec, INT64_MAX, INT64_MIN, MAX_DETAIL_LIST,
                     MAX_MAP_ENTRIES, MAX_MAP_KEY_LEN, MAX_TEXT_LEN)
from .message_types import Message
from .decoding import resolve_type


def to_json_dict(msg: Message) -> dict[str, Any]:
    """A JSON-ready dict of ``msg`` (the wire map; tuples become lists)."""
    if not isinstance(msg, Message):
        raise TypeError(f"expected a message, got {describe_type(msg)}")
    return msg.wire_dict()


_SCALAR_JSON = {"type": ["number", "string", "boolean"]}


def _spec_schema(spec: FieldSpec) -> dict[str, Any]:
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
    elif kind == "task":
        out = {"type": "string", "pattern": "^[0-9a-f]{16}$"}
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
    elif kind == "message":
        out = {"type": "object", "properties": {name: _spec_schema(s) for name, s in spec.message.SPECS.items()},
               "required": list(spec.message.SPECS), "additionalProperties": False}
    else:  # pragma: no cover
        raise AssertionError(kind)
    if spec.doc:
        out["description"] = spec.doc
    return out


def json_schema(cls: type[Message] | str) -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of the JSON twin of message type ``cls``."""
    cls = resolve_type(cls)
    properties: dict[str, Any] = {
        "v": {"const": cls.VERSION, "description": "schema version"},
        "type": {"const": cls.TYPE, "description": "message type name"},
    }
    for name, spec in cls.SPECS.items():
        properties[name] = _spec_schema(spec)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"urn:portal:message:{cls.TYPE}:v{cls.VERSION}",
        "title": f"portal.{cls.TYPE}",
        "description": (cls.__doc__ or "").strip().splitlines()[0],
        "type": "object",
        "properties": properties,
        "required": list(ENVELOPE) + list(cls.SPECS),
        "additionalProperties": False,
    }
