"""Asking for a task's definition: a worker that meets a job of a task it has not seen queries
``portal/tasks/<task>/definition``, and the task's owner answers with its :class:`ProblemSource`
(the owner's side is ``service/task_definitions.TaskDefinitions``)."""

from __future__ import annotations

from . import keys
from . import messages as m

DEFINITION_TIMEOUT = 5.0  # seconds a worker waits for a definition before answering "error"


def fetch_definition(session, task: str, drops: m.DropCounter,
                     timeout: float = DEFINITION_TIMEOUT) -> m.ProblemSource | None:
    """Ask for ``task``'s definition; the first valid reply, or None (invalid ones are counted)."""
    key = keys.definition_key(task)
    for reply in session.get(key, timeout=timeout):
        sample = reply.ok
        if sample is None:
            drops.record(key, "error_reply", bytes(reply.err.payload)[:200].decode("utf-8", "replace"))
            continue
        source = m.decode_or_drop(bytes(sample.payload), m.ProblemSource, key, drops)
        if source is not None:
            return source
    return None
