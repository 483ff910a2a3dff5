"""``portal serve`` after many tasks: its resident memory after the first few and after many more,
each task ended and freed (issue 37: finished tasks kept their problem, solver and publishers).

Every part is a real process on 127.0.0.1: a router as the hub, one simulated robot, serve. The
tasks run one after the other on the one robot, each a short POMCP task (``--max-steps`` actions,
no worker needed) that starts where the last left the robot (its ``:init`` overridden by the
robot's last reported cell). serve's RSS is read from ``/proc/<pid>/status`` after the task
counts of ``--at``. The result is printed and appended as one JSON row to
``docs/results/serve-soak-<date>.jsonl`` (``--out``), from which ``python -m bench.reliability_doc``
makes docs/RELIABILITY.md's table.

    python -m bench.serve_soak [--tasks 1000] [--at 10,1000] [--scenario teaser] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from bench import machine

from portal_service.client import TaskClient
from portal_service.service.processes import Part, free_port
from portal_service.testing.waits import Arrivals, wait_until
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.session import ZenohOptions

ROBOT = "soak1"
REPO = Path(__file__).resolve().parents[1]


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return round(int(line.split()[1]) / 1024, 1)
    raise RuntimeError(f"no VmRSS for process {pid}")


class Deployment:
    """A router, the robot and serve, each its own process, on a free loopback port."""

    def __init__(self, tmp: Path, scenario: str):
        self.tmp, self.port = tmp, free_port()
        member = ["--connect", f"tcp/127.0.0.1:{self.port}"]
        self.parts = [Part("router", ["router", "--listen", f"tcp/127.0.0.1:{self.port}"], tmp)]
        self.parts[0].wait_ready(30)
        self.parts.append(Part("robot", ["robot", "--robot", ROBOT, "--scenario", scenario, "--seed", "1",
                                         "--journal", str(tmp / "robot.journal"), *member], tmp))
        self.serve = Part("serve", ["serve", "--journal", str(tmp / "serve.journal"), *member], tmp)
        self.parts.append(self.serve)
        for part in self.parts[1:]:
            part.wait_ready(60)
        self.client = TaskClient(ZenohOptions(connect=(f"tcp/127.0.0.1:{self.port}",)), timeout=60)
        self.states = Arrivals(lambda sample: m.decode(bytes(sample.payload), m.RobotState))
        self.client.session.declare_subscriber(keys.state_key(ROBOT), self.states)
        if not wait_until(lambda: self.states.items(), 30):
            raise RuntimeError("the robot sent no state")

    def close(self) -> None:
        self.client.close()
        for part in reversed(self.parts):
            part.stop()


def soak(tasks: int, at: list[int], scenario: str, max_steps: int, iterations: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        run = Deployment(Path(tmp), scenario)
        try:
            pid = run.serve.proc.pid
            rss = {"start": rss_mb(pid)}
            outcomes: Counter[str] = Counter()
            started = time.perf_counter()
            for n in range(1, tasks + 1):
                where = run.states.items()[-1].position
                handle = run.client.submit(ROBOT, scenario, init=(f"robot-at {where}",), algo="pomcp",
                                           iterations=iterations, seed=n, max_steps=max_steps)
                outcomes[handle.result(timeout=120).outcome] += 1
                if n in at:
                    rss[str(n)] = rss_mb(pid)
            seconds = time.perf_counter() - started
            listing = run.client.list()
            return {"scenario": scenario, "tasks": tasks, "max_steps": max_steps, "iterations": iterations,
                    "rss_mb": rss, "outcomes": dict(sorted(outcomes.items())), "seconds": round(seconds, 1),
                    "listed_tasks": len(listing.tasks), "refused": dict(listing.refused)}
        finally:
            run.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=1000)
    parser.add_argument("--at", default="10,1000", help="task counts after which serve's RSS is read")
    parser.add_argument("--scenario", default="teaser", choices=("teaser", "office"))
    parser.add_argument("--max-steps", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--out", default=None, help="the rows' file, appended to "
                                                     "(default docs/results/serve-soak-<date>.jsonl)")
    args = parser.parse_args()
    at = sorted({int(x) for x in args.at.split(",")} | {args.tasks})
    started = machine.machine()
    out = soak(args.tasks, at, args.scenario, args.max_steps, args.iterations)
    first, last = str(at[0]), str(args.tasks)
    out["rss_last_over_first"] = round(out["rss_mb"][last] / out["rss_mb"][first], 3)
    print(f"serve RSS after {first} tasks: {out['rss_mb'][first]} MB; after {last}: {out['rss_mb'][last]} MB "
          f"({out['rss_last_over_first']:.2f}x)", flush=True)
    out["machine"] = {**started, "load_average_end": machine.machine()["load_average_start"]}
    date = time.strftime("%Y-%m-%d", time.gmtime())
    out.update(date=date, command=" ".join(["python -m bench.serve_soak", *sys.argv[1:]]))
    path = Path(args.out) if args.out else REPO / "docs" / "results" / f"serve-soak-{date}.jsonl"
    with open(path, "a") as rows:
        rows.write(json.dumps(out, sort_keys=True) + "\n")
    print(json.dumps(out, indent=2))
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
