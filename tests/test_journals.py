"""Journals survive a tear: serve's task journal and the robot's journal of executed actions,
torn at every byte offset and restarted twice (read, append, read again), read every complete
line each time and lose nothing; a damaged line in the middle is skipped, counted, and the lines
after it are read (issue 37, finding 6)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from portal_service.model.simulator import Simulator
from portal_service import journal_lines
from portal_service.service.journal import TaskJournal, read_tasks
from portal_service.transport import messages as m
from portal_service.transport.session import ZenohOptions
from robot_sim.robot import Robot

TASK_ENTRIES = [
    {"kind": "task", "task": "t1", "submit": {"robot": "r1", "problem": "teaser"}},
    {"kind": "action", "task": "t1", "seq": 1, "action": "(move start hall)"},
    {"kind": "observation", "task": "t1", "seq": 1, "failed": False, "facts": []},
    {"kind": "action", "task": "t1", "seq": 2, "action": "(move hall kitchen)"},
    {"kind": "end", "task": "t1", "outcome": "cancelled", "steps": 2},
    {"kind": "task", "task": "t2", "submit": {"robot": "r2", "problem": "teaser"}},
    {"kind": "action", "task": "t2", "seq": 1, "action": "(move start hall)"},
]
# What each restart appends: t2's observation and its end (the "end" a restart used to lose).
RESTART_ENTRIES = [
    {"kind": "observation", "task": "t2", "seq": 1, "failed": False, "facts": []},
    {"kind": "end", "task": "t2", "outcome": "goal", "steps": 1},
]


def written(path: Path, entries: list[dict]) -> bytes:
    journal = TaskJournal(path)
    for entry in entries:
        journal.write(entry)
    journal.close()
    return path.read_bytes()


def test_serve_journal_torn_at_every_byte_offset_reads_every_complete_line_across_two_restarts(tmp_path):
    whole = written(tmp_path / "whole.journal", TASK_ENTRIES)
    path = tmp_path / "serve.journal"
    checked = 0
    for offset in range(len(whole) + 1):
        torn = whole[:offset]
        complete = torn.count(b"\n")
        path.write_bytes(torn)
        kept = list(TASK_ENTRIES[:complete])
        for restart in range(3):
            lines = journal_lines.read_lines(path)
            assert lines.entries == kept, (offset, restart)
            assert lines.skipped == 0 and lines.torn == (restart == 0 and not torn.endswith(b"\n") and bool(torn))
            tasks, skipped = read_tasks(path)
            expected, expected_skipped = read_tasks(_intact(tmp_path / "intact.journal", kept))
            assert _shape(tasks) == _shape(expected) and skipped == expected_skipped + int(lines.torn), offset
            if restart < 2:  # a restarted serve opens the journal and appends
                journal = TaskJournal(path)
                journal.write(RESTART_ENTRIES[restart])
                journal.close()
                kept.append(RESTART_ENTRIES[restart])
            checked += 1
        ended = tasks.get("t2")
        # t2's end, written after the restarts, is read whenever t2's own entry survived the tear
        assert (ended is not None and ended.ended and ended.outcome == "goal") == (complete >= 6), offset
    assert checked == 3 * (len(whole) + 1)


def _intact(path: Path, entries: list[dict]) -> Path:
    path.write_bytes(b"".join(journal_lines.encode(e) for e in entries))
    return path


def _shape(tasks) -> dict:
    return {t: (j.submit, j.actions, sorted(j.observations), j.ended, j.outcome, j.cancelled) for t, j in tasks.items()}


def test_a_damaged_line_in_the_middle_is_skipped_and_counted_and_the_rest_read(tmp_path):
    path = tmp_path / "serve.journal"
    whole = written(path, TASK_ENTRIES)
    lines = whole.split(b"\n")
    lines[3] = lines[3][:10] + b"\xff garbage"  # the second action's line, damaged in place
    path.write_bytes(b"\n".join(lines))
    read = journal_lines.read_lines(path)
    assert read.skipped == 1 and not read.torn
    assert read.entries == TASK_ENTRIES[:3] + TASK_ENTRIES[4:]
    tasks, skipped = read_tasks(path)
    assert skipped == 1
    assert tasks["t1"].ended and tasks["t1"].outcome == "cancelled"  # read past the damage
    assert tasks["t2"].actions == [(1, "(move start hall)")]


def test_an_entry_whose_task_was_lost_is_skipped_and_counted(tmp_path):
    path = _intact(tmp_path / "serve.journal", TASK_ENTRIES[1:])  # t1's own entry is gone
    tasks, skipped = read_tasks(path)
    assert list(tasks) == ["t2"] and skipped == 4


def test_a_failed_write_is_cut_back_so_the_next_entry_starts_a_line(tmp_path):
    path = tmp_path / "serve.journal"
    writer = journal_lines.JournalWriter(path)
    writer.write(TASK_ENTRIES[0])

    class Full:  # a disk that takes part of a write and then fails, as when it fills up
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def write(self, data):
            self.inner.write(data[:7])
            self.inner.flush()
            raise OSError(28, "No space left on device")

    writer._file = Full(writer._file)
    with pytest.raises(OSError):
        writer.write(TASK_ENTRIES[1])
    writer._file = writer._file.inner
    writer.write(TASK_ENTRIES[2])
    writer.close()
    assert journal_lines.read_lines(path).entries == [TASK_ENTRIES[0], TASK_ENTRIES[2]]


# ---- the robot's journal ------------------------------------------------------------------

ROBOT_ACTIONS = ["(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)",
                 "(move ktable kitchen)"]
ROBOT_RESTARTS = ["(move kitchen hall)", "(move hall start)"]


def _action(seq: int, name: str) -> m.Action:
    return m.Action(seq=seq, episode="task1", action=name, stamp=1000.0 + seq)


def _state_after(problem, names: list[str]) -> int:
    sim = Simulator(problem)
    state = problem.initial_state(1)
    for name in names:
        state = sim.step(state, problem.task.action_index[name]).state
    return state


def test_robot_journal_torn_at_every_byte_offset_replays_every_complete_line_across_two_restarts(
        tmp_path, load_scenario):
    problem = load_scenario("teaser")
    whole_path = tmp_path / "whole.journal"
    writer = Robot(problem, 1, "r1", ZenohOptions(), journal=whole_path)
    for seq, name in enumerate(ROBOT_ACTIONS, 1):
        writer.execute(_action(seq, name))
    whole = whole_path.read_bytes()
    path = tmp_path / "robot.journal"
    checked = 0
    for offset in range(len(whole) + 1):
        torn = whole[:offset]
        path.write_bytes(torn)
        executed = ROBOT_ACTIONS[:torn.count(b"\n")]
        for restart in range(3):
            robot = Robot(problem, 1, "r1", ZenohOptions(), journal=path)
            assert robot.replayed == len(executed), (offset, restart)
            assert robot.executed == executed and robot.state == _state_after(problem, executed), (offset, restart)
            if restart < 2:  # the restarted robot executes the next action and journals it
                robot.execute(_action(len(executed) + 1, ROBOT_RESTARTS[restart]))
                executed = executed + [ROBOT_RESTARTS[restart]]
            checked += 1
    assert checked == 3 * (len(whole) + 1)


def test_robot_journal_reads_past_a_damaged_line(tmp_path, load_scenario):
    problem = load_scenario("teaser")
    path = tmp_path / "robot.journal"
    lines = [json.dumps({"episode": "task1", "seq": i, "action": a, "stamp": 1.0}) for i, a in enumerate(ROBOT_ACTIONS, 1)]
    lines[1] = '{"episode": "task1", "seq": 2, "act'  # damaged in place, its newline kept
    lines.insert(3, '{"episode": "task1"}')  # a JSON object that is not an executed action
    path.write_text("\n".join(lines) + "\n")
    robot = Robot(problem, 1, "r1", ZenohOptions(), journal=path)
    survivors = [a for i, a in enumerate(ROBOT_ACTIONS) if i != 1]
    assert robot.replayed == len(survivors) and robot.executed == survivors
