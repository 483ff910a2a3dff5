"""Task definitions over Zenoh: the owner of a task answers ``portal/tasks/<task>/definition``
with the task's :class:`ProblemSource`, and a worker that meets an unknown task asks for it
(the asking side is :mod:`portal_service.transport.definition_query`, re-exported here).

The owner (a coordinator, or ``portal serve`` for every task it accepted) registers each task it
plans with one :class:`TaskDefinitions`; a query for a task it does not own gets no reply from
it (another owner may have it), and a malformed key gets an error reply. The Zenoh callback
only looks the encoded source up in a dict under a lock and replies.
"""

from __future__ import annotations

import logging
import threading

from portal_service.model.problem import Problem
from portal_service.scenarios.reference import ProblemRef
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.definition_query import DEFINITION_TIMEOUT, fetch_definition

__all__ = ["TaskDefinitions", "source_of", "fetch_definition", "DEFINITION_TIMEOUT"]

log = logging.getLogger(__name__)


def source_of(ref: ProblemRef) -> m.ProblemSource:
    """The ProblemSource of a problem: a built-in by its generator options, a folder by its three
    files inline (MessageError if one is over the size limit)."""
    return m.ProblemSource(**ref.wire())


class TaskDefinitions:
    """The queryable that hands out the definitions of the tasks registered with it."""

    def __init__(self, session):
        self._lock = threading.Lock()
        self._payloads: dict[str, bytes] = {}
        self.drops = m.DropCounter("task_definitions")
        self.answered = 0
        self._queryable = session.declare_queryable(keys.definitions_pattern(), self._on_query)

    def register(self, task: str, source: m.ProblemSource) -> None:
        """Answer for ``task`` from now on (its content hash, as
        :meth:`~portal_service.scenarios.reference.ProblemRef.content_hash` names the source's problem)."""
        payload = source.encode()
        with self._lock:
            self._payloads[keys.validate_task(task)] = payload

    def register_problem(self, problem: Problem, source: m.ProblemSource) -> None:
        self.register(problem.problem_id, source)

    def unregister(self, task: str) -> None:
        with self._lock:
            self._payloads.pop(task, None)

    def tasks(self) -> list[str]:
        with self._lock:
            return sorted(self._payloads)

    def _on_query(self, query) -> None:
        key = str(query.key_expr)
        info = keys.parse_key(key)
        if info is None or info.kind != "definition":
            self.drops.record(key, "malformed", "not a task definition key")
            query.reply_err(b"not a task definition key")
            return
        with self._lock:
            payload = self._payloads.get(info.task)
        if payload is None:
            return  # not ours: the owner of that task answers
        query.reply(key, payload)
        with self._lock:
            self.answered += 1

    def close(self) -> None:
        try:
            self._queryable.undeclare()
        except Exception:  # undeclaring after the session closed is harmless
            pass
