"""A Python child process for tests that need a second real process (a Zenoh peer, a router, a
recorder): its stdout lines can be awaited with a timeout; ``wait_until`` (from
:mod:`portal_service.testing.waits`), for any other event such a test waits for; and the
processes running, read from /proc."""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

from portal_service.testing.waits import wait_until

__all__ = ["Child", "alive", "live_children", "wait_until"]

REPO = Path(__file__).resolve().parents[1]
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (exists and is not a zombie)."""
    stat = _stat(pid)
    return stat is not None and stat[0] != "Z"


def live_children(parent: int) -> list[int]:
    """The running processes whose parent is ``parent``."""
    found = []
    for entry in os.listdir("/proc"):
        stat = _stat(int(entry)) if entry.isdigit() else None
        if stat is not None and stat[0] != "Z" and int(stat[1]) == parent:
            found.append(int(entry))
    return found


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command name (state, parent, ...), or None."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


class Child:
    """``python ARGV...`` in the repository; stdout lines are readable with a timeout. Its stdin
    is a pipe from the test, closed when the test stops it (or dies): a child that must stay up
    until then waits on ``sys.stdin.read()``, never on the clock."""

    expect_timeout = 10.0  # default for expect()

    def __init__(self, argv: list[str], **env: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1", **env)
        self.proc = subprocess.Popen([sys.executable, *argv], cwd=REPO, env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.lines: queue.Queue[str] = queue.Queue()
        self.stdout: list[str] = []  # every stdout line, ANSI colours removed
        self.stderr: list[str] = []
        self._readers = [threading.Thread(target=self._pump, args=(stream, sink), daemon=True)
                         for stream, sink in ((self.proc.stdout, self._stdout_line),
                                              (self.proc.stderr, self.stderr.append))]
        for reader in self._readers:
            reader.start()

    @classmethod
    def python(cls, code: str, *args: str) -> "Child":
        """The child running a code string (``python -c CODE ARGS...``)."""
        return cls(["-c", textwrap.dedent(code), *args])

    def _stdout_line(self, line: str) -> None:
        self.stdout.append(ANSI.sub("", line))
        self.lines.put(line)

    @staticmethod
    def _pump(stream, sink) -> None:
        for line in stream:
            sink(line.rstrip("\n"))

    def expect(self, prefix: str, timeout: float | None = None) -> str:
        """The next stdout line starting with ``prefix``; fails after the timeout, or as soon as
        the child's stdout has closed with no such line left."""
        limit = self.expect_timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if not self._readers[0].is_alive() and self.lines.empty():
                    break  # its stdout is closed and every line of it has been read
                continue
            if line.startswith(prefix):
                return line
        raise AssertionError(f"no {prefix!r} line from child within {limit} s; rc={self.proc.poll()} "
                             f"stderr={self.stderr[-20:]}")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        self._close_stdin()

    def _close_stdin(self) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass  # the child is gone: the pipe may be broken

    def stop(self) -> int:
        """SIGTERM (SIGKILL after 10 s); the exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        code = self.proc.wait(timeout=10)
        self._close_stdin()
        return code
