"""Faults injected into real `portal up` episodes, K times each, and what each run lost.

Every run is one `portal up` episode of the office scenario with 2 locations (seed 2, 0.2 s of
planning per action), with its own robot name (so `pgrep -f` finds only its own parts), its own
hub port on 127.0.0.1 and its own temporary out dir. A bench session connects to the hub to see
planning jobs, so a worker is killed after the robot's first action, once a job of its own has
been outstanding for 10 ms ("mid-job"; the coordinator's `job_resent` events confirm it). Faults:

- worker-sigkill: worker w1 SIGKILLed with a job outstanding (2 workers);
- worker-sigstop: worker w1 SIGSTOPped with a job outstanding: it hangs past its 1 s lease (2 workers);
- all-workers-sigkill: both workers SIGKILLed with a job outstanding;
- worker-joins: a worker started by hand (`portal worker --connect tcp/127.0.0.1:<hub-port>`) 1 s
  after the coordinator process appears (1 worker at the start); it must get work if any job is
  sent after it joined (most jobs go out in the first seconds; the run records how many came after);
- robot-restart: the robot SIGKILLed after 5 executed actions and restarted 0.5 s later with the
  same argv (read from /proc/<pid>/cmdline; it has --journal), the coordinator re-sending after 2 s;
- coordinator-sigkill: the coordinator SIGKILLed after 5 executed actions (the robot taking 0.2 s
  per action);
- link-cut: a worker on "another host": started in its own network namespace (`unshare --net`,
  no interface but a down loopback) in Zenoh client mode, reaching the hub only through a relay
  from a Unix socket to the hub's port (portal_service/testing/link_relay.py); the link is cut like a pulled cable
  (nothing forwarded, no FIN) right after a PlanJob has been delivered to it (1 local worker).

Per run: survived (goal reached with the fault's own checks; for the coordinator kill: the
recording reads and `portal replay` prints it), messages lost (actions the robot executed, per
its journal, that are not in the recording, plus executed actions whose observation is not in
it, plus messages a surviving part reported sending that the recording does not hold; target 0)
and wall time.

    python -m bench.faults [--repeat 3] [--fault worker-sigkill ...] [--table rows.md] [--json out.json]
                           [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from portal_service.service.processes import PROGRAMS, free_port
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import Recording
from portal_service.transport.session import ZenohOptions, close_session, open_session

from portal_service.testing.link_relay import LinkRelay, isolated_worker_argv
from portal_service.testing.processes import FAULT_SCENARIO as SCENARIO
from portal_service.testing.processes import pids, up_argv

PLANNING = ["--time-per-action", "0.2"]
RUN_TIMEOUT = 300.0


def kill(pid: int, sig: int = signal.SIGKILL) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


class JobWatch:
    """A session on the hub that sees planning jobs and results: which jobs are outstanding where."""

    def __init__(self, robot: str, port: int):
        self.robot = robot
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.session = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
        self.subs = [self.session.declare_subscriber(k, lambda s: self.inbox.put((str(s.key_expr), bytes(s.payload))))
                     for k in (keys.jobs_pattern(), keys.results_pattern())]
        self.outstanding: dict[str, dict[str, float]] = {}  # worker -> job id -> when the bench saw it

    def poll(self) -> None:
        while True:
            try:
                key, payload = self.inbox.get_nowait()
            except queue.Empty:
                return
            info = keys.parse_key(key)
            if info is None:
                continue
            try:
                msg = m.decode(payload, info.message_type)
            except m.MessageError:
                continue
            jobs = self.outstanding.setdefault(info.worker_id, {})
            if info.kind == "job":
                jobs.setdefault(msg.job_id, time.monotonic())
            else:
                jobs.pop(msg.job_id, None)

    def wait_outstanding(self, worker: str | None, timeout: float, searching: float = 0.01) -> bool:
        """Until ``worker`` (any worker if None) has had a job outstanding for ``searching`` seconds.

        A worker answers a job it has cached within a millisecond or two; one outstanding for 10 ms
        is being searched by Fast Downward, so a kill now lands mid-job. False on timeout.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.poll()
            now = time.monotonic()
            busy = [w for w, jobs in self.outstanding.items() if any(now - t >= searching for t in jobs.values())]
            if (worker in busy) if worker else busy:
                return True
            time.sleep(0.002)
        return False

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        close_session(self.session)


@dataclass
class Run:
    """One `portal up` episode with a fault; its own robot name, hub port and out dir."""

    fault: str
    robot: str
    out: Path
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen | None = None
    started: float = 0.0
    extra_procs: list[subprocess.Popen] = field(default_factory=list)
    extra_sent: dict = field(default_factory=dict)  # SENT counts of the parts the bench started
    fault_at: float | None = None  # wall clock of the injection, to time what the coordinator reported
    notes: dict = field(default_factory=dict)

    def pattern(self, role: str, after: str = "") -> str:
        """`pgrep -f` pattern of this run's part ``role`` (``portal up`` puts --robot NAME first)."""
        program = PROGRAMS.get(role, f"portal_service.cli {role}")
        return f"-m {program} .*--robot {self.robot} " + (f"{after} " if after else "")

    def start(self, *extra: str) -> None:
        self.started = time.perf_counter()
        self.proc = subprocess.Popen(up_argv(self.out, self.robot, *PLANNING, "--hub-port", str(self.port), *extra),
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)

    def wait_for(self, role: str, after: str = "", timeout: float = 60.0) -> list[int]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            found = pids(self.pattern(role, after))
            if found:
                return found
            time.sleep(0.05)
        raise RuntimeError(f"{self.fault}: no {role} of robot {self.robot} within {timeout:g} s")

    def journal(self) -> Path:
        # `portal up` names the journal <robot>-<UTC time>.robot.journal (one per run).
        found = sorted(self.out.glob(f"{self.robot}-*.robot.journal"))
        return found[0] if found else self.out / "no-journal-yet"

    def executed(self) -> list[dict]:
        if not self.journal().exists():
            return []
        entries = []
        for line in self.journal().read_text().splitlines():
            try:
                entries.append(json.loads(line))
            except ValueError:
                break  # a torn last line was not executed
        return entries

    def wait_executed(self, count: int, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.executed()) < count:
            if time.monotonic() > deadline:
                raise RuntimeError(f"{self.fault}: the robot executed fewer than {count} actions in {timeout:g} s")
            time.sleep(0.02)

    def finish(self, while_waiting=None) -> tuple[int, dict, float]:
        """Wait for `portal up` (calling ``while_waiting()`` meanwhile); its exit code, JSON and wall time."""
        deadline = time.monotonic() + RUN_TIMEOUT
        try:
            while self.proc.poll() is None:
                if time.monotonic() > deadline:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                    raise RuntimeError(f"{self.fault}: portal up did not end within {RUN_TIMEOUT:g} s")
                if while_waiting is not None:
                    while_waiting()
                time.sleep(0.05)
            wall = time.perf_counter() - self.started
            out, err = self.proc.communicate()
        finally:
            for proc in self.extra_procs:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
                try:
                    out_extra, _ = proc.communicate(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    out_extra, _ = proc.communicate()
                for key, n in sent_line(out_extra or "").items():
                    self.extra_sent[key] = self.extra_sent.get(key, 0) + n
        path = self.out / "up.json"
        result = json.loads(path.read_text()) if path.exists() else {}
        if self.proc.returncode not in (0, 1):
            self.notes["stderr_tail"] = err[-2000:]
        return self.proc.returncode, result, wall


# ---- the faults: each starts the run, injects, and returns its own checks -------------------

def worker_sigkill(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    run.start("--workers", "2")
    run.wait_for("coordinator")
    victim = run.wait_for("worker", "--id w1")[0]  # the workers are up before the coordinator starts
    watch = JobWatch(run.robot, run.port)
    run.wait_executed(1)  # mid-episode: the first action is done, the tree grows and jobs still go out
    try:
        run.notes["watch_saw_job_outstanding"] = watch.wait_outstanding("w1", 30)
        kill(victim)
        run.fault_at = time.time()
    finally:
        watch.close()
    rc, result, wall = run.finish()
    pool = result.get("pool", {})
    return rc, result, wall, {
        "goal_reached": rc == 0 and bool(result.get("reached_goal")),
        "worker_left_reported": ("worker_left", "w1") in event_kinds(result),
        "every_job_answered": pool.get("results", 0) + pool.get("local_plans", 0) == pool.get("jobs", -1),
    }


def worker_sigstop(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    run.start("--workers", "2")
    run.wait_for("coordinator")
    victim = run.wait_for("worker", "--id w1")[0]
    watch = JobWatch(run.robot, run.port)
    run.wait_executed(1)  # mid-episode: the first action is done, the tree grows and jobs still go out
    try:
        run.notes["watch_saw_job_outstanding"] = watch.wait_outstanding("w1", 30)
        kill(victim, signal.SIGSTOP)  # hung: its sockets stay open, only its lease can expire
        run.fault_at = time.time()
    finally:
        watch.close()

    def release_when_the_coordinator_is_done():
        if not pids(run.pattern("coordinator")):
            kill(victim)

    try:
        rc, result, wall = run.finish(release_when_the_coordinator_is_done)
    finally:
        kill(victim)
    pool = result.get("pool", {})
    return rc, result, wall, {
        "goal_reached": rc == 0 and bool(result.get("reached_goal")),
        "worker_left_reported": ("worker_left", "w1") in event_kinds(result),
        "every_job_answered": pool.get("results", 0) + pool.get("local_plans", 0) == pool.get("jobs", -1),
    }


def all_workers_sigkill(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    run.start("--workers", "2")
    run.wait_for("coordinator")
    watch = JobWatch(run.robot, run.port)
    run.wait_executed(1)  # mid-episode: the first action is done, the tree grows and jobs still go out
    try:
        run.notes["watch_saw_job_outstanding"] = watch.wait_outstanding(None, 30)
        for pid in pids(run.pattern("worker")):
            kill(pid)
        run.fault_at = time.time()
    finally:
        watch.close()
    rc, result, wall = run.finish()
    kinds = event_kinds(result)
    return rc, result, wall, {
        "goal_reached": rc == 0 and bool(result.get("reached_goal")),
        "both_workers_left_reported": sum(1 for k, _ in kinds if k == "worker_left") == 2,
        "planning_in_process_reported": any(k == "planning_in_process" for k, _ in kinds),
        "planned_in_process": result.get("pool", {}).get("local_plans", 0) > 0,
    }


def worker_joins(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    run.start("--workers", "1")
    run.wait_for("coordinator")
    time.sleep(1.0)
    run.extra_procs.append(subprocess.Popen(
        [sys.executable, "-m", "portal_service.cli", "worker", *SCENARIO, "--robot", run.robot, "--id", "late",
         "--connect", f"tcp/127.0.0.1:{run.port}"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True))
    rc, result, wall = run.finish()
    late_results = 0
    if result.get("recording"):
        records = list(Recording(result["recording"]).messages())
        late_results = sum(1 for r in records if r.topic == keys.result_key("late"))
        events = [r.message for r in records if isinstance(r.message, m.Event)]
        start = next((e.stamp for e in events if e.kind == "episode_start"), None)
        joined = next((e.stamp for e in events if e.kind == "worker_joined" and e.detail.get("worker") == "late"), None)
        if start is not None and joined is not None:
            run.notes["joined_after_episode_start_s"] = round(joined - start, 3)
            run.notes["jobs_sent_after_join"] = sum(1 for r in records if isinstance(r.message, m.PlanJob)
                                                    and r.message.stamp >= joined)
    run.notes["late_worker_results"] = late_results
    return rc, result, wall, {
        "goal_reached": rc == 0 and bool(result.get("reached_goal")),
        "worker_joined_reported": ("worker_joined", "late") in event_kinds(result),
        # Most jobs go out in the first seconds (the plan cache answers the rest): a worker that joins after
        # the last job was sent cannot get work, so the bench counts how many runs still had jobs to send.
        "late_worker_got_work_if_any_remained": late_results > 0 or run.notes.get("jobs_sent_after_join") == 0,
    }


def robot_restart(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    run.start("--workers", "1", "--action-time", "0.2", "--action-timeout", "2")
    first = run.wait_for("robot")[0]
    argv = Path(f"/proc/{first}/cmdline").read_text().split("\0")[:-1]
    run.wait_for("coordinator")
    run.wait_executed(5)
    kill(first)
    run.fault_at = time.time()
    run.notes["killed_after_executed"] = len(run.executed())
    time.sleep(0.5)
    run.extra_procs.append(subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True))
    rc, result, wall = run.finish()
    executed = run.executed()
    steps = result.get("steps", -1)
    if result.get("recording"):
        seqs = [r.message.seq for r in Recording(result["recording"]).messages() if isinstance(r.message, m.Action)]
        run.notes["actions_resent"] = len(seqs) - len(set(seqs))  # same seq sent again after the timeout
    return rc, result, wall, {
        "goal_reached": rc == 0 and bool(result.get("reached_goal")),
        "none_executed_twice_or_skipped": [e["seq"] for e in executed] == list(range(1, steps + 1)),
        "executed_the_chosen_actions": [e["action"] for e in executed] == result.get("actions"),
    }


def coordinator_sigkill(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    run.start("--workers", "1", "--action-time", "0.2")
    coordinator = run.wait_for("coordinator")[0]
    run.wait_executed(5)
    kill(coordinator)
    rc, result, wall = run.finish()
    readable, replayed, recorded_actions = False, False, 0
    if result.get("recording"):
        try:
            recorded_actions = sum(1 for r in Recording(result["recording"]).messages() if isinstance(r.message, m.Action))
            readable = recorded_actions > 0
        except Exception as exc:  # the point of the row: report any failure to read, never crash the bench
            run.notes["read_error"] = f"{type(exc).__name__}: {exc}"
        replay = subprocess.run([sys.executable, "-m", "portal_service.cli", "replay", result["recording"]],
                                capture_output=True, text=True, timeout=120)
        replayed = replay.returncode == 0 and replay.stdout.count("action #") == recorded_actions > 0
    run.notes["recorded_actions"] = recorded_actions
    return rc, result, wall, {
        "coordinator_was_killed": result.get("coordinator_exit") == -signal.SIGKILL,
        "up_reports_failure": rc == 1,
        "recording_readable": readable,
        "replay_prints_every_recorded_action": replayed,
    }


def link_cut(run: Run) -> tuple[int, dict, float, dict[str, bool]]:
    link_dir = tempfile.mkdtemp(prefix="portal-link-", dir="/tmp")  # Unix socket paths are short
    relay = LinkRelay(os.path.join(link_dir, "hub.sock"), run.port, cut_after=b"\xa7PlanJob")
    try:
        run.start("--workers", "1")
        run.wait_for("coordinator")
        run.extra_procs.append(subprocess.Popen(isolated_worker_argv(SCENARIO, run.robot, "remote", relay.path),
                                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True))

        def note_the_cut():
            if relay.cut_event.is_set() and run.fault_at is None:
                run.fault_at = time.time()
        rc, result, wall = run.finish(note_the_cut)
        # Results the remote worker published into the dead link are what the fault destroys, not
        # what the system lost: the jobs they answered are checked to be re-sent and answered.
        run.notes["results_sent_into_the_cut_link"] = run.extra_sent.pop(keys.result_key("remote"), 0)
    finally:
        relay.close()
        shutil.rmtree(link_dir, ignore_errors=True)
    lost_jobs = set()
    if result.get("recording"):
        records = list(Recording(result["recording"]).messages())
        to_remote = {r.message.job_id for r in records if isinstance(r.message, m.PlanJob)
                     and r.topic == keys.job_key("remote")}
        answered = {r.message.job_id for r in records if isinstance(r.message, m.PlanResult)
                    and r.message.worker == "remote"}
        lost_jobs = to_remote - answered
        answered_by_anyone = {r.message.job_id for r in records if isinstance(r.message, m.PlanResult)}
        run.notes["remote_jobs_sent"], run.notes["remote_jobs_answered"] = len(to_remote), len(to_remote & answered)
        run.notes["lost_jobs_answered_by_another_worker"] = len(lost_jobs & answered_by_anyone)
    return rc, result, wall, {
        "goal_reached": rc == 0 and bool(result.get("reached_goal")),
        "cut_mid_job": relay.cut_event.is_set() and bool(lost_jobs),
        "worker_left_reported": ("worker_left", "remote") in event_kinds(result),
        "every_job_answered": result.get("pool", {}).get("results", 0) + result.get("pool", {}).get("local_plans", 0)
        == result.get("pool", {}).get("jobs", -1),
    }


FAULTS = {
    "worker-sigkill": worker_sigkill,
    "worker-sigstop": worker_sigstop,
    "all-workers-sigkill": all_workers_sigkill,
    "worker-joins": worker_joins,
    "robot-restart": robot_restart,
    "coordinator-sigkill": coordinator_sigkill,
    "link-cut": link_cut,
}

DESCRIPTIONS = {
    "worker-sigkill": "worker SIGKILLed mid-job (2 workers)",
    "worker-sigstop": "worker SIGSTOPped mid-job, hung past its 1 s lease (2 workers)",
    "all-workers-sigkill": "all workers SIGKILLed mid-job (2 workers)",
    "worker-joins": "worker joins mid-episode (1 worker + 1 started by hand)",
    "robot-restart": "robot SIGKILLed after 5 actions, restarted with the same argv",
    "coordinator-sigkill": "coordinator SIGKILLed after 5 actions",
    "link-cut": "link to a worker in its own network namespace cut mid-job (1 local worker + 1 remote)",
}


# ---- what was lost ------------------------------------------------------------------------

def event_kinds(result: dict) -> list[tuple[str, str | None]]:
    if not result.get("recording"):
        return []
    return [(r.message.kind, r.message.detail.get("worker")) for r in Recording(result["recording"]).messages()
            if isinstance(r.message, m.Event)]


def reactions(run: Run, result: dict) -> dict:
    """What the coordinator reported after the fault, and how long after it (from its events' stamps)."""
    out: dict = {}
    if result.get("pool"):
        out["pool"] = result["pool"]
    if not result.get("recording") or run.fault_at is None:
        return out
    events = [r.message for r in Recording(result["recording"]).messages() if isinstance(r.message, m.Event)]
    start = next((e.stamp for e in events if e.kind == "episode_start"), run.fault_at)
    out["fault_after_episode_start_s"] = round(run.fault_at - start, 3)
    # Every roster change and fallback, seconds from the episode's start: a worker_left before the fault is
    # a worker the coordinator lost on its own (e.g. a lease expired on a loaded machine).
    out["worker_events"] = [(e.kind, e.detail.get("worker", ""), round(e.stamp - start, 3)) for e in events
                            if e.kind in ("worker_joined", "worker_left", "planning_in_process")]
    after = [e for e in events if e.stamp >= run.fault_at]
    for kind in ("worker_left", "planning_in_process"):
        first = next((e for e in after if e.kind == kind), None)
        if first is not None:
            out[f"{kind}_after_s"] = round(first.stamp - run.fault_at, 3)
    out["jobs_resent"] = sum(1 for e in after if e.kind == "job_resent")
    # The coordinator's own word that the kill was mid-job: it re-sent a job whose worker vanished.
    out["jobs_resent_worker_vanished"] = sum(1 for e in after if e.kind == "job_resent"
                                             and e.detail.get("why") == "worker vanished")
    return out


def sent_line(stdout: str) -> dict:
    for line in stdout.splitlines():
        if line.startswith("SENT "):
            return json.loads(line[5:])
    return {}


def losses(run: Run, result: dict, extra_sent: dict) -> dict:
    """Executed actions (journal) missing from the recording, and sent-but-unrecorded messages."""
    executed = run.executed()
    if not result.get("recording"):
        return {"executed": len(executed), "actions_missing": len(executed), "observations_missing": len(executed),
                "sent_unrecorded": None}
    recording = Recording(result["recording"])
    records = list(recording.messages())
    actions = {(r.message.episode, r.message.seq, r.message.action) for r in records if isinstance(r.message, m.Action)}
    answered = {(r.message.episode, r.message.seq) for r in records if isinstance(r.message, m.Observation)}
    counts: dict[str, int] = {}
    # The pictures (viz/...) are JSON channels beside the messages: what was sent counts them too.
    for topic in [*(r.topic for r in records), *(t.topic for t in recording.json_twins())]:
        counts[topic] = counts.get(topic, 0) + 1
    sent = dict(result.get("sent", {}))
    for key, n in extra_sent.items():  # parts the bench started (late worker, restarted robot)
        sent[key] = sent.get(key, 0) + n
    # Only parts that stopped cleanly report what they sent; a killed part's count is unknown.
    unrecorded = {key: n - counts.get(key, 0) for key, n in sent.items() if n > counts.get(key, 0)}
    return {
        "executed": len(executed),
        "actions_missing": sum(1 for e in executed if (e["episode"], e["seq"], e["action"]) not in actions),
        "observations_missing": sum(1 for e in executed if (e["episode"], e["seq"]) not in answered),
        "sent_unrecorded": sum(unrecorded.values()),
        "sent_unrecorded_by_key": unrecorded,
    }


def run_once(fault: str, index: int, tmp: Path) -> dict:
    robot = f"f{os.getpid()}-{fault.replace('-', '')[:12]}-{index}"
    run = Run(fault, robot, tmp / robot)
    run.out.mkdir(parents=True)
    try:
        got = FAULTS[fault](run)
    except Exception as exc:  # a run that breaks is a run that did not survive; say why and go on
        if run.proc is not None and run.proc.poll() is None:
            os.killpg(run.proc.pid, signal.SIGKILL)
        for proc in run.extra_procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        return {"fault": fault, "run": index, "robot": robot, "survived": False, "error": f"{type(exc).__name__}: {exc}",
                "lost": None, "wall_seconds": None, "checks": {}, "notes": run.notes}
    rc, result, wall, checks = got
    lost = losses(run, result, run.extra_sent)
    notes = {**run.notes, **reactions(run, result)}
    return {"fault": fault, "run": index, "robot": robot, "up_exit": rc, "survived": all(checks.values()),
            "checks": checks, "steps": result.get("steps"), "episode_seconds": result.get("seconds"),
            "wall_seconds": round(wall, 2), "lost": lost,
            "messages_lost": lost["actions_missing"] + lost["observations_missing"] + (lost["sent_unrecorded"] or 0),
            "notes": notes}


def summarise(rows: list[dict]) -> list[dict]:
    out = []
    for fault in FAULTS:
        mine = [r for r in rows if r["fault"] == fault]
        if not mine:
            continue
        walls = [r["wall_seconds"] for r in mine if r["wall_seconds"] is not None]
        lost = [r.get("messages_lost") for r in mine]
        out.append({"fault": fault, "runs": len(mine), "survived": sum(r["survived"] for r in mine),
                    "messages_lost": None if None in lost else sum(lost),
                    "actions_executed": sum(r["lost"]["executed"] for r in mine if r["lost"]),
                    "mid_job": sum(r["notes"].get("jobs_resent_worker_vanished", 0) > 0 for r in mine)
                    if fault in MID_JOB else None,
                    **({"work_after_join": sum(r["notes"].get("jobs_sent_after_join", 0) > 0 for r in mine),
                        "late_got_work": sum(r["notes"].get("late_worker_results", 0) > 0 for r in mine)}
                       if fault == "worker-joins" else {}),
                    "wall_seconds_mean": round(statistics.mean(walls), 1) if walls else None,
                    "wall_seconds_max": round(max(walls), 1) if walls else None,
                    **{f"{key}_max": max(r["notes"][key] for r in mine if key in r["notes"])
                       for key in ("worker_left_after_s", "planning_in_process_after_s")
                       if any(key in r["notes"] for r in mine)}})
    return out


MID_JOB = ("worker-sigkill", "worker-sigstop", "all-workers-sigkill")


def table(summary: list[dict], repeat: int) -> str:
    lines = ["| fault injected | runs | survived | messages lost | actions executed | wall s (mean / max) | reproduce |",
             "|---|---|---|---|---|---|---|"]
    for s in summary:
        what = DESCRIPTIONS[s["fault"]]
        if s["mid_job"] is not None:
            what += f"; in {s['mid_job']}/{s['runs']} the coordinator re-sent a job of the faulted worker"
        if s.get("work_after_join") is not None:
            what += (f"; {s['work_after_join']}/{s['runs']} joined while jobs remained, "
                     f"{s['late_got_work']}/{s['runs']} got work")
        lost = "?" if s["messages_lost"] is None else str(s["messages_lost"])
        lines.append(f"| {what} | {s['runs']} | {s['survived']} | {lost} | {s['actions_executed']} | "
                     f"{s['wall_seconds_mean']} / {s['wall_seconds_max']} | "
                     f"`python -m bench.faults --fault {s['fault']} --repeat {repeat}` |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per fault (default 3)")
    ap.add_argument("--fault", action="append", choices=sorted(FAULTS), help="only this fault (repeatable)")
    ap.add_argument("--table", metavar="PATH", help="write the markdown table rows here")
    ap.add_argument("--json", metavar="PATH", help="write every run's record here")
    ap.add_argument("--keep", metavar="DIR", help="keep each run's logs, recording and journal under DIR")
    args = ap.parse_args()
    faults = args.fault or list(FAULTS)
    rows = []
    with tempfile.TemporaryDirectory(prefix="portal-faults-") as scratch:
        tmp = args.keep or scratch
        for fault in faults:
            for index in range(1, args.repeat + 1):
                row = run_once(fault, index, Path(tmp))
                rows.append(row)
                print(f"{fault} #{index}: survived={row['survived']} lost={row.get('messages_lost')} "
                      f"wall={row['wall_seconds']}s", file=sys.stderr, flush=True)
    summary = summarise(rows)
    report = {"machine": {"cpus": os.cpu_count(), "load_average_after": os.getloadavg()},
              "date": time.strftime("%Y-%m-%d", time.gmtime()),
              "repeat": args.repeat, "summary": summary}
    if args.json:
        Path(args.json).write_text(json.dumps({**report, "runs": rows}, indent=1))
    if args.table:
        Path(args.table).write_text(table(summary, args.repeat))
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
