"""The distributed service with real processes, real Zenoh on 127.0.0.1 and real MCAP files."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading

import pytest

from portal_service.service.processes import free_port
from portal_service.service.replay import verify
from portal_service.testing.processes import pids
from portal_service.testing.waits import wait_until
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.session import ZenohOptions, open_session

SCENARIO = ["--scenario", "office", "--locations", "2", "--variance", "low", "--seed", "1"]


def portal(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "portal_service.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


# Algorithm 1 as printed (not the defaults): the coordinator must pass them to its solver, record
# them, and replay --verify must re-run with them.
NON_DEFAULT = ("--setting", "choose=value", "--setting", "approx=siblings")


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    out = tmp_path_factory.mktemp("up")
    proc = portal("up", *SCENARIO, "--algo", "portal", "--workers", "2", "--iterations", "10", *NON_DEFAULT,
                  "--out-dir", str(out), "--json", str(out / "up.json"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((out / "up.json").read_text()), out


def test_up_reaches_the_goal_and_records_every_message_sent(episode):
    result, _out = episode
    assert result["reached_goal"]
    assert result["steps"] == len(result["actions"]) > 0
    recording = Recording(result["recording"])
    counts: dict[str, int] = {}
    for rec in recording.messages():
        counts[rec.topic] = counts.get(rec.topic, 0) + 1
    for twin in recording.json_twins():  # the pictures are JSON channels of their own
        if keys.parse_viz_key(twin.topic) is not None:
            counts[twin.topic] = counts.get(twin.topic, 0) + 1
    assert recording.complete
    # Every part reported what it sent; the recording holds exactly that, key by key.
    assert {k: n for k, n in result["sent"].items() if n} == counts
    assert counts["portal/robot1/robot/action"] == result["steps"]
    assert counts["portal/robot1/robot/observation"] == result["steps"]
    start = next(r.message for r in recording.messages() if r.topic == "portal/robot1/coordinator/event"
                 and r.message.kind == "episode_start")
    assert list(start.detail["settings"]) == ["choose=value", "approx=siblings"]


def test_up_records_the_pictures_of_every_step(episode):
    """scene, pose, belief and stats once per step, and the log, each valid against its published
    schema; they say what the step did: its action, where the robot is, what it believes, the
    plan branch the root chose (POrTAL's principal variation, from the action chosen)."""
    from schema_check import schema_errors

    from portal_service.transport.picture_channels import schema_of

    result, _out = episode
    recording = Recording(result["recording"])
    actions = {r.message.seq: r.message for r in recording.messages() if r.topic == keys.action_key("robot1")}
    recorded_stats = {r.message.seq: r.message.payload for r in recording.messages()
                      if r.topic == keys.stats_key("robot1")}
    pictures: dict[str, list] = {name: [] for name in keys.VIZ_CHANNELS}
    for twin in recording.json_twins():
        parsed = keys.parse_viz_key(twin.topic)
        if parsed is not None:
            assert twin.schema_name == keys.VIZ_CHANNELS[parsed[1]]
            assert schema_errors(twin.value, schema_of(twin.schema_name)) == [], twin.topic
            pictures[parsed[1]].append(twin.value)
    steps = result["steps"]
    assert result["pictures"]["messages"] == sum(len(v) for v in pictures.values())
    assert [b["seq"] for b in pictures["belief"]] == [s["seq"] for s in pictures["stats"]] == list(range(1, steps + 1))
    assert len(pictures["scene"]) == len(pictures["pose"]) == steps and len(pictures["log"]) >= steps
    step_logs = [e["message"] for e in pictures["log"] if e["message"].startswith("step ")]
    assert [int(text.split(":")[0].split()[1]) for text in step_logs] == list(range(1, steps + 1))
    for seq, (scene, pose, belief, stats) in enumerate(zip(pictures["scene"], pictures["pose"], pictures["belief"],
                                                            pictures["stats"]), start=1):
        entities = {e["id"]: e for e in scene["entities"]}
        assert entities["action"]["texts"][0]["text"].startswith(f"{seq}: {actions[seq].action} -> ")
        branch = entities["plan"]["metadata"][0]["value"]
        assert branch.startswith(actions[seq].action)  # the branch the root chose begins with its action
        assert stats["iterations"] == recorded_stats[seq]["iterations"] and stats["episode"] == result["episode"]
        for entity in belief["entities"]:
            assert sum(entity["p"]) == pytest.approx(1.0)
        assert {e["name"] for e in belief["entities"]} == {"cup", "plate", "box"}
    # the pose is where the step's move took the robot (the belief is certain of its place)
    (map_entity,) = [e for e in pictures["scene"][0]["entities"] if e["id"] == "map"]
    place_xy = {text["text"]: (cube["pose"]["position"]["x"], cube["pose"]["position"]["y"])
                for text, cube in zip(map_entity["texts"], map_entity["cubes"])}
    moves = 0
    for seq, pose in enumerate(pictures["pose"], start=1):
        words = actions[seq].action.strip("()").split()
        if words[0] == "move":
            assert (pose["translation"]["x"], pose["translation"]["y"]) == place_xy[words[2]], actions[seq].action
            moves += 1
    assert moves > steps // 2


def test_distributed_and_in_process_choose_the_same_actions(episode, tmp_path):
    result, _out = episode
    proc = portal("run", *SCENARIO, "--algo", "portal", "--iterations", "10", *NON_DEFAULT, "--quiet",
                  "--json", str(tmp_path / "run.json"))
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "run.json").read_text())["actions"] == result["actions"]


def test_replay_prints_a_timeline_and_verifies(episode):
    result, _out = episode
    proc = portal("replay", result["recording"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("action #") == result["steps"]
    assert "event episode_start" in proc.stdout
    proc = portal("replay", result["recording"], "--verify")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "verified: all" in proc.stdout


def test_verify_reports_the_first_divergence_of_an_altered_recording(episode):
    result, _out = episode
    records = list(Recording(result["recording"]).messages())
    # Alter the first sense observation that saw something: the robot now "saw nothing".
    altered, where = [], None
    for rec in records:
        msg = rec.message
        if where is None and isinstance(msg, m.Observation) and msg.facts:
            msg = m.Observation(seq=msg.seq, episode=msg.episode, action=msg.action, failed=msg.failed,
                                facts=(), reached_goal=msg.reached_goal, stamp=msg.stamp)
            where = msg.seq
            rec = rec._replace(message=msg, data=msg.encode())
        altered.append(rec)
    assert where is not None
    ok, text = verify(altered)
    assert not ok
    assert "step" in text
    ok, _text = verify(records)
    assert ok


def test_verify_of_a_recording_without_settings_says_it_used_the_defaults(episode):
    """Recordings from before settings were recorded: the episode ran NON_DEFAULT settings,
    so today's defaults diverge, and the verdict must say which settings it re-ran with."""
    result, _out = episode
    stripped = []
    for rec in Recording(result["recording"]).messages():
        msg = rec.message
        if isinstance(msg, m.Event) and msg.kind == "episode_start":
            old = {k: v for k, v in msg.detail.items() if k not in ("settings", "solver_settings")}
            msg = dataclasses.replace(msg, detail=old)
        stripped.append(rec._replace(message=msg))
    ok, text = verify(stripped)
    assert "names no solver settings" in text
    assert not ok, text


def test_pomcp_with_plan_rollouts_plans_on_the_workers_and_verifies(tmp_path):
    """rollout=plan is the one POMCP that needs Fast Downward: up must give it the worker pool,
    and replay --verify must re-run it with a planner."""
    out = tmp_path / "pomcp"
    proc = portal("up", "--scenario", "teaser", "--algo", "pomcp", "--setting", "rollout=plan", "--iterations", "30",
                  "--workers", "1", "--robot", "rsvcpomcp", "--out-dir", str(out), "--json", str(out / "up.json"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads((out / "up.json").read_text())
    assert result["reached_goal"]
    assert result["pool"]["jobs"] > 0, result["pool"]
    proc = portal("replay", result["recording"], "--verify")
    assert proc.returncode == 0 and "verified: all" in proc.stdout, proc.stdout + proc.stderr


def test_worker_killed_mid_job_loses_no_job(tmp_path):
    """SIGKILL one worker while jobs are in flight: they are re-sent and the episode ends."""
    out = tmp_path / "kill"
    port = free_port()
    # World 6 of this variant (28 steps) rather than the one its seed draws (40): the kill comes
    # with w1's first answer, so the rest of the episode only has to finish.
    proc = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "up", *SCENARIO, "--algo", "portal",
                             "--robot", "rsvckill", "--world", "6", "--hub-port", str(port),
                             "--workers", "2", "--time-per-action", "0.3", "--out-dir", str(out),
                             "--json", str(out / "up.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    answered = threading.Event()
    # A peer opened before the hub listens keeps trying to connect; its subscription goes with the link.
    session = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
    victim = None
    try:
        sub = session.declare_subscriber(keys.result_key("w1"), lambda _sample: answered.set())
        # Kill w1 once it has answered a job: the episode is under way and w1 is in the
        # coordinator's roster with work.
        wait_until(lambda: answered.is_set() or proc.poll() is not None, 120)
        if answered.is_set():
            victim = pids("-m workers .*--robot rsvckill .*--id w1")[0]
            os.kill(victim, signal.SIGKILL)
        sub.undeclare()
    finally:
        session.close()
        stdout, stderr = proc.communicate(timeout=300)
    assert victim is not None, "worker w1 never answered a job"
    assert proc.returncode == 0, stdout + stderr
    result = json.loads((out / "up.json").read_text())
    assert result["reached_goal"]
    events = [r.message for r in Recording(result["recording"]).messages() if isinstance(r.message, m.Event)]
    assert any(e.kind == "worker_left" and e.detail.get("worker") == "w1" for e in events)
    # The step's log picture says so too, as a warning (Foxglove's level 3).
    logs = [t.value for t in Recording(result["recording"]).json_twins() if t.topic == keys.viz_key("rsvckill", "log")]
    assert any(e["level"] == 3 and e["message"].startswith("worker_left: worker=w1") for e in logs), logs
    pool = result["pool"]
    # No job lost: every job got an answer (re-sent ones included), none is left unanswered.
    assert pool["results"] + pool["local_plans"] == pool["jobs"]


def test_up_whose_hub_port_is_taken_fails_at_once_in_one_line(tmp_path):
    """The recorder cannot listen: up says so when the recorder exits (not after its 30 s ready
    timeout, with a traceback), exit code 2."""
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = portal("up", *SCENARIO, "--robot", "rtaken", "--hub-port", str(port), "--out-dir", str(tmp_path))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "recorder exited with code 2 before it was ready" in proc.stderr, proc.stderr
    assert "Address already in use" in proc.stderr and "(log: " in proc.stderr, proc.stderr


def test_up_whose_robot_cannot_start_stops_every_part_and_closes_the_recording(tmp_path):
    """A part that exits before READY (the robot, given a world out of range) ends up at once:
    the parts already running are stopped by SIGTERM, so none is left and the recorder closes its
    MCAP file (killed, it left an empty file)."""
    from mcap.reader import make_reader

    proc = portal("up", *SCENARIO, "--robot", "rnoworld", "--world", "999", "--out-dir", str(tmp_path))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "robot exited with code 2 before it was ready" in proc.stderr, proc.stderr
    assert "--world 999 is out of range" in proc.stderr, proc.stderr
    assert pids("portal_service.cli .*--robot rnoworld") == [], "parts left running"
    (recording,) = tmp_path.glob("*.mcap")
    with open(recording, "rb") as f:
        assert make_reader(f).get_summary() is not None, "the recording was not closed"
