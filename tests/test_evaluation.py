"""``portal bench``: the smoke grid end to end (files made and sane, not the numbers), resuming,
paired worlds, and the grid definitions and statistics by hand."""

from __future__ import annotations

import json
import dataclasses
import math
import os
import shutil
import time
from collections import defaultdict
from pathlib import Path

import pytest
from child_process import live_children

from portal_service.evaluation import grid as grids
from portal_service.evaluation import report, store

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, portal_cli):
    """One real smoke run through the command line: (output folder, completed process)."""
    out = tmp_path_factory.mktemp("bench") / "smoke"
    done = portal_cli("bench", "--grid", "smoke", "--jobs", "2", "--out", str(out), timeout=300)
    assert done.returncode == 0, done.stderr
    return out, done


@pytest.fixture(scope="module")
def smoke_grid():
    return grids.make_grid("smoke")


def test_smoke_writes_one_record_per_episode(smoke, smoke_grid):
    out, _ = smoke
    records = _lines(out / store.RESULTS)
    assert len(records) == len(smoke_grid.cells) * smoke_grid.default_episodes
    keys = {store.episode_key(r) for r in records}
    assert keys == {f"{c.key}#{i}" for c in smoke_grid.cells for i in range(smoke_grid.default_episodes)}
    for r in records:
        assert r["grid"] == "smoke" and r["seed"] == r["episode"]
        assert 0 < r["steps"] <= r["max_steps"] and isinstance(r["reached_goal"], bool)
        assert len(r["actions"]) == r["steps"]
        # The measure: every action costs at least 1, so the cost is at least the steps.
        assert r["cost"] >= r["steps"] and (r["cost"] == r["steps"]) == (r["domain"] != "ward")
        for field in ("domain", "locations", "variance", "algo", "budget_seconds", "budget_iterations", "world",
                      "seconds", "planner_calls"):
            assert field in r
    assert {r["algo"] for r in records} >= {"portal", "ffreplan"}
    # FF-Replan always reaches the goal of these small problems.
    assert all(r["reached_goal"] for r in records if r["algo"] == "ffreplan")


def test_smoke_writes_reference_values(smoke, smoke_grid):
    out, _ = smoke
    refs = _lines(out / store.BOUNDS)
    assert len(refs) == len(smoke_grid.settings) * smoke_grid.default_episodes
    for r in refs:
        assert r["world_optimal"] > 0
        assert r["clairvoyant"] is not None  # 2 and 8 worlds: the expectation is computed
        assert r["exact_status"] in ("solved", "stopped", "killed", "error")
        if r["exact_status"] in ("solved", "stopped"):
            assert r["exact_clairvoyant"] <= r["exact_lower"] <= r["exact_upper"]
    teaser = [r for r in refs if r["domain"] == "teaser"]
    # The teaser's optimum, worked out in portal_service/limit/bounds.py: 23.8 expected steps.
    assert all(r["exact_status"] == "solved" and r["exact_lower"] == r["exact_upper"] == r["exact_value"]
               == pytest.approx(23.8) for r in teaser)


def test_smoke_plots_are_pngs_that_open(smoke):
    out, done = smoke
    import matplotlib.image

    for name in (report.ALGORITHM_FIGURE, report.TIME_FIGURE):
        path = out / name
        assert str(path) in done.stdout
        assert path.read_bytes()[:8] == PNG_SIGNATURE
        pixels = matplotlib.image.imread(path)
        assert pixels.ndim == 3 and pixels.shape[0] > 200 and pixels.shape[1] > 400
        assert pixels.std() > 0.01  # not a blank canvas


def test_smoke_table_has_every_cell(smoke, smoke_grid):
    out, _ = smoke
    text = (out / report.TABLE).read_text()
    assert "## Algorithm Comparison" in text and "## Time Comparison" in text and "## Reference values" in text
    assert "iteration budgets" in text  # the budgets are stated
    every = text.split("## Every cell", 1)[1].split("## Reference values", 1)[0]
    rows = [line for line in every.splitlines() if line.startswith("| ") and not line.startswith("| domain")]
    assert len(rows) == len(smoke_grid.cells)
    for row in rows:
        cols = [c.strip() for c in row.strip("|").split("|")]
        assert cols[6] == str(smoke_grid.default_episodes)  # episodes
        assert cols[7].endswith("%") and "±" in cols[8] and "±" in cols[9]  # goal rate; cost, steps: mean ± s.e.
        if cols[0] == "ward":  # doors cost 3: the cost column is not the steps'
            assert float(cols[8].split()[0]) > float(cols[9].split()[0])


def test_smoke_shows_progress_and_what_it_skipped(smoke, smoke_grid):
    _, done = smoke
    total = (len(smoke_grid.cells) + len(smoke_grid.settings)) * smoke_grid.default_episodes
    assert f"[{total}/{total}]" in done.stderr
    assert "elapsed" in done.stderr and "left" in done.stderr
    for algo in smoke_grid.skipped:
        assert f"skipping {algo}" in done.stderr


def test_paired_worlds_same_episode_same_world_for_every_algorithm(smoke):
    out, _ = smoke
    worlds: dict[tuple, set] = defaultdict(set)
    algos: dict[tuple, set] = defaultdict(set)
    for r in _lines(out / store.RESULTS):
        key = (r["setting"], r["episode"])
        worlds[key].add((r["world"], r["problem_id"], tuple(r["world_facts"])))
        algos[key].add(r["algo"])
    assert worlds
    for key, seen in worlds.items():
        assert len(seen) == 1, f"{key}: episodes of one index met different worlds: {seen}"
        assert len(algos[key]) >= 2
    for r in _lines(out / store.BOUNDS):  # the references are of the same worlds
        (world, problem_id, _facts), = worlds[(r["setting"], r["episode"])]
        assert (r["world"], r["problem_id"]) == (world, problem_id)
    # Different episode indices do draw different scenario variants (office N=2: seed picks locations).
    assert len({next(iter(v))[1] for k, v in worlds.items() if k[0].startswith("office")}) > 1


def test_rerun_of_a_finished_run_runs_nothing(smoke, portal_cli, tmp_path):
    out = tmp_path / "smoke"
    shutil.copytree(smoke[0], out)
    before = (out / store.RESULTS).read_text(), (out / store.BOUNDS).read_text()
    done = portal_cli("bench", "--grid", "smoke", "--out", str(out), timeout=120)
    assert done.returncode == 0, done.stderr
    assert ((out / store.RESULTS).read_text(), (out / store.BOUNDS).read_text()) == before
    assert " 0 to run" in done.stderr
    assert _lines(out / store.RUNS)[-1]["ran"] == 0
    assert (out / report.TABLE).exists()


def test_interrupted_run_resumes_only_what_is_missing(smoke, portal_cli, tmp_path):
    out = tmp_path / "smoke"
    shutil.copytree(smoke[0], out)
    lines = (out / store.RESULTS).read_text().splitlines()
    # Drop two quick episodes, as if the run had been killed before they finished, and leave a
    # torn last line, as if it had been killed while writing.
    dropped = [i for i, line in enumerate(lines) if json.loads(line)["algo"] == "ffreplan"][:2]
    missing = {store.episode_key(json.loads(lines[i])) for i in dropped}
    kept = [line for i, line in enumerate(lines) if i not in dropped]
    (out / store.RESULTS).write_text("\n".join(kept) + "\n" + kept[0][: len(kept[0]) // 2])
    done = portal_cli("bench", "--grid", "smoke", "--out", str(out), timeout=120)
    assert done.returncode == 0, done.stderr
    assert " 2 to run" in done.stderr and "ignored 1 unreadable line" in done.stderr
    records = [json.loads(line) for line in (out / store.RESULTS).read_text().splitlines()
               if line.startswith("{") and line.endswith("}")]
    new = records[len(kept):]
    assert {store.episode_key(r) for r in new} == missing
    assert len({store.episode_key(r) for r in records}) == len(lines)


def test_bench_refuses_bad_flags_in_one_line(portal_cli, tmp_path):
    for args in (["--grid", "smoke", "--budget-scale", "0.5"], ["--grid", "smoke", "--episodes", "0"],
                 ["--grid", "huge"], ["--grid", "paper", "--budget-scale", "-1"],
                 ["--grid", "paper", "--locations", "3"], ["--grid", "paper", "--locations", "two"],
                 ["--grid", "paper", "--variances", "extreme"], ["--grid", "smoke", "--algos", "portal", "--skip", "portal"]):
        done = portal_cli("bench", *args, "--out", str(tmp_path / "x"), timeout=60)
        assert done.returncode == 2, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1 and done.stderr.startswith("error:"), done.stderr
    assert not (tmp_path / "x").exists()


# ---- the grids and the statistics, by hand ---------------------------------------------------

ALL = ("portal", "pomcp", "ffreplan", "hindsight")


def test_paper_grid_sizes_and_budgets():
    g = grids.paper_grid(algorithms=ALL, skipped={})
    # 3 domains x 5 N x 3 variances x (POrTAL x2, POMCP x2, tuned POMCP x2, FF-Replan, hindsight).
    assert len(g.algorithm_comparison) == 3 * 5 * 3 * 8 == 360
    tuned = [c for c in g.algorithm_comparison if c.algo == "pomcp" and dict(c.settings).get("exploration") == "auto"]
    assert len(tuned) == 90 and all(c.name == "POMCP (tuned c)" for c in tuned)
    # POrTAL at 5 budgets x N in {4, 8} x 3 domains; the 4 s and 16 s cells are shared.
    assert len(g.time_comparison) == 30
    assert len(g.cells) == 360 + 18
    assert len(g.settings) == 45
    portal = {c.budget_seconds for c in g.algorithm_comparison if c.algo == "portal"}
    assert sorted(portal) == [0.25, 1.0]  # the paper's 4 s and 16 s at the default scale 1/16
    assert sorted({c.budget_seconds for c in g.time_comparison}) == [0.125, 0.25, 0.5, 1.0, 2.0]
    assert {c.paper_seconds for c in g.time_comparison} == {2.0, 4.0, 8.0, 16.0, 32.0}
    assert all(c.variance == "high" and c.locations in (4, 8) for c in g.time_comparison)
    assert all(c.budget().first_action_factor == 5 for c in g.cells)
    ff = [c for c in g.cells if c.algo == "ffreplan"]
    assert ff and all(c.budget_seconds is None and c.budget_iterations is None for c in ff)
    assert len({c.key for c in g.cells}) == len(g.cells)
    scaled = grids.paper_grid(0.125, algorithms=ALL, skipped={})
    assert sorted({c.budget_seconds for c in scaled.algorithm_comparison if c.algo == "pomcp"}) == [0.5, 2.0]


def test_select_keeps_only_the_asked_part_of_the_grid():
    g = grids.paper_grid(algorithms=ALL, skipped={})
    part = g.select(algorithms=("portal", "pomcp"), locations=(2, 8), variances=("high",), skip=("pomcp/1s",))
    assert part.cells and all(c.algo in ("portal", "pomcp") and c.locations in (2, 8) and c.variance == "high"
                              for c in part.cells)
    assert not any(c.algo == "pomcp" and c.budget_seconds == 1.0 for c in part.cells)
    assert any(c.algo == "portal" and c.budget_seconds == 1.0 for c in part.cells)  # "pomcp/1s" only
    # 3 domains x 2 N x (POrTAL 0.25 s and 1 s, POMCP 0.25 s with the paper's c and tuned), plus POrTAL's
    # N = 8 time budgets 0.125, 0.5, 2 s ("pomcp/1s" skips both POMCPs at 1 s).
    assert len(part.cells) == 3 * 2 * 4 + 3 * 3
    assert {c.key for c in part.cells} <= {c.key for c in g.cells}  # same keys: a full run resumes from it
    from portal_service.evaluation.run import tasks_for
    assert part.references and {t.kind for t in tasks_for(part, 2)} == {"episode", "references"}
    alone = g.select(algorithms=("portal",), skip=("references",))
    assert not alone.references and {t.kind for t in tasks_for(alone, 2)} == {"episode"}
    assert len(tasks_for(alone, 2)) == 2 * len(alone.cells)


def test_grid_without_the_optional_solvers_says_what_it_skipped():
    g = grids.paper_grid(algorithms=("portal", "ffreplan"), skipped={"pomcp": "x", "hindsight": "y"})
    assert {c.algo for c in g.cells} == {"portal", "ffreplan"}
    assert len(g.algorithm_comparison) == 3 * 5 * 3 * 3
    assert g.skipped == {"pomcp": "x", "hindsight": "y"}
    smoke = grids.smoke_grid(algorithms=("portal", "ffreplan"), skipped={})
    assert all(c.budget_iterations is not None for c in smoke.cells if c.algo != "ffreplan")


def test_the_grids_run_every_online_solver_of_the_registry(monkeypatch):
    """A solver added to the registry is in the grids under its display name; the optimal policy
    (the limit's) is not an online planner of the grid."""
    from portal_service.solvers import registry

    algorithms, skipped = grids.available_algorithms()
    assert algorithms == ("portal", "pomcp", "ffreplan", "hindsight") and skipped == {}
    new = dataclasses.replace(registry.SOLVERS["ffreplan"], name="newcomer", display="Newcomer")
    monkeypatch.setitem(registry.SOLVERS, "newcomer", new)
    assert "newcomer" in grids.available_algorithms()[0]
    assert {c.algo for c in grids.smoke_grid().cells} >= {"newcomer"}
    assert grids.ALGORITHM_NAMES["ffreplan"] == "FF-Replan"


def test_standard_error_by_hand():
    s = report.Stat.of([1, 2, 3])
    assert (s.n, s.mean) == (3, 2.0)
    assert s.se == pytest.approx(1 / math.sqrt(3))  # s.d. 1, n 3
    assert math.isnan(report.Stat.of([5]).se) and report.Stat.of([]).n == 0
    assert report.Stat.of([1, 2, 3]).text() == "2.0 ± 0.6"


def test_jsonl_store_first_record_wins_and_survives_a_torn_line(tmp_path):
    path = tmp_path / "r.jsonl"
    a = store.JsonLines(path, store.episode_key)
    a.append({"cell": "c", "episode": 0, "steps": 3})
    a.append({"cell": "c", "episode": 0, "steps": 4})  # a duplicate: ignored on reading
    with open(path, "a") as f:
        f.write('{"cell": "c", "epis')  # torn
    b = store.JsonLines(path, store.episode_key)
    assert len(b) == 1 and b.records["c#0"]["steps"] == 3 and b.bad_lines == 1
    b.append({"cell": "c", "episode": 1, "steps": math.inf})  # starts on a fresh line; inf -> null
    c = store.JsonLines(path, store.episode_key)
    assert len(c) == 2 and c.records["c#1"]["steps"] is None and c.bad_lines == 1


def test_exact_optimum_overrunning_its_limit_is_killed(monkeypatch):
    """The exact search can overrun its own time limit by minutes; the hard limit ends it."""
    from portal_service.evaluation import episodes

    monkeypatch.setattr(episodes, "EXACT_GRACE", 0.0)
    started = time.perf_counter()
    # The distances of 1,000 worlds come before the search reads its clock (7 s alone on 2 cores),
    # so the child overruns 0.3 s however fast the machine. Office N = 2 solved in 0.44 s, which a
    # parent descheduled under load for a tenth of a second could see finish.
    out = episodes._exact_with_hard_limit(grids.Setting("elevator", 10, "low"), 0, 0, time_limit=0.3)
    assert out["exact_status"] == "killed" and out["exact_time_limit"] == 0.3
    assert time.perf_counter() - started < 10
    assert not live_children(os.getpid())


def test_planners_grid_is_the_issue_table():
    """office and elevator x N in {2, 4} x low/high; POrTAL, POMCP and hindsight at 1:4."""
    from portal_service.evaluation.grid import planners_grid

    grid = planners_grid(("portal", "pomcp", "ffreplan", "hindsight"), {})
    settings = {(c.domain, c.locations, c.variance) for c in grid.cells}
    assert settings == {(d, n, v) for d in ("office", "elevator") for n in (2, 4) for v in ("low", "high")}
    budgets = {}
    for c in grid.cells:
        budgets.setdefault(c.algo, set()).add(c.budget_label)
    assert budgets["portal"] == {"25it", "100it", "25it,approx=siblings,choose=value",
                                 "100it,approx=siblings,choose=value"}
    assert budgets["pomcp"] == {"250it", "1000it", "250it,exploration=auto", "1000it,exploration=auto",
                                "25it,rollout=plan", "100it,rollout=plan"}
    assert budgets["hindsight"] == {"samples=4", "samples=16"} and budgets["ffreplan"] == {"-"}
    assert len(grid.cells) == 8 * (1 + 4 + 6 + 2)
    assert len({c.key for c in grid.cells}) == len(grid.cells)
    # Each cell has its own legend line: a plot would merge cells that shared one.
    assert len({c.line for c in grid.cells if c.setting == grid.cells[0].setting}) == 1 + 4 + 6 + 2
    # The tuned POMCP is never mistaken for the paper's.
    assert {c.line for c in grid.cells if c.settings == (("exploration", "auto"),)} >= {"POMCP (tuned c) 250 it exploration=auto"}


def test_a_cells_settings_reach_its_solver_and_its_record():
    """Hindsight's two planners-grid cells differ by ``samples``: the solver must get it."""
    from portal_service.evaluation.episodes import run_cell_episode
    from portal_service.evaluation.grid import Cell

    cell = Cell("teaser", 2, "fixed", "hindsight", settings=(("samples", 3),), max_steps=60)
    record = run_cell_episode(cell, 0, "test")
    assert record["cell"] == "teaser/N2/fixed/hindsight/samples=3/max60"
    assert record["settings"] == {"samples": 3}
    assert record["first_action"]["samples"] == 3
    assert record["info_totals"]["samples"] == 3 * record["steps"]


def test_a_cells_robot_noise_reaches_the_simulated_robot_and_its_record():
    """The noise grid's robot noisier than its model: its sensor must miss as the cell says."""
    from portal_service.evaluation.episodes import run_cell_episode
    from portal_service.evaluation.grid import Cell

    model = Cell("office", 2, "medium", "ffreplan", noise=(0.1, 0.0, 0.0), max_steps=60)
    noisier = Cell("office", 2, "medium", "ffreplan", noise=(0.1, 0.0, 0.0), robot_noise=(0.9, 0.0, 0.0),
                   max_steps=60)
    as_modelled, missing = run_cell_episode(model, 0, "test"), run_cell_episode(noisier, 0, "test")
    assert as_modelled["robot_noise"] is None and missing["robot_noise"] == [0.9, 0.0, 0.0]
    assert missing["cell"] != as_modelled["cell"]
    assert missing["actions"] != as_modelled["actions"]  # it missed what the other one saw


def test_a_speed_setting_reaches_the_solver_but_not_the_cell_key():
    """Hindsight's d* from the state space: the same cell and the same actions, no planner call."""
    from portal_service.evaluation.episodes import run_cell_episode
    from portal_service.evaluation.grid import Cell

    plain = Cell("teaser", 2, "fixed", "hindsight", settings=(("samples", 3),), max_steps=60)
    fast = Cell("teaser", 2, "fixed", "hindsight", settings=(("samples", 3),), max_steps=60,
                speed_settings=(("distances", "state-space"),))
    assert fast.key == plain.key and fast.line == plain.line
    slow_record, fast_record = run_cell_episode(plain, 1, "test"), run_cell_episode(fast, 1, "test")
    assert fast_record["cell"] == slow_record["cell"]
    assert fast_record["actions"] == slow_record["actions"]
    assert fast_record["speed_settings"] == {"distances": "state-space"} and slow_record["speed_settings"] == {}
    assert slow_record["info_totals"]["planner_calls"] > 0 and fast_record["info_totals"]["planner_calls"] == 0
    # A setting that can change the decisions is refused as a speed setting.
    with pytest.raises(ValueError, match="samples can change its decisions"):
        Cell("teaser", 2, "fixed", "hindsight", speed_settings=(("samples", 3),))


def test_the_grids_hindsight_takes_d_star_from_the_state_space():
    for g in (grids.paper_grid(algorithms=ALL, skipped={}), grids.planners_grid(algorithms=ALL, skipped={})):
        hindsight = [c for c in g.cells if c.algo == "hindsight"]
        assert hindsight and all(c.solver_settings.get("distances") == "state-space" for c in hindsight)
        assert all("distances" not in c.key for c in hindsight)
