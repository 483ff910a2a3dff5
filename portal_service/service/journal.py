"""serve's journal: every accepted task and every action and observation, one JSON line each,
flushed and fsynced before the next action goes out, so a restarted serve knows exactly what
each robot executed.

Entries: ``{"kind": "task", "task", "submit"}`` (the TaskSubmit's fields),
``{"kind": "action", "task", "seq", "action"}`` (written before the action is published),
``{"kind": "observation", "task", "seq", "failed", "facts"}``, ``{"kind": "cancel", "task"}``
(written before serve answers that it cancelled the task) and ``{"kind": "end", "task",
"outcome"}``. A torn last line (the process died while writing it) is ignored: everything
before it is complete.
"""

from __future__ import annotations

import json
import logging
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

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
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._file = open(self.path, "a", encoding="utf-8")

    def write(self, entry: dict) -> None:
        line = json.dumps(entry, sort_keys=True) + "\n"
        with self._lock:
            self._file.write(line)
            self._file.flush()
            os.fsync(self._file.fileno())

    def close(self) -> None:
        with self._lock:
            self._file.close()

    @staticmethod
    def read(path: str | Path) -> dict[str, JournaledTask]:
        """Every task of a journal, in the order accepted (empty if there is no file)."""
        path = Path(path)
        tasks: dict[str, JournaledTask] = {}
        if not path.exists():
            return tasks
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            try:
                entry = json.loads(line)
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
            except (ValueError, KeyError, TypeError):
                log.warning("%s: line %d is torn or unknown; ignoring it and what follows", path, number)
                break
        return tasks
