"""The picture channels' schemas and payloads, for the recorder and the live Foxglove server.

A picture is published on ``portal/<robot>/viz/<name>`` (:func:`.keys.viz_key`) as the UTF-8
JSON text of one message of the channel's schema (:data:`.keys.VIZ_CHANNELS`): Foxglove's
well-known ``foxglove.SceneUpdate``, ``foxglove.FrameTransform`` and ``foxglove.Log``, and this
project's ``portal.Belief`` and ``portal.PlanningStats``. The schemas are JSON Schema files in
``schemas/`` beside this module (Foxglove's as that project publishes them).
"""

from __future__ import annotations

import functools
import json
import logging
from pathlib import Path
from typing import Any

import zenoh

from .errors import MessageError
from .keys import VIZ_CHANNELS, validate_robot, viz_key

__all__ = ["SCHEMA_DIR", "MAX_PICTURE_PAYLOAD", "schema_bytes", "schema_of", "channel_schema", "decode_picture",
           "encode_picture", "picture_time_ns", "PicturePublisher"]

log = logging.getLogger(__name__)

SCHEMA_DIR = Path(__file__).with_name("schemas")
MAX_PICTURE_PAYLOAD = 4 * 1024 * 1024  # a scene of a large map; the recorder's own limit is larger


@functools.lru_cache(maxsize=None)
def schema_bytes(schema_name: str) -> bytes:
    """The JSON Schema of ``schema_name`` (``foxglove.SceneUpdate``...) as stored, compacted."""
    path = SCHEMA_DIR / f"{schema_name}.json"
    if "/" in schema_name or not path.is_file():
        raise MessageError(f"no JSON schema named {schema_name!r} in {SCHEMA_DIR}")
    return json.dumps(json.loads(path.read_text(encoding="utf-8")), separators=(",", ":")).encode()


def schema_of(schema_name: str) -> dict[str, Any]:
    """The JSON Schema of ``schema_name``, parsed."""
    return json.loads(schema_bytes(schema_name))


def channel_schema(name: str) -> tuple[str, bytes]:
    """(schema name, JSON Schema bytes) of the picture channel ``name`` (``scene``...)."""
    if name not in VIZ_CHANNELS:
        raise MessageError(f"unknown picture channel {name!r}")
    schema_name = VIZ_CHANNELS[name]
    return schema_name, schema_bytes(schema_name)


def encode_picture(message: dict[str, Any]) -> bytes:
    """The payload of one picture: compact UTF-8 JSON (raises MessageError past the limit)."""
    payload = json.dumps(message, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()
    if len(payload) > MAX_PICTURE_PAYLOAD:
        raise MessageError(f"picture of {len(payload)} bytes exceeds the {MAX_PICTURE_PAYLOAD} byte limit")
    return payload


def decode_picture(payload: bytes) -> dict[str, Any]:
    """One picture's JSON object; raises MessageError if the payload is not one. The schema
    itself is not checked here: the picture's builder follows it, and clients check it."""
    if len(payload) > MAX_PICTURE_PAYLOAD:
        raise MessageError(f"picture of {len(payload)} bytes exceeds the {MAX_PICTURE_PAYLOAD} byte limit")
    try:
        value = json.loads(payload)
    except (UnicodeDecodeError, ValueError) as exc:
        raise MessageError(f"picture is not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise MessageError(f"picture must be a JSON object, got {type(value).__name__}")
    return value


def picture_time_ns(value: dict[str, Any]) -> int | None:
    """A picture's own time in nanoseconds: its ``timestamp``, or a SceneUpdate's first entity's
    (None when it has none that is a valid Foxglove time)."""
    stamp = value.get("timestamp")
    entities = value.get("entities")
    if stamp is None and isinstance(entities, list) and entities and isinstance(entities[0], dict):
        stamp = entities[0].get("timestamp")
    if isinstance(stamp, dict) and all(type(stamp.get(f)) is int and stamp[f] >= 0 for f in ("sec", "nsec")):
        return min(stamp["sec"] * 1_000_000_000 + stamp["nsec"], 2**64 - 1)
    return None


class PicturePublisher:
    """Publish one robot's pictures on ``portal/<robot>/viz/<name>``, one Zenoh publisher per
    channel. Pictures are for looking at, so a congested link drops them rather than holding up
    the episode (congestion control *drop*)."""

    def __init__(self, session: Any, robot: str) -> None:
        self.robot = validate_robot(robot)
        self._publishers = {
            name: session.declare_publisher(viz_key(robot, name), congestion_control=zenoh.CongestionControl.DROP)
            for name in VIZ_CHANNELS}
        self.sent = 0
        self.bytes_sent = 0

    def publish(self, name: str, message: dict[str, Any]) -> int:
        """Send one picture of channel ``name``; returns its size in bytes. Raises MessageError
        for an unknown channel or a picture over the size limit."""
        publisher = self._publishers.get(name)
        if publisher is None:
            raise MessageError(f"unknown picture channel {name!r}")
        payload = encode_picture(message)
        publisher.put(payload)
        self.sent += 1
        self.bytes_sent += len(payload)
        return len(payload)

    def close(self) -> None:
        for publisher in self._publishers.values():
            try:
                publisher.undeclare()
            except Exception as exc:  # a closed session already undeclared it
                log.debug("picture publisher undeclare: %s", exc)
        self._publishers = {}

    def __enter__(self) -> "PicturePublisher":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
