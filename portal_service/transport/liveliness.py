"""Liveliness tokens and the worker roster kept from them.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Callable

import zenoh

from .keys import alive_key, alive_pattern, parse_key

log = logging.getLogger(__name__)


def declare_token(session: zenoh.Session, key: str) -> zenoh.LivelinessToken:
    """Declare a liveliness token on ``key`` (undeclare it or close the session to drop it)."""
    return session.liveliness().declare_token(key)


def declare_worker_token(session: zenoh.Session, worker_id: str) -> zenoh.LivelinessToken:
    """Declare ``portal/workers/<worker_id>/alive``.

    The session should have been opened with ``lease_ms=WORKER_LEASE_MS`` so a
    hung worker disappears within about a second.
    """
    return declare_token(session, alive_key(worker_id))


@dataclass(frozen=True)
class RosterChange:
    """One roster change: ``member`` appeared (``alive``) or disappeared."""

    member: str
    alive: bool
    monotonic: float


class LivelinessRoster:
    """The set of live members under a liveliness key expression.

    The Zenoh callback only updates a set and a bounded change log under a
    lock and notifies a condition; it never blocks, calls user code or
    touches sessions.  Use :meth:`alive`, :meth:`wait_for` and
    :meth:`drain_changes` from your own threads.  Tokens already alive when
    the roster starts are reported too (``history=True``), asynchronously.
    """

    def __init__(self, session: zenoh.Session, key_expr: str,
                 member_of: Callable[[str], str | None], max_changes: int = 10_000) -> None:
        self._key_expr = key_expr
        self._member_of = member_of
        self._cond = threading.Condition(threading.Lock())
        self._alive: set[str] = set()
        self._changes: list[RosterChange] = []
        self._max_changes = max_changes
        self._lost_changes = 0
        self._subscriber = session.liveliness().declare_subscriber(
            key_expr, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        member = self._member_of(str(sample.key_expr))
        if member is None:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._cond:
            if alive == (member in self._alive):
                return
            if alive:
                self._alive.add(member)
            else:
                self._alive.discard(member)
            if len(self._changes) < self._max_changes:
                self._changes.append(RosterChange(member, alive, time.monotonic()))
            else:
                self._lost_changes += 1
            self._cond.notify_all()

    @property
    def key_expr(self) -> str:
        return self._key_expr

    def alive(self) -> frozenset[str]:
        """Members alive now."""
        with self._cond:
            return frozenset(self._alive)

    def drain_changes(self) -> list[RosterChange]:
        """Changes since the last call, oldest first."""
        with self._cond:
            changes, self._changes = self._changes, []
            if self._lost_changes:
                log.warning("roster %s: %d changes were not kept (drain more often)",
                            self._key_expr, self._lost_changes)
                self._lost_changes = 0
            return changes

    def wait_for(self, predicate: Callable[[frozenset[str]], bool],
                 timeout: float | None = None) -> bool:
        """Wait until ``predicate(alive set)`` is true; False on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not predicate(frozenset(self._alive)):
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return False
                self._cond.wait(remaining)
            return True

    def wait_alive(self, member: str, timeout: float | None = None) -> bool:
        return self.wait_for(lambda s: member in s, timeout)

    def wait_gone(self, member: str, timeout: float | None = None) -> bool:
        return self.wait_for(lambda s: member not in s, timeout)

    def close(self) -> None:
        """Undeclare the liveliness subscriber (call from your thread, not a callback)."""
        try:
            self._subscriber.undeclare()
        except zenoh.ZError as exc:
            log.debug("roster undeclare: %s", exc)

    def __enter__(self) -> "LivelinessRoster":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _worker_of(key: str) -> str | None:
    info = parse_key(key)
    if info is None or info.kind != "alive":
        return None
    return info.worker_id


def worker_roster(session: zenoh.Session) -> LivelinessRoster:
    """Roster of the shared workers (``portal/workers/*/alive``)."""
    return LivelinessRoster(session, alive_pattern(), _worker_of)
