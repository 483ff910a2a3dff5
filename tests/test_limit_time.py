"""`portal bounds --time-limit T` answers within a few seconds of T, the clairvoyant bound first.

The problem cannot close within a short limit: colorballs-like, a 3 x 3 grid, two balls of two
colours each in an unknown cell (324 worlds), knowledge flags for what was seen and read
(tests/limit_problems.py). With its distances by Dijkstra in the state space the exact search
runs into the limit; with them by Fast Downward (``--max-states 1``: every distance a planner
call) the distances alone, the clairvoyant bound's included, take longer than the limit. Each
search alone (``--search exact``, ``--search beliefs``) and both at once (the default) keep it.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import write_problem
from limit_problems import colorballs

LIMIT = 5.0
# Process start, imports and grounding, the policy completion's grace (2 s) and a loaded machine.
SLACK = 7.0


@pytest.fixture(scope="module")
def balls(tmp_path_factory):
    return write_problem(tmp_path_factory.mktemp("colorballs"), *colorballs(3, 2))


def _bounds(folder, *extra: str) -> tuple[float, list[str]]:
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "portal_service.cli", "bounds", str(folder),
                           "--time-limit", str(LIMIT), *extra], capture_output=True, text=True,
                          timeout=LIMIT + 120)
    assert done.returncode == 0, done.stderr
    return time.perf_counter() - started, done.stdout.splitlines()


@pytest.mark.parametrize("options", [(), ("--max-states", "1"), ("--search", "beliefs"), ("--search", "exact")],
                         ids=["both", "fast-downward", "beliefs", "exact"])
def test_an_open_problem_answers_within_the_limit(balls, options):
    seconds, lines = _bounds(balls, *options)
    assert seconds < LIMIT + SLACK, (seconds, lines)
    assert lines[0].startswith("clairvoyant bound"), lines
    assert "stopped by the time limit of 5 s" in lines[1], lines
    lower, upper = lines[1].split("[", 1)[1].split("]", 1)[0].split(", ")
    # A clairvoyant bound cut short says "at least" and over how many worlds; either way the
    # interval's lower end is never below it.
    clairvoyant = float(re.search(r"(?:world\): |at least )([0-9.]+)", lines[0]).group(1))
    assert float(lower) >= clairvoyant - 1e-4
    assert upper == "inf" or float(upper) >= float(lower)


def test_the_clairvoyant_bound_is_said_before_the_search(balls):
    """Read as it is printed: the first line arrives while the search still runs (the process is
    killed then, as a user would), and it is the clairvoyant bound."""
    process = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "bounds", str(balls),
                                "--time-limit", "300"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = process.stdout.readline()
        assert process.poll() is None, "the run ended before it could be killed"
    finally:
        process.kill()
        process.communicate(timeout=30)
    assert first.startswith("clairvoyant bound (expected optimal cost knowing the world): "), first
    assert float(first.rsplit(" ", 1)[1]) > 0


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except FileNotFoundError:
        return []


def test_a_killed_bounds_leaves_no_search_holding_its_output(balls):
    """kill -9 of ``portal bounds`` while its searches run: they die with it, so whoever reads its
    output sees the end at once, not when the searches' own time limit (300 s) runs out."""
    process = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "bounds", str(balls),
                                "--time-limit", "300"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        process.stdout.readline()  # the clairvoyant bound: the searches start after it
        deadline = time.monotonic() + 60
        while not _children(process.pid) and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        searches = _children(process.pid)
        assert searches, "no search process started within 60 s"
        process.kill()
        process.communicate(timeout=30)  # before: the searches held the pipes for their 300 s
        gone = time.monotonic() + 10
        while any(Path(f"/proc/{c}").exists() for c in searches) and time.monotonic() < gone:
            time.sleep(0.05)
        assert not any(Path(f"/proc/{c}").exists() for c in searches), "a search outlived its command"
    finally:
        process.kill()
        for child in _children(process.pid):
            os.kill(child, signal.SIGKILL)
