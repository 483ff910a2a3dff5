"""Duplicated, late, out-of-order and malformed messages are told apart by sequence number.

Real Zenoh sessions on 127.0.0.1: the test opens the hub session on a free port and the parts
connect to it. The robot side runs the simulated robot on a thread (so its drop counts can be
read); the coordinator side runs a real ``portal robot`` and ``portal worker`` process, the
coordinator in the test, and a forger that answers every action with observations of the wrong
seq or episode before the real robot does.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from pathlib import Path

import msgpack
import pytest

from portal_service.scenarios.reference import ProblemRef
from portal_service.service.coordinator import Coordinator
from portal_service.service.processes import Part, free_port
from portal_service.solvers.base import Budget
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher, MessageSubscriber
from portal_service.transport.session import ZenohOptions, close_session, hub_options, open_session
from robot_sim.robot import Robot

TEASER = ("teaser", 4, "low", 0)  # the CLI's defaults for --scenario teaser
TEASER_ARGV = ["--scenario", "teaser", "--locations", "4", "--variance", "low", "--seed", "0"]
FORGED_STAMP = 1.0  # marks the forger's observations for the test; the coordinator does not look at stamps


@pytest.fixture
def hub():
    port = free_port()
    session = open_session(hub_options(port))
    try:
        yield session, f"tcp/127.0.0.1:{port}"
    finally:
        close_session(session)


def journal_lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_robot_answers_a_duplicate_once_and_drops_late_and_malformed_actions(hub, load_scenario, tmp_path):
    session, endpoint = hub
    problem = load_scenario(*TEASER)
    robot = "seqrobot"
    journal = tmp_path / "robot.journal"
    observations = MessageSubscriber(session, keys.observation_key(robot), m.Observation)
    states = MessageSubscriber(session, keys.state_key(robot), m.RobotState)
    bot = Robot(problem, 0, robot, ZenohOptions(connect=(endpoint,)), journal=journal)
    stop = threading.Event()
    thread = threading.Thread(target=bot.serve, args=(stop,), daemon=True)
    thread.start()
    try:
        assert states.recv(timeout=15) is not None, "the robot never sent its idle state"
        actions = MessagePublisher(session, keys.action_key(robot), m.Action)
        assert actions.wait_for_subscribers(10)
        names = [a.name for a in problem.task.actions[:4]]
        episode = "seq-test"

        def action(seq: int, name: str) -> m.Action:
            return m.Action(seq=seq, episode=episode, action=name, stamp=time.time())

        def answer() -> m.Observation:
            got = observations.recv(timeout=10)
            assert got is not None, "the robot did not answer"
            return got.message

        first = action(1, names[0])
        actions.publish(first)
        obs1 = answer()
        assert (obs1.seq, obs1.episode, obs1.action) == (1, episode, names[0])

        actions.publish(first)  # duplicate: answered again with the identical observation
        assert answer() == obs1

        actions.publish(action(3, names[2]))  # a gap is accepted: seq 2 never came
        obs3 = answer()
        assert (obs3.seq, obs3.action) == (3, names[2])

        actions.publish(action(2, names[1]))  # late, out of order: dropped, not executed, not answered
        key = keys.action_key(robot)
        session.put(key, b"\xc1 not msgpack")  # malformed bytes
        session.put(key, obs3.encode())  # a valid message of the wrong type for the key
        session.put(key, msgpack.packb({**action(5, names[3]).wire_dict(), "v": m.SCHEMA_VERSION + 1}))  # unknown version

        actions.publish(action(4, names[3]))
        # The robot takes its inbox in order, so the next answer comes after seq 2 and the garbage were handled:
        # it is seq 4's, nothing was answered for seq 2, and the robot is still serving.
        obs4 = answer()
        assert (obs4.seq, obs4.action) == (4, names[3])

        actions.publish(first)  # a late duplicate of an old seq: answered from memory, not executed again
        assert answer() == obs1
        assert observations.recv(timeout=0.5) is None
    finally:
        stop.set()
        thread.join(10)
    assert not thread.is_alive()
    executed = journal_lines(journal)
    assert [(e["seq"], e["action"]) for e in executed] == [(1, names[0]), (3, names[2]), (4, names[3])]
    assert bot.executed == [names[0], names[2], names[3]]
    assert bot.drops.by_reason() == {"out_of_order": 1, "malformed": 3}
    assert bot.sent["observation"] == 5  # 1, 1 again, 3, 4, 1 again


class Forger:
    """Answers every action at once with observations the coordinator must not take.

    For action (episode E, seq N): one of another episode, one of a future seq (N + 1000), one of
    the previous seq (N - 1), each claiming the goal is reached: taken, any of them would end the
    episode at once. Callbacks only enqueue; the forger's thread publishes.
    """

    def __init__(self, session, robot: str):
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.sent = 0
        self.stop = threading.Event()
        self._pub = MessagePublisher(session, keys.observation_key(robot), m.Observation)
        self._sub = session.declare_subscriber(keys.action_key(robot), lambda s: self.inbox.put(bytes(s.payload)))
        self._session, self._key = session, keys.observation_key(robot)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                payload = self.inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            action = m.decode(payload, m.Action)
            forged = [("another-episode", action.seq), (action.episode, action.seq + 1000)]
            if action.seq > 1:
                forged.append((action.episode, action.seq - 1))
            else:
                self._session.put(self._key, b"\x92garbage")
                self.sent += 1
            for episode, seq in forged:
                self._pub.publish(m.Observation(seq=seq, episode=episode, action=action.action, failed=False,
                                                facts=(), reached_goal=True, stamp=FORGED_STAMP))
                self.sent += 1

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self._sub.undeclare()


def test_coordinator_ignores_observations_of_another_seq_or_episode(hub, load_scenario, tmp_path):
    session, endpoint = hub
    problem = load_scenario(*TEASER)
    robot = "seqcoord"
    journal = tmp_path / "robot.journal"
    member = ["--connect", endpoint]
    real: list[bytes] = []  # every observation on the key, the forged ones too
    seen = session.declare_subscriber(keys.observation_key(robot), lambda s: real.append(bytes(s.payload)))
    parts = [Part("worker", ["worker", *TEASER_ARGV, "--robot", robot, "--id", "w1", *member], tmp_path),
             Part("robot", ["robot", *TEASER_ARGV, "--robot", robot, "--action-time", "0.2",
                            "--journal", str(journal), *member], tmp_path)]
    forger = Forger(session, robot)
    stop = threading.Event()
    watchdog = threading.Timer(90, stop.set)  # an episode that hangs fails instead of blocking the suite
    try:
        for part in parts:
            part.wait_ready(60)
        coordinator = Coordinator(problem, robot, ZenohOptions(connect=(endpoint,)), "portal",
                                  Budget(iterations=10), seed=0, ref=ProblemRef.builtin("teaser"), episode="seqepisode")
        watchdog.start()
        result = coordinator.run(stop)
    finally:
        watchdog.cancel()
        forger.close()
        codes = [part.stop() for part in parts]
        seen.undeclare()
    assert codes == [0, 0]
    assert result["reached_goal"]
    steps = result["steps"]
    executed = journal_lines(journal)
    # Every action was executed once, in order, and it is the action the coordinator chose.
    assert [e["seq"] for e in executed] == list(range(1, steps + 1))
    assert [e["action"] for e in executed] == result["actions"]
    # The robot answered each action once; the coordinator updated its belief with those answers only.
    robot_sent = json.loads(parts[1].value("SENT"))
    assert robot_sent[keys.observation_key(robot)] == steps
    answers = {}
    for payload in real:
        try:
            obs = m.decode(payload, m.Observation)
        except m.MessageError:
            continue
        if obs.stamp != FORGED_STAMP:
            answers[obs.seq] = obs
    assert sorted(answers) == list(range(1, steps + 1))
    assert answers[steps].reached_goal and not any(answers[s].reached_goal for s in range(1, steps))
    sim = coordinator.sim
    for record in result["trace"]:
        obs = answers[record["step"]]
        assert record["observation"] == sim.describe_observation(sim.encode_observation(obs.failed, list(obs.facts)))
    # The forged ones reached the coordinator and were counted as dropped (those sent after the last
    # action was answered may arrive after the episode has ended).
    drops = coordinator.drops.by_reason()
    assert forger.sent == 3 * steps  # 3 per action, the first action's third being malformed bytes
    assert drops.get("malformed") == 1
    assert drops.get("unexpected", 0) >= 3 * (steps - 1) - 1
