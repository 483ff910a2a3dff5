"""``portal serve``: two robots served at once against one after the other, the time from a
restart of serve to its first action, and the overhead of a task submit.

Every part is a real process on 127.0.0.1 (a recorder as the hub, two shared workers, two
simulated robots, serve); each phase starts them afresh, so no plan cache carries over.

- ``at_once`` / ``one_after_other``: the wall time of the two robots' tasks (office, N=2, an
  iteration budget, so both phases plan the same), the jobs per second over it, and how busy
  each worker was (the search time its results report over the wall time);
- ``restart``: serve SIGKILLed after three steps of each task, started again on its journal:
  seconds from the new process's start to the first action it publishes, and to READY;
- ``submit``: the round trip of an accepted submit (query to reply), median of ``--submits``.

    python -m bench.serve_figures [--iterations 10] [--submits 10]
"""

from __future__ import annotations

import argparse
import json
import signal
import statistics
import tempfile
import threading
import time
from pathlib import Path

from bench import machine

from portal_service.client import TaskClient
from portal_service.service.processes import Part, free_port
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.session import ZenohOptions

ROBOTS = {"r1": ["office", "--locations", "2", "--seed", "1"], "r2": ["office", "--locations", "2", "--seed", "2"]}


class Phase:
    def __init__(self, tmp: Path, action_time: float = 0.0):
        self.tmp, self.port = tmp, free_port()
        self.member = ["--connect", f"tcp/127.0.0.1:{self.port}"]
        self.parts = [Part("recorder", ["record", "--robot", "r1", "--path", str(tmp / "r1.mcap"),
                                        "--listen", f"tcp/127.0.0.1:{self.port}"], tmp)]
        self.parts[0].wait_ready(30)
        for w in ("w1", "w2"):
            self.start(f"worker {w}", ["worker", "--id", w])
        for robot, problem in ROBOTS.items():
            self.start(f"robot {robot}", ["robot", "--robot", robot, *problem, "--action-time", str(action_time),
                                          "--journal", str(tmp / f"{robot}.journal")])
        self.serve = self.start("serve", ["serve", "--journal", str(tmp / "serve.journal")])
        self.client = TaskClient(ZenohOptions(connect=(f"tcp/127.0.0.1:{self.port}",)))
        self.search: dict[str, float] = {}
        self.jobs = 0
        self.actions: list[float] = []
        self._lock = threading.Lock()
        self.client.session.declare_subscriber(keys.results_pattern(), self._on_result)
        for robot in ROBOTS:
            self.client.session.declare_subscriber(keys.action_key(robot),
                                                   lambda s: self.actions.append(time.perf_counter()))

    def start(self, role: str, argv: list[str]) -> Part:
        part = Part(role, [*argv, *self.member], self.tmp)
        self.parts.append(part)
        part.wait_ready(60)
        return part

    def _on_result(self, sample) -> None:
        try:
            res = m.decode(bytes(sample.payload), m.PlanResult)
        except m.MessageError:
            return
        with self._lock:
            self.jobs += 1
            self.search[res.worker] = self.search.get(res.worker, 0.0) + res.search_time

    def submit(self, robot: str, iterations: int):
        problem = ROBOTS[robot]
        return self.client.submit(robot, problem[0], locations=int(problem[2]), problem_seed=int(problem[4]),
                                  iterations=iterations, seed=1)

    def close(self) -> None:
        self.client.close()
        for part in reversed(self.parts):
            part.stop()


def _figures(phase: Phase, seconds: float, results) -> dict:
    return {"seconds": round(seconds, 3), "jobs": phase.jobs, "jobs_per_s": round(phase.jobs / seconds, 2),
            "worker_busy": {w: round(t / seconds, 3) for w, t in sorted(phase.search.items())},
            "outcomes": [r.outcome for r in results], "steps": [r.steps for r in results]}


def two_robots(iterations: int, at_once: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        phase = Phase(Path(tmp))
        try:
            start = time.perf_counter()
            if at_once:
                handles = [phase.submit(r, iterations) for r in ROBOTS]
                results = [h.result(timeout=600) for h in handles]
            else:
                results = [phase.submit(r, iterations).result(timeout=600) for r in ROBOTS]
            return _figures(phase, time.perf_counter() - start, results)
        finally:
            phase.close()


def restart(iterations: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        phase = Phase(Path(tmp), action_time=0.1)
        try:
            handles = [phase.submit(r, iterations) for r in ROBOTS]
            for h in handles:
                feedback = h.feedback(timeout=120)
                for _ in range(3):
                    next(feedback)
            phase.serve.proc.send_signal(signal.SIGKILL)
            phase.serve.proc.wait()
            before = len(phase.actions)
            spawned = time.perf_counter()
            phase.serve = phase.start("serve", ["serve", "--journal", str(Path(tmp) / "serve.journal")])
            ready = time.perf_counter() - spawned
            while len(phase.actions) <= before and time.perf_counter() - spawned < 60:
                time.sleep(0.005)
            first = phase.actions[before] - spawned if len(phase.actions) > before else None
            results = [h.result(timeout=300) for h in handles]
            return {"to_ready_s": round(ready, 3), "to_first_action_s": round(first, 3) if first else None,
                    "outcomes": [r.outcome for r in results]}
        finally:
            phase.close()


def submit_overhead(n: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        phase = Phase(Path(tmp))
        try:
            times = []
            for _ in range(n):
                t0 = time.perf_counter()
                handle = phase.submit("r1", 1000)  # cancelled at once: only the submit is timed
                times.append(time.perf_counter() - t0)
                handle.cancel()
                handle.result(timeout=60)
            return {"submits": n, "median_ms": round(statistics.median(times) * 1000, 1),
                    "max_ms": round(max(times) * 1000, 1)}
        finally:
            phase.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--submits", type=int, default=10)
    args = parser.parse_args()
    before = machine.machine()
    out = {"at_once": two_robots(args.iterations, True), "one_after_other": two_robots(args.iterations, False),
           "restart": restart(args.iterations), "submit": submit_overhead(args.submits)}
    out["ratio_wall_one_after_other_over_at_once"] = round(
        out["one_after_other"]["seconds"] / out["at_once"]["seconds"], 2)
    out["machine"] = before
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
