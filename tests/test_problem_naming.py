"""One way to name a problem: every command takes a built-in name or a folder, as PROBLEM or as
``--scenario``; generator options with a folder are refused; a recording names a folder by its
path and the content hash of its three files.

Runs the real ``portal`` command (and, once, the real distributed service).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from portal_service import scenarios
from portal_service.scenarios.reference import ProblemRef
from portal_service.errors import ProblemError
from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import Recording

TEASER = Path(scenarios.__file__).parent / "teaser"


@pytest.fixture
def folder(tmp_path) -> Path:
    """The teaser as a folder a user brings."""
    out = tmp_path / "my-teaser"
    shutil.copytree(TEASER, out)
    (out / "scenario.toml").unlink()
    return out


@pytest.mark.parametrize("form", ["positional", "--scenario"])
@pytest.mark.parametrize("where", ["builtin", "folder"])
def test_check_run_bounds_and_export_take_either_form(portal_cli, folder, tmp_path, form, where):
    name = "teaser" if where == "builtin" else str(folder)
    problem = [name] if form == "positional" else ["--scenario", name]
    check = portal_cli("check", *problem)
    assert check.returncode == 0, check.stderr
    assert "possible worlds 2" in check.stdout
    run = portal_cli("run", *problem, "--algo", "ffreplan", "--world", "0", "--quiet")
    assert run.returncode == 0, run.stderr
    assert "reached the goal in 28 steps" in run.stdout  # to the likely desk first, then the kitchen table
    bounds = portal_cli("bounds", *problem)
    assert bounds.returncode == 0, bounds.stderr
    assert "23.8000" in bounds.stdout  # the teaser's exact optimum
    export = portal_cli("export", *problem, "--out", str(tmp_path / "out"))
    assert export.returncode == 0, export.stderr
    assert (tmp_path / "out" / "uncertainty.toml").read_text() == (TEASER / "uncertainty.toml").read_text()


@pytest.mark.parametrize("command", ["check", "export", "run", "bounds", "up", "coordinator", "worker", "robot"])
@pytest.mark.parametrize("option", [["--locations", "6"], ["--variance", "high"]])
def test_generator_options_with_a_folder_are_refused_in_one_line(portal_cli, folder, tmp_path, command, option):
    extra = {"export": ["--out", str(tmp_path / "out")], "worker": ["--id", "w1"]}.get(command, [])
    proc = portal_cli(command, "--scenario", str(folder), *option, *extra, timeout=60)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert option[0] in lines[0] and str(folder) in lines[0] and "built-in" in lines[0]
    assert not (tmp_path / "out").exists()


def test_two_different_problems_are_refused(portal_cli, folder):
    proc = portal_cli("run", "teaser", "--scenario", str(folder))
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
    assert "two problems" in proc.stderr


def test_check_without_a_problem_says_what_to_name(portal_cli):
    proc = portal_cli("check")
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
    assert "name a problem" in proc.stderr and "ward" in proc.stderr


def test_a_recorded_folder_is_named_by_path_and_content_hash(folder):
    problem = scenarios.load(str(folder))
    record = ProblemRef.folder(folder).record()
    assert record == {"kind": "folder", "problem": str(folder.resolve()), "init": [],
                      "content_hash": problem.problem_id}
    assert ProblemRef.from_record({**record, "seed": 0}).load().problem_id == problem.problem_id
    # A changed file: the recording is not of this problem any more.
    unc = folder / "uncertainty.toml"
    unc.write_text(unc.read_text().replace("p = 0.2", "p = 0.3").replace("p = 0.8", "p = 0.7"))
    with pytest.raises(ProblemError, match="changed since the recording"):
        ProblemRef.from_record({**record, "seed": 0})


def test_a_built_in_is_named_by_its_generator_settings(load_scenario):
    office = load_scenario("office", 2, "high", 3)
    record = ProblemRef.builtin("office", 2, "high", 3).record()
    assert record == {"kind": "builtin", "problem": "office", "init": [], "locations": 2, "variance": "high",
                      "problem_seed": 3, "content_hash": office.problem_id}
    assert ProblemRef.from_record(record).load().problem_id == office.problem_id
    # Recordings made before the kind was recorded: the episode's seed is the generator's.
    assert ProblemRef.from_record({"problem": "office", "locations": 2, "variance": "high",
                                   "seed": 3}).load().problem_id == office.problem_id
    # The teaser's uncertainty is fixed: the generator options do not name another problem.
    assert ProblemRef.builtin("teaser", 2, "high", 5) == ProblemRef.builtin("teaser")


def test_one_reference_names_the_same_problem_on_every_path(folder):
    """The command line's, the wire's and the recording's forms of one problem are one ProblemRef
    and one content hash; overrides in their PDDL form are the same overrides."""
    built = ProblemRef.builtin("office", 2, "low", 3, init=("(robot-at h1)", "(not (robot-at h0))"))
    assert built.init == ("robot-at h1", "not robot-at h0")
    assert ProblemRef.from_wire(m.ProblemSource(**built.wire())) == built
    assert ProblemRef.from_record(built.record()) == built
    assert built.load().problem_id == built.content_hash() != ProblemRef.builtin("office", 2, "low", 3).content_hash()
    on_disk = ProblemRef.folder(folder)
    sent = ProblemRef.from_wire(m.ProblemSource(**on_disk.wire()))
    assert sent.kind == "inline" and sent.content_hash() == on_disk.content_hash() == on_disk.load().problem_id


def test_up_with_a_folder_records_its_path_and_hash_and_verifies(portal_cli, folder, tmp_path):
    """The whole service on a folder problem: the parts get the folder, not generator settings."""
    out = tmp_path / "logs"
    proc = portal_cli("up", str(folder), "--algo", "portal", "--iterations", "5", "--workers", "1",
                      "--world", "1", "--out-dir", str(out), "--json", str(tmp_path / "up.json"), timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads((tmp_path / "up.json").read_text())
    start = next(r.message for r in Recording(result["recording"]).messages()
                 if isinstance(r.message, m.Event) and r.message.kind == "episode_start")
    assert start.detail["problem"] == str(folder.resolve())
    assert start.detail["content_hash"] == scenarios.load(str(folder)).problem_id
    assert "locations" not in start.detail and "variance" not in start.detail
    verify = portal_cli("replay", result["recording"], "--verify")
    assert verify.returncode == 0, verify.stdout + verify.stderr
