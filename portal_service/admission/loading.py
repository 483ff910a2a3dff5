"""A problem built only once a child process has shown that it parses and grounds within the
limits: a wall-time limit, a memory limit, and then its grounded size and estimated memory.

The child (``admission/load_child.py``, a fresh interpreter started with ``subprocess``, so no
lock or thread of the caller is inherited) sets its own address-space and CPU limits, builds
the problem as the caller will and answers with its sizes as one JSON line: nothing comes back
by pickle, and the caller's memory never holds a problem that was too large. The caller builds
the problem again only if the child's answer is within every limit: a built problem is not
sent back, because rebuilding it costs about what the child measured (a few hundredths of a
second for the built-ins, well under what starting the child costs) and bounded by the limits
it passed, while sending it back would need the whole grounded task serialised and trusted.

A :class:`ProblemLoader` runs at most ``limits.concurrent_loads`` children at once, so a flood
of requests cannot start a flood of processes; a wait for a slot or for the child ends at once
when the caller's ``cancel`` event is set (the child is killed).
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from portal_service.admission.sizes import ProblemSizes, check_sizes
from portal_service.errors import LimitError, PortalError, ProblemError
from portal_service.limits import DEFAULT_LIMITS, Limits
from portal_service.model.problem import Problem, ProblemFiles
from portal_service.scenarios.reference import ProblemRef

log = logging.getLogger(__name__)

POLL_SECONDS = 0.05
"""How often a wait looks at the caller's cancel event and the child's memory."""
AT_MEMORY_LIMIT_GRACE = 1.0
"""Seconds a child whose address space has reached its limit gets to report that itself: an
interpreter out of memory can also spin on failing allocations instead of raising."""
AT_LIMIT_MARGIN = 16 * 1024 * 1024
"""An address space within this of the limit counts as having reached it."""
_CHILD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class LoadCancelled(PortalError):
    """The caller cancelled a load before it finished (its child process was killed)."""


def _where(ref: ProblemRef) -> str:
    return ref.label if ref.kind != "folder" else ref.name


def _vm_peak(pid: int) -> int | None:
    """The peak address space of a process in bytes (Linux), or None if it cannot be read."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    for line in status.splitlines():
        if line.startswith("VmPeak:"):
            return int(line.split()[1]) * 1024
    return None


def check_texts(ref: ProblemRef, limits: Limits) -> None:
    """The three files' sizes (texts inline, or a folder's files) and the ``:init`` overrides'
    count, before a process is started for them."""
    if len(ref.init) > limits.init_literals:
        raise LimitError("init_literals", f"init literals {len(ref.init)} is over the limit {limits.init_literals}")
    names = ("domain.pddl", "problem.pddl", "uncertainty.toml")
    if ref.kind == "inline":
        for name, text in zip(names, ref.texts):
            size = len(text.encode("utf-8"))
            if size > limits.file_bytes:
                raise LimitError("file_bytes", f"{size} bytes is over the limit {limits.file_bytes}", name)
    elif ref.kind == "folder":
        for name in names:
            path = Path(ref.name) / name
            size = path.stat().st_size if path.is_file() else 0
            if size > limits.file_bytes:
                raise LimitError("file_bytes", f"{size} bytes is over the limit {limits.file_bytes}", path)


class ProblemLoader:
    """Builds problems within ``limits``; one per process that admits requests."""

    def __init__(self, limits: Limits = DEFAULT_LIMITS):
        self.limits = limits
        self._slots = threading.BoundedSemaphore(limits.concurrent_loads)
        self._lock = threading.Lock()
        self._running: set[int] = set()

    def running(self) -> int:
        """Child processes loading now."""
        with self._lock:
            return len(self._running)

    # ---- what the callers use -----------------------------------------------------------

    def check(self, ref: ProblemRef, cancel: threading.Event | None = None) -> ProblemSizes:
        """The sizes of ``ref``'s problem (``:init`` overrides applied), found in a child process;
        LimitError over a limit, ProblemError if it is not a valid problem."""
        return self._check(ref, cancel)

    def load(self, ref: ProblemRef, particles: int = 0,
             cancel: threading.Event | None = None) -> tuple[Problem, ProblemSizes]:
        """``ref``'s problem and its sizes, built here once the child found it within the limits
        (its estimated memory counted with ``particles`` at the root)."""
        if ref.kind == "folder":
            ProblemFiles.folder(ref.name)  # not a folder, or no uncertainty file: its own error
        sizes = self._check(ref, cancel)
        check_sizes(sizes, self.limits, particles, _where(ref))
        return ref.load(), sizes

    # ---- the child ----------------------------------------------------------------------

    def _check(self, ref: ProblemRef, cancel: threading.Event | None) -> ProblemSizes:
        check_texts(ref, self.limits)
        where = _where(ref)
        while not self._slots.acquire(timeout=POLL_SECONDS):
            if cancel is not None and cancel.is_set():
                raise LoadCancelled(f"{where}: cancelled while waiting to be loaded")
        try:
            if cancel is not None and cancel.is_set():
                raise LoadCancelled(f"{where}: cancelled while waiting to be loaded")
            return self._run_child(ref.fields(), where, cancel)
        finally:
            self._slots.release()

    def _run_child(self, fields: dict, where: str, cancel: threading.Event | None) -> ProblemSizes:
        limits = self.limits
        request = json.dumps({"problem": fields, "memory_bytes": int(limits.load_memory_mb * 1024 * 1024),
                              "cpu_seconds": math.ceil(limits.load_seconds) + 1})
        command = [sys.executable, "-m", "portal_service.admission.load_child"]
        started = time.perf_counter()
        proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                env={**os.environ, **_CHILD_ENV}, encoding="utf-8",
                                errors="replace")
        log.debug("loading %s in child %d: %s", where, proc.pid, " ".join(command))
        pending: str | None = request
        with self._lock:
            self._running.add(proc.pid)
        memory = int(limits.load_memory_mb * 1024 * 1024)
        at_limit_since: float | None = None
        try:
            while True:
                now = time.perf_counter()
                left = limits.load_seconds - (now - started)
                if at_limit_since is None and (_vm_peak(proc.pid) or 0) >= memory - AT_LIMIT_MARGIN:
                    at_limit_since = now
                if at_limit_since is not None and (now - at_limit_since > AT_MEMORY_LIMIT_GRACE or left <= 0):
                    raise self._out_of_memory(where)
                if left <= 0:
                    raise LimitError("load_seconds", f"parsing and grounding it took longer than the limit of "
                                                     f"{limits.load_seconds:g} s", where)
                if cancel is not None and cancel.is_set():
                    raise LoadCancelled(f"{where}: cancelled while being loaded")
                try:
                    stdout, stderr = proc.communicate(pending, timeout=min(POLL_SECONDS, left))
                    break
                except subprocess.TimeoutExpired:
                    pending = None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
            with self._lock:
                self._running.discard(proc.pid)
        return self._answer(proc.returncode, stdout, stderr, where)

    def _out_of_memory(self, where: str) -> LimitError:
        return LimitError("load_memory_mb", f"parsing and grounding it needs more memory than the limit of "
                                            f"{self.limits.load_memory_mb:g} MiB", where)

    def _answer(self, code: int, stdout: str, stderr: str, where: str) -> ProblemSizes:
        limits = self.limits
        lines = stdout.strip().splitlines()
        try:
            reply = json.loads(lines[-1]) if lines else None
        except ValueError:
            reply = None
        if not isinstance(reply, dict):
            if code == -signal.SIGXCPU:
                raise LimitError("load_seconds", f"parsing and grounding it took more CPU time than the limit of "
                                                 f"{limits.load_seconds:g} s", where)
            said = stderr.strip().splitlines()[-1] if stderr.strip() else "nothing"
            how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            raise ProblemError(where, f"could not be loaded: its loading process ended with {how} ({said})")
        if reply.get("ok"):
            return ProblemSizes.from_fields(reply["sizes"])
        if reply.get("kind") == "memory":
            raise self._out_of_memory(where)
        if reply.get("kind") == "problem":
            raise ProblemError(reply.get("path") or where, str(reply.get("message", "")))
        log.debug("the loading process of %s failed: %s", where, stderr)
        raise ProblemError(where, f"could not be loaded: {reply.get('message', '')}")


def load_within_limits(ref: ProblemRef, limits: Limits = DEFAULT_LIMITS) -> tuple[Problem, ProblemSizes]:
    """:meth:`ProblemLoader.load` with a loader of its own (a command that loads one problem)."""
    return ProblemLoader(limits).load(ref)
