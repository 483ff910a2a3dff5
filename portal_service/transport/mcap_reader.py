"""Read a POrTAL MCAP recording back, including one whose writer was killed.

The reader walks the file sequentially, record by record, checking each
record's framing (opcode + length) against the bytes actually present.  A
complete file ends with a Footer and the magic; a file whose recorder was
SIGKILLed has no summary or footer and usually ends inside a chunk.  Reading
stops at the first record that is incomplete or does not parse (a truncated or
torn tail), so everything in complete chunks before it is returned and the
tail is ignored.  :attr:`Recording.complete` and :attr:`Recording.tail_bytes`
say what happened.

Only the MCAP library's record parsers are used (``mcap.records`` and
``mcap.stream_reader.breakup_chunk``, with chunk CRCs checked); no index or
summary is needed.
"""

from __future__ import annotations

import io
import json
import logging
import os
import struct
from dataclasses import dataclass, field
from typing import Any, Iterator, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from . import messages as _m
from .errors import MessageError, RecordingError
from .keys import message_type_for_key
from .recorder import JSON_TWIN_SUFFIX, RAW_ENCODING

__all__ = ["RecordedMessage", "JsonTwin", "Recording", "iter_messages", "read_messages"]

log = logging.getLogger(__name__)

MAGIC = bytes([0x89, 0x4D, 0x43, 0x41, 0x50, 0x30, 0x0D, 0x0A])
_RECORD_HEADER = struct.Struct("<BQ")
DEFAULT_RECORD_LIMIT = 256 * 1024 * 1024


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
class Recording:
    """A recording on disk.  Iterate with :meth:`messages` / :meth:`json_twins`.

    After an iteration has run to its end: ``complete`` is True if the footer
    was reached; ``valid_bytes`` is where the last good record ends;
    ``tail_bytes`` counts ignored bytes after it; ``tail_error`` says why
    reading stopped early (None for a complete file); ``metadata`` holds
    the Metadata records read (e.g. ``"portal.recorder"``).
    """

    path: str | os.PathLike[str]
    record_limit: int = DEFAULT_RECORD_LIMIT
    complete: bool = False
    valid_bytes: int = 0
    tail_bytes: int = 0
    tail_error: str | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    header: Header | None = None

    # --------------------------------------------------------------- public

    def messages(self, *, include_twins: bool = False) -> Iterator[RecordedMessage]:
        """Raw messages in file order, decoded where possible.

        With ``include_twins`` the JSON twin messages are yielded too (with
        ``message=None``); by default only the raw msgpack channels are.
        """
        for channel, schema, msg in self._iter_messages():
            is_raw = channel.message_encoding == RAW_ENCODING
            if not is_raw and not include_twins:
                continue
            decoded = self._decode(channel.topic, msg.data) if is_raw else None
            yield RecordedMessage(channel.topic, msg.log_time, msg.publish_time, msg.data, decoded)

    def json_twins(self) -> Iterator[JsonTwin]:
        """JSON twin messages, parsed, with their parsed JSON Schema."""
        schemas: dict[int, dict[str, Any] | None] = {}
        for channel, schema, msg in self._iter_messages():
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

    # ------------------------------------------------------------- internals

    @staticmethod
    def _decode(topic: str, data: bytes) -> _m.Message | None:
        type_name = message_type_for_key(topic)
        try:
            return _m.decode(data, type_name) if type_name else _m.decode_any(data)
        except MessageError:
            return None

    def _iter_messages(self) -> Iterator[tuple[Channel, Schema | None, Message]]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in self._iter_records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    log.warning("%s: message on unknown channel %d skipped", self.path, record.channel_id)
                    continue
                schema = schemas.get(channel.schema_id) if channel.schema_id else None
                yield channel, schema, record
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)

    def _iter_records(self) -> Iterator[Any]:
        self.complete, self.tail_error, self.valid_bytes, self.tail_bytes = False, None, 0, 0
        self.metadata = {}
        try:
            fh = open(self.path, "rb")
        except OSError as exc:
            raise RecordingError(f"cannot open {self.path}: {exc}") from None
        with fh:
            size = os.fstat(fh.fileno()).st_size
            magic = fh.read(len(MAGIC))
            if magic != MAGIC[: len(magic)]:
                raise RecordingError(f"{self.path} is not an MCAP file")
            if len(magic) < len(MAGIC):
                self._stop(len(magic), size, "file ends inside the magic")
                return
            offset = len(MAGIC)
            while True:
                head = fh.read(_RECORD_HEADER.size)
                if not head:
                    self._stop(offset, size, "file ends without a footer")
                    return
                if len(head) < _RECORD_HEADER.size:
                    self._stop(offset, size, "truncated record header")
                    return
                opcode, length = _RECORD_HEADER.unpack(head)
                if length > self.record_limit or offset + _RECORD_HEADER.size + length > size:
                    self._stop(offset, size, f"truncated or corrupt record (opcode {opcode:#x}, "
                                             f"length {length})")
                    return
                body = fh.read(length)
                try:
                    records = self._parse(opcode, body)
                except Exception as exc:  # torn tail: any parse failure ends the readable part
                    self._stop(offset, size, f"unreadable record (opcode {opcode:#x}): "
                                             f"{type(exc).__name__}: {exc}")
                    return
                offset += _RECORD_HEADER.size + length
                self.valid_bytes = offset
                for record in records:
                    if isinstance(record, Header):
                        self.header = record
                    yield record
                if opcode == Opcode.FOOTER:
                    if fh.read(len(MAGIC)) == MAGIC:
                        self.complete = True
                        self.valid_bytes = offset + len(MAGIC)
                        self.tail_bytes = size - self.valid_bytes
                    else:
                        self._stop(offset, size, "footer not followed by the magic")
                    return

    def _stop(self, offset: int, size: int, reason: str) -> None:
        self.valid_bytes = offset
        self.tail_bytes = size - offset
        self.tail_error = reason
        log.info("%s: read up to byte %d of %d (%s)", self.path, offset, size, reason)

    @staticmethod
    def _parse(opcode: int, body: bytes) -> list[Any]:
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.CHUNK:
            return list(breakup_chunk(Chunk.read(stream), validate_crc=True))
        if opcode == Opcode.MESSAGE:
            return [Message.read(stream, len(body))]
        if opcode == Opcode.CHANNEL:
            return [Channel.read(stream)]
        if opcode == Opcode.SCHEMA:
            return [Schema.read(stream)]
        if opcode == Opcode.METADATA:
            return [Metadata.read(stream)]
        if opcode == Opcode.HEADER:
            return [Header.read(stream)]
        if opcode == Opcode.FOOTER:
            return [Footer.read(stream)]
        return []  # indexes, statistics, summary offsets, data end, attachments: not needed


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
