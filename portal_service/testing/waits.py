"""Waiting for events rather than for the clock: what one subscriber received, in arrival order,
and the canary that bounds an assertion that a message did NOT arrive.

A message that must not arrive cannot be waited for. Waiting a fixed time and then finding it
absent proves nothing on a slow machine: it may simply be late. The canary turns the absence into
an event: right after the forbidden message, a message that must arrive is sent on the same path
(the same session, the same key space, through the same links, so Zenoh delivers the two in the
order they were sent: reliable, same priority, one link at each hop). Once the canary is in,
everything sent before it on that path is in too, so a forbidden message that is not among what
came before the canary never came. The only bound is on the wait for the canary itself, which
must arrive: a canary that does not come fails the test (:class:`CanaryLost`), it never lets it
pass.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Generic, Sequence, TypeVar

T = TypeVar("T")

__all__ = ["Arrivals", "CanaryLost", "before_canary", "wait_until"]


class CanaryLost(TimeoutError):
    """The canary did not arrive within its bound: the path itself is broken, so nothing can be
    said of what else did or did not arrive on it."""


def wait_until(predicate: Callable[[], Any], timeout: float, step: float = 0.01) -> bool:
    """Whether ``predicate()`` came true within ``timeout`` seconds (asked every ``step``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


class Arrivals(Generic[T]):
    """What one subscriber received, in arrival order: pass the object itself as the Zenoh
    callback. ``decode`` turns a sample into what is kept (default: its payload's bytes)."""

    def __init__(self, decode: Callable[[Any], T] | None = None) -> None:
        self._decode = decode or (lambda sample: sample.payload.to_bytes())
        self._items: list[T] = []
        self._changed = threading.Condition()

    def __call__(self, sample: Any) -> None:
        item = self._decode(sample)
        with self._changed:
            self._items.append(item)
            self._changed.notify_all()

    def items(self) -> list[T]:
        """A copy of everything received so far, oldest first."""
        with self._changed:
            return list(self._items)

    def wait_for(self, predicate: Callable[[list[T]], Any], timeout: float) -> bool:
        """Whether ``predicate(items)`` came true within ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while not predicate(list(self._items)):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._changed.wait(left)
            return True


def before_canary(received: Callable[[], Sequence[T]], is_canary: Callable[[T], bool],
                  timeout: float, step: float = 0.01) -> list[T]:
    """What had arrived before the canary: the items of ``received()`` ahead of the first one
    ``is_canary`` accepts, once it is there. The canary must have been sent after the message
    whose absence is checked, on the same path; it must come within ``timeout`` seconds, or
    :class:`CanaryLost` is raised."""
    deadline = time.monotonic() + timeout
    while True:
        items = list(received())
        for index, item in enumerate(items):
            if is_canary(item):
                return items[:index]
        if time.monotonic() >= deadline:
            raise CanaryLost(f"the canary did not arrive within {timeout:g} s ({len(items)} other items did)")
        time.sleep(step)
