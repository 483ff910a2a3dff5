"""Each part as a process (``portal worker|robot|coordinator|record``) and ``portal up``.

A part prints ``READY <role>`` on stdout once its Zenoh session, subscriptions and tokens are
declared, and ``SENT <json>`` (its counts of messages sent, by key) when it stops (the printing
is the command line's, ``cli/distributed.py``, ``workers/program.py`` and ``robot_sim/program.py``;
the functions here run the recorder, stop a part on a signal and start the parts of ``portal
up``). A part stops on SIGTERM or SIGINT through a stop event, never by being killed mid-write.
A part that does not stop can be asked where it is stuck: SIGUSR1 writes every thread's stack to
its stderr.

``portal up`` starts the recorder first, as the hub listening on a free loopback port, then the
workers, the robot and the coordinator, each connecting to it. When the coordinator ends the
episode, the others are stopped and say what they sent; the recorder is told those counts (an
``EXPECT`` line on its stdin) and stops itself once it has written as many messages of each key,
so nothing in flight is cut off, and ``portal up`` reports.
"""

from __future__ import annotations

import faulthandler
import json
import logging
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from portal_service.errors import PartError
from portal_service.transport.recorder import Recorder, default_recording_path
from portal_service.transport.session import ZenohOptions

log = logging.getLogger(__name__)

EXPECT = "EXPECT"  # the line portal up writes to its recorder's stdin: what every other part sent
PROGRAMS = {"worker": "workers", "robot": "robot_sim"}
"""The parts that are programs of their own packages (``python -m workers``): ``portal worker`` and
``portal robot`` hand over to them, and ``portal up`` starts them so; the library imports neither."""
RECORDED_WAIT = 10.0  # seconds a recorder told what was sent waits for it before it stops anyway


def stop_on_signals() -> threading.Event:
    stop = threading.Event()

    def handler(_signum, _frame):
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    # A stop that never comes back is most often inside a C call (a Zenoh close, a publish),
    # where no Python handler runs; faulthandler's dump is written from the C signal handler.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    return stop


@dataclass(frozen=True)
class Recorded:
    """What a recorder part wrote: its file, its messages by key, and the CPU seconds it used."""

    path: Path
    counts: dict[str, int]
    cpu_seconds: float


def run_recorder(robot: str, options: ZenohOptions, out_dir: str, path: str | None,
                 started: Callable[[Path], None], control: Iterable[str] | None = None) -> Recorded:
    """The recorder until SIGTERM or, with ``control`` (lines, e.g. its stdin), until it has
    written what an ``EXPECT`` line there says was sent. ``started(path)`` once it records."""
    from portal_service.transport.session import close_session, open_session

    stop = stop_on_signals()
    session = open_session(options)
    try:
        recorder = Recorder(robot, session, out_dir=out_dir, path=path).start()
        started(recorder.path)
        if control is not None:
            threading.Thread(target=stop_once_recorded, args=(control, recorder, stop), name="recorder-control",
                             daemon=True).start()
        stop.wait()
        recorder.stop()
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return Recorded(recorder.path, recorder.counts(), usage.ru_utime + usage.ru_stime)
    finally:
        close_session(session)


def stop_once_recorded(lines: Iterable[str], recorder: Recorder, stop: threading.Event,
                       timeout: float = RECORDED_WAIT) -> None:
    """Set ``stop`` once ``recorder`` has written at least the counts of the first ``EXPECT
    <json>`` line of ``lines``, or ``timeout`` seconds after it came (saying what is missing)."""
    for line in lines:
        if not line.startswith(EXPECT + " "):
            continue
        try:
            expected = {str(k): int(n) for k, n in json.loads(line[len(EXPECT) + 1:]).items()}
        except (ValueError, AttributeError, TypeError) as exc:
            log.warning("recorder: ignoring a malformed %s line (%s)", EXPECT, exc)
            continue
        missing = await_recorded(recorder, expected, timeout, stop)
        if missing:
            log.warning("recorder: stopping %g s after it was told what was sent, still missing %s",
                        timeout, json.dumps(missing, sort_keys=True))
        stop.set()
        return


def await_recorded(recorder: Recorder, expected: Mapping[str, int], timeout: float,
                   stop: threading.Event | None = None) -> dict[str, int]:
    """Wait until ``recorder`` has written at least ``expected[key]`` messages of each key (or
    ``timeout`` s pass, or ``stop`` is set); how many of each key are still missing."""
    deadline = time.monotonic() + timeout
    while True:
        counts = recorder.counts()
        missing = {k: n - counts.get(k, 0) for k, n in expected.items() if counts.get(k, 0) < n}
        if not missing or time.monotonic() >= deadline or (stop is not None and stop.is_set()):
            return missing
        time.sleep(0.01)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def kill_stuck(proc: subprocess.Popen, grace: float = 2.0) -> int:
    """SIGKILL a part that did not stop on SIGTERM, after SIGUSR1 has had its stacks written to
    its stderr (within ``grace`` seconds), so its log says where it was stuck; its exit code."""
    kill_all_stuck([proc], grace)
    return proc.wait()


def kill_all_stuck(procs: list[subprocess.Popen], grace: float = 2.0) -> None:
    """:func:`kill_stuck` for several parts at once: one ``grace`` for all, not one each."""
    live = [proc for proc in procs if proc.poll() is None]
    for proc in live:
        proc.send_signal(signal.SIGUSR1)
    _wait_all(live, grace)
    for proc in live:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


def stop_all(procs: list[subprocess.Popen], timeout: float, grace: float = 2.0) -> None:
    """SIGTERM to every part still running, at once; those still running ``timeout`` s later are
    killed by :func:`kill_all_stuck` (their stacks into their logs first)."""
    live = [proc for proc in procs if proc.poll() is None]
    for proc in live:
        proc.send_signal(signal.SIGTERM)
    _wait_all(live, timeout)
    kill_all_stuck(live, grace)


def _wait_all(procs: list[subprocess.Popen], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for proc in procs:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass


class Part:
    """A child process of ``portal up``, with its stdout read line by line on a thread."""

    def __init__(self, role: str, argv: list[str], log_dir: Path, prefix: str = "", stdin: bool = False):
        """``stdin``: the part's stdin is a pipe to :meth:`tell` it lines (else it inherits ours)."""
        self.role = role
        self.lines: list[str] = []
        self.started = False
        self._ready_or_ended = threading.Event()
        self.stderr_path = log_dir / f"{prefix}{role.replace(' ', '-')}.stderr.log"
        self._stderr = open(self.stderr_path, "w")
        program = ["-m", PROGRAMS[argv[0]], *argv[1:]] if argv[:1] and argv[0] in PROGRAMS else \
            ["-m", "portal_service.cli", *argv]
        self.proc = subprocess.Popen([sys.executable, *program], stdout=subprocess.PIPE,
                                     stderr=self._stderr, stdin=subprocess.PIPE if stdin else None, text=True,
                                     bufsize=1)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.lines.append(line)
            if line.startswith("READY"):
                self.started = True
                self._ready_or_ended.set()
        self._ready_or_ended.set()  # stdout closed: the part has exited (or is exiting)

    def wait_ready(self, timeout: float) -> None:
        """Return once the part printed READY; PartError as soon as it exits without (a part that
        cannot listen on its port exits at once: no reason to wait the whole timeout for it)."""
        if not self._ready_or_ended.wait(timeout):
            said = self._last_words()
            if self.proc.poll() is None:  # where it hangs is what its log should say
                self.proc.send_signal(signal.SIGUSR1)
            raise PartError(f"{self.role} was not ready within {timeout:g} s{said}; SIGUSR1 asked it to write "
                            "its threads' stacks there", None)
        if not self.started:
            try:
                code = self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                code = None
            raise PartError(f"{self.role} exited with code {code} before it was ready{self._last_words()}", code)

    def _last_words(self) -> str:
        """': <its last line on stderr> (log: <path>)', for an error message."""
        try:
            last = [line for line in self.stderr_path.read_text(errors="replace").splitlines() if line.strip()]
        except OSError:
            last = []
        said = f": {last[-1].strip().removeprefix('error: ')}" if last else ""
        return f"{said} (log: {self.stderr_path})"

    def tell(self, line: str) -> bool:
        """Write one line to the part's stdin; False if it has exited (or has no stdin pipe)."""
        if self.proc.stdin is None:
            return False
        try:
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
            return True
        except (BrokenPipeError, ValueError):
            return False

    def sent(self) -> dict[str, int]:
        """What the part said it sent, by key (its ``SENT`` line; empty without one)."""
        value = self.value("SENT")
        return json.loads(value) if value else {}

    def value(self, prefix: str):
        for line in self.lines:
            if line.startswith(prefix + " "):
                return line[len(prefix) + 1:]
        return None

    def stop(self, timeout: float = 15.0) -> int:
        stop_all([self.proc], timeout)
        code = self.proc.wait()
        self._reader.join(2.0)
        self._close_files()
        return code

    def _close_files(self) -> None:
        self._stderr.close()
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except OSError:  # a pipe whose reader is gone
                pass


def up(problem_args: list[str], robot: str, workers: int, coordinator_args: list[str], action_time: float,
       world: int | None, out_dir: str, json_path: str | None, worker_config: str,
       hub_port: int | None = None, robot_args: list[str] | None = None) -> dict:
    """Start every part as its own process, run one episode, stop everything, report."""
    port = hub_port or free_port()
    hub = ["--listen", f"tcp/127.0.0.1:{port}"]
    member = ["--connect", f"tcp/127.0.0.1:{port}"]
    log_dir = Path(out_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    # Every file of this run shares the recording's name: <robot>-<UTC time>.mcap, .<part>.stderr.log
    # and .robot.journal, so a recording's logs are found by its name and a later run clobbers none.
    recording = default_recording_path(robot, log_dir)
    run = recording.name[: -len(".mcap")] + "."
    parts: list[Part] = []
    try:
        recorder = Part("recorder", ["record", "--robot", robot, "--path", str(recording), "--stop-on-expect",
                                     *hub], log_dir, run, stdin=True)
        parts.append(recorder)
        recorder.wait_ready(30)
        for i in range(workers):
            # The problem is only a head start: the worker translates it before READY, so the
            # first action's budget is not spent translating (any other task it would fetch).
            parts.append(Part(f"worker w{i + 1}", ["worker", "--robot", robot, "--id", f"w{i + 1}",
                                                  "--planner-config", worker_config, *problem_args, *member],
                              log_dir, run))
        robot_argv = ["robot", "--robot", robot, "--action-time", str(action_time), *problem_args,
                      *(robot_args or ()), *member,
                      # One journal per `up` run: only a restart within this run may replay it.
                      "--journal", str(log_dir / f"{run}robot.journal")]
        if world is not None:
            robot_argv += ["--world", str(world)]
        parts.append(Part("robot", robot_argv, log_dir, run))
        for part in parts[1:]:
            part.wait_ready(60)
        summary_file = log_dir / f".coordinator-{port}.json"
        coordinator = Part("coordinator", ["coordinator", "--robot", robot, *problem_args, *coordinator_args,
                                           "--json", str(summary_file), *member], log_dir, run)
        parts.append(coordinator)
        code = coordinator.proc.wait()
        coordinator.stop()
        for part in parts[1:-1]:
            part.stop()
        # Every part but the recorder has stopped and said what it sent; the recorder stops
        # itself once it has written as much (what is still on its way is not cut off).
        sent: dict[str, int] = {}
        for part in parts[1:]:
            for key, n in part.sent().items():
                sent[key] = sent.get(key, 0) + n
        if recorder.tell(f"{EXPECT} {json.dumps(sent, sort_keys=True)}"):
            try:
                recorder.proc.wait(RECORDED_WAIT + 5.0)
            except subprocess.TimeoutExpired:
                pass  # stop() below sends it SIGTERM
        recorder.stop()
        result = json.loads(summary_file.read_text()) if summary_file.exists() else {"reached_goal": False}
        if summary_file.exists():
            summary_file.unlink()
        result["coordinator_exit"] = code
        result["recording"] = recorder.value("RECORDING")
        cpu = recorder.value("RECORDER_CPU")
        result["recorder_cpu_seconds"] = float(cpu) if cpu else None
        recorded = recorder.value("RECORDED")
        result["recorded"] = json.loads(recorded) if recorded else {}
        result["sent"] = sent
        result["logs"] = {p.role: str(p.stderr_path) for p in parts}
        _write_summary(json_path, result)
        return result
    finally:
        _stop_left(parts)


def up_many(problem_argvs: list[list[str]], robots: list[str], workers: int,
            run_tasks: Callable[[str], list[tuple[str, Any]]], action_time: float, out_dir: str,
            json_path: str | None, worker_config: str, hub_port: int | None = None,
            action_timeout: float = 30.0) -> dict:
    """``portal up --robots N``: one recorder per robot (the first is the hub), the workers, the
    robots, one ``portal serve``; then ``run_tasks(endpoint)`` submits one task per robot to that
    serve at once and awaits them: (task id, its ``TaskResult``) per robot, in ``robots``' order.
    Stops everything and reports.

    serve plans the robots' tasks at once, one thread each, over the same workers."""
    port = hub_port or free_port()
    member = ["--connect", f"tcp/127.0.0.1:{port}"]
    log_dir = Path(out_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    recordings = [default_recording_path(robot, log_dir) for robot in robots]
    run = recordings[0].name[: -len(".mcap")] + "."
    parts: list[Part] = []
    try:
        for i, (robot, recording) in enumerate(zip(robots, recordings)):
            where = ["--listen", f"tcp/127.0.0.1:{port}"] if i == 0 else member
            part = Part(f"recorder {robot}", ["record", "--robot", robot, "--path", str(recording), *where],
                        log_dir, run)
            parts.append(part)
            part.wait_ready(30)
        for w in range(workers):  # shared by every robot: a worker fetches a task it has not seen
            parts.append(Part(f"worker w{w + 1}", ["worker", "--id", f"w{w + 1}", "--planner-config", worker_config,
                                                   *member], log_dir, run))
        for robot, problem_argv in zip(robots, problem_argvs):
            parts.append(Part(f"robot {robot}", ["robot", "--robot", robot, "--action-time", str(action_time),
                                                 *problem_argv, *member,
                                                 "--journal", str(log_dir / f"{run}{robot}.journal")], log_dir, run))
        parts.append(Part("serve", ["serve", "--journal", str(log_dir / f"{run}serve.journal"), "--planner-config",
                                    worker_config, "--action-timeout", str(action_timeout), *member], log_dir, run))
        for part in parts[len(robots):]:
            part.wait_ready(60)
        start = time.perf_counter()
        tasks = run_tasks(f"tcp/127.0.0.1:{port}")
        seconds = round(time.perf_counter() - start, 3)
        serve = parts[-1]
        serve.stop()
        for part in parts[len(robots):-1]:
            part.stop()
        for part in parts[:len(robots)]:
            part.stop()
        served = json.loads(serve.value("SERVED") or "{}")
        summary = {"seconds": seconds, "reached_goal": all(r.outcome == "goal" for _, r in tasks), "robots": {}}
        for robot, (task_id, result), recorder in zip(robots, tasks, parts[:len(robots)]):
            task = served.get("tasks", {}).get(task_id, {})
            summary["robots"][robot] = {"task": task_id, "outcome": result.outcome, "steps": result.steps,
                                        "cost": result.cost, "seconds": result.seconds,
                                        "jobs_per_worker": task.get("jobs_per_worker", {}),
                                        "recording": recorder.value("RECORDING")}
        summary["logs"] = {p.role: str(p.stderr_path) for p in parts}
        _write_summary(json_path, summary)
        return summary
    finally:
        _stop_left(parts)


def _write_summary(json_path: str | None, summary: dict) -> None:
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(summary, indent=2))


def _stop_left(parts, timeout: float = 5.0, grace: float = 2.0) -> None:
    """Stop whatever part is still running after a failure: SIGTERM to all at once, so the
    recorder closes its MCAP file (nothing recorded is lost) and each part says SENT; those still
    running ``timeout`` s later get SIGUSR1 (their stacks into their logs), ``grace`` s, SIGKILL."""
    stop_all([part.proc for part in parts], timeout, grace)
    for part in parts:
        part._close_files()
