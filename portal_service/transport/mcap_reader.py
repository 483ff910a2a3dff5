"""Read a POrTAL MCAP recording back, including one whose writer was killed or whose bytes are damaged.

How damage is read past is :mod:`.mcap_salvage`'s (generic MCAP); this module knows what the
recorder (:mod:`.recorder`) writes: a raw msgpack channel per POrTAL key, decoded into its
message, beside a JSON twin (``<key>/json``) with its JSON Schema.  Of a summary whose CRC fails
it trusts only the channels that name a POrTAL key and come with their twin.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Iterator, NamedTuple

from mcap.records import Channel

from . import messages as _m
from .errors import MessageError
from .keys import message_type_for_key, parse_key
from .mcap_salvage import SalvagedMcap, UnreadableChunk
from .recorder import JSON_TWIN_SUFFIX, RAW_ENCODING

__all__ = ["RecordedMessage", "JsonTwin", "Recording", "UnreadableChunk", "iter_messages", "read_messages"]


class RecordedMessage(NamedTuple):
    """One recorded raw message: (topic, log_time, publish_time, data, message)."""

    topic: str
    log_time: int
    publish_time: int
    data: bytes
    message: _m.Message | None  # None if the bytes do not decode (they are still recorded)


@dataclass(frozen=True)
class JsonTwin:
    """One message of a JSON twin channel (``<key>/json``)."""

    topic: str
    log_time: int
    publish_time: int
    value: Any
    schema_name: str
    schema: dict[str, Any] | None


@dataclass
class Recording(SalvagedMcap):
    """A recording on disk.  Iterate with :meth:`messages` / :meth:`json_twins`.

    After an iteration has run to its end, the attributes of :class:`~.mcap_salvage.SalvagedMcap`
    say what was read (``complete``, ``tail_bytes``, ``unreadable``...; ``metadata`` holds e.g.
    ``"portal.recorder"``), and :attr:`lost_messages` how many raw messages were lost.
    """

    @property
    def lost_messages(self) -> int | None:
        """Raw (msgpack) messages in skipped chunks plus orphans; None if a count is unknown.

        A channel not known at all (its definition was lost too) is counted as raw.
        """
        total = self.orphans
        for chunk in self.unreadable:
            if chunk.messages is None:
                return None
            for channel_id, n in chunk.messages.items():
                channel = self.channels.get(channel_id)
                if channel is None or channel.message_encoding == RAW_ENCODING:
                    total += n
        return total

    # --------------------------------------------------------------- public

    def messages(self, *, include_twins: bool = False) -> Iterator[RecordedMessage]:
        """Raw messages in file order, decoded where possible.

        With ``include_twins`` the JSON twin messages are yielded too (with
        ``message=None``); by default only the raw msgpack channels are.
        """
        for channel, schema, msg in self.channel_messages():
            is_raw = channel.message_encoding == RAW_ENCODING
            if not is_raw and not include_twins:
                continue
            decoded = self._decode(channel.topic, msg.data) if is_raw else None
            yield RecordedMessage(channel.topic, msg.log_time, msg.publish_time, msg.data, decoded)

    def json_twins(self) -> Iterator[JsonTwin]:
        """JSON twin messages, parsed, with their parsed JSON Schema."""
        schemas: dict[int, dict[str, Any] | None] = {}
        for channel, schema, msg in self.channel_messages():
            if channel.message_encoding != "json":
                continue
            parsed: dict[str, Any] | None = None
            if schema is not None:
                if schema.id not in schemas:
                    try:
                        schemas[schema.id] = json.loads(schema.data)
                    except ValueError:
                        schemas[schema.id] = None
                parsed = schemas[schema.id]
            yield JsonTwin(channel.topic, msg.log_time, msg.publish_time, json.loads(msg.data),
                           schema.name if schema is not None else "", parsed)

    # ------------------------------------------------- what a damaged summary lends

    def vouches_for(self, channel: Channel) -> bool:
        """A channel the recorder could have written: a POrTAL key in msgpack, or its JSON twin."""
        return _robot_of(channel) is not None

    def consistent_channels(self, channels: dict[int, Channel]) -> dict[int, Channel]:
        """A damaged topic can still be a valid key (worker w2 -> 32). The recorder writes each
        key's raw channel with a JSON twin, so a topic is kept only when its partner has it too."""
        topics = {(c.topic, c.message_encoding) for c in channels.values()}

        def paired(c: Channel) -> bool:
            if c.message_encoding == RAW_ENCODING:
                return (c.topic + JSON_TWIN_SUFFIX, "json") in topics
            return (c.topic[: -len(JSON_TWIN_SUFFIX)], RAW_ENCODING) in topics

        return {i: c for i, c in channels.items() if paired(c)}

    # ------------------------------------------------------------- internals

    @staticmethod
    def _decode(topic: str, data: bytes) -> _m.Message | None:
        type_name = message_type_for_key(topic)
        try:
            return _m.decode(data, type_name) if type_name else _m.decode_any(data)
        except MessageError:
            return None


def _robot_of(channel: Channel) -> str | None:
    """The robot of a channel the recorder could have written (a POrTAL key in msgpack, or its
    JSON twin), else None."""
    topic = channel.topic
    if channel.message_encoding == "json" and topic.endswith(JSON_TWIN_SUFFIX):
        topic = topic[: -len(JSON_TWIN_SUFFIX)]
    elif channel.message_encoding != RAW_ENCODING:
        return None
    info = parse_key(topic)
    return info.robot if info is not None and info.message_type is not None else None


def iter_messages(path: str | os.PathLike[str], *, include_twins: bool = False) -> Iterator[RecordedMessage]:
    """Iterate (topic, log_time, publish_time, raw bytes, decoded message or None)."""
    return Recording(path).messages(include_twins=include_twins)


def read_messages(path: str | os.PathLike[str]) -> tuple[list[RecordedMessage], Recording]:
    """All raw messages of ``path`` plus the :class:`Recording` (complete? tail?)."""
    recording = Recording(path)
    return list(recording.messages()), recording


def twin_topic(key: str) -> str:
    """Topic of the JSON twin of ``key``."""
    return key + JSON_TWIN_SUFFIX
