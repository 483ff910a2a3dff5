"""A cell whose first episodes all end at the step limit without the goal runs no more, in the
run that finds it out and in every run after; other cells run all their episodes."""

from __future__ import annotations

import json

from portal_service.evaluation import store
from portal_service.evaluation.grid import Cell, Grid
from portal_service.evaluation.run import at_limit, execute, plan_run, stopped_at_limit

# FF-Replan on the teaser: one step is never the goal, sixty always are.
CUT = Cell("teaser", 2, "fixed", "ffreplan", max_steps=1)
WHOLE = Cell("teaser", 2, "fixed", "ffreplan", max_steps=60)


def _grid(limit_stop: int | None = 2) -> Grid:
    return Grid("test", (CUT, WHOLE), (), 4, None, 10.0, references=False, limit_stop=limit_stop)


def test_the_rule_needs_every_first_episode_in_and_at_the_limit():
    limit = {"reached_goal": False, "steps": 1}
    goal = {"reached_goal": True, "steps": 1}
    assert at_limit(limit, CUT) and not at_limit(goal, CUT) and not at_limit(limit, WHOLE)
    assert stopped_at_limit(CUT, {0: limit, 1: limit}, 2)
    assert not stopped_at_limit(CUT, {0: limit}, 2)  # episode 1 not in yet
    assert not stopped_at_limit(CUT, {0: limit, 1: goal}, 2)
    assert not stopped_at_limit(CUT, {0: limit, 1: limit}, None)


def test_a_cell_at_the_limit_stops_during_the_run_and_stays_stopped(tmp_path):
    grid = _grid()
    plan = plan_run(grid, tmp_path, 4)
    assert len(plan.todo) == 8 and not plan.stopped
    summary = execute(plan, 2)
    assert not summary.failed
    ran = {(r["cell"], r["episode"]) for r in store.results_file(tmp_path).values()}
    # Episodes 2 and 3 of the cut cell waited for its first two, then were left out.
    assert ran == {(CUT.key, 0), (CUT.key, 1)} | {(WHOLE.key, i) for i in range(4)}
    assert sorted(t.key for t in summary.stopped) == [f"{CUT.key}#2", f"{CUT.key}#3"]
    again = plan_run(grid, tmp_path, 4)
    assert not again.todo and sorted(t.key for t in again.stopped) == [f"{CUT.key}#2", f"{CUT.key}#3"]
    meta = json.loads((tmp_path / "runs.jsonl").read_text().splitlines()[-1])
    assert meta["stopped_at_limit"] == 2 and meta["ran"] == 6
    # Without the rule the same folder has the two episodes to run.
    assert sorted(t.key for t in plan_run(_grid(None), tmp_path, 4).todo) == [f"{CUT.key}#2", f"{CUT.key}#3"]


def test_the_command_line_says_what_it_left_out_in_one_line():
    from portal_service.cli.bench import stopped_text
    from portal_service.evaluation.run import Task

    tasks = [Task("episode", CUT.setting, i, CUT) for i in (2, 3)]
    text = stopped_text(tasks, _grid())
    assert text.startswith("2 episodes of 1 cell not run: each cell's first 2 episodes ended at the step limit")
    assert CUT.key in text and "\n" not in text
