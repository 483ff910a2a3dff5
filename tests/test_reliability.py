"""Faults the distributed service survives, with real processes on 127.0.0.1."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from child_process import Child, alive, wait_until

from portal_service.service.processes import free_port, kill_stuck
from portal_service.testing.link_relay import LinkRelay, isolated_worker_argv
from portal_service.testing.processes import FAULT_SCENARIO as SCENARIO
from portal_service.testing.processes import pids, up_argv
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import Recording


# The true world of each episode. FAULT_SCENARIO's own seed draws world 6, whose episode is the
# longest of its 8 worlds (46 steps); these tests need only a few steps after their fault, so
# they run a short one (world 3, 17 steps). In either, the coordinator asks for plans only up to
# about its 8th step (then every plan it needs is known): a fault that must meet planning work
# comes in the first steps, with the robot held (robot_held) until it has taken effect.
SHORT = ("--world", "3")
HOLD = 8.0  # seconds a test may hold the robot: well within its Zenoh lease (10 s)


def start_up(tmp: Path, robot: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(up_argv(tmp, robot, *extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(pattern: str, timeout: float = 60.0) -> list[int]:
    """The processes matching ``pattern``, once there is one."""
    found: list[int] = []

    def appeared() -> bool:
        found[:] = pids(pattern)
        return bool(found)

    assert wait_until(appeared, timeout, step=0.1), f"no process matches {pattern!r}"
    return found


@contextlib.contextmanager
def robot_held(robot: str):
    """The episode held still: ``robot``'s process stopped (SIGSTOP) until the block ends, so it
    answers no action meanwhile, however slow the machine; the coordinator waits for the
    observation and ponders, planning on the workers. What a test waits for inside the block
    happens mid-episode, never after its end. Keep the block short (HOLD): the robot's Zenoh
    lease (10 s) runs while it is stopped."""
    robot_pid = wait_for(f"-m robot_sim .*--robot {robot}")[0]
    os.kill(robot_pid, signal.SIGSTOP)
    try:
        yield
    finally:
        os.kill(robot_pid, signal.SIGCONT)


class Events:
    """The coordinator's events (``portal/<robot>/coordinator/event``) as seen on up's hub."""

    def __init__(self, port: int, robot: str) -> None:
        from portal_service.testing.waits import Arrivals
        from portal_service.transport.session import ZenohOptions, open_session

        self.session = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
        self.seen: Arrivals[m.Event] = Arrivals(lambda sample: m.decode(bytes(sample.payload), m.Event))
        self._sub = self.session.declare_subscriber(keys.event_key(robot), self.seen)

    def wait_for(self, kind: str, worker: str, timeout: float) -> bool:
        return self.seen.wait_for(lambda got: any(e.kind == kind and e.detail.get("worker") == worker
                                                  for e in got), timeout)

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


def wait_until_acting(port: int, robot: str, workers: int, timeout: float = 90.0, actions: int = 1) -> None:
    """Until ``workers`` workers hold their liveliness tokens on up's hub (seen through the
    coordinator's own roster class) and the coordinator has sent ``actions`` actions since, so
    it has planned with them. A fixed sleep was not enough under load: the coordinator was still
    starting when the workers were killed, never saw them, and so reported no worker_left."""
    import threading

    from portal_service.transport import keys
    from portal_service.transport.session import ZenohOptions, open_session, worker_roster

    acted = threading.Event()
    seen = []

    def on_action(_sample) -> None:
        seen.append(1)
        if len(seen) >= actions:
            acted.set()

    session = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
    try:
        sub = session.declare_subscriber(keys.action_key(robot), on_action)
        roster = worker_roster(session)  # with history: tokens already there count too
        deadline = time.time() + timeout
        assert roster.wait_for(lambda alive: len(alive) >= workers, timeout), \
            f"{workers} workers of {robot} did not come up in {timeout} s"
        assert acted.wait(max(0.0, deadline - time.time())), \
            f"the coordinator of {robot} sent {len(seen)} actions, not {actions}"
        roster.close()
        sub.undeclare()
    finally:
        session.close()


def events(recording: str) -> list[m.Event]:
    return [r.message for r in Recording(recording).messages() if isinstance(r.message, m.Event)]


def executed_actions_recorded(result: dict) -> None:
    """Every action the robot executed (answered) is in the recording, once per seq."""
    recs = list(Recording(result["recording"]).messages())
    actions = {r.message.seq for r in recs if isinstance(r.message, m.Action)}
    answered = {r.message.seq for r in recs if isinstance(r.message, m.Observation)}
    assert answered <= actions
    robot_sent = result["sent"].get(f"portal/{result['robot']}/robot/observation", 0)
    assert robot_sent == sum(1 for r in recs if isinstance(r.message, m.Observation))


def test_a_part_stuck_past_sigterm_is_killed_with_its_stacks_in_its_log():
    """A part stuck where SIGTERM's stop event is never looked at (here a sleep the handler
    does not end) is killed by kill_stuck, and its stderr says where it was."""
    stuck = Child.python("""
        import time
        from portal_service.cli.distributed import announce
        from portal_service.service.processes import stop_on_signals
        stop_on_signals()
        announce("stuck")
        time.sleep(600)  # stuck here
    """)
    try:
        stuck.expect("READY stuck")
        stuck.proc.send_signal(signal.SIGTERM)
        code = kill_stuck(stuck.proc)
    finally:
        stuck.kill()
    assert code == -signal.SIGKILL, "the part stopped of itself: the test did not make it stuck"
    assert wait_until(lambda: any("<module>" in line for line in stuck.stderr), 10), stuck.stderr
    where = next(line for line in stuck.stderr if "<module>" in line)
    # READY is read as soon as it is printed: under load the main thread may still be returning
    # from announce (line 6) rather than asleep (line 7) when the signal comes
    assert re.search(r'File "<string>", line [67] in <module>', where), stuck.stderr


def test_a_part_not_ready_in_time_is_named_and_asked_for_its_stacks(tmp_path, monkeypatch):
    """portal up's Part: one that never prints READY fails wait_ready with its role and log, and
    SIGUSR1 has it write where it hangs into that log; _stop_left then ends it (SIGTERM is not
    enough here) with no part left running."""
    from portal_service.errors import PartError
    from portal_service.service import processes

    hanging = tmp_path / "python"  # stands in for the interpreter: a part that hangs before READY
    hanging.write_text(f"""#!/bin/sh
exec {sys.executable} -c 'import sys, time
from portal_service.service.processes import stop_on_signals
stop_on_signals()
print("armed", file=sys.stderr, flush=True)
time.sleep(600)  # hangs here
'
""")
    hanging.chmod(0o755)
    monkeypatch.setattr(processes.sys, "executable", str(hanging))
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).resolve().parents[1]))
    part = processes.Part("worker w9", [], tmp_path)
    try:
        # Until it has registered the dump on SIGUSR1, the signal would end it, dumping nothing.
        assert wait_until(lambda: "armed" in part.stderr_path.read_text(), 30)
        with pytest.raises(PartError, match=r"^worker w9 was not ready within 0.1 s: armed \(log: .*worker-w9"):
            part.wait_ready(0.1)
        monkeypatch.undo()
        # "armed" is read once printed: the signal may find the main thread still on the print
        # (line 4) rather than asleep (line 5)
        assert wait_until(lambda: re.search(r"line [45] in <module>", part.stderr_path.read_text()), 10), \
            part.stderr_path.read_text()
        processes._stop_left([part], timeout=0.5, grace=2.0)
        assert part.proc.returncode == -signal.SIGKILL
    finally:
        if part.proc.poll() is None:
            part.proc.kill()


def test_all_workers_gone_the_coordinator_plans_in_process(tmp_path):
    port = free_port()
    proc = start_up(tmp_path, "rgone", "--workers", "2", "--time-per-action", "0.3", "--hub-port", str(port), *SHORT)
    wait_for("portal_service.cli coordinator .*--robot rgone")
    heard = Events(port, "rgone")
    try:
        wait_until_acting(port, "rgone", 2)
        with robot_held("rgone"):  # so that the episode still needs plans once both have gone
            for pid in pids("-m workers .*--robot rgone"):
                os.kill(pid, signal.SIGKILL)
            assert heard.wait_for("worker_left", "w1", HOLD) and heard.wait_for("worker_left", "w2", HOLD)
        out, err = proc.communicate(timeout=300)
    finally:
        heard.close()
    assert proc.returncode == 0, out + err
    result = json.loads((tmp_path / "up.json").read_text())
    result["robot"] = "rgone"
    assert result["reached_goal"]
    kinds = [e.kind for e in events(result["recording"])]
    assert kinds.count("worker_left") == 2
    assert "planning_in_process" in kinds
    assert result["pool"]["local_plans"] > 0
    executed_actions_recorded(result)


def test_a_hung_worker_is_dropped_and_its_jobs_resent(tmp_path):
    port = free_port()
    proc = start_up(tmp_path, "rhang", "--workers", "2", "--time-per-action", "0.3", "--hub-port", str(port), *SHORT)
    wait_for("portal_service.cli coordinator .*--robot rhang")
    heard = Events(port, "rhang")
    try:
        wait_until_acting(port, "rhang", 2)
        victim = wait_for("-m workers .*--robot rhang .*--id w1")[0]
        with robot_held("rhang"):  # the lease must expire while the episode goes on
            os.kill(victim, signal.SIGSTOP)  # hangs: its sockets stay open, only its lease can expire
            try:
                dropped = heard.wait_for("worker_left", "w1", HOLD)
            finally:
                # Dropped (only the lease could tell), the hung worker is killed: up would
                # otherwise wait out its stop timeout on a process that cannot stop.
                os.kill(victim, signal.SIGKILL)
        out, err = proc.communicate(timeout=300)
    finally:
        heard.close()
    assert dropped, f"the coordinator did not drop the hung worker within {HOLD} s (its lease is 1 s)"
    result = json.loads((tmp_path / "up.json").read_text())
    assert proc.returncode == 0, out + err
    assert result["reached_goal"]
    left = [e for e in events(result["recording"]) if e.kind == "worker_left"]
    assert any(e.detail.get("worker") == "w1" for e in left)
    assert result["pool"]["results"] + result["pool"]["local_plans"] == result["pool"]["jobs"]


def test_a_worker_joining_mid_episode_gets_work(tmp_path):
    port = free_port()
    proc = start_up(tmp_path, "rjoin", "--workers", "1", "--time-per-action", "0.4", "--hub-port", str(port),
                    *SHORT)
    wait_for("portal_service.cli coordinator .*--robot rjoin")
    heard = Events(port, "rjoin")
    late = None
    try:
        wait_until_acting(port, "rjoin", 1)  # mid-episode: a fixed second could fall before the first action
        # Held from its first action until the late worker has joined, the episode still has
        # planning work for it: the next job goes to the worker with the fewest jobs (ties by id).
        with robot_held("rjoin"):
            deadline = time.monotonic() + HOLD
            late = Child(["-m", "portal_service.cli", "worker", *SCENARIO, "--robot", "rjoin", "--id", "late",
                          "--connect", f"tcp/127.0.0.1:{port}"])
            late.expect("READY worker late", timeout=HOLD)
            assert heard.wait_for("worker_joined", "late", max(0.0, deadline - time.monotonic())), \
                f"the coordinator did not see the late worker within {HOLD} s of its start"
        out, err = proc.communicate(timeout=300)
    finally:
        heard.close()
        if late is not None:
            late.stop()
    late_out = late.expect("SENT")
    assert proc.returncode == 0, out + err
    result = json.loads((tmp_path / "up.json").read_text())
    assert result["reached_goal"]
    kinds = [(e.kind, e.detail.get("worker")) for e in events(result["recording"])]
    assert ("worker_joined", "late") in kinds
    topics = {r.topic for r in Recording(result["recording"]).messages()}
    assert keys.result_key("late") in topics, "the late worker answered no job"
    assert "SENT" in late_out


def test_coordinator_killed_the_recording_holds_every_executed_action(tmp_path):
    port = free_port()
    proc = start_up(tmp_path, "rkill", "--workers", "1", "--time-per-action", "0.3", "--action-time", "0.2",
                    "--hub-port", str(port))
    wait_for("portal_service.cli coordinator .*--robot rkill")
    wait_until_acting(port, "rkill", 1, actions=4)  # a few actions in
    for pid in pids("portal_service.cli coordinator .*--robot rkill"):
        os.kill(pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1  # the episode did not end at the goal, and up says so
    result = json.loads((tmp_path / "up.json").read_text())
    result["robot"] = "rkill"
    assert result["coordinator_exit"] == -signal.SIGKILL
    recording = Recording(result["recording"])
    records = list(recording.messages())
    assert any(isinstance(r.message, m.Action) for r in records)
    executed_actions_recorded(result)
    # and the recording replays up to that point
    replay = subprocess.run([sys.executable, "-m", "portal_service.cli", "replay", result["recording"]],
                            capture_output=True, text=True, timeout=60)
    assert replay.returncode == 0 and "action #1" in replay.stdout


def test_robot_restarted_mid_episode_resumes_without_repeating_or_skipping(tmp_path):
    port = free_port()
    proc = start_up(tmp_path, "rrest", "--workers", "1", "--time-per-action", "0.2", "--action-time", "0.2",
                    "--hub-port", str(port), "--action-timeout", "2", *SHORT)
    robot_pattern = "-m robot_sim .*--robot rrest"
    first = wait_for(robot_pattern)[0]
    argv = Path(f"/proc/{first}/cmdline").read_text().split("\0")[:-1]
    wait_for("portal_service.cli coordinator .*--robot rrest")
    journal = Path(argv[argv.index("--journal") + 1])
    # Mid-episode: once its journal holds two executed actions, not after a guessed time.
    assert wait_until(lambda: journal.is_file() and len(journal.read_text().splitlines()) >= 2, 120, step=0.1), \
        "the robot's journal never held 2 executed actions"
    os.kill(first, signal.SIGKILL)
    assert wait_until(lambda: not alive(first), 60, step=0.1), "the killed robot still runs"
    restarted_log = tmp_path / "restarted-robot.stderr.log"
    with open(restarted_log, "w") as stderr:
        restarted = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=stderr)
    try:
        out, err = proc.communicate(timeout=300)
    finally:
        if restarted.poll() is None:
            restarted.send_signal(signal.SIGTERM)
        try:
            restarted.wait(timeout=30)
        except subprocess.TimeoutExpired:
            kill_stuck(restarted)
            raise AssertionError("the restarted robot did not stop within 30 s of SIGTERM; where it was:\n"
                               + restarted_log.read_text()[-4000:]) from None
    assert proc.returncode == 0, out + err
    result = json.loads((tmp_path / "up.json").read_text())
    assert result["reached_goal"]
    executed = [json.loads(line) for line in journal.read_text().splitlines()]
    seqs = [e["seq"] for e in executed]
    assert seqs == list(range(1, result["steps"] + 1)), "an action was executed twice or skipped"
    assert [e["action"] for e in executed] == result["actions"]


def _can_make_network_namespace() -> str | None:
    """None if ``unshare --net`` works here, else why not."""
    if shutil.which("unshare") is None:
        return "no unshare(1) on this machine"
    probe = subprocess.run(["unshare", "--net", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot make a network namespace here (needs root or user namespaces): {probe.stderr.strip()}"
    return None


def test_a_worker_on_another_host_loses_its_link_mid_job(tmp_path):
    """The remote worker runs in its own network namespace (no interface but a down loopback),
    so the only way to it is a cuttable relay from a Unix socket to the hub's port: another host
    without any address but 127.0.0.1 (the project's rule) on the way. The link is cut right
    after a PlanJob has been delivered to it, so that job's answer can never come back."""
    why_not = _can_make_network_namespace()
    if why_not:
        pytest.skip(why_not)
    port = free_port()
    link_dir = tempfile.mkdtemp(prefix="portal-link-", dir="/tmp")  # Unix socket paths are short
    relay = LinkRelay(os.path.join(link_dir, "hub.sock"), port, cut_after=b"\xa7PlanJob")
    proc = start_up(tmp_path, "rcut", "--workers", "1", "--time-per-action", "0.4", "--hub-port", str(port), *SHORT)
    remote = None
    heard = None
    try:
        wait_for("portal_service.cli coordinator .*--robot rcut")
        heard = Events(port, "rcut")
        remote = subprocess.Popen(isolated_worker_argv(SCENARIO, "rcut", "remote", relay.path),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_until_acting(port, "rcut", 1)
        # Held from its first action until the remote worker has joined, the episode still has
        # planning work for it: the next job goes to the worker with the fewest jobs (ties by id).
        with robot_held("rcut"):
            assert heard.wait_for("worker_joined", "remote", HOLD), \
                f"the remote worker had not joined {HOLD} s after the first action"
        # Its first job cuts the link once through; held again, the episode cannot end before the
        # job lost with the link is re-sent.
        assert relay.cut_event.wait(60), "the remote worker never got a job"
        with robot_held("rcut"):
            assert heard.wait_for("job_resent", "remote", HOLD), "the job lost with the link was not re-sent"
        out, err = proc.communicate(timeout=300)
    finally:
        if heard is not None:
            heard.close()
        relay.close()
        if remote is not None:
            remote.send_signal(signal.SIGTERM)
            try:
                remote.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                remote.kill()
        shutil.rmtree(link_dir, ignore_errors=True)
    assert relay.cut_event.is_set(), "the remote worker never got a job"
    assert proc.returncode == 0, out + err
    result = json.loads((tmp_path / "up.json").read_text())
    result["robot"] = "rcut"
    assert result["reached_goal"]
    recs = list(Recording(result["recording"]).messages())
    happened = [(e.kind, e.detail.get("worker")) for e in events(result["recording"])]
    assert ("worker_joined", "remote") in happened and ("worker_left", "remote") in happened
    to_remote = {r.message.job_id for r in recs if isinstance(r.message, m.PlanJob) and r.topic.endswith("/remote/job")}
    answered = {r.message.job_id for r in recs if isinstance(r.message, m.PlanResult) and r.message.worker == "remote"}
    lost = to_remote - answered
    assert lost, "every job sent to the remote worker was answered: the cut was not mid-job"
    resent = {e.detail.get("job_id") for e in events(result["recording"])
              if e.kind == "job_resent" and e.detail.get("worker") == "remote"}
    assert lost <= resent, "a job lost with the link was not re-sent"
    answered_elsewhere = {r.message.job_id for r in recs if isinstance(r.message, m.PlanResult)}
    assert lost <= answered_elsewhere, "a re-sent job was never answered"
    executed_actions_recorded(result)
