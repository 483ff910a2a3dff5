"""Zenoh access control (deploy/, portal_service.transport.acl) -- a real router process on 127.0.0.1.

The router runs in its own process (``portal acl router``), as deployed; the clients are sessions of this test process.  Each
``zenoh.open`` has its own runtime and its own TCP link to the router, and the
router's ACL judges each link by the user name authenticated on it, so
clients in one process are judged exactly like clients in separate processes
(``test_clients_in_separate_processes_are_judged_alike`` checks it).

Every forbidden put is sent by a session that *knows* a matching subscriber
(its publisher's matching status is true, so its client really sends the
put) and that subscribes to nothing itself (so no local delivery can hide
anything): the put reaches the router and is refused there.

No check that something did not arrive waits a fixed time. The router logs
each decision it makes on a message (TRACE), so a test waits for the line
saying it refused *this* session's put or declaration: a refused message is
dropped there and never forwarded later, so from that line on its absence is
final. Where nothing can cross at all, the bound is said where it is used.
"""

from __future__ import annotations

import json
import os
import socket
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import child_process
import pytest
import zenoh

from child_process import wait_until
from portal_service.transport import acl, keys, task_keys
from portal_service.transport import session as s
from portal_service.transport.errors import SessionError, ZenohConfigError

REPO = Path(__file__).resolve().parents[1]
ROBOT = "r1"
USERS = {"coordinator": "coordinator", "robot": "robot", "worker": "worker",
         "worker-w2": "worker:w2", "recorder": "recorder", "client": "client"}
GUEST = "guest"  # in the dictionary, so it can connect, but without a role
# The router logs each ACL decision at TRACE level (zenoh writes its log to stdout).
ACL_TRACE = {"RUST_LOG": "zenoh::net::routing::interceptor::access_control=trace"}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Inbox:
    """Payloads received by one subscriber."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self._lock = threading.Lock()
        self._payloads: list[bytes] = []
        self.subscriber = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self._payloads.append(sample.payload.to_bytes())

    def payloads(self) -> list[bytes]:
        with self._lock:
            return list(self._payloads)

    def has(self, payload: bytes) -> bool:
        return payload in self.payloads()


class Child(child_process.Child):
    expect_timeout = 15.0  # a router with access-control tracing on starts slower


# ------------------------------------------------------------ the deployment


class Deployment:
    def __init__(self, folder: Path) -> None:
        self.files = acl.write_credentials(folder, [*USERS, GUEST])
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        user_flags = [f"--user={user}={role}" for user, role in USERS.items()]
        self.router = Child(["-m", "portal_service.cli", "acl", "router", "--robot", ROBOT,
                             "--dictionary", str(self.files["dictionary"]),
                             "--listen", self.endpoint, *user_flags], **ACL_TRACE)
        self.router.expect("READY")
        self._sessions: list[zenoh.Session] = []
        self._senders: dict[str, zenoh.Session] = {}

    def refusals(self, session: zenoh.Session | str, message: str, key: str) -> int:
        """How many times so far the router logged that it refused ``message`` of ``session``
        (or of that zenoh id) on ``key``: ``message`` as zenoh names it, "Put (ingress)",
        "Declare Subscriber (ingress)", "Liveliness Token (ingress)", ... A put is judged against
        the permissions the router cached when the publisher declared its key ("Using cached
        result"); the table it logs while caching says "Put (ingress)" too, so only the cached
        line is a put's own. Declarations are judged one by one; the table says
        "Declare/Undeclare ..." and never matches."""
        zid = session if isinstance(session, str) else str(session.info.zid())
        verdict = f"is unauthorized to {message} on {key}"
        if message.startswith("Put "):
            verdict = f"Using cached result: {zid} {verdict}"
        return sum(1 for line in list(self.router.stdout) if zid in line and verdict in line)

    def wait_refused(self, session: zenoh.Session | str, message: str, key: str, before: int = 0) -> None:
        """Until the router has logged more than ``before`` refusals of ``message`` on ``key``."""
        assert wait_until(lambda: self.refusals(session, message, key) > before, 15.0), \
            f"the router logged no refusal of {message} on {key}"

    def password(self, user: str) -> str:
        return self.files[user].read_text().strip()

    def connect(self, user: str) -> zenoh.Session:
        session = s.open_session(acl.client_options(self.endpoint, user, self.password(user)))
        self._sessions.append(session)
        return session

    def sender(self, user: str) -> zenoh.Session:
        """A session of ``user`` that subscribes to nothing (one per user)."""
        if user not in self._senders:
            self._senders[user] = self.connect(user)
        return self._senders[user]

    def close(self) -> int:
        for session in self._sessions:
            s.close_session(session)
        return self.router.stop()


@pytest.fixture(scope="module")
def deployment(tmp_path_factory):
    dep = Deployment(tmp_path_factory.mktemp("acl"))
    yield dep
    assert dep.close() == 0, dep.router.stderr[-20:]


LEGIT_SUBSCRIPTIONS = {
    "coordinator": [keys.observation_key(ROBOT), keys.state_key(ROBOT), keys.results_pattern()],
    "robot": [keys.action_key(ROBOT)],
    "worker": [keys.job_key("w1")],
    "worker-w2": [keys.job_key("w2")],
    "recorder": [keys.all_keys(ROBOT), keys.workers_keys()],
    "client": [task_keys.feedback_key(ROBOT), task_keys.result_key(ROBOT)],
}


@pytest.fixture(scope="module")
def inboxes(deployment):
    """Each user's session with the subscriptions it needs: ``inboxes[user]`` (one Inbox per user)."""
    boxes: dict[str, list[Inbox]] = {}
    for user, key_exprs in LEGIT_SUBSCRIPTIONS.items():
        session = deployment.connect(user)
        boxes[user] = [Inbox(session, k) for k in key_exprs]

    class Boxes:
        def has(self, user: str, payload: bytes) -> bool:
            return any(box.has(payload) for box in boxes[user])

    return Boxes()


def publish(session: zenoh.Session, key: str, payload: bytes, *, must_match: bool = True) -> None:
    publisher = session.declare_publisher(key)
    try:
        if must_match:
            assert wait_until(lambda: publisher.matching_status.matching, 10.0), \
                f"the sender never learnt of a subscriber on {key}"
        publisher.put(payload)
    finally:
        publisher.undeclare()


def forge(deployment: "Deployment", session: zenoh.Session, key: str, payload: bytes, *,
          must_match: bool = True) -> None:
    """Put ``payload`` on ``key`` from a session that may not, and wait until the router has
    logged its refusal of that put: it has dropped it, so it can never arrive anywhere."""
    before = deployment.refusals(session, "Put (ingress)", key)
    publish(session, key, payload, must_match=must_match)
    deployment.wait_refused(session, "Put (ingress)", key, before)


# ------------------------------------------------------------ allowed


ALLOWED = [
    ("coordinator", keys.action_key(ROBOT), "robot"),
    ("coordinator", keys.job_key("w1"), "worker"),
    ("coordinator", keys.job_key("w2"), "worker-w2"),
    ("coordinator", keys.stats_key(ROBOT), "recorder"),
    ("coordinator", keys.event_key(ROBOT), "recorder"),
    ("robot", keys.observation_key(ROBOT), "coordinator"),
    ("robot", keys.state_key(ROBOT), "coordinator"),
    ("worker", keys.result_key("w1"), "coordinator"),
    ("worker", keys.result_key("w7"), "coordinator"),  # an unbound worker may take any id
    ("worker-w2", keys.result_key("w2"), "coordinator"),
    ("coordinator", task_keys.feedback_key(ROBOT), "client"),  # portal serve logs in as the coordinator
    ("coordinator", task_keys.result_key(ROBOT), "client"),
]


@pytest.mark.parametrize("sender,key,receiver", ALLOWED, ids=[f"{a}->{k.split('/', 2)[2]}" for a, k, _ in ALLOWED])
def test_right_user_is_allowed(deployment, inboxes, sender, key, receiver):
    tag = f"allowed {sender} {key} {time.monotonic_ns()}".encode()
    publish(deployment.sender(sender), key, tag)
    assert wait_until(lambda: inboxes.has(receiver, tag), 10.0), f"{receiver} did not receive it"
    assert wait_until(lambda: inboxes.has("recorder", tag), 10.0), "the recorder did not receive it"


# ------------------------------------------------------------ refused

# (sender, key, the user that would receive it if it passed, the user allowed to send on key)
REFUSED = [
    ("recorder", keys.action_key(ROBOT), "robot", "coordinator"),
    ("robot", keys.action_key(ROBOT), "robot", "coordinator"),
    ("worker", keys.action_key(ROBOT), "robot", "coordinator"),
    ("coordinator", keys.observation_key(ROBOT), "coordinator", "robot"),
    ("worker", keys.observation_key(ROBOT), "coordinator", "robot"),
    ("recorder", keys.state_key(ROBOT), "coordinator", "robot"),
    ("robot", keys.result_key("w1"), "coordinator", "worker"),
    ("coordinator", keys.result_key("w1"), "coordinator", "worker"),
    ("worker-w2", keys.result_key("w1"), "coordinator", "worker"),  # bound to w2
    ("robot", keys.job_key("w1"), "worker", "coordinator"),
    ("worker", keys.job_key("w1"), "worker", "coordinator"),
    ("recorder", keys.job_key("w2"), "worker-w2", "coordinator"),
    ("robot", keys.stats_key(ROBOT), "recorder", "coordinator"),
    ("worker", keys.event_key(ROBOT), "recorder", "coordinator"),
    ("client", task_keys.result_key(ROBOT), "client", "coordinator"),
    ("robot", task_keys.feedback_key(ROBOT), "client", "coordinator"),
    ("worker", task_keys.result_key(ROBOT), "recorder", "coordinator"),
    ("client", keys.action_key(ROBOT), "robot", "coordinator"),
]


@pytest.mark.parametrize("sender,key,receiver,owner", REFUSED,
                         ids=[f"{a}->{k.split('/', 2)[2]}" for a, k, _, _ in REFUSED])
def test_wrong_user_is_refused(deployment, inboxes, sender, key, receiver, owner):
    stamp = time.monotonic_ns()
    forged = f"forged {sender} {key} {stamp}".encode()
    canary = f"canary {owner} {key} {stamp}".encode()
    forge(deployment, deployment.sender(sender), key, forged)  # known subscriber: the put is really sent
    # The router has judged and dropped the forged put. The rightful sender's put, afterwards,
    # shows the path to the receivers works: had the forged one passed, it would be there.
    publish(deployment.sender(owner), key, canary)
    assert wait_until(lambda: inboxes.has(receiver, canary) and inboxes.has("recorder", canary), 10.0)
    assert not inboxes.has(receiver, forged)
    assert not inboxes.has("recorder", forged)


def test_the_router_process_is_the_one_refusing(deployment, inboxes):
    forged = f"forged {time.monotonic_ns()}".encode()
    forge(deployment, deployment.sender("recorder"), keys.action_key(ROBOT), forged)  # this put's own verdict
    verdict = f"is unauthorized to Put (ingress) on {keys.action_key(ROBOT)}"
    assert any("Username(recorder)" in line and verdict in line for line in deployment.router.stdout)
    assert not inboxes.has("robot", forged)


def test_user_without_role_may_do_nothing(deployment, inboxes):
    guest = deployment.connect(GUEST)  # its password is right: it does connect...
    assert wait_until(lambda: len(guest.info.routers_zid()) == 1, 10.0)
    spy = Inbox(guest, keys.all_keys(ROBOT))
    forged = f"forged guest {time.monotonic_ns()}".encode()
    key = keys.action_key(ROBOT)
    publisher = guest.declare_publisher(key)
    publisher.put(forged)  # ...but is told of no subscriber: its client may not even send the put
    # A query after the put on the guest's one link: once the router has judged the query, it has
    # judged the put (if it was sent) before it, and dropped it: the guest has no grant at all.
    before = deployment.refusals(guest, "Query (ingress)", key)
    guest.get(key, timeout=1.0)
    deployment.wait_refused(guest, "Query (ingress)", key, before)
    publisher.undeclare()
    canary = f"canary {time.monotonic_ns()}".encode()
    publish(deployment.sender("coordinator"), keys.action_key(ROBOT), canary)
    assert wait_until(lambda: inboxes.has("robot", canary) and inboxes.has("recorder", canary), 10.0)
    assert not inboxes.has("robot", forged) and not inboxes.has("recorder", forged)
    # Only its own put, delivered locally. Nothing from the router: with no role, the guest's
    # subscription never enters the router's routes (default deny, in both flows), so the canary
    # the router has just routed to the robot and the recorder had no route to it.
    assert spy.payloads() == [forged]


def test_refused_subscriptions_receive_nothing(deployment, inboxes):
    wanted = {
        "robot reads results": ("robot", keys.results_pattern()),
        "robot reads jobs": ("robot", keys.job_key("w1")),
        "w2 reads w1's jobs": ("worker-w2", keys.job_key("w1")),
        "worker reads everything": ("worker", keys.all_keys(ROBOT)),
        "coordinator reads everything": ("coordinator", keys.all_keys(ROBOT)),
        "recorder reads every robot": ("recorder", "portal/**"),
    }
    spies = {}
    for name, (user, key_expr) in wanted.items():
        session = deployment.connect(user)
        spies[name] = Inbox(session, key_expr)
        # The router refuses the declaration: it never routes anything to this subscriber.
        deployment.wait_refused(session, "Declare Subscriber (ingress)", key_expr)
    tag = f"secret {time.monotonic_ns()}".encode()
    for sender, key, receiver in [("coordinator", keys.job_key("w1"), "worker"),
                                  ("worker", keys.result_key("w1"), "coordinator"),
                                  ("robot", keys.observation_key(ROBOT), "coordinator")]:
        publish(deployment.sender(sender), key, tag + key.encode())
        assert wait_until(lambda: inboxes.has(receiver, tag + key.encode()), 10.0)
    # Routed after every spy's declaration was refused: no route led to any spy.
    assert {name: spy.payloads() for name, spy in spies.items()} == {name: [] for name in spies}


def test_only_workers_declare_worker_tokens(deployment):
    coordinator = deployment.connect("coordinator")
    roster = s.worker_roster(coordinator)
    watcher = deployment.connect("recorder")
    recorder_roster = s.worker_roster(watcher)  # may not watch tokens
    refused = [(deployment.connect("worker-w2"), "w3"),  # bound to w2
               (deployment.connect("robot"), "evil"), (deployment.connect("recorder"), "spy")]
    tokens = [
        s.declare_worker_token(deployment.connect("worker"), "w1"),
        s.declare_worker_token(deployment.connect("worker-w2"), "w2"),
        *(s.declare_worker_token(session, worker) for session, worker in refused),
    ]
    try:
        assert roster.wait_for(lambda alive: alive >= {"w1", "w2"}, 10.0)
        # Each refused token and the recorder's watch were dropped by the router, never routed:
        # once it has logged them, neither roster can hear of them any more.
        for session, worker in refused:
            deployment.wait_refused(session, "Liveliness Token (ingress)", keys.alive_key(worker))
        deployment.wait_refused(watcher, "Declare Liveliness Subscriber (ingress)", keys.alive_pattern())
        assert roster.alive() == {"w1", "w2"}
        assert recorder_roster.alive() == frozenset()
    finally:
        for token in tokens:
            token.undeclare()
        roster.close()
        recorder_roster.close()


def test_queries_are_refused(deployment):
    worker = deployment.connect("worker")
    queryable = worker.declare_queryable(keys.job_key("w1"),
                                         lambda query: query.reply(query.key_expr, b"answer"))
    try:
        deployment.wait_refused(worker, "Declare Queryable (ingress)", keys.job_key("w1"))
        asker = deployment.connect("coordinator")
        replies = list(asker.get(keys.job_key("w1"), timeout=0.5))
        assert [r for r in replies if r.ok is not None] == []
        # the query itself never passed the router either: no reply could have come after the timeout
        deployment.wait_refused(asker, "Query (ingress)", keys.job_key("w1"))
    finally:
        queryable.undeclare()



def test_only_workers_query_task_definitions_and_only_the_coordinator_answers(deployment):
    """Workers fetch a task they have not seen from its owner (portal/tasks/<task>/definition)."""
    from portal_service.scenarios.reference import ProblemRef
    from portal_service.service.task_definitions import TaskDefinitions, fetch_definition, source_of
    from portal_service.transport import messages as m

    source = source_of(ProblemRef.builtin("office", 2, "low", 3))
    task = "0123456789abcdef"
    sessions = {user: deployment.connect(user) for user in ("coordinator", "robot")}
    owners = {user: TaskDefinitions(session) for user, session in sessions.items()}
    owners["coordinator"].register(task, source)
    owners["robot"].register("fedcba9876543210", source)  # a robot may not answer
    try:
        # The router has judged both queryables (the robot's refused) before anyone asks.
        deployment.wait_refused(sessions["robot"], "Declare Queryable (ingress)", keys.definitions_pattern())
        assert wait_until(lambda: any(str(sessions["coordinator"].info.zid()) in line and
                                      f"is authorized to Declare Queryable (ingress) on {keys.definitions_pattern()}"
                                      in line for line in list(deployment.router.stdout)), 15.0)
        drops = m.DropCounter("test")
        assert fetch_definition(deployment.connect("worker"), task, drops, timeout=3.0) == source
        assert fetch_definition(deployment.connect("worker-w2"), task, drops, timeout=3.0) == source
        assert fetch_definition(deployment.connect("worker"), "fedcba9876543210", drops, timeout=1.0) is None
        for user in ("robot", "recorder"):
            assert fetch_definition(deployment.connect(user), task, drops, timeout=1.0) is None, user
        assert owners["robot"].answered == 0
    finally:
        for owner in owners.values():
            owner.close()

# ------------------------------------------------------------ no credentials


@pytest.mark.parametrize("username,password", [(None, None), ("robot", "wrong"), ("intruder", "x")],
                         ids=["no credentials", "wrong password", "unknown user"])
def test_client_without_valid_credentials_cannot_connect(deployment, username, password):
    opts = s.ZenohOptions(mode="client", connect=(deployment.endpoint,), username=username, password=password)
    with pytest.raises(SessionError):
        s.open_session(opts)


def test_peer_without_credentials_gets_no_link(deployment, inboxes):
    # A peer's zenoh.open returns even when it cannot connect (it keeps retrying); it returns
    # once its connect endpoint is linked or after Zenoh's scouting delay, so its first attempt
    # has been made (and refused) by then.
    peer = s.open_session(s.ZenohOptions(connect=(deployment.endpoint,)))
    try:
        forged = f"forged anonymous {time.monotonic_ns()}".encode()
        assert peer.info.routers_zid() == [] and peer.info.peers_zid() == []
        peer.put(keys.action_key(ROBOT), forged)
        # No link before the put nor after it: the put had nowhere to go, and Zenoh keeps no put
        # for a link that opens later. The canary shows the robot's path works.
        assert peer.info.routers_zid() == [] and peer.info.peers_zid() == []
        canary = f"canary {time.monotonic_ns()}".encode()
        publish(deployment.sender("coordinator"), keys.action_key(ROBOT), canary)
        assert wait_until(lambda: inboxes.has("robot", canary), 10.0)
        assert not inboxes.has("robot", forged)
    finally:
        s.close_session(peer)


CLIENT = """
import sys
from portal_service.testing.waits import wait_until
from portal_service.transport import acl, keys, session as s
endpoint, robot, tag = sys.argv[1:4]
for user, password in zip(sys.argv[4::2], sys.argv[5::2]):
    session = s.open_session(acl.client_options(endpoint, user, password))
    pub = session.declare_publisher(keys.action_key(robot))
    wait_until(lambda: pub.matching_status.matching, 10)
    pub.put(f"{tag} {user}".encode())
    print("SENT", user, pub.matching_status.matching, session.info.zid(), flush=True)
sys.stdin.read()  # up until the test stops it: the puts have left by then
"""


def test_clients_in_separate_processes_are_judged_alike(deployment, inboxes):
    tag = f"child {time.monotonic_ns()}"
    child = Child(["-c", textwrap.dedent(CLIENT), deployment.endpoint, ROBOT, tag,
                   "recorder", deployment.password("recorder"),
                   "coordinator", deployment.password("coordinator")])
    try:
        recorder = child.expect("SENT recorder").split()
        assert recorder[:3] == ["SENT", "recorder", "True"]
        assert child.expect("SENT coordinator").split()[:3] == ["SENT", "coordinator", "True"]
        assert wait_until(lambda: inboxes.has("robot", f"{tag} coordinator".encode()), 10.0)
        deployment.wait_refused(recorder[3], "Put (ingress)", keys.action_key(ROBOT))  # dropped there
        assert not inboxes.has("robot", f"{tag} recorder".encode())
    finally:
        assert child.stop() in (0, -15)


def test_an_episode_runs_through_the_access_controlled_router(tmp_path):
    """The real service (recorder, bound worker w2, robot, coordinator) as clients of the ACL router."""
    users = {"coordinator": "coordinator", "robot": "robot", "worker-w2": "worker:w2", "recorder": "recorder"}
    files = acl.write_credentials(tmp_path / "creds", users)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = Child(["-m", "portal_service.cli", "acl", "router", "--robot", ROBOT, "--listen", endpoint,
                    "--dictionary", str(files["dictionary"]), *[f"--user={u}={r}" for u, r in users.items()]])
    parts: list[Child] = []
    try:
        router.expect("READY")

        def portal(user: str, *argv: str) -> list[str]:
            return ["-m", "portal_service.cli", *argv, "--scenario", "teaser", "--robot", ROBOT,
                    "--mode", "client", "--connect", endpoint, "--user", user,
                    "--password-file", str(files[user])]

        for user, argv, ready in [("recorder", ("record", "--out-dir", str(tmp_path / "rec")), "READY recorder"),
                                  ("worker-w2", ("worker", "--id", "w2"), "READY worker w2"),
                                  ("robot", ("robot",), "READY robot")]:
            argv = portal(user, *argv)
            if user == "recorder":  # portal record takes no --scenario
                argv = [a for a in argv if a not in ("--scenario", "teaser")]
            parts.append(Child(argv))
            parts[-1].expect(ready, timeout=30)
        done = subprocess.run([sys.executable, *portal("coordinator", "coordinator", "--iterations", "50",
                                                       "--json", str(tmp_path / "c.json"))],
                              cwd=REPO, capture_output=True, text=True, timeout=120,
                              env=dict(os.environ, PYTHONPATH=str(REPO)))
        assert done.returncode == 0, done.stderr[-2000:]
        summary = json.loads((tmp_path / "c.json").read_text())
        assert summary["reached_goal"] is True
        assert summary["pool"]["jobs"] > 0 and summary["pool"]["results"] == summary["pool"]["jobs"]
        assert summary["pool"]["resent"] == 0 and summary["pool"]["local_plans"] == 0
        recorder = parts[0]
        assert recorder.stop() in (0, -15)
        recorded = json.loads(recorder.expect("RECORDED").split(" ", 1)[1])
        assert recorded[keys.result_key("w2")] == summary["pool"]["results"]
        assert recorded[keys.action_key(ROBOT)] == summary["steps"]
        assert recorded[keys.observation_key(ROBOT)] == summary["steps"]
    finally:
        for part in parts:
            part.stop()
        router.stop()


def test_a_client_submits_through_the_access_controlled_router_and_a_worker_cannot(tmp_path):
    """portal serve (as the coordinator) and a robot as clients of the ACL router; a client's task
    runs through it, feedback and result included; a worker's and a robot's submit get no answer."""
    from portal_service.client import TaskClient

    users = {"coordinator": "coordinator", "robot": "robot", "worker": "worker", "client": "client"}
    files = acl.write_credentials(tmp_path / "creds", users)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = Child(["-m", "portal_service.cli", "acl", "router", "--robot", ROBOT, "--listen", endpoint,
                    "--dictionary", str(files["dictionary"]), *[f"--user={u}={r}" for u, r in users.items()]])
    parts: list[Child] = []

    def login(user: str) -> list[str]:
        return ["--mode", "client", "--connect", endpoint, "--user", user, "--password-file", str(files[user])]

    def client(user: str, timeout: float) -> TaskClient:
        return TaskClient(acl.client_options(endpoint, user, files[user].read_text().strip()), timeout=timeout)

    try:
        router.expect("READY")
        for argv, ready in [(["robot", "--scenario", "teaser", "--robot", ROBOT], "READY robot"),
                            (["serve", "--journal", str(tmp_path / "serve.journal")], "READY serve")]:
            parts.append(Child(["-m", "portal_service.cli", *argv, *login(argv[0] == "robot" and "robot"
                                                                          or "coordinator")]))
            parts[-1].expect(ready, timeout=30)
        for user in ("worker", "robot"):
            with client(user, timeout=2.0) as refused:
                with pytest.raises(TimeoutError):
                    refused.list()
                with pytest.raises(TimeoutError):
                    refused.submit(ROBOT, "teaser", algo="pomcp", iterations=20, max_steps=3)
        with client("client", timeout=30.0) as allowed:
            # pomcp plans without workers: serve's actions, the robot's observations and state, and
            # the feedback and result all cross the router
            task = allowed.submit(ROBOT, "teaser", algo="pomcp", iterations=20, seed=1, max_steps=3)
            feedback = list(task.feedback(timeout=60))
            result = task.result()
            assert result.outcome in ("goal", "not_reached") and result.steps == len(feedback) > 0
            assert [f.seq for f in feedback] == list(range(1, result.steps + 1))
            listing = allowed.list()
            assert list(listing.tasks) == [task.task] and listing.tasks[task.task][1] == "done"
    finally:
        for part in parts:
            part.stop()
        router.stop()


# ------------------------------------------------------------ why a router


def _acl_peer(tmp_path: Path, user: str, listen: list[str], connect: list[str], allow_user: str | None):
    opts = s.ZenohOptions(listen=tuple(listen) or ("tcp/127.0.0.1:0",), connect=tuple(connect),
                          username=user, password=f"{user}-pw", auth_dictionary_file=str(tmp_path / "users"),
                          access_control=None if allow_user is None else {
                              "enabled": True, "default_permission": "deny",
                              "rules": [{"id": "all", "permission": "allow", "flows": ["ingress", "egress"],
                                         "messages": ["put", "declare_subscriber"], "key_exprs": ["t/**"]}],
                              "subjects": [{"id": "them", "usernames": [allow_user]}],
                              "policies": [{"rules": ["all"], "subjects": ["them"]}]})
    return s.open_session(opts)


def test_peer_acl_only_knows_the_peers_that_connected_to_it(tmp_path):
    """usrpwd authenticates the side that opens a link to the side that accepts it, not back.

    So an ACL in a peer matches only the users of links *it accepted*; on a link
    it opened the remote is anonymous and gets default_permission.  This is why
    the deployment puts the ACL in a router that accepts every link.
    """
    (tmp_path / "users").write_text("a:a-pw\nb:b-pw\n")
    outcome = {}
    took = {}  # seconds the acceptor case needed: for its declarations to cross, for its puts to arrive
    for acl_in in ("acceptor", "opener"):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        a = _acl_peer(tmp_path, "a", [endpoint], [], "b" if acl_in == "acceptor" else None)
        b = _acl_peer(tmp_path, "b", [], [endpoint], "a" if acl_in == "opener" else None)
        try:
            assert wait_until(lambda: len(b.info.peers_zid()) == 1, 10.0)
            start = time.monotonic()
            at_a, at_b = Inbox(a, "t/x"), Inbox(b, "t/x")
            # Publishers that count only the other side's subscribers: whether each side knows of
            # the other's subscriber (a session's own always matches its local one).
            to_b = a.declare_publisher("t/x", allowed_destination=zenoh.Locality.REMOTE)
            to_a = b.declare_publisher("t/x", allowed_destination=zenoh.Locality.REMOTE)
            known = lambda: to_b.matching_status.matching or to_a.matching_status.matching  # noqa: E731
            crossed = lambda: len(at_a.payloads()) > 1 or len(at_b.payloads()) > 1  # noqa: E731
            if acl_in == "acceptor":
                assert wait_until(lambda: to_b.matching_status.matching and to_a.matching_status.matching, 10.0)
                took["declared"] = time.monotonic() - start
                start = time.monotonic()
                a.put("t/x", b"from a")
                b.put("t/x", b"from b")
                assert wait_until(lambda: len(at_a.payloads()) == len(at_b.payloads()) == 2, 10.0)
                took["delivered"] = time.monotonic() - start
            else:
                # Every message across this link is refused, declarations included, so nothing
                # sent after the puts could cross it as a canary. The bound instead: ten times
                # what the same declarations and puts took on the acceptor case's link just
                # before (at least half a second), watched, so that a declaration or a put that
                # does cross ends the wait at once.
                wait_until(known, max(0.5, 10 * took["declared"]))
                a.put("t/x", b"from a")
                b.put("t/x", b"from b")
                wait_until(crossed, max(0.5, 10 * took["delivered"]))
            outcome[acl_in] = (sorted(at_a.payloads()), sorted(at_b.payloads()))
            to_b.undeclare()
            to_a.undeclare()
        finally:
            s.close_session(a)
            s.close_session(b)
    # ACL in the acceptor a: it knows b is "b", allowed: both directions pass.
    assert outcome["acceptor"] == ([b"from a", b"from b"], [b"from a", b"from b"])
    # ACL in the opener b: it cannot tell that a is "a": everything across the link is denied.
    assert outcome["opener"] == ([b"from a"], [b"from b"])


# ------------------------------------------------------------ the configuration itself


def _includes(granted: tuple[str, ...], key: str) -> bool:
    return any(zenoh.KeyExpr(g).includes(zenoh.KeyExpr(key)) for g in granted)


def test_who_may_publish_what():
    roles = [*acl.ROLES, "worker:w1"]
    publishers = {
        key: sorted(r for r in roles if _includes(acl.grants(ROBOT, r).publish, key))
        for key in [keys.action_key(ROBOT), keys.observation_key(ROBOT), keys.state_key(ROBOT),
                    keys.job_key("w1"), keys.result_key("w1"), keys.result_key("w2"),
                    keys.stats_key(ROBOT), keys.event_key(ROBOT), keys.action_key("r2"),
                    keys.alive_key("w1"), task_keys.feedback_key(ROBOT), task_keys.result_key(ROBOT)]
    }
    assert publishers == {
        keys.action_key(ROBOT): ["coordinator"],
        keys.observation_key(ROBOT): ["robot"],
        keys.state_key(ROBOT): ["robot"],
        keys.job_key("w1"): ["coordinator"],
        keys.result_key("w1"): ["worker", "worker:w1"],
        keys.result_key("w2"): ["worker"],
        keys.stats_key(ROBOT): ["coordinator"],
        keys.event_key(ROBOT): ["coordinator"],
        keys.action_key("r2"): [],
        keys.alive_key("w1"): [],  # a token, not a put
        task_keys.feedback_key(ROBOT): ["coordinator"],
        task_keys.result_key(ROBOT): ["coordinator"],
    }
    assert acl.grants(ROBOT, "recorder").publish == ()
    assert [r for r in roles if acl.grants(ROBOT, r).tokens] == ["worker", "worker:w1"]


def test_who_may_ask_and_answer_the_task_interface():
    roles = [*acl.ROLES, "worker:w1"]
    task_queries = [task_keys.SUBMIT, task_keys.CANCEL, task_keys.LIST]
    assert {k: [r for r in roles if _includes(acl.grants(ROBOT, r).query, k)] for k in task_queries} == \
        {k: ["client"] for k in task_queries}
    assert {k: [r for r in roles if _includes(acl.grants(ROBOT, r).answer, k)] for k in task_queries} == \
        {k: ["coordinator"] for k in task_queries}
    followers = {k: sorted(r for r in roles if _includes(acl.grants(ROBOT, r).subscribe, k))
                 for k in (task_keys.feedback_key(ROBOT), task_keys.result_key(ROBOT), task_keys.feedback_key("r2"))}
    assert followers == {task_keys.feedback_key(ROBOT): ["client", "recorder"],
                         task_keys.result_key(ROBOT): ["client", "recorder"], task_keys.feedback_key("r2"): []}
    # serve's one subscription to every robot's state may be declared; only this robot's is passed to it
    rules = {r["id"]: r for r in acl.acl_config(ROBOT)["rules"]}
    assert task_keys.ALL_ROBOT_STATES in rules["coordinator subscribes"]["key_exprs"]
    assert not _includes(tuple(rules["coordinator receives"]["key_exprs"]), task_keys.ALL_ROBOT_STATES)
    assert [r for r in roles if acl.grants(ROBOT, r).subscribe_wide] == ["coordinator"]


def test_acl_config_is_well_formed_and_accepted_by_zenoh(tmp_path):
    config = acl.acl_config(ROBOT, {**USERS, "worker-b": "worker"})
    assert config["enabled"] is True and config["default_permission"] == "deny"
    rule_ids = [r["id"] for r in config["rules"]]
    subject_ids = [sub["id"] for sub in config["subjects"]]
    assert len(set(rule_ids)) == len(rule_ids) and len(set(subject_ids)) == len(subject_ids)
    assert all(r["permission"] == "allow" for r in config["rules"])
    # a subject without user names would match every link
    assert all(sub["usernames"] and set(sub) == {"id", "usernames"} for sub in config["subjects"])
    assert {u for sub in config["subjects"] for u in sub["usernames"]} == {*USERS, "worker-b"}
    for policy in config["policies"]:
        assert set(policy["rules"]) <= set(rule_ids) and set(policy["subjects"]) <= set(subject_ids)
    assert all(k.startswith((f"portal/{ROBOT}/", "portal/workers/", "portal/tasks/"))
               or k == task_keys.ALL_ROBOT_STATES for r in config["rules"] for k in r["key_exprs"])
    assert acl.acl_config(ROBOT, dict(reversed(list(USERS.items())))) == acl.acl_config(ROBOT, USERS)
    made = s.make_config(acl.router_options(ROBOT, _dictionary_of(USERS, tmp_path)))
    assert json.loads(made.get_json("access_control"))["enabled"] is True


def _dictionary_of(users, folder: Path) -> str:
    path = folder / "dictionary"
    path.write_text("".join(f"{u}:pw\n" for u in users))
    return str(path)


@pytest.mark.parametrize("users", [{}, {"a:b": "robot"}, {"": "robot"}, {"a": "admin"}, {"a": "worker:"},
                                   {"a": "worker:x/y"}, {"a": "worker:*"}, {"a": None}],
                         ids=["empty", "colon", "blank", "unknown role", "no id", "slash", "wildcard", "none"])
def test_bad_users_are_refused(users):
    with pytest.raises(ZenohConfigError):
        acl.acl_config(ROBOT, users)


def test_options_refuse_a_non_mapping_acl():
    with pytest.raises(ZenohConfigError):
        s.ZenohOptions(access_control=[("enabled", True)])  # type: ignore[arg-type]
    assert s.make_config(s.ZenohOptions()).get_json("access_control/enabled") == "false"


def test_router_options_warn_about_dictionary_mismatches(tmp_path, caplog):
    dictionary = _dictionary_of(["coordinator", "stranger"], tmp_path)
    with caplog.at_level("WARNING", logger="portal_service.transport.acl"):
        opts = acl.router_options(ROBOT, dictionary, {"coordinator": "coordinator", "robot": "robot"})
    assert opts.mode == "router" and opts.auth_dictionary_file == dictionary
    text = caplog.text
    assert "robot has a role but no password" in text and "stranger" in text and "no role" in text
    with pytest.raises(ZenohConfigError):
        acl.router_options(ROBOT, tmp_path / "missing")


def test_write_credentials(tmp_path):
    files = acl.write_credentials(tmp_path / "c", ["robot", "coordinator"])
    assert sorted(files) == ["coordinator", "dictionary", "robot"]
    lines = files["dictionary"].read_text().splitlines()
    assert [line.split(":")[0] for line in lines] == ["coordinator", "robot"]
    assert {line.split(":", 1)[1] for line in lines} == {files[u].read_text().strip() for u in ("robot", "coordinator")}
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in files.values())
    assert s.read_password_file(str(files["robot"])) == files["robot"].read_text().strip()
    with pytest.raises(ZenohConfigError):
        acl.write_credentials(tmp_path / "c", ["robot"])  # never overwrites
    with pytest.raises(ZenohConfigError):
        acl.write_credentials(tmp_path / "d", ["bad:name"])


def test_shipped_config_is_the_generated_one():
    text = (REPO / "deploy" / "acl" / "robot1-router.json5").read_text()
    body = "\n".join(line for line in text.splitlines() if not line.startswith("//"))
    assert json.loads(body) == acl.router_config("robot1", "/etc/portal/zenoh/dictionary")
    read = json.loads(zenoh.Config.from_json5(text).get_json("access_control"))
    # zenoh fills the subject fields we leave out (interfaces, cert_common_names,
    # link_protocols, zids) with null, which matches anything: only user names count.
    read["subjects"] = [{k: v for k, v in sub.items() if v is not None} for sub in read["subjects"]]
    assert read == acl.acl_config("robot1")


def test_cli_prints_config_and_refuses_bad_roles(tmp_path):
    run = lambda *argv: subprocess.run([sys.executable, "-m", "portal_service.cli", "acl", *argv],
                                       capture_output=True, text=True, timeout=30, cwd=REPO)
    done = run("config", "--robot", "r9", "--dictionary", "/d", "--user", "c=coordinator",
               "--listen", "tcp/127.0.0.1:7999")
    assert done.returncode == 0, done.stderr
    body = json.loads("\n".join(line for line in done.stdout.splitlines() if not line.startswith("//")))
    assert body == acl.router_config("r9", "/d", {"c": "coordinator"}, ["tcp/127.0.0.1:7999"])
    bad = run("config", "--robot", "r9", "--dictionary", "/d", "--user", "c=boss")
    assert bad.returncode == 2 and "invalid role 'boss'" in bad.stderr
