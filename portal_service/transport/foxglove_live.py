"""The live view: every robot's pictures and the service's status, served over the Foxglove
WebSocket protocol (Foxglove's own server, from the ``foxglove-sdk`` package) on loopback.

It subscribes to ``portal/*/viz/*`` and forwards each picture, as the JSON bytes that were
published, on a channel of its own per robot and picture: topic ``/<robot>/<name>`` (``scene``,
``pose``, ``log``, ``belief``, ``stats``) with the channel's JSON Schema, so a client decodes
them with the schemas the server advertises. Once a period it asks ``portal/tasks/status`` for
the service's :class:`~.status_messages.ServiceStatus` and publishes its JSON view on
``/service/status``. Channels appear as their first message arrives.

The Zenoh callbacks only enqueue; one loop, on the caller's thread, creates channels and logs
messages, until the stop event is set.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Any, Callable

import foxglove
import zenoh

from .errors import SessionError, TransportError
from .keys import STATUS_KEY, parse_viz_key, viz_pattern
from .lifecycle import close_session, open_session
from .picture_channels import channel_schema, decode_picture, encode_picture, schema_bytes
from .status_messages import VIEW_SCHEMA, ServiceStatus, status_view
from .task_messages import decode_task
from .zenoh_options import ZenohOptions

__all__ = ["serve_foxglove", "STATUS_TOPIC", "DEFAULT_PORT", "live_topic"]

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765  # Foxglove's usual WebSocket port
STATUS_TOPIC = "/service/status"
STATUS_PERIOD = 1.0
QUEUE_SIZE = 10_000


def live_topic(robot: str, name: str) -> str:
    """The live view's topic of a robot's picture channel: ``/<robot>/<name>``."""
    return f"/{robot}/{name}"


class _Bridge:
    """The channels of one server, created as messages arrive (on the loop's thread only)."""

    def __init__(self, context: foxglove.Context) -> None:
        self.context = context
        self.channels: dict[str, foxglove.Channel] = {}
        self.forwarded = 0

    def channel(self, topic: str, schema_name: str, schema: bytes, metadata: dict[str, str]) -> foxglove.Channel:
        found = self.channels.get(topic)
        if found is None:
            described = foxglove.Schema(name=schema_name, encoding="jsonschema", data=schema)
            found = foxglove.Channel(topic, schema=described, message_encoding="json", context=self.context,
                                     metadata=metadata)
            self.channels[topic] = found
            log.info("live view: channel %s (%s)", topic, schema_name)
        return found

    def picture(self, key: str, payload: bytes, receive_ns: int) -> None:
        parsed = parse_viz_key(key)
        if parsed is None:
            return
        robot, name = parsed
        try:
            decode_picture(payload)
        except TransportError as exc:
            log.info("live view: picture on %s dropped: %s", key, exc)
            return
        schema_name, schema = channel_schema(name)
        channel = self.channel(live_topic(robot, name), schema_name, schema, {"robot": robot, "key": key})
        channel.log(payload, log_time=receive_ns)
        self.forwarded += 1

    def status(self, payload: bytes, receive_ns: int) -> None:
        try:
            status = decode_task(payload, ServiceStatus)
        except TransportError as exc:
            log.info("live view: status answer dropped: %s", exc)
            return
        assert isinstance(status, ServiceStatus)
        channel = self.channel(STATUS_TOPIC, VIEW_SCHEMA, schema_bytes(VIEW_SCHEMA), {"key": STATUS_KEY})
        channel.log(encode_picture(status_view(status)), log_time=receive_ns)
        self.forwarded += 1


def serve_foxglove(zenoh_options: ZenohOptions | None, port: int, stop_event: threading.Event, *,
                   host: str = "127.0.0.1", status_period: float = STATUS_PERIOD,
                   ready: Callable[[int], None] | None = None, session: Any | None = None) -> int:
    """Serve the live view on ``host:port`` (``port`` 0: a free one) until ``stop_event`` is set;
    returns the number of messages forwarded. ``ready`` is called with the port once the server
    listens and the subscription is declared. With ``session`` given it is used (and left open),
    else one is opened from ``zenoh_options`` and closed at the end. Raises
    :class:`SessionError` if the server cannot listen there."""
    if not status_period > 0:
        raise ValueError("status_period must be > 0")
    own_session = session is None
    if own_session:
        session = open_session(zenoh_options or ZenohOptions())
    inbox: queue.Queue[tuple[str, str, bytes, int]] = queue.Queue(maxsize=QUEUE_SIZE)

    def enqueue(kind: str, key: str, payload: bytes) -> None:
        try:
            inbox.put_nowait((kind, key, payload, time.time_ns()))
        except queue.Full:
            log.warning("live view: queue full, %s on %s dropped", kind, key)

    def on_picture(sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            enqueue("picture", str(sample.key_expr), sample.payload.to_bytes())

    def on_status(reply: Any) -> None:
        if reply.ok is not None:
            enqueue("status", STATUS_KEY, reply.ok.payload.to_bytes())

    context = foxglove.Context()
    bridge = _Bridge(context)
    subscriber = server = None
    try:
        try:
            server = foxglove.start_server(name="portal", host=host, port=port, context=context)
        except Exception as exc:  # the SDK raises its own error types for a taken port
            raise SessionError(f"live view: cannot serve on {host}:{port}: {exc}") from None
        subscriber = session.declare_subscriber(viz_pattern(), on_picture)
        log.info("live view on ws://%s:%d", host, server.port)
        if ready is not None:
            ready(server.port)
        next_status = time.monotonic()
        while not stop_event.is_set():
            now = time.monotonic()
            if now >= next_status:
                session.get(STATUS_KEY, on_status, timeout=status_period,
                            consolidation=zenoh.ConsolidationMode.NONE)
                next_status = now + status_period
            try:
                kind, key, payload, receive_ns = inbox.get(timeout=min(0.1, max(next_status - now, 0.0)))
            except queue.Empty:
                continue
            if kind == "picture":
                bridge.picture(key, payload, receive_ns)
            else:
                bridge.status(payload, receive_ns)
    finally:
        if subscriber is not None:
            try:
                subscriber.undeclare()
            except Exception as exc:  # a closed session already undeclared it
                log.debug("live view undeclare: %s", exc)
        if server is not None:
            server.stop()
        for channel in bridge.channels.values():
            channel.close()
        if own_session:
            close_session(session)
    return bridge.forwarded
