"""portal serve with real processes over real Zenoh on loopback: robots, workers, a recorder as
the hub, serve, and the Python client; events are awaited, never slept for."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import msgpack
import pytest

from portal_service.client import TaskClient, TaskRefused
from portal_service.service.processes import Part, free_port, stop_all
from portal_service.testing.waits import before_canary, wait_until
from portal_service.transport import keys, task_keys
from portal_service.transport import messages as m
from portal_service.transport import task_messages as tm
from portal_service.transport.session import ZenohOptions

TEASER = Path(__file__).resolve().parents[1] / "portal_service" / "scenarios" / "teaser"
TEASER_SOURCE = m.ProblemSource(kind="builtin", name="teaser", locations=4, variance="low", seed=0, domain="",
                                problem="", uncertainty="", init=())


class Cluster:
    """A recorder as the hub, then workers, robots and serve, each its own process. Workers and
    robots start at once and are awaited together (their READY) when serve starts or a client
    connects; serve is awaited when it starts, since a client may already be waiting for it."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.port = free_port()
        self.member = ["--connect", f"tcp/127.0.0.1:{self.port}"]
        self.parts: list[Part] = []
        self._starting: list[Part] = []
        self.journal = tmp / "serve.journal"
        hub = Part("recorder", ["record", "--robot", "r1", "--path", str(tmp / "r1.mcap"),
                                "--listen", f"tcp/127.0.0.1:{self.port}"], tmp)
        self.parts.append(hub)
        hub.wait_ready(30)

    def start(self, role: str, argv: list[str]) -> Part:
        part = Part(role, [*argv, *self.member], self.tmp)
        self.parts.append(part)
        self._starting.append(part)
        return part

    def ready(self) -> None:
        """Until every part started so far has printed READY."""
        while self._starting:
            self._starting.pop(0).wait_ready(60)

    def worker(self, wid: str) -> Part:
        """A worker shared by every robot: it fetches the definition of a task it has not seen."""
        return self.start(f"worker {wid}", ["worker", "--id", wid])

    def robot(self, robot: str, *problem: str, action_time: float = 0.0) -> Part:
        return self.start(f"robot {robot}", ["robot", "--robot", robot, *problem, "--seed", "1",
                                             "--action-time", str(action_time),
                                             "--journal", str(self.tmp / f"{robot}.journal")])

    def serve(self) -> Part:
        part = self.start("serve", ["serve", "--journal", str(self.journal), "--action-timeout", "5"])
        self.ready()
        return part

    def client(self) -> TaskClient:
        self.ready()
        return TaskClient(ZenohOptions(connect=(f"tcp/127.0.0.1:{self.port}",)))

    def journal_of(self, robot: str) -> list[dict]:
        path = self.tmp / f"{robot}.journal"
        return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []

    def close(self) -> None:
        stop_all([part.proc for part in self.parts[1:]], 15.0)  # all at once; the hub last
        for part in reversed(self.parts):
            part.stop()


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    yield c
    c.close()


def _actions_of(journal: list[dict], task: str) -> list[tuple[int, str]]:
    return [(e["seq"], e["action"]) for e in journal if e["episode"] == task]


def test_two_robots_served_at_once_then_a_second_task_in_the_same_world(cluster, tmp_path):
    cluster.worker("w1")
    cluster.worker("w2")
    cluster.robot("r1", "teaser")
    cluster.robot("r2", "office", "--locations", "2")
    cluster.serve()
    with cluster.client() as client:
        one = client.submit("r1", "teaser", iterations=10, seed=1)
        two = client.submit("r2", "office", locations=2, problem_seed=1, iterations=10, seed=1)
        steps = {one.task: list(one.feedback(timeout=120)), two.task: list(two.feedback(timeout=120))}
        assert one.result().outcome == "goal" and two.result().outcome == "goal"
        for handle in (one, two):
            feedback = steps[handle.task]
            assert [f.seq for f in feedback] == list(range(1, handle.result().steps + 1))
            assert feedback[-1].belief and all(float(c.split()[0]) >= 0 for cs in feedback[-1].belief.values()
                                               for c in cs)
            journal = cluster.journal_of(handle.robot)
            assert [a for _s, a in _actions_of(journal, handle.task)] == [f.action for f in feedback]
        assert _actions_of(cluster.journal_of("r1"), one.task)[-1][1] == "(put cup kitchen)"

        # The same robot, the same world: the next task starts where the last one left it.
        home = tmp_path / "home"
        home.mkdir()
        for name in ("domain.pddl", "uncertainty.toml"):
            (home / name).write_text((TEASER / name).read_text())
        (home / "problem.pddl").write_text((TEASER / "problem.pddl").read_text()
                                           .replace("(at cup kitchen))))", "(robot-at start))))"))
        again = client.submit("r1", str(home), init=("robot-at kitchen", "not robot-at start"), iterations=5, seed=1)
        assert again.result(timeout=120).outcome == "goal"
        second = [a for _s, a in _actions_of(cluster.journal_of("r1"), again.task)]
        assert second == ["(move kitchen hall)", "(move hall start)"]
        listing = client.list()
        assert {listing.tasks[t][1] for t in (one.task, two.task, again.task)} == {"done"}


def test_a_task_with_a_time_budget_ponders_while_the_robot_acts(cluster):
    # POrTAL set to ponder: serve's wait for each observation plans meanwhile.
    cluster.worker("w1")
    cluster.robot("r1", "teaser", action_time=0.1)
    cluster.serve()
    with cluster.client() as client:
        handle = client.submit("r1", "teaser", seconds=0.1, seed=1, settings={"ponder": True})
        feedback = list(handle.feedback(timeout=120))
        result = handle.result()
    assert result.outcome == "goal", result.reason
    assert [f.seq for f in feedback] == list(range(1, result.steps + 1))
    assert sum(int(f.stats["pondered"]) for f in feedback) > 0


def test_busy_robot_refused_cancel_sends_no_further_action(cluster):
    cluster.worker("w1")
    cluster.robot("r1", "teaser", action_time=0.3)
    cluster.serve()
    with cluster.client() as client:
        seen: list[m.Action] = []
        states: list[m.RobotState] = []
        sub = client.session.declare_subscriber(keys.action_key("r1"),
                                                lambda s: seen.append(m.decode(bytes(s.payload), m.Action)))
        state_sub = client.session.declare_subscriber(
            keys.state_key("r1"), lambda s: states.append(m.decode(bytes(s.payload), m.RobotState)))
        task = client.submit("r1", "teaser", iterations=10, seed=1)
        feedback = task.feedback(timeout=60)
        first = next(feedback)
        with pytest.raises(TaskRefused, match="robot busy"):
            client.submit("r1", "teaser", iterations=10, seed=2)
        second = next(feedback)  # the running task goes on, untouched
        assert (first.seq, second.seq) == (1, 2)
        reply = client.cancel("r1", task.task)
        assert reply.accepted
        sent_at_cancel = len([a for a in seen if a.episode == task.task])
        result = task.result(timeout=60)
        assert result.outcome == "cancelled" and result.steps < 28
        # Wait for the robot's idle heartbeat (it comes a second after its last action), so the
        # last state heard is where the cancelled task left it.
        heard = len(states)
        assert wait_until(lambda: len(states) > heard + 1, 10)
        executed = _actions_of(cluster.journal_of("r1"), task.task)
        assert len(executed) <= sent_at_cancel
        state_sub.undeclare()
        assert client.list().tasks[task.task][3] == "cancelled"

        # A submit that asks to preempt ends the running task as preempted and takes the robot.
        where = states[-1].position  # the robot stays where the cancelled task left it
        here = ("not robot-at start", f"robot-at {where}") if where != "start" else ()
        first = client.submit("r1", "teaser", iterations=10, seed=1, init=here)
        next(first.feedback(timeout=60))
        # The canary of "no further action": the next task's first action, which serve sends
        # after, on the same key from the same session, so it arrives after any late one.
        before = before_canary(lambda: seen, lambda a: a.episode == first.task, 10)
        assert len([a for a in before if a.episode == task.task]) == sent_at_cancel
        sub.undeclare()
        second = client.submit("r1", "teaser", iterations=10, seed=1, init=("not robot-at start", "robot-at hall"),
                               preempt=True)
        assert first.result(timeout=60).outcome == "preempted"
        assert second.result(timeout=120).outcome in ("goal", "failed")  # the world moved under it; it ends


def test_a_repeated_submit_or_cancel_is_answered_as_the_first_before_and_after_a_restart(cluster):
    cluster.worker("w1")
    cluster.robot("r1", "teaser", action_time=0.3)
    serve = cluster.serve()
    with cluster.client() as client:
        submit = tm.TaskSubmit(robot="r1", problem=TEASER_SOURCE, algo="portal", settings="{}",
                               iterations=10, seconds=0.0, seed=1, max_steps=300, preempt=False,
                               request="a-retried-submit", stamp=time.time())
        task = client.submit_message(submit)
        next(task.feedback(timeout=60))
        # The retry a client sends when its query's reply was lost: the very same bytes.
        again = client.query(task_keys.SUBMIT, submit.encode(), tm.TaskReply)
        assert again.accepted and again.task == task.task
        # The same request id on another submit is an error, not the first task's answer.
        changed = client.query(task_keys.SUBMIT, replace(submit, seed=2).encode(), tm.TaskReply)
        assert not changed.accepted and "was used for another submit" in changed.reason
        with pytest.raises(TaskRefused, match="robot busy"):
            client.submit("r1", "teaser", iterations=10, seed=1)  # a new request id: a new submit
        assert [t for t, v in client.list().tasks.items() if v[0] == "r1"] == [task.task]

        serve.proc.send_signal(signal.SIGKILL)
        serve.proc.wait()
        serve = cluster.serve()
        resent = client.query(task_keys.SUBMIT, replace(submit, stamp=time.time()).encode(), tm.TaskReply)
        assert resent.accepted and resent.task == task.task
        listing = client.list()
        assert list(listing.tasks) == [task.task] and listing.tasks[task.task][1] == "running"
        assert listing.refused == {"total": 0}  # repeats are no refusals, nor is the first run's count kept

        assert client.cancel("r1", task.task).accepted
        assert client.cancel("r1", task.task).accepted  # the repeat of a cancel whose reply was lost
        assert task.result(timeout=60).outcome == "cancelled"
        serve.proc.send_signal(signal.SIGKILL)
        serve.proc.wait()
        cluster.serve()
        assert client.cancel("r1", task.task).accepted  # still, after a restart
        refused = client.cancel("r1", "nosuchtask")
        assert not refused.accepted and refused.reason.startswith("no task")
        executed = _actions_of(cluster.journal_of("r1"), task.task)
        assert [s for s, _a in executed] == list(range(1, len(executed) + 1))  # one task, each action once


def test_a_task_cancelled_just_before_serve_died_is_ended_not_resumed(cluster):
    # The journal serve leaves when it is killed between journaling a cancel and the task's end.
    submit = tm.TaskSubmit(robot="r1", problem=TEASER_SOURCE, algo="portal", settings="{}", iterations=10,
                           seconds=0.0, seed=1, max_steps=300, preempt=False, request="req-1", stamp=time.time())
    entries = [{"kind": "task", "task": "t1", "submit": submit.wire_dict()},
               {"kind": "action", "task": "t1", "seq": 1, "action": "(move start hall)"},
               {"kind": "observation", "task": "t1", "seq": 1, "failed": False, "facts": []},
               {"kind": "cancel", "task": "t1"}]
    cluster.journal.write_text("".join(json.dumps(e) + "\n" for e in entries))
    cluster.serve()
    end = json.loads(cluster.journal.read_text().splitlines()[-1])
    assert end == {"kind": "end", "task": "t1", "outcome": "cancelled", "steps": 1}
    with cluster.client() as client:
        assert client.list().tasks == {}  # nothing resumed
        assert client.cancel("r1", "t1").accepted
        again = client.query(task_keys.SUBMIT, submit.encode(), tm.TaskReply)
        assert again.accepted and again.task == "t1"


def test_malformed_oversized_and_wrong_version_requests_are_refused_and_counted(cluster):
    cluster.serve()
    with cluster.client() as client:
        good = tm.TaskSubmit(robot="r9", problem=TEASER_SOURCE, algo="portal", settings="{}", iterations=5,
                             seconds=0.0, seed=0, max_steps=10, preempt=False, request="", stamp=time.time())
        wrong_version = {**good.wire_dict(), "v": 1}
        oversized = {**good.wire_dict(), "problem": {**good.wire_dict()["problem"], "kind": "inline", "name": "",
                                                     "domain": "x" * (m.MAX_SOURCE_TEXT + 1), "problem": "p",
                                                     "uncertainty": "u"}}
        cases = {"malformed": b"\xc1not msgpack", "version": msgpack.packb(wrong_version),
                 "oversized": b"\x00" * (tm.TaskSubmit.MAX_PAYLOAD + 1)}
        for kind, payload in cases.items():
            reply = client.query(task_keys.SUBMIT, payload, tm.TaskReply)
            assert not reply.accepted and reply.reason.startswith(kind), reply.reason
        reply = client.query(task_keys.SUBMIT, msgpack.packb(oversized), tm.TaskReply)
        assert not reply.accepted and "longer than" in reply.reason
        nowhere = {**good.wire_dict(), "problem": {**good.wire_dict()["problem"], "name": "nowhere"}}
        reply = client.query(task_keys.SUBMIT, msgpack.packb(nowhere), tm.TaskReply)
        assert not reply.accepted and reply.reason.startswith("bad problem")
        listing = client.list()
        assert listing.refused == {"malformed": 2, "version": 1, "oversized": 1, "bad_problem": 1, "total": 5}
        assert listing.tasks == {}
    refused = subprocess.run([sys.executable, "-m", "portal_service.cli", "task", "submit", "--robot", "r9",
                              "nowhere", "--iterations", "5", *cluster.member],
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and "refused: bad problem" in refused.stdout, refused.stdout + refused.stderr
    listed = subprocess.run([sys.executable, "-m", "portal_service.cli", "task", "list", *cluster.member],
                            capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0 and "bad_problem 2" in listed.stdout and "total 6" in listed.stdout


def test_serve_killed_mid_task_resumes_from_its_journal(cluster):
    cluster.worker("w1")
    cluster.worker("w2")
    cluster.robot("r1", "teaser", action_time=0.1)
    cluster.robot("r2", "office", "--locations", "2", action_time=0.25)  # 40 steps: 10 s of moves
    serve = cluster.serve()
    with cluster.client() as client:
        # Both must be mid-task when serve dies, whatever the load: the short teaser task starts
        # once the long office task is under way, and serve is killed at the teaser's third step.
        # (Submitted together, the teaser once finished while the office task made its third.)
        two = client.submit("r2", "office", locations=2, problem_seed=1, iterations=10, seed=1)
        feedback = two.feedback(timeout=60)
        for _ in range(3):
            next(feedback)
        one = client.submit("r1", "teaser", iterations=10, seed=1)
        feedback = one.feedback(timeout=60)
        for _ in range(3):
            next(feedback)
        serve.proc.send_signal(signal.SIGKILL)
        serve.proc.wait()
        before = {r: len(cluster.journal_of(r)) for r in ("r1", "r2")}
        cluster.serve()
        assert one.result(timeout=120).outcome == "goal"
        assert two.result(timeout=120).outcome == "goal"
        for handle in (one, two):
            executed = _actions_of(cluster.journal_of(handle.robot), handle.task)
            assert [s for s, _a in executed] == list(range(1, len(executed) + 1))  # once each, in order
            assert len(executed) == handle.result().steps > before[handle.robot] >= 3


@pytest.mark.parametrize("cls", list(tm.TASK_MESSAGE_TYPES.values()), ids=lambda c: c.TYPE)
def test_every_task_message_field_is_in_protocol_md(cls):
    protocol = (Path(tm.__file__).with_name("PROTOCOL.md")).read_text(encoding="utf-8")
    section = protocol[protocol.index(f"### `{cls.TYPE}`"):]
    section = section[:section.find("\n### ", 5) if "\n### " in section[5:] else len(section)]
    for name in cls.SPECS:
        assert f"| `{name}` |" in section, f"{cls.TYPE}.{name} not in PROTOCOL.md"
    decoded = tm.decode_task(cls(**_example(cls)).encode(), cls)
    assert decoded.wire_dict()["v"] == tm.TASK_SCHEMA_VERSION


def _example(cls) -> dict:
    values = {"int": 1, "float": 1.0, "bool": False, "str": "x", "strlist": ("(a b)",), "scalarmap": {},
              "detailmap": {}, "message": TEASER_SOURCE}
    out = {name: (spec.choices[0] if spec.kind == "enum" else values[spec.kind]) for name, spec in cls.SPECS.items()}
    if cls is tm.TaskSubmit:
        out.update(robot="r1", problem=TEASER_SOURCE)
    if cls is tm.TaskCancel:
        out.update(robot="r1")
    return out


def test_up_two_robots_one_recording_each_verified_per_task(tmp_path, portal_cli):
    out = tmp_path / "logs"
    up = portal_cli("up", "--robots", "2", "office", "--locations", "2", "--seed", "1", "--workers", "1",
                    "--iterations", "10", "--out-dir", str(out), "--json", str(out / "up.json"), timeout=300)
    assert up.returncode == 0, up.stdout + up.stderr
    summary = json.loads((out / "up.json").read_text())
    assert set(summary["robots"]) == {"robot1", "robot2"}
    for robot, r in summary["robots"].items():
        assert r["outcome"] == "goal" and Path(r["recording"]).name.startswith(robot)
        verify = portal_cli("replay", "--verify", r["recording"])
        assert verify.returncode == 0 and f"task {r['task']}: verified: all {r['steps']} actions" in verify.stdout, \
            verify.stdout


def test_task_submit_wait_prints_feedback_and_exits_with_the_outcome(cluster):
    cluster.worker("w1")
    cluster.robot("r1", "teaser")
    cluster.serve()
    submit = [sys.executable, "-m", "portal_service.cli", "task", "submit", "teaser", "--robot", "r1",
              "--iterations", "10", "--seed", "1", "--request", "from-a-script", *cluster.member]
    done = subprocess.run([*submit, "--wait"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("accepted ") and lines[1].startswith("step 1: (move start hall)")
    assert "belief cup: " in lines[1] and lines[-1].startswith("result: goal in 28 steps")
    # The script runs it again (it never saw the answer): the same task, not a second one.
    again = subprocess.run(submit, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and again.stdout.splitlines()[0] == lines[0], again.stdout + again.stderr
    with cluster.client() as client:
        assert len(client.list().tasks) == 1
