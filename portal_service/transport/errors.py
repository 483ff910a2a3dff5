"""Typed exceptions raised by the transport layer.

Every failure the transport layer reports is one of these, so callers can
catch :class:`TransportError` to handle "anything the wire or the recorder
refused" without also catching programming errors.
"""

from __future__ import annotations

__all__ = [
    "TransportError",
    "MessageError",
    "ZenohConfigError",
    "SessionError",
    "RecordingError",
]


class TransportError(Exception):
    """Base class of every error raised by ``portal_service.transport``."""


class MessageError(TransportError, ValueError):
    """A payload is not a valid POrTAL message (or a message is not encodable).

    ``reason`` is a short, log-friendly explanation of the first problem found.
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class ZenohConfigError(TransportError, ValueError):
    """Zenoh options are invalid (bad mode, endpoint, credentials, file...)."""


class SessionError(TransportError, RuntimeError):
    """A Zenoh session could not be opened (e.g. the listen port is taken)."""


class RecordingError(TransportError):
    """An MCAP recording could not be written or is not readable at all."""
