"""The live view (transport/foxglove_live.py): Foxglove's own WebSocket server, started on a free
loopback port, forwards every robot's pictures from real Zenoh sessions, one namespace per robot,
and the service's status; a client reads them with the schemas the server advertises."""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest
from foxglove_ws import FoxgloveWsClient
from schema_check import schema_errors

from portal_service.model.layout import layout_of
from portal_service.service.pictures import EpisodePictures
from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import session as s
from portal_service.transport.errors import SessionError
from portal_service.transport.foxglove_live import STATUS_TOPIC, live_topic, serve_foxglove
from portal_service.transport.status_messages import reply_status, service_status
from portal_service.viz import StepView


def step(robot: str, seq: int) -> StepView:
    return StepView(robot=robot, episode=f"{robot}-ep", seq=seq, stamp=time.time(), action="(move start hall)",
                    observation="", failed=False, belief={"cup": (("(at cup ktable)", 0.2), ("(at cup desk)", 0.8))},
                    position="hall", plan_branch=("(move start hall)", "(move hall kitchen)"),
                    stats={"iterations": seq, "planner_calls": 1, "seconds": 0.01},
                    events=(("worker_left", "w2"),) if seq % 2 else ())


def a_status():
    return service_status(tasks={"0123456789abcdef": ("robot1", "running", 3, "")}, workers_alive=["w1", "w2"],
                          in_flight={"w1": 2}, answered={"w1": 7, "w2": 5}, queued=4, jobs_per_second=1.5,
                          window=10.0, uptime=12.0)


class Service:
    """A hub session, the live server on a member session of its own, robots publishing steps
    on the hub until stopped, and a status queryable answering with the real reply function."""

    def __init__(self, load_scenario):
        self.zenoh_port = free_port()
        self.hub = s.open_session(s.hub_options(self.zenoh_port))
        self.stop = threading.Event()
        self.ws_port: int | None = None
        listening = threading.Event()

        def ready(port: int) -> None:
            self.ws_port = port
            listening.set()

        options = s.ZenohOptions(connect=(f"tcp/127.0.0.1:{self.zenoh_port}",))
        self.forwarded: list[int] = []
        self.server = threading.Thread(target=lambda: self.forwarded.append(
            serve_foxglove(options, 0, self.stop, ready=ready, status_period=0.2)), daemon=True)
        self.server.start()
        assert listening.wait(20), "the live server did not start"
        self.status_queryable = self.hub.declare_queryable(keys.STATUS_KEY, lambda q: reply_status(q, a_status()))
        problem = load_scenario("teaser")
        layout = layout_of(problem)
        self.robots = [EpisodePictures(self.hub, r, problem, layout) for r in ("robot1", "robot2")]
        self.publisher = threading.Thread(target=self._publish, daemon=True)
        self.publisher.start()

    def _publish(self) -> None:
        seq = 0
        while not self.stop.is_set() and seq < 400:  # bounded: 40 s at most
            seq += 1
            for robot in self.robots:
                robot.step(step(robot.publisher.robot, seq))
            self.stop.wait(0.1)

    def close(self) -> None:
        self.stop.set()
        self.publisher.join(10)
        self.server.join(20)
        for robot in self.robots:
            robot.close()
        self.status_queryable.undeclare()
        s.close_session(self.hub)


@pytest.fixture
def service(load_scenario):
    svc = Service(load_scenario)
    yield svc
    svc.close()


def test_a_client_receives_each_robots_pictures_and_the_status(service):
    client = FoxgloveWsClient(service.ws_port)
    try:
        assert "foxglove.sdk.v1" in client.headers
        wanted = {live_topic(r, n) for r in ("robot1", "robot2") for n in ("scene", "log")} | {STATUS_TOPIC}
        received: dict[str, list] = {}
        asked: dict[str, tuple[int, float]] = {}  # topic -> (channel id, when it was last subscribed)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(len(received.get(t, [])) >= 2 for t in wanted):
            event = client.next_event(deadline)
            if event[0] == "advertise":
                for channel in event[1]:
                    if channel["topic"] in wanted and channel["topic"] not in asked:
                        client.subscribe(channel["id"])
                        asked[channel["topic"]] = (channel["id"], time.monotonic())
            elif event[0] == "message":
                _kind, channel, log_time, payload = event
                received.setdefault(channel["topic"], []).append((channel, log_time, payload))
            # The SDK can answer "Unknown channel ID" to a subscribe sent right after the channel's
            # advertise (its first channel, about one run in ten): a channel quiet for 2 s is asked again.
            for topic, (channel_id, when) in list(asked.items()):
                if not received.get(topic) and time.monotonic() - when > 2.0:
                    client.subscribe(channel_id)
                    asked[topic] = (channel_id, time.monotonic())
        assert client.server_info is not None and client.server_info["name"] == "portal"
        assert {t for t in wanted if len(received.get(t, [])) >= 2} == wanted
    finally:
        client.close()
    topics = {c["topic"]: c for c in client.channels.values()}
    for robot in ("robot1", "robot2"):  # one namespace per robot, every picture channel
        assert {live_topic(robot, n) for n in keys.VIZ_CHANNELS} <= set(topics)
    for topic, messages in received.items():
        channel = messages[0][0]
        assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
        schema = json.loads(channel["schema"])
        for _channel, log_time, payload in messages:
            assert log_time > 0
            assert schema_errors(json.loads(payload), schema) == [], topic
    scene = json.loads(received[live_topic("robot2", "scene")][-1][2])
    robot = next(e for e in scene["entities"] if e["id"] == "robot")
    assert robot["frame_id"] == "robot2"
    status = json.loads(received[STATUS_TOPIC][-1][2])
    assert status["workers_alive"] == 2 and status["queued"] == 4 and status["jobs_in_flight"] == 2
    assert status["robots"] == [{"robot": "robot1", "task": "0123456789abcdef", "status": "running", "step": 3}]
    assert {w["worker"]: (w["in_flight"], w["done"]) for w in status["workers"]} == {"w1": (2, 7), "w2": (0, 5)}


def test_the_server_refuses_a_port_in_use():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        hub_port = free_port()
        hub = s.open_session(s.hub_options(hub_port))
        try:
            with pytest.raises(SessionError, match=f"127.0.0.1:{port}"):
                serve_foxglove(None, port, threading.Event(), session=hub)
        finally:
            s.close_session(hub)


def test_serve_with_a_live_view_on_a_port_in_use_says_so_in_one_line(portal_cli, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = portal_cli("serve", "--journal", str(tmp_path / "serve.journal"), "--foxglove", str(port),
                          "--connect", f"tcp/127.0.0.1:{free_port()}", timeout=60)
    assert done.returncode == 2 and done.stdout == "", done.stdout
    assert done.stderr.count("\n") == 1 and f"127.0.0.1:{port}" in done.stderr, done.stderr
