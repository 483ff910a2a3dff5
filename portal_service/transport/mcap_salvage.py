"""Read an MCAP file record by record past damage: a file whose writer was killed (no summary or
footer; it usually ends inside a chunk) or whose bytes are damaged.

The reader walks the file record by record, checking each record's framing (opcode + length)
against the bytes actually present.  A complete file ends with a Footer and the magic.

MCAP chunks are independent, so a chunk that cannot be read (CRC error, bad compression, a
length that runs past the file) is skipped and reading goes on with the next chunk: from the
file's summary (its chunk indexes give every chunk's offset and its channels are known even if
they were first defined in the lost chunk) when the footer and summary are intact, otherwise
from a scan for the next chunk record whose CRC checks.  A summary whose CRC fails lends only
its channel records that still parse and that the reader vouches for
(:meth:`SalvagedMcap.vouches_for`, :meth:`SalvagedMcap.consistent_channels`).  The lost messages
are counted from the chunk's message index records where those survive.  Reading stops at the
first unreadable record with no readable chunk after it (a truncated or torn tail), so
everything before it is returned.  :attr:`SalvagedMcap.complete`,
:attr:`SalvagedMcap.tail_bytes` and :attr:`SalvagedMcap.unreadable` say what happened.

The MCAP library's reader stops at the first bad chunk (``SeekingReader.iter_messages`` raises
on a CRC error), so only its record parsers (``mcap.records``, ``breakup_chunk`` with chunk
CRCs checked) and its summary reader (``SeekingReader.get_summary``) are used here.  Nothing
here knows what the messages mean: :mod:`.mcap_reader` reads POrTAL's recordings with it.
"""

from __future__ import annotations

import io
import logging
import mmap
import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.summary import Summary

from .errors import RecordingError

__all__ = ["SalvagedMcap", "UnreadableChunk", "MAGIC", "DEFAULT_RECORD_LIMIT"]

log = logging.getLogger(__name__)

MAGIC = bytes([0x89, 0x4D, 0x43, 0x41, 0x50, 0x30, 0x0D, 0x0A])
_RECORD_HEADER = struct.Struct("<BQ")
# A chunk's fixed fields after the record header: start, end, uncompressed size, CRC, name length.
_CHUNK_FIELDS = struct.Struct("<QQQII")
_COMPRESSIONS = ("", "zstd", "lz4")
# The footer record: opcode, length, summary start, summary offset start, summary CRC.
_FOOTER = struct.Struct("<BQQQI")
DEFAULT_RECORD_LIMIT = 256 * 1024 * 1024


@dataclass(frozen=True)
class UnreadableChunk:
    """A chunk that could not be read and was skipped.

    ``offset`` is where its record starts, ``resumed_at`` where reading went on; ``messages``
    counts its messages per channel id from its message index records (None when they were
    lost too, so the number is unknown).
    """

    offset: int
    resumed_at: int
    reason: str
    messages: dict[int, int] | None


@dataclass
class SalvagedMcap:
    """An MCAP file on disk, read past damage.  Iterate with :meth:`channel_messages` (or
    :meth:`records`).

    After an iteration has run to its end: ``complete`` is True if the footer
    was reached; ``valid_bytes`` is where the last good record ends;
    ``tail_bytes`` counts ignored bytes after it; ``tail_error`` says why
    reading stopped early (None for a complete file); ``metadata`` holds
    the Metadata records read; ``unreadable`` lists the chunks skipped;
    ``channels`` the channels known, by id; ``orphans`` counts
    messages read whose channel was defined only in a skipped chunk (a file
    without a usable summary), which cannot be named and are not yielded.
    """

    path: str | os.PathLike[str]
    record_limit: int = DEFAULT_RECORD_LIMIT
    complete: bool = False
    valid_bytes: int = 0
    tail_bytes: int = 0
    tail_error: str | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    header: Header | None = None
    unreadable: list[UnreadableChunk] = field(default_factory=list)
    orphans: int = 0
    channels: dict[int, Channel] = field(default_factory=dict, init=False, repr=False)

    # ------------------------------------------------- what a damaged summary lends

    def vouches_for(self, channel: Channel) -> bool:
        """Whether a channel record that parses in a summary whose CRC failed is trusted (every
        one, unless a reader that knows its topics says otherwise)."""
        return True

    def consistent_channels(self, channels: dict[int, Channel]) -> dict[int, Channel]:
        """Of the vouched channels of a damaged summary, those that hold together (all of them,
        unless a reader that knows how its writer pairs channels says otherwise)."""
        return channels

    # --------------------------------------------------------------- reading

    def channel_messages(self) -> Iterator[tuple[Channel, Schema | None, Message]]:
        """Every message in file order with its channel and schema (None without one)."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self.channels = channels
        for record in self.records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:  # defined in a skipped chunk (counted in orphans)
                    log.info("%s: message on unknown channel %d skipped", self.path, record.channel_id)
                    self.orphans += 1
                    continue
                schema = schemas.get(channel.schema_id) if channel.schema_id else None
                yield channel, schema, record
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)

    def records(self) -> Iterator[Any]:
        """Every readable record (schemas and channels of the summary first, when it has one)."""
        self.complete, self.tail_error, self.valid_bytes, self.tail_bytes = False, None, 0, 0
        self.metadata, self.unreadable, self.orphans = {}, [], 0
        try:
            fh = open(self.path, "rb")
        except OSError as exc:
            raise RecordingError(f"cannot open {self.path}: {exc}") from None
        with fh:
            size = os.fstat(fh.fileno()).st_size
            magic = fh.read(len(MAGIC))
            if magic != MAGIC[: len(magic)] and not self._damaged_magic(fh, size):
                raise RecordingError(f"{self.path} is not an MCAP file")
            if len(magic) < len(MAGIC):
                self._stop(len(magic), size, "file ends inside the magic")
                return
            with mmap.mmap(fh.fileno(), size, access=mmap.ACCESS_READ) as data:
                summary = self._summary(fh, data, size)
                if summary is not None:  # channels first, so a lost chunk's channels stay known
                    yield from summary.schemas.values()
                    yield from summary.channels.values()
                yield from self._walk(data, size, summary)

    def _walk(self, data: mmap.mmap, size: int, summary: Summary | None) -> Iterator[Any]:
        chunks = {index.chunk_start_offset: index for index in summary.chunk_indexes} if summary else {}
        starts = sorted(chunks)
        offset = len(MAGIC)
        while True:
            if offset == size:
                self._stop(offset, size, "file ends without a footer")
                return
            if offset + _RECORD_HEADER.size > size:
                self._stop(offset, size, "truncated record header")
                return
            opcode, length = _RECORD_HEADER.unpack_from(data, offset)
            end = offset + _RECORD_HEADER.size + length
            indexed = chunks.get(offset)
            error = None
            if length > self.record_limit or end > size:
                error = f"truncated or corrupt record (opcode {opcode:#x}, length {length})"
            elif indexed is not None and opcode != Opcode.CHUNK:
                error = f"the summary indexes a chunk here, found opcode {opcode:#x}"
            else:
                try:
                    records = self._parse(opcode, data[offset + _RECORD_HEADER.size:end])
                except Exception as exc:  # any parse failure: this record is unreadable
                    error = f"unreadable record (opcode {opcode:#x}): {type(exc).__name__}: {exc}"
            if error is None:
                offset = self.valid_bytes = end
                for record in records:
                    if isinstance(record, Header):
                        self.header = record
                    yield record
                if opcode == Opcode.FOOTER:
                    if data[offset:offset + len(MAGIC)] == MAGIC:
                        self.complete = True
                        self.valid_bytes = offset + len(MAGIC)
                        self.tail_bytes = size - self.valid_bytes
                    else:
                        self._stop(offset, size, "footer not followed by the magic")
                    return
                continue
            # Where this record really ends: the summary knows for a chunk, else its own length.
            known_end = indexed.chunk_start_offset + indexed.chunk_length if indexed is not None else end
            if known_end > size:
                known_end = None
            after = self._next_chunk(data, size, offset, starts)
            if after is None and known_end is None:
                self._stop(offset, size, error)  # nothing readable after it: a torn tail
                return
            resume = known_end if after is None or (known_end is not None and known_end <= after) else after
            if indexed is not None or opcode == Opcode.CHUNK:
                counts = self._count_messages(data, known_end, after or size) if known_end is not None else None
                self.unreadable.append(UnreadableChunk(offset, resume, error, counts))
                log.info("%s: chunk at byte %d skipped (%s); reading on at byte %d", self.path, offset,
                         error, resume)
            else:
                log.info("%s: record at byte %d skipped (%s); reading on at byte %d", self.path, offset,
                         error, resume)
            offset = resume

    def _summary(self, fh, data: mmap.mmap, size: int) -> Summary | None:
        """The file's summary section by the MCAP library, or None (no footer, or damaged).

        The library does not check the summary's CRC; a damaged channel record there would name
        messages wrongly, so of a summary whose CRC (in the footer) does not match only the
        channels :meth:`_salvage_channels` keeps are used.
        """
        footer_at = size - len(MAGIC) - _FOOTER.size
        if footer_at < len(MAGIC) or data[size - len(MAGIC):] != MAGIC:
            return None
        opcode, length, start, _offsets, crc = _FOOTER.unpack_from(data, footer_at)
        if opcode != Opcode.FOOTER or length != _FOOTER.size - _RECORD_HEADER.size or not 0 < start <= footer_at:
            return None
        if crc != 0 and zlib.crc32(data[start:footer_at + _FOOTER.size - 4]) != crc:
            log.info("%s: the summary's CRC does not match; using only the channels it still names", self.path)
            return self._salvage_channels(data, start, footer_at)
        try:
            fh.seek(0)
            return SeekingReader(fh, record_size_limit=self.record_limit).get_summary()
        except Exception as exc:  # damaged in a way the CRC did not cover (or no CRC)
            log.debug("%s: no usable summary (%s: %s)", self.path, type(exc).__name__, exc)
            return self._salvage_channels(data, start, footer_at)

    def _salvage_channels(self, data: mmap.mmap, offset: int, end: int) -> Summary:
        """The schemas and channels of a damaged summary that still parse and that
        :meth:`vouches_for` and :meth:`consistent_channels` keep.

        Its chunk indexes are not trusted (chunks are then found by scanning); a channel read in
        a chunk (CRC-checked) replaces the summary's. This keeps the messages of a lost chunk's
        channels readable in the chunks after it.
        """
        summary = Summary()
        # Every position that could start a schema or channel record is tried, so one damaged
        # length does not hide the records after it.
        for pos in range(offset, end - _RECORD_HEADER.size):
            opcode = data[pos]
            if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL):
                continue
            _opcode, length = _RECORD_HEADER.unpack_from(data, pos)
            record_end = pos + _RECORD_HEADER.size + length
            if record_end > end:
                continue
            try:
                (record,) = self._parse(opcode, data[pos + _RECORD_HEADER.size:record_end])
            except Exception:  # not a record, or a damaged one
                continue
            if isinstance(record, Schema):
                summary.schemas.setdefault(record.id, record)
            elif isinstance(record, Channel) and self.vouches_for(record):
                summary.channels.setdefault(record.id, record)
        summary.channels = self.consistent_channels(summary.channels)
        return summary

    @staticmethod
    def _damaged_magic(fh, size: int) -> bool:
        """The leading magic is damaged but the file is MCAP: the trailing magic is intact, or a
        Header record follows."""
        fh.seek(max(size - len(MAGIC), len(MAGIC)))
        if size >= 2 * len(MAGIC) and fh.read(len(MAGIC)) == MAGIC:
            return True
        fh.seek(len(MAGIC))
        head = fh.read(_RECORD_HEADER.size)
        if len(head) < _RECORD_HEADER.size:
            return False
        opcode, length = _RECORD_HEADER.unpack(head)
        if opcode != Opcode.HEADER or length > 1 << 20:
            return False
        try:
            Header.read(ReadDataStream(io.BytesIO(fh.read(length))))
        except Exception:  # not a header: not an MCAP file
            return False
        return True

    def _next_chunk(self, data: mmap.mmap, size: int, offset: int, starts: list[int]) -> int | None:
        """The start of the next readable chunk after ``offset``: from the summary, else by scanning."""
        if starts:
            return next((start for start in starts if start > offset), None)
        pos = offset + 1
        while True:
            pos = data.find(bytes([Opcode.CHUNK]), pos, size)
            if pos < 0:
                return None
            if self._is_chunk(data, size, pos):
                return pos
            pos += 1

    def _is_chunk(self, data: mmap.mmap, size: int, pos: int) -> bool:
        """A chunk record starts at ``pos``: framing fits, and it decompresses to its CRC."""
        if pos + _RECORD_HEADER.size + _CHUNK_FIELDS.size > size:
            return False
        _opcode, length = _RECORD_HEADER.unpack_from(data, pos)
        end = pos + _RECORD_HEADER.size + length
        if length > self.record_limit or end > size:
            return False
        _start, _stop, unpacked, crc, name_length = _CHUNK_FIELDS.unpack_from(data, pos + _RECORD_HEADER.size)
        name_at = pos + _RECORD_HEADER.size + _CHUNK_FIELDS.size
        # Only a CRC-checked chunk is trusted: the scan runs over compressed bytes of other chunks.
        if crc == 0 or unpacked > self.record_limit or name_length > 4:
            return False
        if bytes(data[name_at:name_at + name_length]).decode("ascii", "replace") not in _COMPRESSIONS:
            return False
        try:
            self._parse(Opcode.CHUNK, data[pos + _RECORD_HEADER.size:end])
        except Exception:  # not a chunk after all
            return False
        return True

    @staticmethod
    def _count_messages(data: mmap.mmap, offset: int, limit: int) -> dict[int, int] | None:
        """Messages per channel from the message index records at ``offset`` (they follow a chunk)."""
        counts: dict[int, int] = {}
        while offset + _RECORD_HEADER.size <= limit:
            opcode, length = _RECORD_HEADER.unpack_from(data, offset)
            end = offset + _RECORD_HEADER.size + length
            if opcode != Opcode.MESSAGE_INDEX or end > limit:
                break
            try:
                index = MessageIndex.read(ReadDataStream(io.BytesIO(data[offset + _RECORD_HEADER.size:end])))
            except Exception:  # a damaged index: what was counted so far is not the whole chunk
                return None
            counts[index.channel_id] = counts.get(index.channel_id, 0) + len(index.records)
            offset = end
        return counts or None

    def _stop(self, offset: int, size: int, reason: str) -> None:
        if not self.unreadable:  # else valid_bytes stays where the last readable record ended
            self.valid_bytes = offset
        self.tail_bytes = size - offset
        self.tail_error = reason
        log.info("%s: read up to byte %d of %d (%s)", self.path, offset, size, reason)

    @staticmethod
    def _parse(opcode: int, body: bytes) -> list[Any]:
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            if chunk.uncompressed_size > DEFAULT_RECORD_LIMIT:  # a damaged size: do not allocate it
                raise ValueError(f"uncompressed size {chunk.uncompressed_size} is implausible")
            return list(breakup_chunk(chunk, validate_crc=True))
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
