"""Bad input gives one clean line and exit code 2: every folder under tests/broken, and bad flags.

Folders named ``warning_*`` are accepted with a modelling warning instead (exit 0, one
``warning:`` line; exit 2 with ``--strict``).

Runs the real ``portal`` command as a subprocess, so what is tested is what a user sees.
"""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

BROKEN = Path(__file__).parent / "broken"
FOLDERS = sorted(p.name for p in BROKEN.iterdir() if p.is_dir())
WARNING_CASES = [c for c in FOLDERS if c.startswith("warning_")]
CASES = [c for c in FOLDERS if c not in WARNING_CASES]

# Cases that do not give a clean one-line error today: case -> what the code does instead.
KNOWN_BAD: dict[str, str] = {}


@pytest.fixture(scope="module")
def checked(portal_cli) -> dict[str, subprocess.CompletedProcess]:
    """``portal check`` of every case, run concurrently (each is its own process)."""
    with ThreadPoolExecutor(max_workers=min(8, os.cpu_count() or 1)) as pool:
        procs = pool.map(lambda case: portal_cli("check", str(BROKEN / case)), CASES)
        return dict(zip(CASES, procs))


def expected_substrings(case: str) -> list[str]:
    lines = (BROKEN / case / "expect.txt").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]


def assert_clean_error(proc: subprocess.CompletedProcess, substrings: list[str]) -> None:
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    for sub in substrings:
        assert sub in lines[0], f"{sub!r} not in {lines[0]!r}"


def test_enough_cases_and_each_has_an_expectation():
    assert len(CASES) >= 25
    assert len(WARNING_CASES) >= 4
    for case in FOLDERS:
        assert expected_substrings(case), f"{case}/expect.txt names no substring"
    assert set(KNOWN_BAD) <= set(CASES)


@pytest.mark.parametrize("case", [
    pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=KNOWN_BAD[c])) if c in KNOWN_BAD else c
    for c in CASES
])
def test_broken_folder_is_refused_in_one_line(case, checked):
    assert_clean_error(checked[case], expected_substrings(case))


@pytest.mark.parametrize("case", WARNING_CASES)
def test_modelling_mistake_is_one_warning_and_strict_refuses_it(case, portal_cli):
    folder = str(BROKEN / case)
    for strict, code in ((False, 0), (True, 2)):
        proc = portal_cli("check", folder, *(["--strict"] if strict else []))
        assert "Traceback" not in proc.stderr, proc.stderr
        assert proc.returncode == code, (strict, proc.returncode, proc.stderr)
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("warning: "), proc.stderr
        for sub in expected_substrings(case):
            assert sub in lines[0], f"{sub!r} not in {lines[0]!r}"
        assert "modelling warnings 1" in proc.stdout


def test_the_unbroken_base_is_accepted(portal_cli):
    """The cases are the teaser with one thing broken; the teaser itself must pass."""
    proc = portal_cli("check", str(Path(__file__).parent.parent / "portal_service" / "scenarios" / "teaser"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "modelling warnings 0" in proc.stdout
    assert portal_cli("check", "--strict", str(Path(__file__).parent.parent / "portal_service" / "scenarios"
                                               / "teaser")).returncode == 0


BAD_FLAGS = [  # (arguments, substrings the one-line error must contain)
    (["run", "--locations", "11"], ["--locations", "11"]),
    (["run", "--locations", "1"], ["--locations", "1"]),
    (["run", "--variance", "extreme"], ["--variance", "extreme"]),
    (["run", "--iterations", "0"], ["--iterations", "0"]),
    (["run", "--time-per-action", "-1"], ["--time-per-action", "-1"]),
    (["run", "--time-per-action", "nan"], ["--time-per-action", "nan"]),
    (["run", "--iterations", "5", "--time-per-action", "1"], ["--time-per-action", "--iterations"]),
    (["run", "--scenario", "teaser", "--algo", "portal", "--iterations", "1", "--no-shaping"], ["--no-shaping", "pomcp"]),
    (["run", "--scenario", "teaser", "--setting", "chose=value"], ["--setting", "'chose'", "choose"]),
    (["run", "--scenario", "teaser", "--setting", "particles=many"], ["--setting", "particles", "int"]),
    (["up", "--scenario", "teaser", "--setting", "choose=first"], ["--setting", "choose", "visits"]),
    (["run", "--scenario", "teaser", "--algo", "pomcp", "--setting", "rollout=smart"], ["--setting", "rollout", "plan"]),
    (["run", "--seed", "-3"], ["--seed", "-3"]),
    (["run", "--scenario", "teaser", "--world", "99"], ["--world 99", "0..1"]),
    (["run", "--scenario", "no-such-scenario"], ["no-such-scenario"]),
    (["check", "no-such-scenario"], ["no-such-scenario"]),
    (["check", "office", "--locations", "eleven"], ["--locations", "eleven"]),
    (["run", "--algo", "magic"], ["--algo", "magic"]),
    (["frobnicate"], ["frobnicate"]),
]


@pytest.mark.parametrize("args, substrings", [pytest.param(a, s, id=" ".join(a)) for a, s in BAD_FLAGS])
def test_bad_command_line_value_is_refused_in_one_line(portal_cli, args, substrings):
    proc = portal_cli(*args)
    assert_clean_error(proc, substrings)
    assert proc.stdout == ""
