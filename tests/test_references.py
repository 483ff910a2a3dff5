"""The grid's references with real Fast Downward: the exact optimum where the search finishes, its
[lower, upper] interval where a limit stops it, and old rows superseded on a rerun."""

from __future__ import annotations

import json

import pytest

from bench import results_doc
from portal_service.evaluation import grid as grids
from portal_service.evaluation import report, store
from portal_service.evaluation.episodes import compute_references
from portal_service.evaluation.run import execute, plan_run, references_outdated

OFFICE = grids.Setting("office", 2, "low")  # 8 worlds: solved in about a second


def _references(setting=OFFICE, seed=0, clairvoyant_max_worlds=64, **limits) -> dict:
    limits.setdefault("exact_time_limit", 20.0)
    return compute_references(setting, seed, clairvoyant_max_worlds, grids.EXACT_MAX_LOCATIONS, **limits)


@pytest.fixture(scope="module")
def solved() -> dict:
    return _references()


def test_a_solved_search_has_its_optimum_at_both_ends(solved):
    assert solved["exact_status"] == "solved" and solved["exact_stopped_by"] is None
    assert solved["exact_lower"] == solved["exact_upper"] == solved["exact_value"]
    assert solved["exact_clairvoyant"] <= solved["exact_value"]
    assert solved["exact_policy_cost"] >= solved["world_optimal"]  # no policy beats a robot told the world
    assert solved["upper_policy_cost"] is None and solved["upper_policy_steps"] is None
    # Where both exist, the N^3 optimal searches and the exact search's distances give one sum.
    assert solved["exact_clairvoyant"] == pytest.approx(solved["clairvoyant"], abs=1e-9)


@pytest.mark.parametrize("limit, which", [({"exact_max_nodes": 0}, "nodes"), ({"exact_time_limit": 0.0}, "time")])
def test_a_stopped_search_says_which_limit_and_brackets_the_optimum(solved, limit, which):
    # No direct clairvoyant expectation: the search's own fills it.
    got = _references(clairvoyant_max_worlds=0, **limit)
    assert got["exact_status"] == "stopped" and got["exact_stopped_by"] == which
    assert got["clairvoyant"] == got["exact_clairvoyant"] == pytest.approx(solved["clairvoyant"], abs=1e-9)
    assert got["clairvoyant"] <= got["exact_lower"] <= solved["exact_value"] <= got["exact_upper"]
    assert got["exact_lower"] < got["exact_upper"]  # stopped this early, the interval is not closed
    # The best policy found is no optimum, and is not named as one.
    assert got["exact_value"] is None and got["exact_policy_cost"] is None and got["exact_policy_steps"] is None
    assert got["upper_policy_cost"] >= got["world_optimal"] and got["upper_policy_steps"] >= 1
    assert got["exact_seconds"] > 0 and got["exact_expansions"] <= 1


def _row(seed: int, **fields) -> dict:
    return {"setting": OFFICE.key, "domain": "office", "locations": 2, "variance": "low", "seed": seed,
            "episode": seed, "world": 0, "worlds": 8, "world_optimal": 20, "clairvoyant": 25.0, **fields}


def test_a_row_of_the_rule_before_intervals_is_run_again_and_superseded(tmp_path):
    grid = grids.smoke_grid(("portal", "ffreplan"), {}).select(algorithms=("ffreplan",), domains=("office",))
    assert [s.key for s in grid.settings] == [OFFICE.key]
    cell = grid.cells[0]
    (tmp_path / store.RESULTS).write_text("".join(
        json.dumps({"cell": cell.key, "episode": i, "seed": i, "steps": 9, "cost": 9, "reached_goal": True}) + "\n"
        for i in range(2)))
    # Variant 0 stopped under the old rule and kept no bounds; variant 1 was solved under it.
    old = [_row(0, exact_status="limit", exact_value=None),
           _row(1, exact_status="solved", exact_value=30.0, exact_policy_steps=24, exact_policy_cost=24)]
    (tmp_path / store.BOUNDS).write_text("".join(json.dumps(r) + "\n" for r in old))

    plan = plan_run(grid, tmp_path, 2)
    assert [t.key for t in plan.todo] == [f"{OFFICE.key}#0"] and plan.already == 3
    _cells, refs = report.collect(grid, tmp_path, 2)
    assert len(refs[OFFICE.key].outdated) == 1 and len(refs[OFFICE.key].current) == 1
    assert report.exact_columns(refs[OFFICE.key])[0] == "1/1 (1 to rerun)"

    summary = execute(plan, jobs=1)
    assert summary.ran == 1 and not summary.failed
    assert len((tmp_path / store.BOUNDS).read_text().splitlines()) == 3  # the old row stays in the file
    rows = store.bounds_file(tmp_path)
    assert len(rows) == 2 and rows.records[f"{OFFICE.key}#0"]["exact_status"] == "solved"
    assert rows.records[f"{OFFICE.key}#1"]["exact_lower"] == 30.0  # read as [value, value]
    assert not plan_run(grid, tmp_path, 2).todo
    _cells, refs = report.collect(grid, tmp_path, 2)
    ref = refs[OFFICE.key]
    assert len(ref.records) == 2 and not ref.outdated  # the newest row of each variant, counted once
    assert ref.stopped_text() == "none" and ref.interval_text().startswith("[")


def test_the_results_doc_counts_an_old_row_as_to_rerun(tmp_path):
    folder = tmp_path / "paper"
    folder.mkdir()
    # The references table is shown once some episode has run.
    ffreplan = next(c for c in results_doc.planned_grid().cells if c.key.startswith("office/N4/low/ffreplan/"))
    (folder / store.RESULTS).write_text(json.dumps({"cell": ffreplan.key, "episode": 0, "seed": 0, "steps": 30,
                                                    "cost": 30, "reached_goal": True, "actions": []}) + "\n")
    n4 = {"setting": "office/N4/low", "domain": "office", "locations": 4, "variance": "low", "world": 0,
          "worlds": 64, "world_optimal": 20, "clairvoyant": 25.0, "exact_status": "not attempted",
          "exact_value": None}
    stopped = {**n4, "setting": "office/N6/low", "locations": 6, "worlds": 216, "exact_status": "stopped",
               "exact_stopped_by": "time", "exact_lower": 30.0, "exact_upper": 50.0, "exact_clairvoyant": 25.0}
    rows = [{**n4, "seed": 0, "episode": 0}, {**stopped, "seed": 0, "episode": 0},
            {**stopped, "seed": 1, "episode": 1, "exact_lower": 32.0, "exact_upper": 60.0}]
    (folder / store.BOUNDS).write_text("".join(json.dumps(r) + "\n" for r in rows))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    cover = next(line for line in text.splitlines() if line.startswith("| office | low | 4 |"))
    assert cover.endswith("| 0/10 (1 to rerun) |")
    assert "| office N=4 low | 1 | 20.0 ± - | 25.00 ± - | 0/0 (1 to rerun) | - | - | pending rerun | - |" in text
    assert "| office N=6 low | 2 | 20.0 ± 0.0 | 25.00 ± 0.00 | 0/2 | - | - | [31.00, 55.00] | time 2 |" in text


def test_a_killed_search_is_run_again_and_a_failed_one_is_not():
    grid = grids.smoke_grid(("portal", "ffreplan"), {})
    current = {"locations": 2, "exact_lower": None, "exact_upper": None}
    assert references_outdated({**current, "exact_status": "killed"}, grid)
    assert not references_outdated({**current, "exact_status": "error", "exact_error": "ValueError: x"}, grid)
    assert not references_outdated({**current, "exact_status": "stopped", "exact_lower": 30.0, "exact_upper": 40.0},
                                   grid)
    killed = report.References(OFFICE, [_row(0, exact_status="killed", exact_lower=None, exact_upper=None)], True)
    assert killed.outdated and report.exact_columns(killed)[0] == "0/0 (1 to rerun)"
