"""Zenoh sessions, discovery, liveliness and typed pub/sub -- real sessions on 127.0.0.1."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time

import pytest
import zenoh
from child_process import Child, wait_until

from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport import session as s
from portal_service.transport.errors import MessageError, SessionError, ZenohConfigError
from portal_service.transport.pubsub import MessagePublisher, MessageSubscriber


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture
def children():
    started: list[Child] = []

    def start(code: str, *args: str) -> Child:
        child = Child.python(code, *args)
        started.append(child)
        return child

    yield start
    for child in started:
        child.kill()


@pytest.fixture
def sessions():
    opened: list[zenoh.Session] = []

    def open_(opts: s.ZenohOptions) -> zenoh.Session:
        session = s.open_session(opts)
        opened.append(session)
        return session

    yield open_
    for session in opened:
        s.close_session(session)


# ------------------------------------------------------------ configuration


def test_default_options_are_a_loopback_member():
    opts = s.ZenohOptions()
    assert opts.resolved_listen() == ("tcp/127.0.0.1:0",)
    assert opts.resolved_connect() == (s.DEFAULT_HUB_ENDPOINT,) == ("tcp/127.0.0.1:7450",)
    config = s.make_config(opts)
    assert '"peer"' in config.get_json("mode")
    assert "tcp/127.0.0.1:0" in config.get_json("listen/endpoints")
    assert "tcp/127.0.0.1:7450" in config.get_json("connect/endpoints")
    assert config.get_json("scouting/multicast/enabled") == "false"
    assert config.get_json("scouting/gossip/enabled") == "true"


def test_hub_router_and_lease_options():
    hub = s.hub_options(7461)
    assert hub.resolved_listen() == ("tcp/127.0.0.1:7461",) and hub.resolved_connect() == ()
    router = s.ZenohOptions(mode="router")
    assert router.resolved_listen() == (s.DEFAULT_ROUTER_ENDPOINT,) and router.resolved_connect() == ()
    client = s.ZenohOptions(mode="client", connect=("tcp/127.0.0.1:7447",))
    assert client.resolved_listen() == ()
    config = s.make_config(s.ZenohOptions(lease_ms=s.WORKER_LEASE_MS))
    assert config.get_json("transport/link/tx/lease") == "1000"
    creds = s.ZenohOptions(username="u", password="secret", auth_dictionary_file="/x")
    assert "secret" not in repr(creds)
    assert '"u"' in s.make_config(creds).get_json("transport/auth/usrpwd/user")


@pytest.mark.parametrize("kwargs", [
    {"mode": "bogus"},
    {"connect": ("not an endpoint",)},
    {"listen": ("",)},
    {"username": "u"},
    {"password": "p"},
    {"lease_ms": 10},
    {"lease_ms": True},
])
def test_invalid_options(kwargs):
    with pytest.raises(ZenohConfigError):
        s.ZenohOptions(**kwargs)


def test_zenoh_rejects_bad_endpoint_port():
    # the endpoint's shape passes, zenoh itself refuses the port when opening
    with pytest.raises(SessionError, match="invalid port"):
        s.open_session(s.ZenohOptions(listen=("tcp/127.0.0.1:notaport",)))


def test_argparse_flags(tmp_path):
    pw = tmp_path / "pw"
    pw.write_text("s3cret\nignored\n")
    pw.chmod(0o600)
    parser = s.add_argparse_flags(argparse.ArgumentParser())
    args = parser.parse_args(["--connect", "tcp/127.0.0.1:1", "--connect", "tcp/127.0.0.1:2",
                              "--listen", "tcp/127.0.0.1:3", "--user", "bob",
                              "--password-file", str(pw)])
    opts = s.options_from_args(args, lease_ms=1000)
    assert opts.connect == ("tcp/127.0.0.1:1", "tcp/127.0.0.1:2")
    assert opts.listen == ("tcp/127.0.0.1:3",)
    assert (opts.username, opts.password, opts.lease_ms) == ("bob", "s3cret", 1000)
    # there is deliberately no way to pass a password inline, not even by prefix matching
    for argv in (["--password", "x"], ["--passw", "x"], ["--password=x"]):
        with pytest.raises(SystemExit):
            with open(os.devnull, "w") as devnull:
                old, sys.stderr = sys.stderr, devnull
                try:
                    parser.parse_args(argv)
                finally:
                    sys.stderr = old
    hub = s.options_from_args(parser.parse_args([]), role="hub")
    assert hub.resolved_listen() == (s.DEFAULT_HUB_ENDPOINT,) and hub.resolved_connect() == ()
    member = s.options_from_args(parser.parse_args([]))
    assert member.resolved_connect() == (s.DEFAULT_HUB_ENDPOINT,)
    with pytest.raises(ZenohConfigError):
        s.options_from_args(parser.parse_args(["--user", "bob"]))
    with pytest.raises(ZenohConfigError):
        s.options_from_args(parser.parse_args(["--user", "b", "--password-file", str(tmp_path / "no")]))
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(ZenohConfigError):
        s.options_from_args(parser.parse_args(["--user", "b", "--password-file", str(tmp_path / "empty")]))


def test_busy_listen_port_is_a_session_error(sessions):
    port = free_port()
    sessions(s.hub_options(port))
    with pytest.raises(SessionError, match="Address already in use"):
        sessions(s.hub_options(port))


# ------------------------------------------------------- two processes


ECHO_ROBOT = """
import sys, time
from portal_service.transport import keys, messages as m, session as s
from portal_service.transport.pubsub import MessagePublisher, MessageSubscriber
robot, listen = sys.argv[1], sys.argv[2]
sess = s.open_session(s.ZenohOptions(listen=(listen,)))
sub = MessageSubscriber(sess, keys.action_key(robot), m.Action)
pub = MessagePublisher(sess, keys.observation_key(robot), m.Observation)
print("READY", flush=True)
while True:
    got = sub.recv(timeout=30)
    if got is None:
        break
    a = got.message
    pub.wait_for_subscribers(10)
    pub.publish(m.Observation(a.seq, a.episode, a.action, False, ["at robot c2"], a.seq == 2, time.time()))
"""


def test_two_processes_exchange_messages(children, sessions):
    port = free_port()
    robot = children(ECHO_ROBOT, "r1", loopback(port))
    robot.expect("READY")
    sess = sessions(s.ZenohOptions(connect=(loopback(port),), listen=("tcp/127.0.0.1:0",)))
    obs = MessageSubscriber(sess, keys.observation_key("r1"), m.Observation)
    act = MessagePublisher(sess, keys.action_key("r1"), m.Action)
    # the subscription must reach the robot before the first action is sent
    assert act.wait_for_subscribers(5.0)
    tracker = m.SeqTracker()
    for seq in range(3):
        act.publish(m.Action(seq, "ep1", f"move c{seq} c{seq + 1}", time.time()))
        got = obs.recv(timeout=5)
        assert got is not None, f"no observation for seq {seq}"
        assert got.key == "portal/r1/robot/observation"
        assert (got.message.seq, got.message.episode) == (seq, "ep1")
        assert tracker.check(got.message.episode, got.message.seq).accepted
    assert got.message.reached_goal is True
    assert obs.drops.total() == 0


HUB = """
import sys
from portal_service.transport import session as s
sess = s.open_session(s.hub_options(int(sys.argv[1])))
print("READY", flush=True)
sys.stdin.read()  # up until the test ends it
"""

MEMBER_PUBLISHER = """
import sys, time
from portal_service.transport import keys, messages as m, session as s
from portal_service.transport.pubsub import MessagePublisher
sess = s.open_session(s.ZenohOptions(connect=(sys.argv[1],)))
pub = MessagePublisher(sess, keys.state_key("r1"), m.RobotState)
print("READY", flush=True)
seq = 0
while True:
    pub.publish(m.RobotState(seq, "ep1", "c1", float(seq), 0.0, [], time.time()))
    print(f"SENT {seq}", flush=True)
    seq += 1
    time.sleep(0.05)
"""


def test_members_mesh_through_hub_and_survive_it(children, sessions):
    """Default semantics: members connect to the hub, gossip meshes them, the hub may die.

    The member (this process) starts *before* the hub exists: its connection is retried.
    """
    hub_port = free_port()
    hub_endpoint = loopback(hub_port)
    me = sessions(s.ZenohOptions(connect=(hub_endpoint,)))  # listens on tcp/127.0.0.1:0
    states = MessageSubscriber(me, keys.state_key("r1"), m.RobotState)
    hub = children(HUB, str(hub_port))
    hub.expect("READY")
    publisher = children(MEMBER_PUBLISHER, hub_endpoint)
    publisher.expect("READY")
    first = states.recv(timeout=10)
    assert first is not None, "no state through the hub-bootstrapped mesh"
    hub.kill()  # the members are linked directly now (kill returns once the hub has exited)
    hub_gone = time.time()
    # A state the publisher stamped after the hub died, not one already on its way through it.
    after = states.recv(timeout=5)
    while after is not None and after.message.stamp <= hub_gone:
        after = states.recv(timeout=5)
    assert after is not None, "no state sent after the hub died"


# ----------------------------------------------------------- liveliness


WORKER = """
import sys
from portal_service.transport import session as s
opts = s.ZenohOptions(connect=(sys.argv[1],), lease_ms=int(sys.argv[4]))
sess = s.open_session(opts)
token = s.declare_worker_token(sess, sys.argv[3])  # argv[2]: a robot, which workers no longer have
print("READY", flush=True)
sys.stdin.read()  # up until the test ends it
"""


def test_roster_sees_worker_appear_and_vanish_on_sigkill(children, sessions):
    port = free_port()
    coordinator = sessions(s.hub_options(port))
    roster = s.worker_roster(coordinator)
    try:
        early = children(WORKER, loopback(port), "r1", "w-early", "1000")
        early.expect("READY")
        assert roster.wait_alive("w-early", timeout=5)
        worker = children(WORKER, loopback(port), "r1", "w-1", str(s.WORKER_LEASE_MS))
        worker.expect("READY")
        assert roster.wait_alive("w-1", timeout=5)
        assert roster.alive() == {"w-early", "w-1"}
        roster.drain_changes()
        t0 = time.monotonic()
        worker.proc.send_signal(signal.SIGKILL)
        assert roster.wait_gone("w-1", timeout=5), "SIGKILLed worker still in the roster"
        elapsed = time.monotonic() - t0
        print(f"\nroster: SIGKILLed worker gone after {elapsed * 1000:.1f} ms")
        assert elapsed < 2.0
        assert roster.alive() == {"w-early"}
        changes = roster.drain_changes()
        assert [(c.member, c.alive) for c in changes] == [("w-1", False)]
    finally:
        roster.close()


def test_roster_history_and_short_lease_on_hung_worker(children, sessions):
    """A worker that started first is seen (history); a hung (SIGSTOPped) one is dropped by lease."""
    port = free_port()
    coordinator = sessions(s.hub_options(port))
    worker = children(WORKER, loopback(port), "r1", "w-hung", str(s.WORKER_LEASE_MS))
    worker.expect("READY")
    # The roster must learn of the token from history: make sure the token is known here first.
    assert wait_until(lambda: any(r.ok is not None for r in coordinator.liveliness().get(keys.alive_pattern(),
                                                                                         timeout=1.0)), 5)
    roster = s.worker_roster(coordinator)
    try:
        assert roster.wait_alive("w-hung", timeout=5)
        t0 = time.monotonic()
        worker.proc.send_signal(signal.SIGSTOP)  # sockets stay open: only the lease can tell
        try:
            assert roster.wait_gone("w-hung", timeout=6), "hung worker not dropped by its lease"
            elapsed = time.monotonic() - t0
        finally:
            worker.proc.send_signal(signal.SIGKILL)
        print(f"\nroster: SIGSTOPped worker (lease {s.WORKER_LEASE_MS} ms) gone after {elapsed:.2f} s")
        assert 0.5 < elapsed < 4.0
    finally:
        roster.close()


# --------------------------------------------------------------- router


def test_run_router_forwards_between_peers_and_clients(sessions):
    port = free_port()
    stop, ready = threading.Event(), threading.Event()
    errors: list[BaseException] = []

    def target():
        try:
            s.run_router(s.ZenohOptions(listen=(loopback(port),)), stop, ready)
        except BaseException as exc:  # surfaced below
            errors.append(exc)
            ready.set()

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    try:
        assert ready.wait(10) and not errors, errors
        # neither side listens, so only the router can carry the data
        client = sessions(s.ZenohOptions(mode="client", connect=(loopback(port),)))
        peer = sessions(s.ZenohOptions(connect=(loopback(port),), listen=()))
        sub = MessageSubscriber(client, keys.event_key("r1"), m.Event)
        pub = MessagePublisher(peer, keys.event_key("r1"), m.Event)
        assert pub.wait_for_subscribers(5.0)
        pub.publish(m.Event("none", "warning", {"text": "hello"}, time.time()))
        got = sub.recv(timeout=5)
        assert got is not None and got.message.detail == {"text": "hello"}
    finally:
        stop.set()
        thread.join(10)
    assert not thread.is_alive()


def test_client_without_router_fails_to_open():
    with pytest.raises(SessionError):
        s.open_session(s.ZenohOptions(mode="client", connect=(loopback(free_port()),)))


# ------------------------------------------------------------- auth


def test_usrpwd_authentication(sessions, tmp_path):
    dictionary = tmp_path / "users"
    dictionary.write_text("hub:hpw\nbob:bpw\n")
    port = free_port()
    common = {"auth_dictionary_file": str(dictionary)}
    hub = sessions(s.hub_options(port, username="hub", password="hpw", **common))
    received: list[bytes] = []
    sub = hub.declare_subscriber("portal/r1/**", lambda sample: received.append(sample.payload.to_bytes()))
    good = sessions(s.ZenohOptions(connect=(loopback(port),), username="bob", password="bpw", **common))
    assert wait_until(lambda: len(good.info.peers_zid()) == 1, 10)
    # A peer's open returns once its connect endpoint is linked, or after Zenoh's scouting delay
    # if it is not: by then bad's first attempt has been made (and refused), as good's succeeded.
    bad = sessions(s.ZenohOptions(connect=(loopback(port),), username="bob", password="wrong", **common))
    assert bad.info.peers_zid() == []
    bad.put("portal/r1/robot/state", b"bad")
    # No link before its put nor after it: the put had nowhere to go, and Zenoh keeps no put for a
    # link that opens later; so it can never arrive. good's put shows the hub's subscriber hears.
    assert bad.info.peers_zid() == []
    good.put("portal/r1/robot/state", b"good")
    assert wait_until(lambda: b"good" in received, 10)
    assert b"bad" not in received and bad.info.peers_zid() == []
    sub.undeclare()


# ----------------------------------------------------------- pub/sub


def test_subscriber_drops_and_counts_garbage(sessions):
    port = free_port()
    a = sessions(s.hub_options(port))
    b = sessions(s.ZenohOptions(connect=(loopback(port),)))
    drops = m.DropCounter("test")
    sub = MessageSubscriber(b, keys.action_key("r1"), m.Action, drops=drops)
    pub = MessagePublisher(a, keys.action_key("r1"), m.Action)
    assert pub.wait_for_subscribers(5.0)
    # A plain put uses congestion control DROP, and Zenoh may drop the fragmented
    # oversized payload under load (CI saw 2 of 3); BLOCK makes all three arrive.
    block = zenoh.CongestionControl.BLOCK
    a.put(keys.action_key("r1"), b"\x93garbage", congestion_control=block)
    a.put(keys.action_key("r1"), m.Observation(0, "e", "a", False, [], False, 0.0).encode(),
          congestion_control=block)
    a.put(keys.action_key("r1"), b"x" * (m.DEFAULT_MAX_PAYLOAD + 1), congestion_control=block)
    pub.publish(m.Action(0, "e", "move a b", 1.0))
    got = sub.recv(timeout=5)
    assert got is not None and got.message == m.Action(0, "e", "move a b", 1.0)
    # Nothing valid follows; draining counts any garbage still in flight.
    assert wait_until(lambda: sub.recv(timeout=0.05) is None and drops.total() >= 3, 5)
    assert drops.counts() == {(keys.action_key("r1"), "malformed"): 3}
    with pytest.raises(MessageError):
        pub.publish(m.Observation(0, "e", "a", False, [], False, 0.0))  # type: ignore[arg-type]


def test_subscriber_queue_full_is_counted(sessions):
    port = free_port()
    a = sessions(s.hub_options(port))
    b = sessions(s.ZenohOptions(connect=(loopback(port),)))
    sub = MessageSubscriber(b, keys.state_key("r1"), m.RobotState, maxsize=5)
    pub = MessagePublisher(a, keys.state_key("r1"), m.RobotState)
    assert pub.wait_for_subscribers(5.0)
    for seq in range(20):
        pub.publish(m.RobotState(seq, "e", "c", 0.0, 0.0, [], 1.0))
    assert wait_until(lambda: sub.drops.total() == 15, 5)
    assert [r.message.seq for r in sub.drain()] == [0, 1, 2, 3, 4]


# -------------------------------------------------------- process exit


FORGETFUL = """
from portal_service.transport import session as s
sess = s.open_session(s.ZenohOptions(listen=("tcp/127.0.0.1:0",), connect=()))
sub = sess.declare_subscriber("portal/r1/**", lambda sample: None)
roster = s.worker_roster(sess)
print("READY", flush=True)
# exits without closing anything: zenoh's callback threads would keep it alive
"""


def test_process_exits_even_if_session_left_open(children):
    child = children(FORGETFUL)
    child.expect("READY")
    assert child.proc.wait(timeout=10) == 0
