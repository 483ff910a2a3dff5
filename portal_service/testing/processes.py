"""The real ``portal up`` as the fault tests and the fault benchmark start it, and how they find
its parts: one scenario, one command line, one process finder for both."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

# Small enough that an episode ends in seconds, large enough that it plans more than once.
FAULT_SCENARIO = ["--scenario", "office", "--locations", "2", "--variance", "low", "--seed", "2"]


def up_argv(out: Path, robot: str, *extra: str) -> list[str]:
    """``portal up`` of :data:`FAULT_SCENARIO` for ``robot``, recording to ``out`` and writing its
    summary to ``out/up.json``. Its parts carry ``--robot NAME`` right after the scenario, which
    :func:`pids` patterns rely on."""
    return [sys.executable, "-m", "portal_service.cli", "up", *FAULT_SCENARIO, "--robot", robot,
            "--out-dir", str(out), "--json", str(out / "up.json"), *extra]


def pids(pattern: str) -> list[int]:
    """Process ids whose command line matches ``pattern`` (``pgrep -f``)."""
    found = subprocess.run(["pgrep", "-f", "--", pattern], capture_output=True, text=True)
    return [int(p) for p in found.stdout.split()]
