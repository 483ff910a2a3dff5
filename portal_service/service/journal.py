"""serve's journal: every accepted task and every action and observation, one JSON line each,
flushed and fsynced before the next action goes out, so a restarted serve knows exactly what
each robot executed.

Entries: ``{"kind": "task", "task", "submit"}`` (the TaskSubmit's fields),
``{"kind": "action", "task", "seq", "action"}`` (written before the action is published),
``{"kind": "observation", "task", "seq", "failed", "facts"}``, ``{"kind": "cancel", "task"}``
(written before serve answers that it cancelled the task) and ``{"kind": "end", "task",
"outcome"}``. The lines are read and written by :mod:`portal_service.journal_lines`: a
torn or damaged line is skipped and counted and the lines after it are read, and nothing is
appended after a torn line. An entry of a task whose own entry was lost is skipped the same way.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from portal_service.journal_lines import JournalWriter, read_lines

log = logging.getLogger(__name__)


@dataclass
class JournaledTask:
    task: str
    submit: dict
    actions: list[tuple[int, str]] = field(default_factory=list)
    observations: dict[int, dict] = field(default_factory=dict)
    ended: bool = False
    outcome: str = ""
    cancelled: bool = False

    def steps(self) -> list[tuple[int, str, dict | None]]:
        """(seq, action, observation or None) in order; only the last may lack its observation."""
        return [(seq, action, self.observations.get(seq)) for seq, action in self.actions]


class TaskJournal:
    """Append-only and shared by the task threads (one lock around each write)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._writer = JournalWriter(self.path)

    def write(self, entry: dict) -> None:
        self._writer.write(entry)

    def close(self) -> None:
        self._writer.close()

    @staticmethod
    def read(path: str | Path) -> dict[str, JournaledTask]:
        """Every task of a journal, in the order accepted (empty if there is no file)."""
        return read_tasks(path)[0]


def read_tasks(path: str | Path) -> tuple[dict[str, JournaledTask], int]:
    """Every task of a journal in the order accepted, and how many lines were skipped: damaged
    or torn ones, and entries that are not one of the kinds above or whose task was lost."""
    lines = read_lines(path)
    skipped = lines.skipped + int(lines.torn)
    tasks: dict[str, JournaledTask] = {}
    for entry in lines.entries:
        try:
            kind, task = entry["kind"], entry["task"]
            if kind == "task":
                tasks[task] = JournaledTask(task, dict(entry["submit"]))
            elif kind == "action":
                tasks[task].actions.append((int(entry["seq"]), str(entry["action"])))
            elif kind == "observation":
                tasks[task].observations[int(entry["seq"])] = entry
            elif kind == "cancel":
                tasks[task].cancelled = True
            elif kind == "end":
                tasks[task].ended = True
                tasks[task].outcome = str(entry.get("outcome", ""))
            else:
                raise KeyError(kind)
        except (ValueError, KeyError, TypeError):
            skipped += 1
            log.warning("%s: an entry of an unknown kind or task is skipped: %.200s", path, entry)
    if skipped:
        log.warning("%s: %d lines skipped; %d tasks read", path, skipped, len(tasks))
    return tasks, skipped
