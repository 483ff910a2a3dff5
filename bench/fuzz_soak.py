"""``portal serve`` under fuzz and abuse while two real tasks run (issue 37): every bad request is
refused with a clear reason or ends its own task with a clear result, no request goes
unanswered, the two real tasks choose the same actions as they do alone, serve's memory stays
bounded.

Every part is a real process on 127.0.0.1: a router as the hub, two shared workers, the real
tasks' robots ``r1`` (teaser) and ``r2`` (office, N=2), a robot ``r3`` (teaser) that the cancel
races use, a robot ``r4`` whose world is the office while its submit says teaser (a robot with
a wrong world), and serve. A first phase runs the two real tasks alone; the second, on a fresh
deployment, runs them again with the cases below sent to serve meanwhile.

Case kinds (``--cases`` of each where a count applies):

- ``random_bytes``: random byte strings of random length as a submit;
- ``truncation``: a real submit's bytes cut at a random length;
- ``garbled``: a real submit (for an absent robot) with 1 to 8 bytes overwritten;
- ``wrong_type``: a real submit with one field of a wrong type (or out of its rule);
- ``oversized``: over the payload limit, an inline file over its limit, 2,000 nested brackets;
- ``huge_settings``: settings and budgets far over their limits (particles, iterations,
  seconds, max_steps, the exploration constant, NaN);
- ``cancel_race``: a cancel at once after the submit, one while the problem loads, one while
  the solver decides a huge budget (``r3``), repeated cancels, cancels of unknown tasks or of
  the wrong robot; the seconds from each cancel's reply to the task's result, per kind of work;
- ``flood``: ``--flood`` submits sent at once, each for another robot that does not exist;
- ``unknown_robot``: submits for robots that never appear (each ends ``failed`` after serve's
  ``--robot-timeout``, freeing its slot);
- ``wrong_world``: a teaser task for ``r4``, whose world is the office.

Prints and writes one JSON row per kind (cases, accepted, refused per reason, results of the
accepted ones, no reply, the longest reply) and a summary row (the real tasks' actions alone and
under fuzz, serve's RSS before, peak and after, the cancel times, the longest reply) to
``docs/results/fuzz-soak-<date>.jsonl`` (``--out``); ``python -m bench.reliability_doc`` makes
docs/RELIABILITY.md's table from the newest such file.

    python -m bench.fuzz_soak [--cases 200] [--flood 100] [--seed 1] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import msgpack
import zenoh

from bench import machine

from portal_service.client import TaskClient, TaskRefused
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.processes import Part, free_port
from portal_service.testing.large_problems import hop_problem
from portal_service.testing.waits import Arrivals, wait_until
from portal_service.transport import keys, task_keys
from portal_service.transport import messages as m
from portal_service.transport import task_messages as tm
from portal_service.transport.session import ZenohOptions

REPO = Path(__file__).resolve().parents[1]
ROBOTS = {"r1": ["teaser"], "r2": ["office", "--locations", "2", "--seed", "1"], "r3": ["teaser"],
          "r4": ["office", "--locations", "2", "--seed", "1"]}
REAL = {"r1": dict(problem="teaser"), "r2": dict(problem="office", locations=2, problem_seed=1)}
SERVE_FLAGS = ["--robot-timeout", "3", "--max-unseen-tasks", "4", "--load-seconds", "5"]
REPLY_TIMEOUT = 20.0


REASON_KINDS = (("malformed", "malformed"), ("version", "version"), ("oversized", "oversized"),
                ("bad request", "bad_request"), ("forbidden", "forbidden"), ("over a limit", "limit"),
                ("robot busy", "busy"), ("bad problem", "bad_problem"), ("no task ", "unknown_task"),
                ("task ", "not_running"))
"""A reason's first words and the kind serve counts it under (transport/PROTOCOL.md, section 8)."""


def kind_of(reason: str) -> str:
    """The kind of a refusal (or of a failed task's reason) from its first words; another
    reason by what it says before its first colon."""
    for words, kind in REASON_KINDS:
        if reason.startswith(words):
            return kind
    for words in ("did not answer", "contradict the model"):  # a task's end, whatever robot or step it names
        if words in reason:
            return words
    return reason.split(":", 1)[0][:48].strip() or "?"


def rss(pid: int, field: str = "VmRSS") -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return round(int(line.split()[1]) / 1024, 1)
    return float("nan")


class Deployment:
    def __init__(self, tmp: Path, action_time: float):
        self.tmp, self.port = tmp, free_port()
        member = ["--connect", f"tcp/127.0.0.1:{self.port}"]
        self.parts = [Part("router", ["router", "--listen", f"tcp/127.0.0.1:{self.port}"], tmp)]
        self.parts[0].wait_ready(30)
        for w in ("w1", "w2"):
            self.parts.append(Part(f"worker {w}", ["worker", "--id", w, *member], tmp))
        for robot, problem in ROBOTS.items():
            self.parts.append(Part(f"robot {robot}", ["robot", "--robot", robot, "--scenario", *problem,
                                                      "--action-time", str(action_time if robot in REAL else 0.05),
                                                      "--journal", str(tmp / f"{robot}.journal"), *member], tmp))
        self.serve = Part("serve", ["serve", "--journal", str(tmp / "serve.journal"), *SERVE_FLAGS, *member], tmp)
        self.parts.append(self.serve)
        for part in self.parts[1:]:
            part.wait_ready(60)
        self.client = TaskClient(ZenohOptions(connect=(f"tcp/127.0.0.1:{self.port}",)), timeout=REPLY_TIMEOUT)
        self.states = {r: Arrivals() for r in ROBOTS}
        self.events = Arrivals(lambda s: m.decode(bytes(s.payload), m.Event))
        for robot in ROBOTS:
            self.client.session.declare_subscriber(keys.state_key(robot), self.states[robot])
        # every robot's events, the fuzz's absent robots' too
        self.client.session.declare_subscriber(keys.event_key("r1").replace("/r1/", "/*/"), self.events)
        if not wait_until(lambda: all(a.items() for a in self.states.values()), 30):
            raise RuntimeError("not every robot sent its state")

    def close(self) -> None:
        self.client.close()
        for part in reversed(self.parts):
            part.stop()


class RealTasks:
    """The two real tasks, their actions collected from their feedback on threads of their own."""

    def __init__(self, client: TaskClient):
        self.handles = {r: client.submit(r, **spec, iterations=10, seed=1) for r, spec in REAL.items()}
        self.actions: dict[str, list[str]] = {r: [] for r in REAL}
        self.results: dict[str, tm.TaskResult] = {}
        self.threads = [threading.Thread(target=self._follow, args=(r,), daemon=True) for r in REAL]
        for t in self.threads:
            t.start()

    def _follow(self, robot: str) -> None:
        handle = self.handles[robot]
        for step in handle.feedback(timeout=300):
            self.actions[robot].append(step.action)
        self.results[robot] = handle.result()

    def running(self) -> bool:
        return any(t.is_alive() for t in self.threads)

    def wait(self) -> dict:
        for t in self.threads:
            t.join(600)
        return {r: {"outcome": self.results[r].outcome, "steps": self.results[r].steps, "actions": self.actions[r]}
                for r in REAL}


class Fuzzer:
    def __init__(self, run: Deployment, rng: random.Random):
        self.run, self.rng = run, rng
        self.client = run.client
        self.rows: dict[str, dict] = {}
        self.handles: list[tuple[str, object]] = []  # accepted fuzz tasks: (kind, handle)
        self.cancel_times: dict[str, list[float]] = {}
        self.base = tm.TaskSubmit(robot="fuzzbot", problem=m.ProblemSource(**ProblemRef.builtin("teaser").wire()),
                                  algo="pomcp", settings="{}", iterations=5, seconds=0.0, seed=0, max_steps=3,
                                  preempt=False, request="", stamp=time.time())

    def row(self, kind: str) -> dict:
        return self.rows.setdefault(kind, {"kind": kind, "cases": 0, "accepted": 0, "refused": {}, "no_reply": 0,
                                           "longest_reply_s": 0.0, "results": {}})

    def note(self, kind: str, seconds: float, reply: tm.TaskReply | None, handle=None) -> None:
        row = self.row(kind)
        row["cases"] += 1
        row["longest_reply_s"] = round(max(row["longest_reply_s"], seconds), 4)
        if reply is None:
            row["no_reply"] += 1
        elif reply.accepted:
            row["accepted"] += 1
            if handle is not None:
                self.handles.append((kind, handle))
        else:
            reason = kind_of(reply.reason)
            row["refused"][reason] = row["refused"].get(reason, 0) + 1

    def query(self, kind: str, key: str, payload: bytes) -> tm.TaskReply | None:
        started = time.perf_counter()
        try:
            reply = self.client.query(key, payload, tm.TaskReply)
        except TimeoutError:
            reply = None
        self.note(kind, time.perf_counter() - started, reply)
        return reply

    def submit(self, kind: str, **fields) -> None:
        """A well-formed submit (a TaskClient's): its handle kept if it is accepted."""
        started = time.perf_counter()
        try:
            handle = self.client.submit(**fields)
            reply = tm.TaskReply(accepted=True, task=handle.task, reason="", stamp=time.time())
        except TaskRefused as exc:
            handle, reply = None, tm.TaskReply(accepted=False, task="", reason=exc.reason, stamp=time.time())
        except TimeoutError:
            handle = reply = None
        self.note(kind, time.perf_counter() - started, reply, handle)

    # ---- the kinds -----------------------------------------------------------------------------------

    def random_bytes(self, n: int) -> None:
        for _ in range(n):
            size = self.rng.choice([0, 1, 2, 8, 64, 512, 4096, 70_000])
            self.query("random_bytes", task_keys.SUBMIT, self.rng.randbytes(size))

    def truncation(self, n: int) -> None:
        whole = self.base.encode()
        for _ in range(n):
            self.query("truncation", task_keys.SUBMIT, whole[:self.rng.randrange(len(whole))])

    def garbled(self, n: int) -> None:
        whole = bytearray(self.base.encode())
        for _ in range(n):
            copy = bytearray(whole)
            for _ in range(self.rng.randint(1, 8)):
                copy[self.rng.randrange(len(copy))] = self.rng.randrange(256)
            reply = self.query("garbled", task_keys.SUBMIT, bytes(copy))
            if reply is not None and reply.accepted:  # still a valid submit: cancel it, it is no test's
                self.client.cancel(msgpack.unpackb(bytes(copy), raw=False).get("robot", ""), reply.task)

    def wrong_type(self, n: int) -> None:
        wire = self.base.wire_dict()
        values = [None, "x", -1, 2 ** 70, 1.5, True, [], {}, ["a"], {"a": 1}, b"\x00", "x" * 5000, math.inf]
        for i in range(n):
            name = list(wire)[i % len(wire)]
            bad = dict(wire, **{name: self.rng.choice([v for v in values if type(v) is not type(wire[name])])})
            try:
                payload = msgpack.packb(bad, use_bin_type=True)
            except (TypeError, ValueError, OverflowError):
                payload = msgpack.packb(dict(wire, **{name: None}), use_bin_type=True)
            self.query("wrong_type", task_keys.SUBMIT, payload)

    def raw(self, kind: str, **changes) -> tm.TaskReply | None:
        """The base submit with ``changes`` to its wire fields, packed as is (no client check)."""
        wire = self.base.wire_dict()
        if "problem" in changes:
            changes["problem"] = {**wire["problem"], **changes["problem"]}
        return self.query(kind, task_keys.SUBMIT, msgpack.packb({**wire, **changes}, use_bin_type=True))

    def oversized(self, tmp: Path) -> None:
        self.query("oversized", task_keys.SUBMIT, b"\x00" * (tm.TaskSubmit.MAX_PAYLOAD + 1))
        texts = [(REPO / "portal_service" / "scenarios" / "teaser" / f).read_text()
                 for f in ("domain.pddl", "problem.pddl", "uncertainty.toml")]
        inline = {"kind": "inline", "name": "fuzz", "domain": texts[0], "problem": texts[1], "uncertainty": texts[2]}
        self.raw("oversized", robot="fuzzbig", problem={**inline, "domain": texts[0] + ";" * (300 * 1024)})
        self.raw("oversized", robot="fuzzinit", problem={"init": [f"robot-at c{i}" for i in range(2000)]})
        deep_domain = texts[0].replace("(robot-at ?from)", "(and " * 2000 + "(robot-at ?from)" + ")" * 2000, 1)
        self.submit("oversized", robot="fuzzdeep", problem=ProblemRef.inline(deep_domain, texts[1], texts[2]),
                    algo="pomcp", iterations=5, max_steps=3)
        slow = ProblemRef.folder(hop_problem(tmp / "hop30", 30))  # grounds past the load limit
        self.submit("oversized", robot="fuzzslow", problem=slow, algo="pomcp", iterations=5, max_steps=3)

    def huge_settings(self) -> None:
        for settings, budget, steps in [({"particles": 10 ** 9}, dict(iterations=10), 3),
                                        ({}, dict(iterations=10 ** 9), 3), ({}, dict(seconds=1e9), 3),
                                        ({}, dict(iterations=10), 10 ** 9), ({"c": 1e300}, dict(iterations=10), 3),
                                        ({"c": float("nan")}, dict(iterations=10), 3),
                                        ({"calibration": 10 ** 8}, dict(iterations=10), 3)]:
            self.submit("huge_settings", robot="fuzzhuge", problem="teaser", algo="pomcp", settings=settings,
                        max_steps=steps, **budget)

    def cancel_race(self, n: int, tmp: Path) -> None:
        client = self.client
        for i in range(n):  # at once after the submit (it waits for its absent robot, or loads)
            robot = f"race{i % 3}"
            try:
                handle = client.submit(robot, "teaser", algo="pomcp", iterations=5, max_steps=3)
            except TaskRefused as exc:
                self.note("cancel_race", 0.0, tm.TaskReply(accepted=False, task="", reason=exc.reason,
                                                           stamp=time.time()))
                continue
            self._timed_cancel("at_once", handle)
        slow = ProblemRef.folder(hop_problem(tmp / "hop30-race", 30))
        handle = client.submit("raceload", slow, algo="pomcp", iterations=5, max_steps=3)
        self._wait_event("task_loading", handle.task)
        self._timed_cancel("while_loading", handle)
        handle = client.submit("r3", "teaser", algo="pomcp", iterations=1_000_000, seed=1)
        self._wait_event("task_start", handle.task)
        self._timed_cancel("while_deciding", handle)
        again = client.cancel("r3", handle.task)  # a repeat: answered as the first
        self.note("cancel_race", 0.0, again)
        for robot, task in [("r3", "nosuchtask"), ("r1", handle.task)]:  # unknown, and the wrong robot
            started = time.perf_counter()
            self.note("cancel_race", time.perf_counter() - started, client.cancel(robot, task))

    def _wait_event(self, kind: str, task: str) -> None:
        if not wait_until(lambda: any(e.kind == kind and e.detail.get("task") == task
                                      for e in self.run.events.items()), 60):
            raise RuntimeError(f"no {kind} event of task {task}")

    def _timed_cancel(self, work: str, handle) -> None:
        started = time.perf_counter()
        reply = self.client.cancel(handle.robot, handle.task)
        replied = time.perf_counter()
        self.note("cancel_race", replied - started, reply)
        result = handle.result(timeout=60)
        self.cancel_times.setdefault(work, []).append(round(time.perf_counter() - replied, 3))
        self.row("cancel_race")["results"][result.outcome] = self.row("cancel_race")["results"].get(result.outcome,
                                                                                                  0) + 1

    def flood(self, n: int) -> None:
        """``n`` submits sent at once (the replies collected after all were sent)."""
        session = self.client.session
        started = time.perf_counter()
        pending = []
        for i in range(n):
            msg = tm.TaskSubmit(**{k: v for k, v in self.base.wire_dict().items() if k not in ("v", "type")}
                                | {"robot": f"flood{i}", "problem": self.base.problem, "stamp": time.time()})
            pending.append(session.get(task_keys.SUBMIT, payload=msg.encode(), timeout=REPLY_TIMEOUT,
                                       consolidation=zenoh.ConsolidationMode.NONE))
        for i, replies in enumerate(pending):
            reply = None
            for answer in replies:
                if answer.ok is not None:
                    reply = tm.decode_task(bytes(answer.ok.payload), tm.TaskReply)
                    break
            self.note("flood", time.perf_counter() - started, reply)
            if reply is not None and reply.accepted:
                self.client.cancel(f"flood{i}", reply.task)

    def unknown_robots(self, n: int) -> None:
        for i in range(n):
            self.submit("unknown_robot", robot=f"nobody{i}", problem="teaser", algo="pomcp", iterations=5,
                        max_steps=3)

    def wrong_world(self) -> None:
        self.submit("wrong_world", robot="r4", problem="teaser", algo="pomcp", iterations=10, seed=1, max_steps=30)

    def finish(self) -> None:
        """Every accepted fuzz task's result (each must end), by kind."""
        for kind, handle in self.handles:
            try:
                result = handle.result(timeout=120)
                outcome = f"{result.outcome} ({kind_of(result.reason)})" if result.reason else result.outcome
            except TimeoutError:
                outcome = "no_result"
            results = self.row(kind)["results"]
            results[outcome] = results.get(outcome, 0) + 1


def phase(action_time: float, fuzz: dict | None, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        run = Deployment(Path(tmp), action_time)
        try:
            pid = run.serve.proc.pid
            before = rss(pid)
            real = RealTasks(run.client)
            out: dict = {"rss_before_mb": before}
            if fuzz is not None:
                fuzzer = Fuzzer(run, random.Random(seed))
                started = time.perf_counter()
                fuzzer.random_bytes(fuzz["cases"])
                fuzzer.truncation(fuzz["cases"])
                fuzzer.garbled(fuzz["cases"])
                fuzzer.wrong_type(fuzz["cases"])
                fuzzer.oversized(Path(tmp))
                fuzzer.huge_settings()
                fuzzer.cancel_race(max(3, fuzz["cases"] // 20), Path(tmp))
                fuzzer.flood(fuzz["flood"])
                fuzzer.unknown_robots(6)
                fuzzer.wrong_world()
                out["fuzz_seconds"] = round(time.perf_counter() - started, 1)
                out["real_tasks_running_after_fuzz"] = real.running()
                fuzzer.finish()
                out["rows"] = list(fuzzer.rows.values())
                out["cancel_times"] = fuzzer.cancel_times
            out["real"] = real.wait()
            out["listed_refused"] = dict(run.client.list().refused)
            out["rss_peak_mb"] = rss(pid, "VmHWM")
            out["rss_after_mb"] = rss(pid)
            return out
        finally:
            run.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=200, help="cases of each kind that takes a count")
    parser.add_argument("--flood", type=int, default=100, help="submits sent at once")
    parser.add_argument("--action-time", type=float, default=0.5, help="seconds the real tasks' robots take an action")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default=None, help="the rows' file (default docs/results/fuzz-soak-<date>.jsonl)")
    args = parser.parse_args()
    started = machine.machine()
    alone = phase(args.action_time, None, args.seed)
    fuzzed = phase(args.action_time, {"cases": args.cases, "flood": args.flood}, args.seed)
    unharmed = {r: fuzzed["real"][r]["actions"] == alone["real"][r]["actions"]
                and fuzzed["real"][r]["outcome"] == alone["real"][r]["outcome"] for r in REAL}
    date = time.strftime("%Y-%m-%d", time.gmtime())
    command = "python -m bench.fuzz_soak " + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                                                      if k != "out")
    rows = [{**row, "date": date} for row in fuzzed["rows"]]
    rows.append({"kind": "summary", "date": date, "command": command, "cases": args.cases, "flood": args.flood,
                 "real_tasks": {r: {"alone": alone["real"][r], "under_fuzz": fuzzed["real"][r],
                                    "unharmed": unharmed[r]} for r in REAL},
                 "real_tasks_running_after_fuzz": fuzzed["real_tasks_running_after_fuzz"],
                 "fuzz_seconds": fuzzed["fuzz_seconds"], "cancel_times": fuzzed["cancel_times"],
                 "rss_mb": {k: fuzzed[f"rss_{k}_mb"] for k in ("before", "peak", "after")},
                 "rss_alone_mb": {k: alone[f"rss_{k}_mb"] for k in ("before", "peak", "after")},
                 "listed_refused": fuzzed["listed_refused"],
                 "longest_reply_s": max(r["longest_reply_s"] for r in fuzzed["rows"]),
                 "machine": {**started, "load_average_end": machine.machine()["load_average_start"]}})
    out = Path(args.out) if args.out else REPO / "docs" / "results" / f"fuzz-soak-{date}.jsonl"
    out.write_text("".join(json.dumps(row, sort_keys=True) + "\n" for row in rows))
    for row in rows[:-1]:
        print(f"{row['kind']:>14}: {row['cases']:5d} cases, {row['accepted']:4d} accepted {row['results'] or ''}, "
              f"refused {row['refused']}, no reply {row['no_reply']}, longest reply {row['longest_reply_s']:.3f} s")
    summary = rows[-1]
    print(f"real tasks unharmed: {unharmed}; still running when the fuzz ended: "
          f"{summary['real_tasks_running_after_fuzz']}")
    print(f"serve RSS MB before/peak/after: {summary['rss_mb']}; alone: {summary['rss_alone_mb']}")
    print(f"cancel to result, s: {summary['cancel_times']}; longest reply {summary['longest_reply_s']:.3f} s")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
