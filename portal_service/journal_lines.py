"""Append-only journals of JSON lines that survive a tear: serve's task journal and the robot's
journal of executed actions both read and write through here.

A line is one JSON object and its newline, written with one write and then fsynced: a line
ends in its newline once it is durable, and the writer acknowledges nothing before that. So

- reading, a complete line that is not a JSON object (damaged) is skipped and counted, and the
  lines after it are read; a last line without its newline (the writer died while writing it)
  was never acknowledged and is skipped too;
- writing, a file that ends in such a torn line is first cut back to its last newline, so no
  entry is ever appended to the end of a torn one (which would make both unreadable); a write
  that fails part-way is cut back the same way before its error is raised.
"""

from __future__ import annotations

import json
import logging
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)

_CHUNK = 64 * 1024


@dataclass
class JournalRead:
    """What a journal held: its entries in order, and what was skipped."""

    entries: list[dict] = field(default_factory=list)
    skipped: int = 0
    """Complete lines that are not a JSON object (damaged), skipped."""
    torn: bool = False
    """Whether the file ended in a line without its newline (never acknowledged), skipped."""


def read_lines(path: str | Path) -> JournalRead:
    """Every entry of a journal (none if there is no file); damaged lines are logged and counted."""
    path = Path(path)
    read = JournalRead()
    if not path.exists():
        return read
    *lines, tail = path.read_bytes().split(b"\n")
    read.torn = bool(tail)
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line.decode("utf-8"))
        except ValueError:  # includes a UnicodeDecodeError
            entry = None
        if isinstance(entry, dict):
            read.entries.append(entry)
        else:
            read.skipped += 1
            log.warning("%s: line %d is damaged; skipping it", path, number)
    if read.torn:
        log.warning("%s: the last line is torn (%d bytes without a newline); skipping it", path, len(tail))
    return read


def _complete_length(handle) -> int:
    """The length of the file up to and including its last newline (0 if it has none)."""
    end = handle.seek(0, os.SEEK_END)
    position = end
    while position > 0:
        start = max(0, position - _CHUNK)
        handle.seek(start)
        chunk = handle.read(position - start)
        newline = chunk.rfind(b"\n")
        if newline >= 0:
            return start + newline + 1
        position = start
    return 0


def cut_torn_tail(path: str | Path) -> int:
    """Cut a journal that ends in a torn line back to its last newline; the bytes cut (0 if the
    file is whole or absent)."""
    path = Path(path)
    if not path.exists():
        return 0
    with open(path, "r+b") as handle:
        end = handle.seek(0, os.SEEK_END)
        if end == 0:
            return 0
        handle.seek(end - 1)
        if handle.read(1) == b"\n":
            return 0
        keep = _complete_length(handle)
        handle.truncate(keep)
        handle.flush()
        os.fsync(handle.fileno())
    log.warning("%s: cut a torn last line (%d bytes) before appending", path, end - keep)
    return end - keep


def encode(entry: dict) -> bytes:
    return (json.dumps(entry, sort_keys=True) + "\n").encode("utf-8")


def _write_synced(handle, line: bytes) -> None:
    """Append one line and fsync it; on a failure part-way, cut the file back to where it was."""
    position = handle.seek(0, os.SEEK_END)
    try:
        handle.write(line)
        handle.flush()
        os.fsync(handle.fileno())
    except OSError:
        try:
            handle.truncate(position)
            handle.flush()
        except OSError:
            log.exception("could not cut back a failed journal write")
        raise


def _sync_folder(path: Path) -> None:
    """fsync the folder, so a journal file just created survives a crash with its name."""
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def append(path: str | Path, entry: dict) -> None:
    """Append one entry and sync it, opening and closing the file (a writer that writes seldom)."""
    path = Path(path)
    created = not path.exists()
    cut_torn_tail(path)
    with open(path, "ab") as handle:
        _write_synced(handle, encode(entry))
    if created:
        _sync_folder(path)


class JournalWriter:
    """A journal held open for appending; one lock around each write (shared by threads)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        created = not self.path.exists()
        cut_torn_tail(self.path)
        self._lock = threading.Lock()
        self._file = open(self.path, "ab")
        if created:
            _sync_folder(self.path)

    def write(self, entry: dict) -> None:
        line = encode(entry)
        with self._lock:
            _write_synced(self._file, line)

    def close(self) -> None:
        with self._lock:
            self._file.close()
