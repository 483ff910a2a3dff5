"""One worker pool for every task: problem sources, task definitions by query, a worker's LRU of
translated tasks, the recorder's filter by robot, and fair sharing of real worker processes
between two tasks. Real Zenoh on 127.0.0.1, real Fast Downward, real worker processes."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from child_process import Child, wait_until

from portal_service.errors import ProblemError
from portal_service import scenarios
from portal_service.planning.fast_downward import planner_available
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.processes import free_port
from portal_service.service.task_definitions import TaskDefinitions, fetch_definition, source_of
from portal_service.service.worker_pool import MAX_ATTEMPTS, WorkerPool
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.mcap_reader import iter_messages
from portal_service.transport.recorder import Recorder
from portal_service.transport.session import ZenohOptions, close_session, hub_options, open_session
from workers.worker import Worker


def load_source(source):
    return ProblemRef.from_wire(source).load()


def source_hash(source):
    return ProblemRef.from_wire(source).content_hash()

needs_planner = pytest.mark.skipif(not planner_available(), reason="Fast Downward is not installed")


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture
def hub():
    port = free_port()
    session = open_session(hub_options(port))
    yield port, session
    close_session(session)


@pytest.fixture
def peers(hub):
    opened = []

    def connect():
        session = open_session(ZenohOptions(connect=(loopback(hub[0]),)))
        opened.append(session)
        return session

    yield connect
    for session in opened:
        close_session(session)


def answered_from(session, task: str) -> None:
    """Until ``session`` knows a queryable for ``task``'s definition: Zenoh does not promise that a
    fresh peer knows the hub's declarations the moment it connects, and a query sent before it
    does gets no reply."""
    querier = session.declare_querier(keys.definition_key(task))
    try:
        assert wait_until(lambda: querier.matching_status.matching, 10), "no queryable for the definition"
    finally:
        querier.undeclare()


def in_process_worker(port: int, worker_id: str, **kwargs):
    """A Worker serving on its own session in a thread; returns (worker, stop)."""
    worker = Worker(worker_id, ZenohOptions(connect=(loopback(port),)), **kwargs)
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=worker.serve, args=(stop,), kwargs={"ready": ready.set}, daemon=True)
    thread.start()
    assert ready.wait(30)
    return worker, stop, thread


# ---------------------------------------------------------------- sources


def test_a_builtin_source_is_the_problem_the_cli_loads():
    source = source_of(ProblemRef.builtin("office", 2, "low", 3))
    problem = load_source(source)
    assert problem.problem_id == scenarios.load("office", 2, "low", 3).problem_id == source_hash(source)
    assert source_hash(source_of(ProblemRef.builtin("office", 2, "low", 4))) != problem.problem_id


def test_init_overrides_change_the_start_and_the_hash():
    plain = load_source(source_of(ProblemRef.builtin("office", 2, "low", 3)))
    moved = load_source(source_of(ProblemRef.builtin("office", 2, "low", 3, init=("robot-at h1", "not robot-at h0"))))
    start = set(moved.task.atoms_of(moved.task.known_init))
    assert "(robot-at h1)" in start and "(robot-at h0)" not in start
    assert "(robot-at h0)" in set(plain.task.atoms_of(plain.task.known_init))
    assert moved.problem_id != plain.problem_id
    assert moved.problem_id == source_hash(source_of(ProblemRef.builtin("office", 2, "low", 3, init=("robot-at h1", "not robot-at h0"))))
    with pytest.raises(ProblemError, match="is not in :init"):
        load_source(source_of(ProblemRef.builtin("office", 2, "low", 3, init=("not robot-at h7",))))


def test_an_inline_source_is_the_folder_it_was_read_from(tmp_path):
    folder = scenarios.write_folder(scenarios.builtin_files("office", 2, "low", 5), tmp_path / "office")
    source = source_of(ProblemRef.folder(folder))
    assert source.kind == "inline" and source.domain and source.problem and source.uncertainty
    back = m.decode(source.encode(), m.ProblemSource)
    assert load_source(back).problem_id == scenarios.load(str(folder)).problem_id


# ------------------------------------------------------- definitions by query


def test_definitions_are_answered_by_their_owner_only(hub, peers):
    _port, session = hub
    definitions = TaskDefinitions(session)
    try:
        source = source_of(ProblemRef.builtin("office", 2, "low", 3))
        task = source_hash(source)
        definitions.register(task, source)
        other = peers()
        answered_from(other, task)
        drops = m.DropCounter("test")
        assert fetch_definition(other, task, drops, timeout=3.0) == source
        assert fetch_definition(other, "0" * 16, drops, timeout=1.0) is None
        definitions.unregister(task)
        assert fetch_definition(other, task, drops, timeout=1.0) is None
        assert definitions.answered == 1 and drops.total() == 0
    finally:
        definitions.close()


@pytest.mark.parametrize("reply", [b"\xc1 not msgpack", b"\x81\xa1v\x7f",
                                   m.ProblemSource("inline", "big", 0, "low", 0, "x" * m.MAX_SOURCE_TEXT,
                                                   "x" * m.MAX_SOURCE_TEXT, "x" * m.MAX_SOURCE_TEXT, ()).encode()
                                   + b"x" * (m.LARGE_MAX_PAYLOAD // 4),
                                   None], ids=["not msgpack", "wrong version", "oversized", "error reply"])
def test_a_bad_definition_is_dropped_and_counted(hub, peers, reply):
    _port, session = hub
    task = "0123456789abcdef"

    def answer(query):
        if reply is None:
            query.reply_err(b"no such task")
        else:
            query.reply(str(query.key_expr), reply)

    queryable = session.declare_queryable(keys.definition_key(task), answer)
    try:
        other = peers()
        answered_from(other, task)
        drops = m.DropCounter("test")
        assert fetch_definition(other, task, drops, timeout=3.0) is None
        assert drops.total() == 1
    finally:
        queryable.undeclare()


@needs_planner
def test_a_worker_fetches_each_task_once_and_forgets_the_least_recently_used(hub):
    port, session = hub
    definitions = TaskDefinitions(session)
    worker, stop, thread = in_process_worker(port, "lru", max_tasks=2)
    pool = WorkerPool(session)
    try:
        problems = [load_source(source_of(ProblemRef.builtin("office", 2, "low", seed))) for seed in (1, 2, 3)]
        for problem, seed in zip(problems, (1, 2, 3)):
            definitions.register(problem.problem_id, source_of(ProblemRef.builtin("office", 2, "low", seed)))
        planners = [pool.planner_for(f"t{i}", p, robot=f"r{i}") for i, p in enumerate(problems)]
        assert pool.roster.wait_for(lambda alive: "lru" in alive, timeout=10)

        def plan(i: int, world: int):
            result = planners[i].plan(problems[i].initial_state(world))
            assert result.status.value == "plan" and result.path == "worker"

        for i in range(3):
            plan(i, 0)
        assert worker.stats == {"fetched": 3, "fetch_failed": 0, "evicted": 1}
        assert list(worker.tasks) == [problems[1].problem_id, problems[2].problem_id]
        plan(2, 1)  # kept: no fetch
        assert worker.stats["fetched"] == 3
        plan(0, 1)  # evicted before: fetched again, and the least recently used (task 1) goes
        assert worker.stats["fetched"] == 4 and list(worker.tasks) == [problems[2].problem_id,
                                                                         problems[0].problem_id]
        assert definitions.answered == 4
    finally:
        for planner in pool._planners.copy().values():
            planner.close()
        pool.close()
        stop.set()
        thread.join(10)
        definitions.close()


@needs_planner
def test_a_task_nobody_defines_is_planned_in_process(hub):
    port, session = hub
    worker, stop, thread = in_process_worker(port, "nodef", definition_timeout=0.5)
    pool = WorkerPool(session)
    try:
        problem = scenarios.load("office", 2, "low", 1)  # no TaskDefinitions answers for it
        planner = pool.planner_for("orphan", problem, robot="r1")
        events = []
        planner.on_event = lambda kind, detail: events.append(kind)
        assert pool.roster.wait_for(lambda alive: "nodef" in alive, timeout=10)
        result = planner.plan(problem.initial_state(0))
        assert result.status.value == "plan" and result.path != "worker"
        assert planner.stats["invalid_plans"] == MAX_ATTEMPTS and planner.stats["local_plans"] == 1
        assert "planning_in_process" in events
        assert worker.stats["fetch_failed"] == MAX_ATTEMPTS and worker.served == 0
        planner.close()
    finally:
        pool.close()
        stop.set()
        thread.join(10)


# ------------------------------------------------------------ recorder filter


def test_the_recorder_keeps_only_its_own_robots_jobs(hub, peers, tmp_path):
    _port, session = hub
    recorder = Recorder("r1", session, path=tmp_path / "r1.mcap", flush_interval=0.2).start()
    sender = peers()
    pub = sender.declare_publisher(keys.job_key("w1"))
    res = sender.declare_publisher(keys.result_key("w1"))
    # nor that it knows the recorder's subscribers then: a put sent before would reach no one
    assert wait_until(lambda: pub.matching_status.matching and res.matching_status.matching, 10)
    task = "0123456789abcdef"
    try:
        for i, robot in enumerate(["r1", "r2", "r1", "r2", "r2"]):
            pub.put(m.PlanJob(f"j{i}", "e", ["a b"], "optimal", 1.0, task, robot, 1.0).encode())
            res.put(m.PlanResult(f"j{i}", "w1", "unsolvable", [], 0, 0.1, False, task, robot, 1.0).encode())
        pub.put(b"\x81\xa1v\x7f")  # undecodable: names no robot, recorded raw
        wait_until(lambda: recorder.stats().other_robots >= 6, 10)
    finally:
        stats = recorder.stop()
    assert stats.other_robots == 6
    assert stats.per_key == {keys.job_key("w1"): 3, keys.result_key("w1"): 2}
    jobs = [r.message for r in iter_messages(recorder.path) if isinstance(r.message, m.PlanJob)]
    assert [j.job_id for j in jobs] == ["j0", "j2"] and {j.robot for j in jobs} == {"r1"}


# ------------------------------------------------------------ fair sharing


def _states(problem, seed: int) -> list[int]:
    """The initial states of the problem's worlds, shuffled: distinct jobs no cache holds."""
    states = [s for _w, _p, s in problem.iter_worlds()]
    np.random.default_rng(seed).shuffle(states)
    return states


def _worker_process(port: int, worker_id: str) -> Child:
    child = Child(["-m", "portal_service.cli", "worker", "--id", worker_id, "--connect", loopback(port)])
    child.expect(f"READY worker {worker_id}", timeout=60)
    return child


@needs_planner
def test_two_tasks_share_two_worker_processes_fairly(hub):
    """Task A floods the pool with jobs; task B, submitting one job at a time meanwhile, gets the
    next free slot each time (FIFO would make it wait for all of A's). Then both flood at once
    and the sends alternate between them."""
    port, session = hub
    definitions = TaskDefinitions(session)
    children = [_worker_process(port, "fa"), _worker_process(port, "fb")]
    pool = WorkerPool(session, jobs_per_worker=2)
    try:
        a_problem, b_problem = (scenarios.load("office", 4, "high", seed) for seed in (0, 1))
        assert a_problem.problem_id != b_problem.problem_id
        for problem, seed in ((a_problem, 0), (b_problem, 1)):
            definitions.register(problem.problem_id, source_of(ProblemRef.builtin("office", 4, "high", seed)))
        assert pool.roster.wait_for(lambda alive: {"fa", "fb"} <= alive, timeout=10)
        a = pool.planner_for("A", a_problem, robot="ra")
        b = pool.planner_for("B", b_problem, robot="rb")
        a_all, b_all = _states(a_problem, 1), _states(b_problem, 2)
        # each worker translates both tasks before the measured part
        for planner, states in ((a, a_all[:4]), (b, b_all[:4])):
            for s in states:
                planner.submit(s)
        for planner in (a, b):
            while planner.in_flight():
                planner.collect(timeout=0.1)

        a_states, more_a = a_all[4:44], a_all[44:64]
        b_states, more_b = b_all[4:10], b_all[10:30]
        mark = len(pool.dispatched)
        for s in a_states:
            a.submit(s)  # far more than the 4 slots
        # the pool's thread fills the 4 slots with A's jobs on its own time: let it, or those
        # first sends would count as A overtaking B's first job
        assert wait_until(lambda: len(pool.dispatched) - mark >= 4, 30)
        a_done = []
        stop = threading.Event()

        def drain_a():
            while not stop.is_set() and len(a_done) < len(a_states):
                a_done.extend(a.collect(timeout=0.05))

        thread = threading.Thread(target=drain_a, daemon=True)
        thread.start()
        b_waits, overtaken, measured = [], [], []
        slots = 4
        for s in b_states:
            before = len(pool.dispatched)
            # More of A's jobs unfinished than the slots hold: some wait, and FIFO would put B
            # behind them. Once A runs dry (a loaded machine runs B slower), B asks an idle pool.
            a_queued = len(a_states) - len(a_done) > slots
            t0 = time.perf_counter()
            assert b.plan(s).status.value == "plan"
            b_waits.append(time.perf_counter() - t0)
            sends = [d for d in list(pool.dispatched)[before:] if d[0] >= t0]
            first_b = next(i for i, d in enumerate(sends) if d[1] == "B")
            overtaken.append(first_b)  # A's jobs sent after B asked and before B's
            if a_queued:
                measured.append(first_b)
        thread.join(120)
        stop.set()
        assert len(a_done) == len(a_states)
        print(f"\nB waits (s): {[round(w, 2) for w in b_waits]}; A jobs sent ahead of each B job: {overtaken}; "
              f"of B's jobs asked while A had jobs waiting: {measured}")
        assert len(measured) >= 2, "A should still have had jobs waiting: the test would show nothing"
        # B's job takes the next free slot: at most the slots freed while B was asking go to A
        assert max(overtaken) <= 2, overtaken

        # both flood at once: sends alternate between the tasks while both have jobs waiting
        before = len(pool.dispatched)
        for sa, sb in zip(more_a, more_b):
            a.submit(sa)
            b.submit(sb)
        done = {"A": 0, "B": 0}
        while done["A"] < len(more_a) or done["B"] < len(more_b):
            done["A"] += len(a.collect(timeout=0.02))
            done["B"] += len(b.collect(timeout=0.02))
        records = list(pool.dispatched)[before:]
        print(f"sends while both flooded: {''.join(d[1] for d in records[:30])}; figures {pool.figures()}")
        # The rule, send by send: the slot went to a waiting task with no more jobs on the workers
        # than any other waiting task. (Counts of sends need not alternate: a task whose jobs
        # finish sooner frees its slots sooner and rightly gets more of them.)
        both = [d for d in records if len(d[4]) == 2]
        assert len(both) >= 10, records  # both had jobs waiting for most of the sends
        for _t, task, _job, _worker, shares in both:
            held = dict(shares)
            assert held[task] <= min(held.values()), (task, shares)
        a.close()
        b.close()
    finally:
        pool.close()
        for child in children:
            child.kill()
        definitions.close()


@needs_planner
def test_a_worker_given_no_problem_serves_a_coordinators_episode(hub, tmp_path):
    """portal worker without a problem, portal robot and portal coordinator: the worker fetches
    the task from the coordinator's definitions queryable and answers every job."""
    port, _session = hub
    problem = ["--scenario", "office", "--locations", "2", "--seed", "3"]
    connect = ["--connect", loopback(port)]
    worker = Child(["-m", "portal_service.cli", "worker", "--id", "bare", *connect])
    robot = Child(["-m", "portal_service.cli", "robot", "--robot", "rbare", *problem, *connect])
    try:
        worker.expect("READY worker bare", timeout=60)
        robot.expect("READY robot", timeout=60)
        summary = tmp_path / "c.json"
        coordinator = Child(["-m", "portal_service.cli", "coordinator", "--robot", "rbare", *problem,
                             "--iterations", "10", "--json", str(summary), *connect])
        assert coordinator.proc.wait(timeout=300) == 0, coordinator.stderr[-20:]
        result = json.loads(summary.read_text())
        assert result["reached_goal"]
        pool = result["pool"]
        assert pool["jobs"] > 0 and pool["results"] == pool["jobs"] and pool["local_plans"] == 0
        assert result["jobs_per_worker"] == {"bare": pool["jobs"]}
    finally:
        worker.stop()
        robot.stop()
    assert f'"{keys.result_key("bare")}": {pool["jobs"]}' in " ".join(worker.stdout)
