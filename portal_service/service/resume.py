"""What a restarted ``portal serve`` reads from its journal: every task it had, as submitted.

:func:`resume_tasks` yields each journaled task with its submit; the server restarts those still
open (their journaled steps rebuild the belief, :mod:`.task_runner`). A task that was cancelled
but whose thread never wrote its end (serve died in between) is ended here, with its result
published, so its client hears of it; the ended and cancelled ones are remembered in
``finished`` (task -> (robot, outcome)), so a cancel repeated after the restart answers as the
first did.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Iterator

from portal_service.errors import ProblemError
from portal_service.model.simulator import Simulator
from portal_service.service.journal import JournaledTask, TaskJournal
from portal_service.scenarios.reference import ProblemRef
from portal_service.transport import task_keys
from portal_service.transport import task_messages as tm
from portal_service.transport.pubsub import MessagePublisher

log = logging.getLogger(__name__)


def resume_tasks(path: str | Path, journal: TaskJournal, session,
                 finished: dict[str, tuple[str, str]]) -> Iterator[tuple[tm.TaskSubmit, JournaledTask]]:
    for entry in TaskJournal.read(path).values():
        wire = {k: v for k, v in entry.submit.items() if k not in ("v", "type")}
        wire.setdefault("request", "")  # journaled before submits carried one
        submit = tm.TaskSubmit(**wire)
        if entry.ended or entry.cancelled:
            finished[entry.task] = (submit.robot, entry.outcome or "cancelled")
            if not entry.ended:  # cancelled, and serve died before the task's thread ended it
                _end_cancelled(entry, submit, journal, session)
        yield submit, entry


def _end_cancelled(entry: JournaledTask, submit: tm.TaskSubmit, journal: TaskJournal, session) -> None:
    executed = [name for _seq, name, obs in entry.steps() if obs is not None]
    try:
        problem = ProblemRef.from_wire(submit.problem).load()
        cost = Simulator(problem).plan_cost([problem.task.action_index[name] for name in executed])
    except (ProblemError, ValueError, OSError, KeyError):
        cost = 0.0  # the problem no longer loads: the steps are still known
    journal.write({"kind": "end", "task": entry.task, "outcome": "cancelled", "steps": len(executed)})
    result = tm.TaskResult(task=entry.task, outcome="cancelled", reason="", steps=len(executed),
                           cost=float(cost), seconds=0.0, stamp=time.time())
    MessagePublisher(session, task_keys.result_key(submit.robot), tm.TaskResult).publish(result)
