"""Results on disk: JSON lines, appended one record at a time, read back to resume.

Only the parent process writes (each line with one ``write`` and a flush), so a run killed at
any moment leaves at most one torn last line; reading skips lines that do not parse (and says
how many), and the next append starts on a fresh line.

Records written before action costs were in the model have no cost: every domain then had
unit costs, so their cost is their steps, filled in as they are read (:func:`with_cost`).

Of two episode records of one key the first wins (a duplicate only comes of two runs racing on
one folder; either is a valid measurement). Of two references records of one key the newest
wins: a variant's references are run again when the rule that made them has changed
(:func:`portal_service.evaluation.run.references_outdated`), and the new row supersedes the old
one, which stays in the file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Iterable

RESULTS = "results.jsonl"
BOUNDS = "bounds.jsonl"
RUNS = "runs.jsonl"


class JsonLines:
    """An append-only JSON-lines file keyed by ``key(record)``: the first record of a key wins,
    or the last one if ``newest_wins``."""

    def __init__(self, path: Path, key: Callable[[dict], str], upgrade: Callable[[dict], dict] | None = None,
                 newest_wins: bool = False):
        self.path = Path(path)
        self.key = key
        self.newest_wins = newest_wins
        self.upgrade = upgrade or (lambda record: record)
        self.records: dict[str, dict] = {}
        self.bad_lines = 0
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                if not line.strip():
                    continue
                try:
                    record = self.upgrade(json.loads(line))
                    k = key(record)
                except (ValueError, KeyError, TypeError):
                    self.bad_lines += 1
                    continue
                self._keep(k, record)

    def __contains__(self, k: str) -> bool:
        return k in self.records

    def __len__(self) -> int:
        return len(self.records)

    def values(self) -> Iterable[dict]:
        return self.records.values()

    def append(self, record: dict) -> None:
        record = _finite(record)
        k = self.key(record)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n"
        with open(self.path, "a+b") as f:
            if f.tell() > 0:  # after a torn last line, start a fresh one
                f.seek(-1, 2)
                if f.read(1) != b"\n":
                    line = "\n" + line
            f.write(line.encode())
            f.flush()
        self._keep(k, record)

    def _keep(self, k: str, record: dict) -> None:
        if self.newest_wins:
            self.records[k] = record
        else:
            self.records.setdefault(k, record)


def _finite(value):
    """JSON has no inf or NaN: they are written as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


# field -> the field it equals in a record of unit-cost actions
_COST_OF_STEPS = {"cost": "steps", "exact_policy_cost": "exact_policy_steps"}


def with_cost(record: dict) -> dict:
    """``record`` with its cost fields; where one is missing (written before action costs were in
    the model, when all actions cost 1) it is the matching step count."""
    for cost, steps in _COST_OF_STEPS.items():
        if cost not in record and steps in record:
            record[cost] = record[steps]
    return record


def with_interval(record: dict) -> dict:
    """A references record with the exact search's interval: a solved one written before the
    interval was recorded has it, [value, value]. (An older unsolved one has none: it is run
    again, :func:`portal_service.evaluation.run.references_outdated`.)"""
    with_cost(record)
    if record.get("exact_status") == "solved" and "exact_lower" not in record:
        record["exact_lower"] = record["exact_upper"] = record.get("exact_value")
        record.setdefault("exact_stopped_by", None)
    return record


def episode_key(record: dict) -> str:
    """Cell key + episode: what a resumed run looks up."""
    return f"{record['cell']}#{int(record['episode'])}"


def bounds_key(record: dict) -> str:
    return f"{record['setting']}#{int(record['seed'])}"


def results_file(out: Path) -> JsonLines:
    return JsonLines(Path(out) / RESULTS, episode_key, with_cost)


def bounds_file(out: Path) -> JsonLines:
    return JsonLines(Path(out) / BOUNDS, bounds_key, with_interval, newest_wins=True)


def append_run(out: Path, meta: dict) -> None:
    path = Path(out) / RUNS
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        f.write(json.dumps(meta, separators=(",", ":")) + "\n")


def read_runs(out: Path) -> list[dict]:
    path = Path(out) / RUNS
    if not path.exists():
        return []
    runs = []
    for line in path.read_text().splitlines():
        try:
            runs.append(json.loads(line))
        except ValueError:
            continue
    return runs
