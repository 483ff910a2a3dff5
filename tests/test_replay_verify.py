"""`portal up`'s per-worker job counts and `portal replay`'s verdicts, with real processes, real
Zenoh on 127.0.0.1 and real MCAP files (made by the real recorder, some of them re-recorded from
a real episode with one message changed or one chunk damaged)."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk

from portal_service.evaluation import report
from portal_service.evaluation.run import EvaluationError
from portal_service.service.replay import Verdict
from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.recorder import Recorder

ROBOT = "rverify"
ROOT = Path(__file__).resolve().parents[1]


def portal(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "portal_service.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """One teaser episode under an iteration budget with two workers: (summary, stdout)."""
    out = tmp_path_factory.mktemp("up")
    proc = portal("up", "--scenario", "teaser", "--algo", "portal", "--iterations", "10", "--workers", "2",
                  "--robot", ROBOT, "--out-dir", str(out), "--json", str(out / "up.json"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((out / "up.json").read_text()), proc.stdout


def rerecord(records, path: Path, chunk_size: int = 1024 * 1024) -> Path:
    """Write ``records`` (RecordedMessage) again with the real recorder, keeping their times."""
    rec = Recorder(ROBOT, path=path, chunk_size=chunk_size).start()
    for r in records:
        assert rec.record(r.topic, r.data, r.log_time)
    rec.stop()
    return path


# ---------------------------------------------------------------- portal up


def test_up_reports_each_workers_job_count(episode):
    result, stdout = episode
    per_worker = result["jobs_per_worker"]
    assert set(per_worker) == {"w1", "w2"}  # an idle worker is listed with 0
    sent = {k.split("/")[2]: n for k, n in result["sent"].items() if k.endswith("/job")}  # portal/workers/<W>/job
    assert sum(per_worker.values()) == sum(sent.values()) == result["pool"]["jobs"] + result["pool"]["resent"] > 0
    assert {w: n for w, n in per_worker.items() if n} == sent
    line = next(line for line in stdout.splitlines() if "jobs per worker:" in line)
    printed = dict((w, int(n)) for w, n in re.findall(r"(w\d+) (\d+)", line.split("jobs per worker:")[1]))
    assert printed == per_worker
    # Without pipelining the coordinator awaits each job, so the first worker takes all
    # of them (README, The distributed service), and the output says why the other is idle.
    assert per_worker["w2"] == 0
    assert "each job is awaited" in stdout


# ------------------------------------------------------------ replay --verify


def test_verify_exit_codes_tell_a_pass_from_a_divergence_and_from_no_verify(episode, tmp_path):
    result, _ = episode
    records = list(Recording(result["recording"]).messages())

    proc = portal("replay", result["recording"], "--verify")
    assert proc.returncode == Verdict.VERIFIED == 0 and "verified: all" in proc.stdout, proc.stdout + proc.stderr

    # The first sense that saw something now "saw nothing": the re-run must go another way.
    altered, changed = [], False
    for r in records:
        if not changed and isinstance(r.message, m.Observation) and r.message.facts:
            r = r._replace(data=dataclasses.replace(r.message, facts=()).encode())
            changed = True
        altered.append(r)
    assert changed
    proc = portal("replay", str(rerecord(altered, tmp_path / "altered.mcap")), "--verify")
    assert proc.returncode == Verdict.DIVERGED == 1, proc.stdout + proc.stderr
    assert "step" in proc.stdout

    # The same episode as if run on a time budget: it cannot be verified, and must not exit 0 or 1.
    timed = []
    for r in records:
        if isinstance(r.message, m.Event) and r.message.kind == "episode_start":
            detail = {**r.message.detail, "iterations": 0, "seconds": 1.0}
            r = r._replace(data=dataclasses.replace(r.message, detail=detail).encode())
        timed.append(r)
    proc = portal("replay", str(rerecord(timed, tmp_path / "timed.mcap")), "--verify")
    assert proc.returncode == Verdict.NOT_VERIFIED == 3, proc.stdout + proc.stderr
    assert "time budget" in proc.stdout and "not verified" in proc.stdout

    no_start = [r for r in records if not (isinstance(r.message, m.Event) and r.message.kind == "episode_start")]
    proc = portal("replay", str(rerecord(no_start, tmp_path / "nostart.mcap")), "--verify")
    assert proc.returncode == 3 and "no episode_start" in proc.stdout, proc.stdout + proc.stderr

    bogus = tmp_path / "bogus.mcap"
    bogus.write_text("not an MCAP file")
    proc = portal("replay", str(bogus), "--verify")
    assert proc.returncode == 2 and proc.stderr.startswith("error:"), proc.stdout + proc.stderr


def _chunks(path: Path) -> list[tuple[int, int, list[int], list[int], bool]]:
    """(start, end, seqs of the actions inside, seqs of the observations inside, holds anything
    the re-run reads) of every chunk."""
    out = []
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
        topics = {cid: c.topic for cid, c in summary.channels.items() if c.message_encoding == "msgpack"}
        for index in summary.chunk_indexes:
            fh.seek(index.chunk_start_offset + 9)
            seqs, observed, read = [], [], False
            for r in breakup_chunk(Chunk.read(ReadDataStream(fh))):
                topic = topics.get(getattr(r, "channel_id", None), "") if isinstance(r, McapMessage) else ""
                if topic.endswith("/robot/action"):
                    seqs.append(m.decode(r.data, m.Action).seq)
                if topic.endswith("/robot/observation"):
                    observed.append(m.decode(r.data, m.Observation).seq)
                read |= topic.endswith(("/robot/action", "/robot/observation", "/coordinator/event"))
            out.append((index.chunk_start_offset, index.chunk_start_offset + index.chunk_length, seqs, observed, read))
    return out


def _damage(path: Path, start: int, end: int, out: Path) -> Path:
    """50 bytes of the chunk at [start, end) flipped, past its fixed fields (so its data is hit)."""
    data = bytearray(path.read_bytes())
    for i in np.random.default_rng(0).choice(np.arange(start + 60, end), size=50, replace=False):
        data[i] ^= 0xFF
    out.write_bytes(bytes(data))
    return out


def test_a_damaged_chunk_is_reported_as_a_gap_not_a_divergence(episode, tmp_path):
    result, _ = episode
    records = list(Recording(result["recording"]).messages())
    path = rerecord(records, tmp_path / "small-chunks.mcap", chunk_size=4096)
    chunks = _chunks(path)
    # a chunk in the middle of the episode, with actions before and after it; the first step it
    # takes away may be an observation's (a chunk can end between an action and its observation)
    k = next(k for k, (_s, _e, seqs, observed, _r) in enumerate(chunks)
             if seqs and min(seqs + observed) > 1 and any(c[2] for c in chunks[k + 1:]))
    start, end, lost_seqs, lost_observations, _ = chunks[k]
    first_lost = min(lost_seqs + lost_observations)
    damaged = _damage(path, start, end, tmp_path / "damaged.mcap")

    proc = portal("replay", str(damaged))
    assert proc.returncode == 0, proc.stderr
    shown = [int(n) for n in re.findall(r"action #(\d+)", proc.stdout)]
    assert shown == [s for s in range(1, result["steps"] + 1) if s not in lost_seqs]  # all the other chunks
    assert "1 unreadable chunk skipped" in proc.stderr and "messages lost" in proc.stderr

    proc = portal("replay", str(damaged), "--verify")
    assert proc.returncode == Verdict.NOT_VERIFIED, proc.stdout + proc.stderr
    assert "gap" in proc.stdout and "divergence" not in proc.stdout
    assert f"before step {first_lost} were chosen again" in proc.stdout

    # A lost chunk of statistics, jobs and states only: every step is still there to verify.
    k = next((k for k, c in enumerate(chunks) if not c[4]), None)
    assert k is not None, chunks
    damaged = _damage(path, chunks[k][0], chunks[k][1], tmp_path / "damaged-stats.mcap")
    proc = portal("replay", str(damaged), "--verify")
    assert proc.returncode == Verdict.VERIFIED, proc.stdout + proc.stderr
    assert f"verified: all {result['steps']} actions" in proc.stdout and "1 unreadable chunk" in proc.stdout


# ------------------------------------------------------------- portal bench


def test_missing_matplotlib_names_the_command_that_installs_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    with pytest.raises(EvaluationError) as err:
        report.check_plotting()
    command = report.install_command("bench")
    assert command in str(err.value)
    # in this checkout that is the setup script with the extra that holds matplotlib
    script, extra = command.split()
    assert (Path.cwd() / script).resolve() == ROOT / "scripts" / "setup.sh" and extra == "bench"
    assert re.search(r'^bench = \[[^\]]*"matplotlib', (ROOT / "pyproject.toml").read_text(), re.M)
