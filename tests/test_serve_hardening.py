"""portal serve hardened (issue 37): requests bounded before any work, a problem loaded off the
request loop, a cancel that ends whatever the task is doing within a second, no slot held by an
absent robot, a restarted robot served again at once, ended tasks freed. Real processes over
real Zenoh on loopback (the cluster of ``test_serve.py``); events are awaited, never slept for."""

from __future__ import annotations

import gc
import signal
import threading
import time
import weakref

import pytest

from portal_service.client import TaskClient, TaskRefused
from portal_service.scenarios.reference import ProblemRef
from portal_service.service import serve as serve_module
from portal_service.service.serve import TaskServer
from portal_service.service.task_runner import TaskRunner, TaskSummary
from portal_service.testing.large_problems import hop_problem
from portal_service.testing.waits import Arrivals, wait_until
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.session import ZenohOptions

from test_serve import Cluster

CANCEL_WITHIN = 1.0  # seconds from a cancel's reply to the task's result, whatever the task is doing


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    yield c
    c.close()


def events(client: TaskClient, robot: str) -> Arrivals:
    """Every event serve publishes for ``robot``'s tasks, decoded, in arrival order."""
    arrivals = Arrivals(lambda sample: m.decode(bytes(sample.payload), m.Event))
    client.session.declare_subscriber(keys.event_key(robot), arrivals)
    return arrivals


def arrivals_of(client: TaskClient, key: str, msg_type) -> Arrivals:
    arrivals = Arrivals(lambda sample: (time.perf_counter(), m.decode(bytes(sample.payload), msg_type)))
    client.session.declare_subscriber(key, arrivals)
    return arrivals


def wait_event(arrivals: Arrivals, kind: str, task: str, timeout: float = 60.0) -> m.Event:
    assert wait_until(lambda: any(e.kind == kind and e.detail.get("task") == task for e in arrivals.items()),
                      timeout), f"no {kind} event of task {task} within {timeout:g} s"
    return next(e for e in arrivals.items() if e.kind == kind and e.detail.get("task") == task)


def cancel_to_result(client: TaskClient, handle) -> tuple[float, str]:
    """Cancel ``handle``'s task; the seconds from the cancel's reply to its result, and the outcome."""
    reply = client.cancel(handle.robot, handle.task)
    assert reply.accepted, reply.reason
    replied = time.perf_counter()
    result = handle.result(timeout=30)
    return time.perf_counter() - replied, result.outcome


def ready_robot(cluster: Cluster, client: TaskClient, robot: str, *argv: str, **kwargs) -> None:
    """Start ``robot`` and wait until serve's side of the mesh has heard its state."""
    states = arrivals_of(client, keys.state_key(robot), m.RobotState)
    cluster.robot(robot, *argv, **kwargs)
    cluster.ready()
    assert wait_until(lambda: states.items(), 30), f"robot {robot} sent no state"


# ---- every input bounded before any work -----------------------------------------------------------

def test_submits_over_a_limit_are_refused_naming_it_and_counted(cluster):
    cluster.serve("--max-iterations", "1000")
    with cluster.client() as client:
        cases = {"particles": dict(settings={"particles": 1_000_000_000}, iterations=10),
                 "iterations": dict(iterations=10 ** 9),
                 "max_steps": dict(iterations=10, max_steps=10 ** 6)}
        for limit, submit in cases.items():
            started = time.perf_counter()
            with pytest.raises(TaskRefused) as refused:
                client.submit("r9", "teaser", **submit)
            assert refused.value.reason.startswith(f"over a limit ({limit}): "), refused.value.reason
            assert time.perf_counter() - started < 5.0  # no solver, no particle was built for it
        with pytest.raises(TaskRefused, match=r"iterations 1001 is over the limit 1000"):
            client.submit("r9", "teaser", iterations=1001)  # serve's own --max-iterations
        listing = client.list()
        assert listing.refused == {"limit": 4, "total": 4} and listing.tasks == {}


def test_a_problem_that_loads_slowly_delays_no_other_request_and_a_cancel_ends_its_load(cluster, tmp_path):
    # Four-parameter hops over 30 cells take longer to ground than the load limit allows.
    cluster.serve("--load-seconds", "6")
    slow = ProblemRef.folder(hop_problem(tmp_path / "hop30", 30))
    with cluster.client() as client:
        seen = events(client, "ra")
        cancelled = client.submit("ra", slow, iterations=10)
        refused = client.submit("rb", slow, iterations=10)
        wait_event(seen, "task_loading", cancelled.task)
        # Both loads are under way: serve's request loop answers at once all the same.
        started = time.perf_counter()
        listing = client.list()
        assert {listing.tasks[t.task][1] for t in (cancelled, refused)} == {"running"}
        with pytest.raises(TaskRefused, match="robot busy"):
            client.submit("ra", "teaser", iterations=10)
        assert time.perf_counter() - started < 2.0
        took, outcome = cancel_to_result(client, cancelled)
        assert outcome == "cancelled" and took < CANCEL_WITHIN, took
        result = refused.result(timeout=30)
        assert result.outcome == "failed" and result.reason.startswith("over a limit (load_seconds): "), result.reason
        assert client.list().refused == {"busy": 1, "limit": 1, "total": 2}  # the load's refusal counted too


# ---- cancel preempts whatever the task is doing ------------------------------------------------------

def test_a_cancel_ends_a_decision_of_a_huge_budget_within_a_second(cluster):
    cluster.serve()
    with cluster.client() as client:
        ready_robot(cluster, client, "r1", "teaser")
        seen = events(client, "r1")
        actions = arrivals_of(client, keys.action_key("r1"), m.Action)
        # POMCP plans in serve's process: five million iterations for its first action.
        handle = client.submit("r1", "teaser", algo="pomcp", iterations=1_000_000, seed=1)
        wait_event(seen, "task_start", handle.task)  # from here on it decides
        took, outcome = cancel_to_result(client, handle)
        assert outcome == "cancelled" and took < CANCEL_WITHIN, took
        assert not [a for _t, a in actions.items() if a.episode == handle.task]
        # The robot and the slot are free: the next task takes the robot at once.
        after = client.submit("r1", "teaser", algo="pomcp", iterations=5, seed=1, max_steps=1)
        assert after.result(timeout=60).outcome in ("goal", "not_reached")


def test_a_cancel_ends_a_wait_for_a_worker_within_a_second(cluster):
    cluster.serve()
    with cluster.client() as client:
        ready_robot(cluster, client, "r1", "teaser")
        seen = events(client, "r1")
        # No worker is alive: the task waits for one before it plans.
        alone = client.submit("r1", "teaser", iterations=10, seed=1)
        wait_event(seen, "waiting_for_worker", alone.task)
        took, outcome = cancel_to_result(client, alone)
        assert outcome == "cancelled" and took < CANCEL_WITHIN, took

        # A worker that stops (SIGSTOP) before the task's first job: the task's planner waits for
        # its answer (or, once the worker's lease ran out, for a worker again).
        jobs = arrivals_of(client, keys.jobs_pattern(), m.PlanJob)
        worker = cluster.worker("w1")
        cluster.ready()
        worker.proc.send_signal(signal.SIGSTOP)
        try:
            waiting = client.submit("r1", "teaser", iterations=10, seed=1)
            assert wait_until(lambda: jobs.items() or any(e.kind == "waiting_for_worker" and
                                                          e.detail.get("task") == waiting.task
                                                          for e in seen.items()), 60), "no job, no wait"
            took, outcome = cancel_to_result(client, waiting)
        finally:
            worker.proc.send_signal(signal.SIGCONT)
        assert outcome == "cancelled" and took < CANCEL_WITHIN, took


# ---- no slot held by an absent robot -------------------------------------------------------------------

def test_a_task_for_an_absent_robot_ends_and_tasks_for_unseen_robots_are_bounded(cluster):
    cluster.serve("--robot-timeout", "2", "--max-unseen-tasks", "2")
    with cluster.client() as client:
        first = client.submit("ghost1", "teaser", algo="pomcp", iterations=5)
        second = client.submit("ghost2", "teaser", algo="pomcp", iterations=5)
        with pytest.raises(TaskRefused, match=r"over a limit \(unseen_robot_tasks\)"):
            client.submit("ghost3", "teaser", algo="pomcp", iterations=5)
        for handle in (first, second):
            result = handle.result(timeout=60)
            assert result.outcome == "failed" and result.reason.startswith(f"robot {handle.robot} did not answer"), \
                result.reason
        # Their slots are free again.
        third = client.submit("ghost3", "teaser", algo="pomcp", iterations=5)
        assert third.result(timeout=60).outcome == "failed"
        listing = client.list()
        assert {listing.tasks[h.task][1] for h in (first, second, third)} == {"done"}
        assert listing.refused == {"limit": 1, "total": 1}


def test_a_robot_that_appears_is_served_at_once(cluster):
    cluster.serve("--robot-timeout", "60")
    with cluster.client() as client:
        seen = events(client, "r1")
        states = arrivals_of(client, keys.state_key("r1"), m.RobotState)
        actions = arrivals_of(client, keys.action_key("r1"), m.Action)
        handle = client.submit("r1", "teaser", algo="pomcp", iterations=5, seed=1, max_steps=2)
        wait_event(seen, "task_start", handle.task)  # loaded and built: it waits for its robot
        cluster.robot("r1", "teaser")
        assert wait_until(lambda: actions.items(), 60), "the robot got no action"
        first_state, first_action = states.items()[0][0], actions.items()[0][0]
        assert first_action - first_state < 1.0
        assert handle.result(timeout=60).outcome in ("goal", "not_reached")


# ---- a restarted robot is served again at once -------------------------------------------------------

def test_a_restarted_robot_is_sent_the_action_it_missed_within_a_second(cluster):
    # Serve's own re-send would come only after 30 s (its --action-timeout).
    cluster.serve("--action-timeout", "30")
    with cluster.client() as client:
        ready_robot(cluster, client, "r1", "teaser", action_time=1.0)
        actions = arrivals_of(client, keys.action_key("r1"), m.Action)
        handle = client.submit("r1", "teaser", algo="pomcp", iterations=20, seed=1, max_steps=6)
        feedback = handle.feedback(timeout=60)
        next(feedback)
        next(feedback)
        assert wait_until(lambda: any(a.seq == 3 for _t, a in actions.items()), 30)
        robot = next(p for p in cluster.parts if p.role == "robot r1")
        robot.proc.send_signal(signal.SIGKILL)  # mid-action: action 3 is never answered
        robot.proc.wait()
        sent = len(actions.items())
        cluster.robot("r1", "teaser", action_time=1.0)
        cluster.ready()
        back = time.perf_counter()
        assert wait_until(lambda: len(actions.items()) > sent, 10), "action 3 was not sent again"
        again_at, again = actions.items()[sent]
        assert again.seq == 3 and again.episode == handle.task
        assert again_at - back < 1.0
        result = handle.result(timeout=60)
        assert result.outcome in ("goal", "not_reached")
        executed = [(e["seq"], e["action"]) for e in cluster.journal_of("r1") if e["episode"] == handle.task]
        assert [s for s, _a in executed] == list(range(1, len(executed) + 1))  # each action once, in order


# ---- finished tasks are freed ---------------------------------------------------------------------------

def test_an_ended_task_is_freed_and_only_a_bounded_summary_kept(cluster, monkeypatch):
    monkeypatch.setattr(serve_module, "MAX_ENDED", 2)
    options = ZenohOptions(connect=(f"tcp/127.0.0.1:{cluster.port}",))
    server = TaskServer(options, cluster.tmp / "inproc.journal")
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop, ready.set), daemon=True)
    thread.start()
    try:
        assert ready.wait(60)
        with cluster.client() as client:
            ready_robot(cluster, client, "r1", "teaser")
            tasks, runners = [], []
            for seed in range(3):
                handle = client.submit("r1", "teaser", algo="pomcp", iterations=5, seed=seed, max_steps=1)
                runner = server.tasks[handle.task]
                assert isinstance(runner, TaskRunner)
                runners.append(weakref.ref(runner))
                del runner
                assert handle.result(timeout=60).outcome in ("goal", "not_reached", "failed")
                tasks.append(handle.task)
                assert wait_until(lambda: isinstance(server.tasks.get(handle.task), TaskSummary), 10)
            # Once each task's thread has returned, nothing holds its runner: its problem, solver and
            # publishers go with it.
            assert wait_until(lambda: gc.collect() >= 0 and [r() for r in runners] == [None, None, None], 10)
            assert list(server.tasks) == tasks[1:]  # the oldest summary forgotten
            assert server.tasks[tasks[-1]].robot == "r1" and server.tasks[tasks[-1]].status == "done"
            assert client.cancel("r1", tasks[0]).reason.startswith("task")  # its outcome is still known
    finally:
        stop.set()
        thread.join(30)
