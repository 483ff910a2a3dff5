"""Receiver helpers: counting dropped messages (rate-limited logs) and tracking sequence numbers.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from enum import Enum

log = logging.getLogger(__name__)


class DropCounter:
    """Thread-safe counts of dropped messages by (key, reason).

    :meth:`record` logs a warning for the first drop of each (key, reason)
    and then at most one summary warning per ``log_interval`` seconds, so a
    flood of garbage cannot flood the log.  It never raises and never blocks
    for long, so it may be called from Zenoh callbacks.
    """

    def __init__(self, name: str = "transport", log_interval: float = 5.0,
                 logger: logging.Logger | None = None) -> None:
        self.name = name
        self.log_interval = float(log_interval)
        self._log = logger or log
        self._lock = threading.Lock()
        self._counts: dict[tuple[str, str], int] = {}
        self._last_log: dict[tuple[str, str], float] = {}
        self._unlogged: dict[tuple[str, str], int] = {}

    def record(self, key: str, reason: str, detail: str = "") -> int:
        """Count one drop; returns the new count for (key, reason)."""
        now = time.monotonic()
        ident = (key, reason)
        with self._lock:
            count = self._counts.get(ident, 0) + 1
            self._counts[ident] = count
            last = self._last_log.get(ident)
            if last is not None and now - last < self.log_interval:
                self._unlogged[ident] = self._unlogged.get(ident, 0) + 1
                return count
            suppressed = self._unlogged.pop(ident, 0)
            self._last_log[ident] = now
        more = f" (+{suppressed} similar drops not logged)" if suppressed else ""
        self._log.warning("%s: dropped message on %s (%s): %s; %d so far%s",
                          self.name, key, reason, detail or "-", count, more)
        return count

    def counts(self) -> dict[tuple[str, str], int]:
        """Snapshot of counts by (key, reason)."""
        with self._lock:
            return dict(self._counts)

    def by_key(self) -> dict[str, int]:
        """Snapshot of counts summed by key."""
        out: dict[str, int] = {}
        for (key, _reason), count in self.counts().items():
            out[key] = out.get(key, 0) + count
        return out

    def by_reason(self) -> dict[str, int]:
        """Snapshot of counts summed by reason."""
        out: dict[str, int] = {}
        for (_key, reason), count in self.counts().items():
            out[reason] = out.get(reason, 0) + count
        return out

    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())


class SeqVerdict(str, Enum):
    """What :meth:`SeqTracker.check` decided about one (episode, seq)."""

    NEW = "new"                    # first seq seen of a new (or the first) episode
    NEXT = "next"                  # seq == last + 1
    GAP = "gap"                    # seq > last + 1 (accepted; some seqs never arrived)
    DUPLICATE = "duplicate"        # seq == last (rejected)
    OUT_OF_ORDER = "out_of_order"  # seq < last (rejected)
    STALE_EPISODE = "stale_episode"  # an episode that was already left (rejected)

    @property
    def accepted(self) -> bool:
        return self in (SeqVerdict.NEW, SeqVerdict.NEXT, SeqVerdict.GAP)


class SeqTracker:
    """Detect duplicate and out-of-order seqs of one stream, per episode.

    A new episode id resets the expectation; the last ``remember`` episode
    ids that were left are rejected as stale if a late message arrives.
    """

    def __init__(self, remember: int = 16) -> None:
        self._lock = threading.Lock()
        self._episode: str | None = None
        self._last: int | None = None
        self._old: deque[str] = deque(maxlen=remember)

    def check(self, episode: str, seq: int) -> SeqVerdict:
        """Classify (episode, seq) and, when accepted, remember it as the last."""
        with self._lock:
            if episode != self._episode:
                if episode in self._old:
                    return SeqVerdict.STALE_EPISODE
                if self._episode is not None:
                    self._old.append(self._episode)
                self._episode, self._last = episode, seq
                return SeqVerdict.NEW
            assert self._last is not None
            if seq == self._last:
                return SeqVerdict.DUPLICATE
            if seq < self._last:
                return SeqVerdict.OUT_OF_ORDER
            verdict = SeqVerdict.NEXT if seq == self._last + 1 else SeqVerdict.GAP
            self._last = seq
            return verdict

    @property
    def episode(self) -> str | None:
        with self._lock:
            return self._episode

    @property
    def last_seq(self) -> int | None:
        with self._lock:
            return self._last
