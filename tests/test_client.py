"""The task client's handle, on an inbox filled by hand: the order in which feedback and result
reach it is not the order serve sent them (two subscribers, each with its callback thread)."""

from __future__ import annotations

import queue
import time

import pytest

from portal_service import client as task_client
from portal_service.client import TaskHandle
from portal_service.transport import task_messages as tm


def _feedback(seq: int, task: str = "t1") -> tuple[str, bytes]:
    return ("feedback", tm.TaskFeedback(task=task, seq=seq, action="(move a b)", failed=False, facts=(), stats={},
                                        belief={}, stamp=1.0).encode())


def _result(steps: int) -> tuple[str, bytes]:
    return ("result", tm.TaskResult(task="t1", outcome="goal", reason="", steps=steps, cost=float(steps),
                                    seconds=1.0, stamp=1.0).encode())


def _handle(*messages) -> TaskHandle:
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    for m in messages:
        inbox.put(m)
    return TaskHandle(None, "r1", "t1", [], inbox)


def test_feedback_that_arrives_after_the_result_is_still_given():
    handle = _handle(_feedback(1), _feedback(2), _result(4), _feedback(3, task="other"), _feedback(3), _feedback(4))
    assert [f.seq for f in handle.feedback(timeout=5)] == [1, 2, 3, 4]
    assert handle.result().steps == 4


def test_feedback_that_never_comes_stops_the_wait_after_the_grace(monkeypatch):
    monkeypatch.setattr(task_client, "LATE_FEEDBACK_SECONDS", 0.2)
    handle = _handle(_feedback(1), _result(3), _feedback(2))  # step 3's feedback is lost
    started = time.perf_counter()
    assert [f.seq for f in handle.feedback(timeout=5)] == [1, 2]
    assert handle.result().outcome == "goal"
    assert 0.2 <= time.perf_counter() - started < 5


def test_a_result_with_all_its_feedback_does_not_wait(monkeypatch):
    monkeypatch.setattr(task_client, "LATE_FEEDBACK_SECONDS", 30.0)
    handle = _handle(_feedback(1), _feedback(2), _result(2))
    started = time.perf_counter()
    assert [f.seq for f in handle.feedback(timeout=5)] == [1, 2]
    assert time.perf_counter() - started < 10
    with pytest.raises(StopIteration):
        next(iter(handle.feedback(timeout=0.1)))
