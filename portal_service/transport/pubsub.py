"""Typed publish/subscribe on top of a Zenoh session.

:class:`MessagePublisher` encodes and puts one message type on one key.
:class:`MessageSubscriber` receives on a key expression: its Zenoh callback
only copies the payload bytes onto a bounded queue (a full queue drops and
counts); decoding and validation happen in :meth:`MessageSubscriber.recv`,
on the caller's thread, where malformed payloads are dropped, counted in a
:class:`~.messages.DropCounter` and logged -- never raised.
"""

from __future__ import annotations

import logging
import queue
import time
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import zenoh

from . import messages as _m
from .errors import MessageError

__all__ = ["MessagePublisher", "MessageSubscriber", "Received"]

log = logging.getLogger(__name__)

M = TypeVar("M", bound=_m.Message)


class MessagePublisher(Generic[M]):
    """Publish messages of type ``msg_type`` on ``key``.

    ``block=True`` (default) uses congestion control *block*: Zenoh waits
    rather than dropping when its queues are full -- right for actions,
    observations, jobs and results.  Use ``block=False`` for state/stats.
    """

    def __init__(self, session: zenoh.Session, key: str, msg_type: type[M], *,
                 block: bool = True, express: bool = False) -> None:
        self.key = key
        self.msg_type = msg_type
        self._publisher = session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP,
            express=express,
        )

    @property
    def has_subscribers(self) -> bool:
        """True if Zenoh knows a subscriber matching this key.

        (``zenoh.Publisher.matching_status`` is a ``MatchingStatus`` object,
        always truthy, despite its stub saying ``bool``: read ``.matching``.)
        """
        return bool(self._publisher.matching_status.matching)

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Wait until a matching subscriber is known; False on timeout.

        A message put before the remote subscription has reached this
        session is not delivered to it (pub/sub has no memory), so a
        sender that must not lose its first message waits here -- and the
        protocol still answers lost messages with timeouts and re-sends.
        """
        deadline = time.monotonic() + timeout
        while not self.has_subscribers:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)
        return True

    def publish(self, msg: M) -> bytes:
        """Encode and send ``msg``; returns the bytes sent.

        Raises :class:`MessageError` if ``msg`` is not a ``msg_type`` or is
        too large to send.
        """
        if type(msg) is not self.msg_type:
            raise MessageError(f"{self.key} carries {self.msg_type.TYPE}, not {type(msg).__name__}")
        payload = msg.encode()
        self._publisher.put(payload)
        return payload

    def close(self) -> None:
        try:
            self._publisher.undeclare()
        except zenoh.ZError as exc:
            log.debug("publisher undeclare: %s", exc)

    def __enter__(self) -> "MessagePublisher[M]":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Received(Generic[M]):
    """A decoded message with the concrete key it came on and its receive time."""

    key: str
    message: M
    receive_ns: int


class MessageSubscriber(Generic[M]):
    """Receive messages of type ``msg_type`` on ``key_expr`` (wildcards allowed)."""

    def __init__(self, session: zenoh.Session, key_expr: str, msg_type: type[M], *,
                 drops: _m.DropCounter | None = None, maxsize: int = 4096) -> None:
        self.key_expr = key_expr
        self.msg_type = msg_type
        self.drops = drops or _m.DropCounter(f"subscriber {key_expr}")
        self._queue: queue.Queue[tuple[str, bytes, int]] = queue.Queue(maxsize=maxsize)
        self._subscriber = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        # Zenoh thread: copy the bytes out and enqueue; nothing else.
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = str(sample.key_expr)
        try:
            self._queue.put_nowait((key, sample.payload.to_bytes(), time.time_ns()))
        except queue.Full:
            self.drops.record(key, "queue_full")

    def recv(self, timeout: float | None = None) -> Received[M] | None:
        """Next valid message, or ``None`` if none arrives within ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                key, payload, receive_ns = self._queue.get(timeout=remaining)
            except queue.Empty:
                return None
            try:
                msg = _m.decode(payload, self.msg_type)
            except MessageError as exc:
                self.drops.record(key, "malformed", exc.reason)
                continue
            return Received(key, msg, receive_ns)  # type: ignore[arg-type]

    def drain(self) -> list[Received[M]]:
        """Every valid message already queued, without waiting."""
        out: list[Received[M]] = []
        while True:
            got = self.recv(timeout=0)
            if got is None:
                return out
            out.append(got)

    def close(self) -> None:
        try:
            self._subscriber.undeclare()
        except zenoh.ZError as exc:
            log.debug("subscriber undeclare: %s", exc)

    def __enter__(self) -> "MessageSubscriber[M]":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
