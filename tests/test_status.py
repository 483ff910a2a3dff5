"""``portal status`` and the ServiceStatus message (transport/status_messages.py): the real command
asks a real Zenoh queryable answered with the reply function serve calls, and a real ``portal
serve`` (its pool's figures, its ``--foxglove`` live view) with a real worker and robot."""

from __future__ import annotations

import queue
import signal
import subprocess
import sys
import threading
import time

import msgpack
import pytest

from portal_service.cli.status import status_lines
from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import session as s
from portal_service.transport.errors import MessageError
from portal_service.transport.status_messages import (JobRate, ServiceStatus, reply_status, service_status,
                                                      status_view)
from portal_service.transport.task_messages import TaskMessageError, decode_task

TASK_A, TASK_B = "0123456789abcdef", "fedcba9876543210"


def a_status(**changes) -> ServiceStatus:
    figures = dict(tasks={TASK_A: ("robot1", "done", 12, "goal"), TASK_B: ("robot1", "running", 3, "")},
                   workers_alive=["w2", "w1"], in_flight={"w1": 2}, answered={"w1": 7, "w3": 1}, queued=4,
                   jobs_per_second=1.5, window=10.0, uptime=42.0)
    figures.update(changes)
    return service_status(**figures)


def test_a_status_names_each_robots_latest_task_and_travels_whole():
    status = a_status()
    assert status.robots == {"robot1": (TASK_B, "running", "3")}  # the robot's last task
    assert status.tasks[TASK_A] == ("robot1", "done", "12", "goal")
    assert status.workers == {"w1": 2, "w2": 0} and status.jobs_done == {"w1": 7, "w3": 1}
    assert decode_task(status.encode(), ServiceStatus) == status
    view = status_view(status)
    assert (view["workers_alive"], view["jobs_in_flight"], view["queued"]) == (2, 2, 4)
    assert [w["worker"] for w in view["workers"]] == ["w1", "w2", "w3"] and view["workers"][2]["alive"] is False


def test_a_status_refuses_what_is_not_one():
    with pytest.raises(MessageError):
        a_status(queued=-1)
    wire = a_status().wire_dict()
    with pytest.raises(TaskMessageError) as err:
        decode_task(msgpack.packb({**wire, "v": 2}), ServiceStatus)
    assert err.value.kind == "version"
    many = {f"t{i:015x}": ("r", "running", 1, "") for i in range(100)}
    assert len(a_status(tasks=many).tasks) == 64  # the wire's map limit: the latest tasks


def test_job_rate_counts_over_its_window():
    rate = JobRate(window=10.0)
    assert rate.update(0, now=0.0) == 0.0
    assert rate.update(5, now=1.0) == 5.0
    assert rate.update(25, now=5.0) == 5.0
    assert rate.update(25, now=14.0) == pytest.approx(20 / 13)  # the sample at 0 s has left the window
    assert rate.update(25, now=30.0) == 0.0
    with pytest.raises(ValueError):
        JobRate(window=0)


def test_status_lines():
    lines = status_lines(a_status())
    assert lines[0] == ("service: up 42 s; 2 workers alive, 2 jobs in flight, 4 queued, 1.50 jobs/s (last 10 s)")
    assert lines[1:] == ["robots:", f"  robot1  task {TASK_B}  running  step 3", "workers:",
                         "  w1  alive  2 in flight  7 done", "  w2  alive  0 in flight  0 done",
                         "  w3  gone   0 in flight  1 done"]


@pytest.fixture
def service():
    port = free_port()
    hub = s.open_session(s.hub_options(port))
    queryable = hub.declare_queryable(keys.STATUS_KEY, lambda query: reply_status(query, a_status()))
    yield f"tcp/127.0.0.1:{port}"
    queryable.undeclare()
    s.close_session(hub)


def test_portal_status_prints_what_serve_answers(portal_cli, service):
    done = portal_cli("status", "--connect", service, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == status_lines(a_status())


def test_portal_status_without_a_service_says_so_in_one_line(portal_cli):
    done = portal_cli("status", "--connect", f"tcp/127.0.0.1:{free_port()}", "--timeout", "1", timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and "portal/tasks/status" in done.stderr and "portal serve" in done.stderr


def test_portal_status_watch_asks_again_until_interrupted(service):
    child = subprocess.Popen([sys.executable, "-m", "portal_service.cli", "status", "--watch", "0.2",
                              "--connect", service], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in child.stdout], daemon=True).start()
    try:
        separators = 0
        while separators < 3:
            line = lines.get(timeout=30)
            separators += line.startswith("-- ")
        child.send_signal(signal.SIGINT)
        assert child.wait(timeout=30) == 0
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()


def test_protocol_md_lists_exactly_the_fields_of_service_status():
    import re
    from pathlib import Path

    protocol = (Path(keys.__file__).with_name("PROTOCOL.md")).read_text(encoding="utf-8")
    section = re.search(r"^### `ServiceStatus`.*?\n(.*?)(?=^#|\Z)", protocol, re.M | re.S)
    assert section is not None
    rows = re.findall(r"^\|\s*`([a-z_]+)`\s*\|", section.group(1), re.M)
    assert rows == list(ServiceStatus.SPECS)
    for key in ("portal/<robot>/viz/<name>", "portal/tasks/status"):
        assert key in protocol


def test_protocol_md_status_table_is_the_generated_one():
    """ServiceStatus is declared like every message: its PROTOCOL.md table is what it generates."""
    from test_message_declarations import PROTOCOL, protocol_table

    from portal_service.transport.message_types import markdown_field_table

    assert protocol_table(PROTOCOL.read_text(encoding="utf-8"), "ServiceStatus") == markdown_field_table(ServiceStatus)


# ---- a real serve --------------------------------------------------------------------------------


def test_portal_status_reads_a_running_serve_and_its_live_view(portal_cli, tmp_path):
    """serve answers the status from its loop with its pool's figures; its --foxglove live view
    shows the same on /service/status and the robot's pictures in its namespace; the hub's
    recording holds a picture of every step of the task."""
    import json
    import re

    from foxglove_ws import FoxgloveWsClient
    from test_serve import Cluster

    from portal_service.client import TaskClient
    from portal_service.transport.foxglove_live import STATUS_TOPIC, live_topic
    from portal_service.transport.mcap_reader import Recording
    from portal_service.transport.session import ZenohOptions

    cluster = Cluster(tmp_path)
    try:
        cluster.worker("w1")
        cluster.robot("r1", "teaser", action_time=0.2)
        serve = cluster.start("serve", ["serve", "--journal", str(tmp_path / "serve.journal"), "--foxglove"])
        cluster.ready()
        live = next(line for line in serve.lines if line.startswith("FOXGLOVE "))
        ws_port = int(re.fullmatch(r"FOXGLOVE ws://127\.0\.0\.1:(\d+)", live).group(1))
        endpoint = f"tcp/127.0.0.1:{cluster.port}"
        with TaskClient(ZenohOptions(connect=(endpoint,))) as client:
            handle = client.submit("r1", "teaser", iterations=10, seed=1)
            feedback = handle.feedback(timeout=120)
            next(feedback)
            next(feedback)  # two steps done: the task is running
            done = portal_cli("status", "--connect", endpoint, timeout=60)
            assert done.returncode == 0, done.stderr
            lines = done.stdout.splitlines()
            assert re.match(r"service: up \d+ s; 1 workers alive, \d+ jobs in flight, \d+ queued, "
                            r"\d+\.\d\d jobs/s \(last 10 s\)$", lines[0]), lines[0]
            (robot_line,) = [line for line in lines if line.startswith("  r1  ")]
            step = int(re.fullmatch(rf"  r1  task {handle.task}  running  step (\d+)", robot_line).group(1))
            assert step >= 2
            assert any(re.fullmatch(r"  w1  alive  [0-2] in flight  \d+ done", line) for line in lines), lines

            # The live view: the status and the robot's scene, decoded with the advertised schemas.
            ws = FoxgloveWsClient(ws_port)
            try:
                wanted, got = {STATUS_TOPIC, live_topic("r1", "scene")}, {}
                deadline = time.monotonic() + 30
                while time.monotonic() < deadline and set(got) != wanted:
                    event = ws.next_event(deadline)
                    if event[0] == "advertise":
                        for channel in event[1]:
                            if channel["topic"] in wanted:
                                ws.subscribe(channel["id"])
                    elif event[0] == "message":
                        got[event[1]["topic"]] = json.loads(event[3])
            finally:
                ws.close()
            assert set(got) == wanted
            view = got[STATUS_TOPIC]
            assert view["workers_alive"] == 1 and view["robots"][0]["robot"] == "r1"
            assert view["robots"][0]["task"] == handle.task
            robot = next(e for e in got[live_topic("r1", "scene")]["entities"] if e["id"] == "robot")
            assert robot["frame_id"] == "r1"

            result = handle.result(timeout=120)
            assert result.outcome == "goal"
            done = portal_cli("status", "--connect", endpoint, timeout=60)
            assert done.returncode == 0, done.stderr
            lines = done.stdout.splitlines()
            assert f"  r1  task {handle.task}  done  step {result.steps}" in lines
            (worker_line,) = [line for line in lines if line.startswith("  w1  ")]
            answered = int(re.fullmatch(r"  w1  alive  0 in flight  (\d+) done", worker_line).group(1))
            assert answered > 0
    finally:
        cluster.close()
    recording = Recording(tmp_path / "r1.mcap")
    results = [r for r in recording.messages() if r.topic == keys.result_key("w1")]
    assert answered == len(results)  # every job answered once, as the pool counted them
    pictures: dict[str, list] = {}
    for twin in recording.json_twins():
        parsed = keys.parse_viz_key(twin.topic)
        if parsed is not None:
            pictures.setdefault(parsed[1], []).append(twin.value)
    assert set(pictures) == set(keys.VIZ_CHANNELS)
    assert [b["seq"] for b in pictures["belief"]] == list(range(1, result.steps + 1))
    assert {b["episode"] for b in pictures["belief"]} == {handle.task}
    assert len(pictures["scene"]) == len(pictures["stats"]) == result.steps
