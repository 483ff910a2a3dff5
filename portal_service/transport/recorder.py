"""MCAP recorder of everything published under ``portal/<robot>/**``, and of the shared
workers' jobs and results (``portal/workers/**``) that belong to that robot's tasks: a
``PlanJob`` or ``PlanResult`` names its robot, and one of another robot is not written (it is
counted in ``other_robots``). Worker traffic that does not decode names no robot; it is
recorded raw, like any undecodable payload, by every recorder that hears it.

Threads: the Zenoh callback (or :meth:`Recorder.record`, for an in-process
publisher) only puts ``(key, payload bytes, receive time ns)`` on a bounded
queue -- never blocking; a full queue drops and counts.  One writer thread
drains the queue, decodes, and writes:

* a raw channel per key (topic = the key, message_encoding ``"msgpack"``, no
  schema) holding the exact bytes that were on the wire, for exact replay;
  ``log_time`` = receive time, ``publish_time`` = the message's own ``stamp``
  when it decodes and has one, else the receive time;
* next to it a JSON twin (topic ``<key>/json``, message_encoding ``"json"``,
  schema encoding ``"jsonschema"`` with :func:`messages.json_schema`) so
  Foxglove can show it -- RobotState's ``x``/``y`` are plain JSON numbers a
  plot panel can use.  Payloads that fail to decode are recorded raw only,
  and counted.

Pictures (``portal/<robot>/viz/<name>``, :mod:`.picture_channels`) are JSON already: each is
written once, as its wire bytes, on a channel of its own (topic = the key, message_encoding
``"json"``, the channel's Foxglove or portal JSON Schema, schema encoding ``"jsonschema"``), so
Foxglove draws a recording with the messages the live view showed. A picture that is not a JSON
object is recorded raw, like any undecodable payload, and counted.

Crash safety: chunks are zstd-compressed; at least every ``flush_interval``
seconds (default 1 s) the writer closes the open chunk with
``mcap.writer.Writer.flush()`` (mcap >= 1.6: finishes the chunk in progress,
writes it and its message indexes, flushes the stream) and ``os.fsync``\\ s the
file, so a SIGKILLed recorder loses at most the messages of the last interval;
:mod:`.mcap_reader` reads such a file back up to its last complete chunk.
:meth:`Recorder.stop` drains the queue, writes a ``portal.recorder`` metadata
record with the recorder's stats, then the summary and footer.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zenoh
from mcap.writer import CompressionType, Writer

from . import messages as _m
from .task_keys import task_message_type
from .errors import MessageError, RecordingError
from .keys import all_keys, message_type_for_key, parse_key, parse_viz_key, validate_robot, workers_keys
from .picture_channels import channel_schema, decode_picture, picture_time_ns

__all__ = ["Recorder", "RecorderStats", "default_recording_path", "JSON_TWIN_SUFFIX"]

log = logging.getLogger(__name__)

JSON_TWIN_SUFFIX = "/json"
RAW_ENCODING = "msgpack"
PROFILE = ""  # no well-known MCAP profile fits msgpack
_STOP = object()


def default_recording_path(robot: str, out_dir: str | os.PathLike[str] = "logs",
                           now: _dt.datetime | None = None) -> Path:
    """``<out_dir>/<robot>-<UTC YYYYmmddTHHMMSS.ffffffZ>.mcap``, e.g. ``logs/robot1-20261215T183312.953825Z.mcap``."""
    validate_robot(robot)
    now = now or _dt.datetime.now(_dt.timezone.utc)
    stamp = now.astimezone(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")
    return Path(out_dir) / f"{robot}-{stamp}.mcap"


@dataclass(frozen=True)
class RecorderStats:
    """Counters of a recorder (a snapshot)."""

    received: int            # items accepted on the queue
    written: int             # raw messages written
    json_twins: int          # JSON twin messages written
    undecodable: int         # raw messages written without a twin
    dropped_queue_full: int  # never recorded: queue full
    dropped_oversize: int    # never recorded: payload over max_payload
    ignored_deletes: int     # Zenoh DELETE samples (no payload; not recorded)
    flushes: int             # chunk closes + fsyncs
    flushed_messages: int    # raw messages on disk as of the last flush
    per_key: dict[str, int]  # raw messages written, by key
    other_robots: int = 0    # shared workers' jobs and results of other robots (not recorded)
    pictures: int = 0        # picture messages written on their JSON channels (in ``written`` too)


def _close_chunk(writer: Writer) -> None:
    """Force a chunk boundary: write the open chunk (if it has messages) now."""
    flush = getattr(writer, "flush", None)
    if flush is not None:  # mcap >= 1.6: public, finishes the chunk and flushes the stream
        flush()
        return
    # older mcap: the same private method finish() uses (name-mangled)
    writer._Writer__finalize_chunk()  # type: ignore[attr-defined]


class Recorder:
    """Record POrTAL messages of one robot to an MCAP file.

    ``session`` may be ``None`` (only :meth:`record` feeds it).  When a
    session is given, every sample under ``portal/<robot>/**`` is recorded,
    including ones this very process publishes on that session (Zenoh delivers
    local publications to local subscribers), so do not also :meth:`record`
    those.
    """

    def __init__(
        self,
        robot: str,
        session: Any | None = None,
        *,
        path: str | os.PathLike[str] | None = None,
        out_dir: str | os.PathLike[str] = "logs",
        flush_interval: float = 1.0,
        chunk_size: int = 1024 * 1024,
        queue_size: int = 100_000,
        max_payload: int = 16 * 1024 * 1024,
        drops: _m.DropCounter | None = None,
    ) -> None:
        self.robot = validate_robot(robot)
        if not flush_interval > 0:
            raise ValueError("flush_interval must be > 0")
        self.path = Path(path) if path is not None else default_recording_path(robot, out_dir)
        self.flush_interval = float(flush_interval)
        self._chunk_size = int(chunk_size)
        self._max_payload = int(max_payload)
        self._session = session
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self.drops = drops or _m.DropCounter("recorder")
        self._lock = threading.Lock()
        self._received = 0
        self._written = 0
        self._twins = 0
        self._undecodable = 0
        self._queue_full = 0
        self._oversize = 0
        self._deletes = 0
        self._flushes = 0
        self._flushed_messages = 0
        self._per_key: dict[str, int] = {}
        self._other_robots = 0
        self._pictures = 0
        self._subscriber: Any = None
        self._workers_subscriber: Any = None
        self._thread: threading.Thread | None = None
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._error: BaseException | None = None
        self._started_utc = ""
        self._accepting = False
        self._stopped = False
        self._raw_channels: dict[str, int] = {}
        self._twin_channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._picture_channels: dict[str, int] = {}
        self._picture_schemas: dict[str, int] = {}

    # ------------------------------------------------------------------ API

    def start(self) -> "Recorder":
        """Create the file, start the writer thread, then subscribe."""
        if self._thread is not None:
            raise RuntimeError("recorder already started")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._stream = open(self.path, "xb")  # never clobber a recording
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc}") from None
        self._writer = Writer(self._stream, chunk_size=self._chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="portal-recorder")
        self._started_utc = _dt.datetime.now(_dt.timezone.utc).isoformat()
        self._accepting = True
        self._thread = threading.Thread(target=self._run, name=f"recorder-{self.robot}", daemon=True)
        self._thread.start()
        if self._session is not None:
            self._subscriber = self._session.declare_subscriber(all_keys(self.robot), self._on_sample)
            self._workers_subscriber = self._session.declare_subscriber(workers_keys(), self._on_sample)
        log.info("recording %s and its jobs on %s to %s", all_keys(self.robot), workers_keys(), self.path)
        return self

    def record(self, key: str, payload: bytes, receive_ns: int | None = None) -> bool:
        """Enqueue one message directly (in-process publisher); False if dropped."""
        return self._enqueue(key, bytes(payload), time.time_ns() if receive_ns is None else receive_ns)

    def stop(self, timeout: float = 30.0) -> RecorderStats:
        """Unsubscribe, drain the queue, write metadata, summary and footer, close.

        Raises :class:`RecordingError` if writing failed at any point (the
        file then holds what was written before the failure).
        """
        if self._stopped:
            return self.stats()
        self._stopped = True
        for sub in (self._subscriber, self._workers_subscriber):
            if sub is None:
                continue
            try:
                sub.undeclare()
            except Exception as exc:  # a closed session already undeclared it
                log.debug("recorder undeclare: %s", exc)
        self._subscriber = self._workers_subscriber = None
        self._accepting = False
        if self._thread is not None:
            deadline = time.monotonic() + timeout
            while self._thread.is_alive():
                try:
                    self._queue.put(_STOP, timeout=0.1)
                    break
                except queue.Full:
                    if time.monotonic() > deadline:
                        break
            self._thread.join(max(0.0, deadline - time.monotonic()))
            if self._thread.is_alive():
                raise RecordingError(f"recorder writer did not finish within {timeout} s")
        if self._error is not None:
            raise RecordingError(f"recording {self.path} failed: {self._error}") from self._error
        stats = self.stats()
        log.info("recorded %d messages (%d undecodable, %d dropped) to %s", stats.written,
                 stats.undecodable, stats.dropped_queue_full + stats.dropped_oversize, self.path)
        return stats

    def counts(self) -> dict[str, int]:
        """Raw messages written so far, by key."""
        with self._lock:
            return dict(self._per_key)

    def stats(self) -> RecorderStats:
        with self._lock:
            return RecorderStats(
                received=self._received, written=self._written, json_twins=self._twins,
                undecodable=self._undecodable, dropped_queue_full=self._queue_full,
                dropped_oversize=self._oversize, ignored_deletes=self._deletes,
                flushes=self._flushes, flushed_messages=self._flushed_messages,
                per_key=dict(self._per_key), other_robots=self._other_robots, pictures=self._pictures)

    @property
    def flushed_messages(self) -> int:
        """Raw messages durably on disk (as of the last chunk close + fsync)."""
        with self._lock:
            return self._flushed_messages

    def __enter__(self) -> "Recorder":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -------------------------------------------------------- callback side

    def _on_sample(self, sample: Any) -> None:
        # Runs on a Zenoh thread: copy out the bytes and enqueue, nothing else.
        receive_ns = time.time_ns()
        if sample.kind != zenoh.SampleKind.PUT:
            with self._lock:
                self._deletes += 1
            return
        self._enqueue(str(sample.key_expr), sample.payload.to_bytes(), receive_ns)

    def _enqueue(self, key: str, payload: bytes, receive_ns: int) -> bool:
        if not self._accepting:
            return False
        if len(payload) > self._max_payload:
            with self._lock:
                self._oversize += 1
            self.drops.record(key, "oversize_unrecorded", f"{len(payload)} bytes")
            return False
        try:
            self._queue.put_nowait((key, payload, receive_ns))
        except queue.Full:
            with self._lock:
                self._queue_full += 1
            self.drops.record(key, "recorder_queue_full")
            return False
        with self._lock:
            self._received += 1
        return True

    # ---------------------------------------------------------- writer side

    def _run(self) -> None:
        next_flush = time.monotonic() + self.flush_interval
        dirty = False
        try:
            while True:
                timeout = max(0.0, next_flush - time.monotonic())
                try:
                    item = self._queue.get(timeout=timeout)
                except queue.Empty:
                    item = None
                stop = item is _STOP
                if item is not None and not stop:
                    self._write(*item)
                    dirty = True
                    # drain what is already there, bounded so flushes stay on time
                    for _ in range(10_000):
                        try:
                            item = self._queue.get_nowait()
                        except queue.Empty:
                            break
                        if item is _STOP:
                            stop = True
                            break
                        self._write(*item)
                if stop:
                    self._drain_rest()
                    break
                if time.monotonic() >= next_flush:
                    if dirty:
                        self._flush()
                        dirty = False
                    next_flush = time.monotonic() + self.flush_interval
        except BaseException as exc:  # keep the error for stop(); stop writing
            self._error = exc
            log.exception("recorder writer failed; %s is incomplete", self.path)
            self._discard_queue()
        finally:
            self._finish()

    def _drain_rest(self) -> None:
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            if item is not _STOP:
                self._write(*item)

    def _discard_queue(self) -> None:
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                return

    def _schema_id(self, type_name: str) -> int:
        sid = self._schemas.get(type_name)
        if sid is None:
            assert self._writer is not None
            schema = json.dumps(_m.json_schema(type_name), separators=(",", ":")).encode()
            sid = self._writer.register_schema(name=f"portal.{type_name}", encoding="jsonschema",
                                               data=schema)
            self._schemas[type_name] = sid
        return sid

    def _raw_channel(self, key: str, type_name: str | None) -> int:
        cid = self._raw_channels.get(key)
        if cid is None:
            assert self._writer is not None
            cid = self._writer.register_channel(
                topic=key, message_encoding=RAW_ENCODING, schema_id=0,
                metadata={"portal_type": type_name or "", "schema_version": str(_m.SCHEMA_VERSION),
                          "content": "exact wire bytes"})
            self._raw_channels[key] = cid
        return cid

    def _twin_channel(self, key: str, type_name: str) -> int:
        cid = self._twin_channels.get(key)
        if cid is None:
            assert self._writer is not None
            cid = self._writer.register_channel(
                topic=key + JSON_TWIN_SUFFIX, message_encoding="json",
                schema_id=self._schema_id(type_name),
                metadata={"portal_type": type_name, "twin_of": key})
            self._twin_channels[key] = cid
        return cid

    def _picture_channel(self, key: str, name: str) -> int:
        cid = self._picture_channels.get(key)
        if cid is None:
            assert self._writer is not None
            schema_name, schema = channel_schema(name)
            if schema_name not in self._picture_schemas:
                self._picture_schemas[schema_name] = self._writer.register_schema(
                    name=schema_name, encoding="jsonschema", data=schema)
            cid = self._writer.register_channel(
                topic=key, message_encoding="json", schema_id=self._picture_schemas[schema_name],
                metadata={"portal_type": "picture", "picture": name, "content": "exact wire bytes"})
            self._picture_channels[key] = cid
        return cid

    def _write_picture(self, key: str, name: str, payload: bytes, receive_ns: int) -> bool:
        """Write a picture on its JSON channel; False (not written) if it is not a JSON object."""
        try:
            value = decode_picture(payload)
        except MessageError:  # recorded raw and counted by the caller, as any undecodable payload
            return False
        publish_ns = picture_time_ns(value) or receive_ns
        cid = self._picture_channel(key, name)
        with self._lock:
            seq = self._per_key.get(key, 0)
        self._writer.add_message(channel_id=cid, log_time=receive_ns, data=payload,  # type: ignore[union-attr]
                                 publish_time=publish_ns, sequence=seq & 0xFFFFFFFF)
        with self._lock:
            self._written += 1
            self._pictures += 1
            self._per_key[key] = seq + 1
        return True

    def _write(self, key: str, payload: bytes, receive_ns: int) -> None:
        assert self._writer is not None
        picture = parse_viz_key(key)
        if picture is not None and self._write_picture(key, picture[1], payload, receive_ns):
            return
        type_name = message_type_for_key(key)
        msg: _m.Message | None = None
        try:
            if type_name is None and task_message_type(key):
                pass  # the task interface's feedback and result: recorded raw, replay decodes them
            else:
                msg = _m.decode(payload, type_name) if type_name else _m.decode_any(payload)
        except MessageError as exc:
            self.drops.record(key, "undecodable_recorded_raw", exc.reason)
        if msg is not None and getattr(msg, "robot", self.robot) != self.robot:
            info = parse_key(key)
            if info is not None and info.robot is None:  # a shared worker's job of another robot
                with self._lock:
                    self._other_robots += 1
                return
        publish_ns = receive_ns
        if msg is not None and msg.stamp_ns is not None:
            publish_ns = msg.stamp_ns
        cid = self._raw_channel(key, type_name or (msg.TYPE if msg else None))
        with self._lock:
            seq = self._per_key.get(key, 0)
        self._writer.add_message(channel_id=cid, log_time=receive_ns, data=payload,
                                 publish_time=publish_ns, sequence=seq & 0xFFFFFFFF)
        twin = False
        if msg is not None:
            text = json.dumps(_m.to_json_dict(msg), separators=(",", ":"), ensure_ascii=False)
            tid = self._twin_channel(key, msg.TYPE)
            self._writer.add_message(channel_id=tid, log_time=receive_ns, data=text.encode(),
                                     publish_time=publish_ns, sequence=seq & 0xFFFFFFFF)
            twin = True
        with self._lock:
            self._written += 1
            self._per_key[key] = seq + 1
            if twin:
                self._twins += 1
            else:
                self._undecodable += 1

    def _flush(self) -> None:
        assert self._writer is not None and self._stream is not None
        _close_chunk(self._writer)
        self._stream.flush()
        os.fsync(self._stream.fileno())
        with self._lock:
            self._flushes += 1
            self._flushed_messages = self._written

    def _finish(self) -> None:
        writer, stream = self._writer, self._stream
        if writer is None or stream is None:
            return
        try:
            if self._error is None:
                stats = self.stats()
                writer.add_metadata("portal.recorder", {
                    "robot": self.robot,
                    "started_utc": self._started_utc,
                    "stopped_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(),
                    "received": str(stats.received),
                    "written": str(stats.written),
                    "json_twins": str(stats.json_twins),
                    "undecodable": str(stats.undecodable),
                    "dropped_queue_full": str(stats.dropped_queue_full),
                    "dropped_oversize": str(stats.dropped_oversize),
                    "ignored_deletes": str(stats.ignored_deletes),
                    "flushes": str(stats.flushes),
                    "per_key": json.dumps(stats.per_key, sort_keys=True),
                    "other_robots": str(stats.other_robots),
                    "pictures": str(stats.pictures),
                    "schema_version": str(_m.SCHEMA_VERSION),
                })
                writer.finish()
                stream.flush()
                os.fsync(stream.fileno())
                with self._lock:
                    self._flushed_messages = self._written
        except BaseException as exc:
            self._error = self._error or exc
            log.exception("finishing %s failed", self.path)
        finally:
            try:
                stream.close()
            except OSError as exc:
                self._error = self._error or exc
