"""A Python client of ``portal serve``: submit a task for a robot and follow it.

    from portal_service.client import TaskClient

    with TaskClient(connect="tcp/127.0.0.1:7450") as client:
        task = client.submit("robot1", "teaser", iterations=10)
        for step in task.feedback():
            print(step.seq, step.action, step.facts, step.belief)
        print(task.result().outcome)

:meth:`TaskClient.submit` raises :class:`TaskRefused` (with the reason) if serve refuses.
Each submit carries a request id made once for it (a UUID), the same on every retry of its
query, so a retry whose first reply was lost gets the same task, never a second one.
"""

from __future__ import annotations

import json
import queue
import time
import uuid
from pathlib import Path

import zenoh

from portal_service.scenarios import BUILTINS
from portal_service.scenarios.reference import ProblemRef, literal
from portal_service.transport import messages as m
from portal_service.transport import task_keys
from portal_service.transport import task_messages as tm
from portal_service.transport.session import ZenohOptions, close_session, open_session


# How long the result waits for the feedback of its last steps (see TaskHandle._late_feedback).
LATE_FEEDBACK_SECONDS = 2.0


class TaskRefused(Exception):
    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class TaskHandle:
    """One accepted task: its feedback as it comes, then its result."""

    def __init__(self, client: "TaskClient", robot: str, task: str, subs, inbox: queue.SimpleQueue):
        self.client, self.robot, self.task = client, robot, task
        self._subs, self._inbox = subs, inbox
        self._result: tm.TaskResult | None = None
        self._last_seq = 0  # the highest step whose feedback was yielded

    def _next(self, timeout: float | None):
        deadline = None if timeout is None else time.perf_counter() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.perf_counter())
            try:
                kind, payload = self._inbox.get(timeout=left)
            except queue.Empty:
                raise TimeoutError(f"nothing from task {self.task} within {timeout:g} s") from None
            try:
                msg = tm.decode_task(payload, tm.TaskFeedback if kind == "feedback" else tm.TaskResult)
            except tm.TaskMessageError:
                continue
            if msg.task == self.task:
                return msg

    def feedback(self, timeout: float | None = None):
        """Every step's TaskFeedback until the task ends (then :meth:`result` returns at once)."""
        while self._result is None:
            msg = self._next(timeout)
            if isinstance(msg, tm.TaskResult):
                self._result = msg
                yield from self._late_feedback()
                self.close()
                return
            self._last_seq = max(self._last_seq, msg.seq)
            yield msg

    def _late_feedback(self):
        """Feedback and result come through two subscribers, and Zenoh runs each subscriber's
        callback on a thread of its own, so the last steps' feedback can reach the inbox after
        the result. Wait for the steps the result counts, at most LATE_FEEDBACK_SECONDS: feedback
        of steps made before this client subscribed (after a restart of serve) never comes."""
        deadline = time.perf_counter() + LATE_FEEDBACK_SECONDS
        while self._last_seq < self._result.steps:
            left = deadline - time.perf_counter()
            if left <= 0:
                return
            try:
                msg = self._next(left)
            except TimeoutError:
                return
            if isinstance(msg, tm.TaskFeedback) and msg.seq > self._last_seq:
                self._last_seq = msg.seq
                yield msg

    def result(self, timeout: float | None = None) -> tm.TaskResult:
        for _ in self.feedback(timeout):
            pass
        return self._result

    def cancel(self) -> tm.TaskReply:
        return self.client.cancel(self.robot, self.task)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._subs = []


class TaskClient:
    def __init__(self, options: ZenohOptions | None = None, connect: str | None = None, timeout: float = 30.0):
        self.options = options or ZenohOptions(connect=(connect,) if connect else ())
        self.timeout = timeout
        self.session = open_session(self.options)

    def __enter__(self) -> "TaskClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        close_session(self.session)

    def query(self, key: str, payload: bytes, expected: type[tm.TaskMessage]):
        """One query and its one reply (TimeoutError if serve does not answer). A retry sends the
        same payload: a submit's request id makes serve answer it as it answered the first."""
        deadline = time.perf_counter() + self.timeout
        while True:  # a query sent before the mesh knows serve's queryable gets no reply: ask again
            # No consolidation: the default holds every reply until all peers have answered the
            # query, which in a mesh of several peers is the query's whole timeout.
            for reply in self.session.get(key, payload=payload, timeout=min(5.0, self.timeout),
                                          consolidation=zenoh.ConsolidationMode.NONE):
                if reply.ok is not None:
                    return tm.decode_task(bytes(reply.ok.payload), expected)
            if time.perf_counter() > deadline:
                raise TimeoutError(f"no answer on {key} within {self.timeout:g} s (is portal serve running?)")
            time.sleep(0.05)

    def submit_message(self, msg: tm.TaskSubmit) -> TaskHandle:
        inbox: queue.SimpleQueue = queue.SimpleQueue()
        subs = [self.session.declare_subscriber(task_keys.feedback_key(msg.robot),
                                                lambda s: inbox.put(("feedback", bytes(s.payload)))),
                self.session.declare_subscriber(task_keys.result_key(msg.robot),
                                                lambda s: inbox.put(("result", bytes(s.payload))))]
        reply = self.query(task_keys.SUBMIT, msg.encode(), tm.TaskReply)
        if not reply.accepted:
            for sub in subs:
                sub.undeclare()
            raise TaskRefused(reply.reason)
        return TaskHandle(self, msg.robot, reply.task, subs, inbox)

    def submit(self, robot: str, problem: "str | ProblemRef", *, locations: int = 0, variance: str = "",
               problem_seed: int = 0, init: tuple[str, ...] = (), algo: str = "portal", settings: dict | None = None,
               iterations: int = 0, seconds: float = 0.0, seed: int = 0, max_steps: int = 300,
               preempt: bool = False, request: str | None = None) -> TaskHandle:
        """``problem``: a built-in scenario's name (with its generator options), a folder (its
        three files go inline), or a :class:`ProblemRef`. ``request``: the submit's request id
        (default: a new UUID); give the same one to submit the same again."""
        if isinstance(problem, ProblemRef):
            source = m.ProblemSource(**problem.with_init(tuple(init) or problem.init).wire())
        elif problem in BUILTINS or Path(problem).is_dir():
            source = m.ProblemSource(**ProblemRef.named(problem, locations or 4, variance or "low", problem_seed,
                                                        tuple(init)).wire())
        else:  # neither: serve says why it is no problem (and counts the refusal)
            source = m.ProblemSource(kind="builtin", name=problem, locations=locations or 4,
                                     variance=variance or "low", seed=problem_seed, domain="", problem="",
                                     uncertainty="", init=tuple(literal(f) for f in init))
        if not iterations and not seconds:
            seconds = 1.0  # serve disregards a budget for a solver that takes none
        msg = tm.TaskSubmit(robot=robot, problem=source, algo=algo,
                            settings=json.dumps(settings or {}), iterations=iterations, seconds=float(seconds),
                            seed=seed, max_steps=max_steps, preempt=preempt,
                            request=uuid.uuid4().hex if request is None else request, stamp=time.time())
        return self.submit_message(msg)

    def cancel(self, robot: str, task: str) -> tm.TaskReply:
        return self.query(task_keys.CANCEL, tm.TaskCancel(robot=robot, task=task, stamp=time.time()).encode(),
                          tm.TaskReply)

    def list(self) -> tm.TaskList:
        return self.query(task_keys.LIST, b"", tm.TaskList)
