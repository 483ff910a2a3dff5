"""The wait for a robot's observation that the coordinator and serve share (service/exchange.py).

Real Zenoh on 127.0.0.1: the test's hub session plays the robot; the exchange's side is a second
session connected to it, whose subscribers fill the exchange's inbox as the coordinator's do. The
robot ignores the first copy of the action, so only a re-send after ``action_timeout`` gets it
answered; it then sends, before the true observation, everything the wait must drop.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

import pytest
import zenoh

from portal_service.service.exchange import ActionExchange
from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import ZenohOptions, close_session, hub_options, open_session

ROBOT = "xrobot"
EPISODE = "xepisode"
TRUE_STAMP = 7.0  # marks the observation the wait must return
TIMEOUT = 0.4  # action_timeout: short, so the test waits for one re-send only
log = logging.getLogger(__name__)


@pytest.fixture
def link():
    port = free_port()
    hub = open_session(hub_options(port))
    client = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
    try:
        yield hub, client
    finally:
        close_session(client)
        close_session(hub)


class Pondering:
    """Stands in for a solver set to ponder while the robot acts: counts its slices."""

    def __init__(self):
        self.slices = 0

    def ponders_while_acting(self) -> bool:
        return True

    def ponder(self, seconds: float) -> int:
        time.sleep(seconds)
        self.slices += 1
        return 3


class Robot:
    """Answers the second copy of an action it receives (never the first), after the junk."""

    def __init__(self, session, atom: str, state_in_inbox: threading.Event):
        self.copies: queue.SimpleQueue = queue.SimpleQueue()
        self._sub = session.declare_subscriber(keys.action_key(ROBOT), lambda s: self.copies.put(bytes(s.payload)))
        block = zenoh.CongestionControl.BLOCK
        self._obs = session.declare_publisher(keys.observation_key(ROBOT), congestion_control=block)
        self._state = session.declare_publisher(keys.state_key(ROBOT), congestion_control=block)
        self.atom = atom
        self.state_in_inbox = state_in_inbox
        self.received: list[m.Action] = []
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _observation(self, action: m.Action, **changes) -> bytes:
        fields = dict(seq=action.seq, episode=action.episode, action=action.action, failed=False,
                      facts=(self.atom,), reached_goal=False, stamp=1.0)
        return m.Observation(**{**fields, **changes}).encode()

    def _run(self) -> None:
        while len(self.received) < 2:
            try:
                self.received.append(m.decode(self.copies.get(timeout=20), m.Action))
            except queue.Empty:
                return
        action = self.received[-1]
        # On the state key: what would be taken if the wait read every key of its inbox.
        self._state.put(self._observation(action, stamp=TRUE_STAMP + 1))
        if not self.state_in_inbox.wait(20):  # keys are not ordered with each other: it goes in first
            return
        for payload in (b"\x92garbage",
                        self._observation(action, seq=action.seq + 1),
                        self._observation(action, episode="another-episode")):
            self._obs.put(payload)
        self._obs.put(self._observation(action, stamp=TRUE_STAMP))

    def close(self) -> None:
        self.thread.join(5)
        self._sub.undeclare()


def _exchange(client, inbox, problem, count_other_episodes, stop_after: float):
    """The exchange as the coordinator builds it, its inbox filled from the robot's observation and
    state keys; its wait gives up after ``stop_after`` seconds, so one that would never end fails
    the test instead of hanging it."""
    state_in_inbox = threading.Event()

    def take(sample) -> None:
        inbox.put((str(sample.key_expr), bytes(sample.payload)))
        if str(sample.key_expr) == keys.state_key(ROBOT):
            state_in_inbox.set()

    for key in (keys.observation_key(ROBOT), keys.state_key(ROBOT)):
        client.declare_subscriber(key, take)
    pub = MessagePublisher(client, keys.action_key(ROBOT), m.Action)
    resent: list[m.Action] = []
    deadline: list[float] = []  # from the wait's first check

    def resend(action: m.Action) -> None:
        resent.append(action)
        pub.publish(action)

    def check_stop() -> None:
        if not deadline:
            deadline.append(time.perf_counter() + stop_after)
        if time.perf_counter() > deadline[0]:
            raise TimeoutError("stopped")

    exchange = ActionExchange(inbox, ROBOT, EPISODE, problem.task.atom_index, m.DropCounter("test"), TIMEOUT,
                              resend=resend, check_stop=check_stop, log=log,
                              count_other_episodes=count_other_episodes)
    return exchange, pub, resent, state_in_inbox


@pytest.mark.parametrize("ponders", [False, True], ids=["blocking", "pondering"])
@pytest.mark.parametrize("count_other_episodes", [True, False], ids=["coordinator", "serve"])
def test_an_unanswered_action_is_sent_again_and_only_its_own_observation_is_taken(
        link, load_scenario, ponders, count_other_episodes):
    hub, client = link
    problem = load_scenario("teaser", 4, "low", 0)
    exchange, pub, resent, state_in_inbox = _exchange(client, queue.SimpleQueue(), problem, count_other_episodes,
                                                      stop_after=30)
    robot = Robot(hub, next(iter(problem.task.atom_index)), state_in_inbox)
    assert pub.wait_for_subscribers(10.0)
    solver = Pondering() if ponders else None
    action = m.Action(seq=3, episode=EPISODE, action=problem.task.actions[0].name, stamp=time.time())
    try:
        pub.publish(action)
        started = time.perf_counter()
        obs, pondered = exchange.await_observation(solver, action)
        waited = time.perf_counter() - started
    finally:
        robot.close()
    assert obs.stamp == TRUE_STAMP and obs.seq == 3 and obs.episode == EPISODE
    # Answered only because it was sent again, with the same seq, after the timeout.
    assert len(robot.received) == 2 and all(a == action for a in robot.received)
    assert resent and all(a == action for a in resent)
    assert waited > TIMEOUT
    # The junk on the observation key was dropped and counted; another episode's only when asked.
    assert exchange.drops.by_reason() == {"malformed": 1, "unexpected": 2 if count_other_episodes else 1}
    if ponders:
        assert solver.slices > 0 and pondered == 3 * solver.slices
    else:
        assert pondered == 0


def test_the_wait_ends_when_the_caller_stops_it(link, load_scenario):
    hub, client = link
    problem = load_scenario("teaser", 4, "low", 0)
    deaf = hub.declare_subscriber(keys.action_key(ROBOT), lambda s: None)  # hears the action, never answers
    exchange, pub, resent, _ = _exchange(client, queue.SimpleQueue(), problem, True, stop_after=1.0)
    assert pub.wait_for_subscribers(10.0)
    action = m.Action(seq=1, episode=EPISODE, action=problem.task.actions[0].name, stamp=time.time())
    pub.publish(action)
    with pytest.raises(TimeoutError):
        exchange.await_observation(Pondering(), action)
    deaf.undeclare()
    assert 1 <= len(resent) <= int(1.0 / TIMEOUT)


class Answering:
    """A robot that answers each action once with the given facts."""

    def __init__(self, session, facts: tuple[str, ...]):
        self._obs = session.declare_publisher(keys.observation_key(ROBOT), congestion_control=zenoh.CongestionControl.BLOCK)
        self.facts = facts
        self._sub = session.declare_subscriber(keys.action_key(ROBOT), self._answer)

    def _answer(self, sample) -> None:
        action = m.decode(bytes(sample.payload), m.Action)
        self._obs.put(m.Observation(seq=action.seq, episode=action.episode, action=action.action, failed=False,
                                    facts=self.facts, reached_goal=False, stamp=TRUE_STAMP).encode())


def test_an_observation_naming_unknown_atoms_is_taken_and_reported_not_sent_again(link, load_scenario):
    """Dropping such an answer would have the action sent again forever: the link takes it, leaves
    the unknown atoms out of the observation the belief weighs, and reports them."""
    from portal_service.model.simulator import Simulator
    from portal_service.service.exchange import RobotLink

    hub, client = link
    problem = load_scenario("teaser", 4, "low", 0)
    known = "(at cup ktable)"
    robot = Answering(hub, (known, "(no such atom)"))
    exchange, pub, resent, _ = _exchange(client, queue.SimpleQueue(), problem, True, stop_after=20)
    assert pub.wait_for_subscribers(10.0)
    reported = []
    link = RobotLink(exchange, Simulator(problem), EPISODE, lambda msg, _new: pub.publish(msg),
                     unknown=lambda obs, atoms: reported.append((obs.seq, atoms)))
    sense = problem.task.action_index["(sense ktable)"]
    executed = link.execute(5, sense, None)
    assert reported == [(5, ["(no such atom)"])]
    assert executed.observation == Simulator(problem).encode_observation(False, [known])
    assert resent == [] and link.last.facts == (known, "(no such atom)")
