"""Clients nobody here wrote (tests/node: @foxglove/ws-protocol, @mcap/core, @foxglove/schemas
and ajv from the npm registry) against a running ``portal up --robots 2 --foxglove`` and its
recordings: the live client decodes every robot's scene and log channels and the service's
status with the schemas the server advertises; the MCAP reader validates every picture message
of the recordings against Foxglove's published JSON schemas.

Skipped, with the reason, where node or the installed packages are missing (``.ci/run`` runs
``npm ci`` in tests/node where npm is installed)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from portal_service.model.layout import layout_of
from portal_service.service.pictures import EpisodePictures
from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import session as s
from portal_service.transport.foxglove_live import STATUS_TOPIC, live_topic
from portal_service.transport.picture_channels import SCHEMA_DIR
from portal_service.transport.recorder import Recorder

try:
    from child_process import wait_until
    from picture_episodes import teaser_episode
except ImportError:  # pragma: no cover - tests imported as a package
    from tests.child_process import wait_until
    from tests.picture_episodes import teaser_episode

NODE_DIR = Path(__file__).with_name("node")


@pytest.fixture(scope="module")
def node() -> str:
    exe = shutil.which("node")
    if exe is None:
        pytest.skip("node is not installed: these checks run Foxglove's own JavaScript clients "
                    "(install nodejs and npm, then `npm ci --prefix tests/node`)")
    if not (NODE_DIR / "node_modules" / "@foxglove" / "ws-protocol").is_dir():
        pytest.skip("tests/node has no node_modules: run `npm ci --prefix tests/node` (.ci/run does)")
    return exe


def run_node(node: str, script: str, *args: str, timeout: float = 120) -> tuple[int, dict]:
    done = subprocess.run([node, script, *args], cwd=NODE_DIR, capture_output=True, text=True, timeout=timeout)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    assert lines, f"{script} printed no summary (exit {done.returncode}): {done.stderr[-2000:]}"
    return done.returncode, json.loads(lines[-1])


def test_the_shipped_foxglove_schemas_are_the_published_ones(node):
    code, result = run_node(node, "check_schemas.mjs", str(SCHEMA_DIR))
    assert code == 0 and result == {f"foxglove.{n}.json": True for n in ("FrameTransform", "Log", "SceneUpdate")}


LIVE_TOPICS = [live_topic(r, n) for r in ("robot1", "robot2") for n in ("scene", "log")] + [STATUS_TOPIC]
MIN_LIVE = 5  # messages of each topic the live client must decode


@pytest.fixture(scope="module")
def served(node, tmp_path_factory):
    """A real ``portal up --robots 2 --foxglove``: two robots served by ``portal serve``, the live
    view on a free port; the ws-protocol client connects as soon as the port is printed and
    decodes until it has MIN_LIVE messages of each topic, while the episodes run. Returns (the
    client's summary and exit code, portal up's summary, its stdout)."""
    out = tmp_path_factory.mktemp("up")
    proc = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "up", "office", "--locations", "2",
                             "--robots", "2", "--workers", "1", "--iterations", "10", "--action-time", "0.3",
                             "--foxglove", "--out-dir", str(out), "--json", str(out / "up.json")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()  # the live view listens before any part starts
        match = re.fullmatch(r"FOXGLOVE ws://127\.0\.0\.1:(\d+)\n", first)
        assert match, first + proc.stderr.read() if proc.poll() is not None else first
        code, client = run_node(node, "live_client.mjs", match.group(1), "90", str(MIN_LIVE), *LIVE_TOPICS,
                                timeout=120)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stdout + stderr
    return (code, client), json.loads((out / "up.json").read_text()), first + stdout


def test_the_ws_protocol_client_decodes_a_running_portal_up(served):
    (code, result), _summary, _stdout = served
    assert code == 0, result["errors"]
    assert result["server"] == "portal" and result["subprotocol"] == "foxglove.sdk.v1"
    advertised = {c["topic"]: c for c in result["channels"]}
    for robot in ("robot1", "robot2"):  # one namespace per robot, every picture channel
        for name, schema in keys.VIZ_CHANNELS.items():
            channel = advertised[live_topic(robot, name)]
            assert (channel["schemaName"], channel["encoding"], channel["schemaEncoding"]) == (schema, "json",
                                                                                           "jsonschema")
    assert advertised[STATUS_TOPIC]["schemaName"] == "portal.ServiceStatus"
    for topic in LIVE_TOPICS:
        entry = result["received"][topic]
        assert entry["valid"] >= MIN_LIVE and entry["invalid"] == 0, topic
    assert result["errors"] == []
    print("ws-protocol client received:", json.dumps(
        {t: {k: e[k] for k in ("schemaName", "messages", "per_second")} for t, e in result["received"].items()}))


def test_mcap_core_reads_portal_ups_recordings_and_every_picture_validates(node, served):
    _client, summary, _stdout = served
    for robot, outcome in summary["robots"].items():
        assert outcome["outcome"] == "goal"
        code, result = run_node(node, "validate_mcap.mjs", outcome["recording"])
        assert code == 0, result
        topics = result["topics"]
        assert result["complete"] and set(topics) == {keys.viz_key(robot, n) for n in keys.VIZ_CHANNELS}
        for topic, entry in topics.items():
            assert entry["invalid"] == 0 and entry["valid"] == entry["messages"] > 0, topic
            if entry["schemaName"].startswith("foxglove."):
                assert entry["source"] == "@foxglove/schemas" and entry["sameAsPublished"] is True
        for name in ("scene", "pose", "belief", "stats"):  # one per step of its task
            assert topics[keys.viz_key(robot, name)]["valid"] == outcome["steps"], name
        assert topics[keys.viz_key(robot, "log")]["valid"] >= outcome["steps"]
        print(f"{robot} validation counts:", json.dumps({t.rsplit("/", 1)[1]: e["valid"] for t, e in topics.items()}))


def test_mcap_core_validates_every_picture_of_an_episode(node, tmp_path, load_scenario):
    """The teaser's best policy drawn step by step (StepViews from the simulator and the exact
    belief), sent over Zenoh to the real recorder: every step's pictures validate."""
    problem = load_scenario("teaser")
    layout = layout_of(problem)
    views, _wire = teaser_episode(problem, layout)
    assert views[3].belief["cup"] == (("(at cup ktable)", 1.0), ("(at cup desk)", 0.0))  # sensed it
    port = free_port()
    hub = s.open_session(s.hub_options(port))
    member = s.open_session(s.ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
    try:
        rec = Recorder("robot1", hub, path=tmp_path / "teaser.mcap", flush_interval=0.2).start()
        try:
            with EpisodePictures(member, "robot1", problem, layout) as pictures:
                probe = member.declare_publisher(keys.viz_key("robot1", "log"))
                assert wait_until(lambda: probe.matching_status.matching, 10)
                probe.undeclare()
                sent = sum(pictures.step(view) for view in views)
            assert wait_until(lambda: rec.stats().pictures == sent, 10)
        finally:
            rec.stop()
    finally:
        s.close_session(member)
        s.close_session(hub)
    code, result = run_node(node, "validate_mcap.mjs", str(rec.path))
    assert code == 0, result
    topics = result["topics"]
    assert set(topics) == {keys.viz_key("robot1", n) for n in keys.VIZ_CHANNELS}
    assert topics[keys.viz_key("robot1", "scene")]["valid"] == len(views)
    assert sum(t["valid"] for t in topics.values()) == sent


def test_the_mcap_check_fails_a_picture_that_breaks_its_schema(node, tmp_path):
    rec = Recorder("robot1", path=tmp_path / "broken.mcap").start()
    rec.record(keys.viz_key("robot1", "scene"), json.dumps({"entities": []}).encode())  # no "deletions"
    rec.record(keys.viz_key("robot1", "log"), json.dumps({"level": 2, "message": "no timestamp"}).encode())
    rec.stop()
    code, result = run_node(node, "validate_mcap.mjs", str(rec.path))
    assert code == 1
    assert [(e["messages"], e["invalid"]) for e in result["topics"].values()] == [(1, 1), (1, 1)]
    assert any("deletions" in error for error in result["errors"])
