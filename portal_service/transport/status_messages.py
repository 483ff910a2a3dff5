"""The service's status (the task interface's schema version): what ``portal status`` prints
and the live Foxglove view's ``/service/status`` channel shows.

A query on ``portal/tasks/status`` (:data:`.keys.STATUS_KEY`) is answered by ``portal serve``
with one :class:`ServiceStatus`: its robots with their task and step, its tasks, the workers
alive with their jobs in flight and done, the jobs waiting for a worker and the jobs answered
per second. :func:`service_status` builds one from the figures serve has; :func:`reply_status`
answers a query with it; :func:`query_status` is the client side. :class:`JobRate` turns a
running count of answered jobs into jobs per second over a sliding window.
"""

from __future__ import annotations

import collections
import time
from typing import Any, ClassVar, Iterable, Mapping

import zenoh

from .errors import TransportError
from .fields import MAX_MAP_ENTRIES, MAX_MAP_KEY_LEN, MAX_TEXT_LEN, detail_map, integer, number, scalar_map, wall_time
from .keys import STATUS_KEY
from .message_types import wire_message
from .task_messages import TaskMessage, decode_task

__all__ = ["ServiceStatus", "JobRate", "StatusUnavailable", "service_status", "reply_status", "query_status",
           "status_view", "VIEW_SCHEMA", "RATE_WINDOW"]

RATE_WINDOW = 10.0  # seconds over which jobs per second are counted
VIEW_SCHEMA = "portal.ServiceStatus"  # the JSON view's schema (schemas/portal.ServiceStatus.json)


@wire_message
class ServiceStatus(TaskMessage):
    """What a running ``portal serve`` is doing (the answer to a query on ``portal/tasks/status``)."""

    TYPE: ClassVar[str] = "ServiceStatus"

    robots: dict[str, tuple[str, ...]] = detail_map("robot -> [task id, task status, steps done] of its current or "
                                                    "last task")
    tasks: dict[str, tuple[str, ...]] = detail_map("task id -> [robot, status, steps, outcome]")
    workers: dict[str, int | float | str | bool] = scalar_map("worker alive -> jobs it has in flight now")
    jobs_done: dict[str, int | float | str | bool] = scalar_map("worker -> jobs it has answered since serve started")
    queued: int = integer("jobs waiting for a free worker slot", minimum=0)
    jobs_per_second: float = number("jobs answered per second over the last window", minimum=0.0)
    window: float = number("that window, seconds", minimum=0.0)
    uptime: float = number("seconds since serve started", minimum=0.0)
    stamp: float = wall_time()


class StatusUnavailable(TransportError):
    """No service answered a status query in time, or its answer was not a ServiceStatus."""


class JobRate:
    """Jobs per second over the last ``window`` seconds, from a running count of answered jobs
    (:meth:`update` with the count now; the clock is passed in so tests need not wait)."""

    def __init__(self, window: float = RATE_WINDOW) -> None:
        if not window > 0:
            raise ValueError("window must be > 0")
        self.window = float(window)
        self._samples: collections.deque[tuple[float, int]] = collections.deque()

    def update(self, done: int, now: float | None = None) -> float:
        now = time.monotonic() if now is None else now
        self._samples.append((now, int(done)))
        while len(self._samples) > 2 and self._samples[1][0] <= now - self.window:
            self._samples.popleft()
        (t0, n0), (t1, n1) = self._samples[0], self._samples[-1]
        return max(n1 - n0, 0) / (t1 - t0) if t1 > t0 else 0.0


def _bounded(mapping: Mapping[str, Any]) -> dict[str, Any]:
    """At most the first MAX_MAP_ENTRIES entries, keys and strings cut to the wire's limits."""
    out: dict[str, Any] = {}
    for key, value in list(mapping.items())[:MAX_MAP_ENTRIES]:
        if isinstance(value, (list, tuple)):
            value = tuple(str(v)[:MAX_TEXT_LEN] for v in value)
        out[str(key)[:MAX_MAP_KEY_LEN]] = value
    return out


def service_status(*, tasks: Mapping[str, tuple[str, str, int, str]], workers_alive: Iterable[str],
                   in_flight: Mapping[str, int], answered: Mapping[str, int], queued: int,
                   jobs_per_second: float, window: float, uptime: float) -> ServiceStatus:
    """A ServiceStatus from serve's figures: ``tasks`` is task id -> (robot, status, steps,
    outcome) in the order the tasks were accepted (a robot's last one names its current task);
    ``workers_alive`` the roster; ``in_flight`` and ``answered`` jobs per worker (a worker alive
    missing from ``in_flight`` has none); ``queued`` the jobs waiting for a slot."""
    robots: dict[str, tuple[str, ...]] = {}
    for task, (robot, status, steps, _outcome) in tasks.items():
        robots[robot] = (task, status, str(steps))
    return ServiceStatus(
        robots=_bounded(robots),
        tasks=_bounded({task: (robot, status, str(steps), outcome)
                        for task, (robot, status, steps, outcome) in list(tasks.items())[-MAX_MAP_ENTRIES:]}),
        workers=_bounded({w: int(in_flight.get(w, 0)) for w in sorted(workers_alive)}),
        jobs_done=_bounded({w: int(n) for w, n in sorted(answered.items())}),
        queued=int(queued), jobs_per_second=float(jobs_per_second), window=float(window), uptime=float(uptime),
        stamp=time.time())


def reply_status(query: Any, status: ServiceStatus) -> None:
    """Answer a query on ``portal/tasks/status`` with ``status`` (serve's loop calls this)."""
    query.reply(STATUS_KEY, status.encode())


def query_status(session: Any, timeout: float = 5.0) -> ServiceStatus:
    """Ask the service for its status. Raises :class:`StatusUnavailable` if none answers
    within ``timeout`` seconds (a query sent before the mesh knows the queryable is asked again)."""
    deadline = time.monotonic() + timeout
    last_error = "no service answered"
    while True:
        left = deadline - time.monotonic()
        for reply in session.get(STATUS_KEY, timeout=max(min(left, 2.0), 0.05),
                                 consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is None:
                last_error = f"error reply: {reply.err.payload.to_string()[:200]}"
                continue
            try:
                return decode_task(bytes(reply.ok.payload), ServiceStatus)  # type: ignore[return-value]
            except TransportError as exc:
                last_error = f"not a ServiceStatus: {exc}"
        if time.monotonic() >= deadline:
            raise StatusUnavailable(f"{STATUS_KEY}: {last_error} within {timeout:g} s (is portal serve running?)")
        time.sleep(0.05)


def status_view(status: ServiceStatus) -> dict[str, Any]:
    """The status as Foxglove shows it (``portal.ServiceStatus`` JSON): tables as arrays of
    objects, the figures a plot follows (``.queued``, ``.jobs_per_second``, ``.workers_alive``)
    at the top level."""
    sec = int(status.stamp)
    return {
        "timestamp": {"sec": sec, "nsec": min(int(round((status.stamp - sec) * 1e9)), 999_999_999)},
        "workers_alive": len(status.workers),
        "jobs_in_flight": sum(int(n) for n in status.workers.values()),
        "queued": status.queued,
        "jobs_per_second": status.jobs_per_second,
        "window": status.window,
        "uptime": status.uptime,
        "robots": [{"robot": robot, "task": _at(row, 0), "status": _at(row, 1), "step": _int(_at(row, 2))}
                   for robot, row in status.robots.items()],
        "workers": [{"worker": w, "alive": w in status.workers, "in_flight": int(status.workers.get(w, 0)),
                     "done": int(status.jobs_done.get(w, 0))}
                    for w in sorted(set(status.workers) | set(status.jobs_done))],
        "tasks": [{"task": task, "robot": _at(row, 0), "status": _at(row, 1), "steps": _int(_at(row, 2)),
                   "outcome": _at(row, 3)} for task, row in status.tasks.items()],
    }


def _at(row: Any, i: int) -> str:
    return str(row[i]) if isinstance(row, tuple) and len(row) > i else ""


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        return 0
