"""The generated docs: the committed ones match the committed data, and the generators compute what
their fixtures say."""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from bench import generated_doc, limit_doc, results_doc

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module", ["bench.results_doc", "bench.limit_doc", "bench.reliability_doc",
                                    "bench.noise_doc", "bench.contingent_doc"])
def test_committed_doc_is_what_the_committed_data_give(module):
    got = subprocess.run([sys.executable, "-m", module, "--check"], cwd=REPO, capture_output=True, text=True,
                         timeout=120)
    assert got.returncode == 0, f"{module} --check: {got.stderr.strip()} (run `python -m {module}` and commit)"


def _episode(cell: str, episode: int, cost: int, goal: bool = True) -> dict:
    return {"cell": f"office/N2/low/{cell}/max300", "episode": episode, "seed": episode, "steps": cost, "cost": cost,
            "reached_goal": goal, "seconds": 1.0, "wall_seconds": 1.5, "actions": []}


def _sample_se(xs: list[float]) -> float:
    return statistics.stdev(xs) / math.sqrt(len(xs))


def test_results_doc_pairs_the_episodes_of_a_tiny_grid(tmp_path):
    portal, ffreplan = [20, 30], [25, 31]
    folder = tmp_path / "paper"
    folder.mkdir()
    rows = [_episode("portal/0.25s", i, c) for i, c in enumerate(portal)]
    rows += [_episode("ffreplan/-", i, c) for i, c in enumerate(ffreplan)]
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    runs = [{"started": "2026-12-20T10:00:00+00:00", "cpus": 2, "jobs": 2, "commit": "abc1234", "ran": 3,
             "seconds": 12.5, "interrupted": False},
            {"started": "2026-12-21T10:00:00+00:00", "cpus": 2, "jobs": 1, "commit": "def5678", "ran": 1,
             "seconds": 3.0, "interrupted": True}]
    (folder / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in runs))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    assert "| 2026-12-20 | 2 | 2 | abc1234 | 3 | 12.5 | finished |" in text
    assert "| 2026-12-21 | 2 | 1 | def5678 | 1 | 3.0 | interrupted |" in text

    diffs = [a - b for a, b in zip(portal, ffreplan)]
    want = f"| office N=2 low | {statistics.fmean(diffs):+.1f} ± {_sample_se(diffs):.1f} (2) | within 2 SE |"
    assert want in text
    # Coverage counts the two episodes of each cell against the 10 planned, and leaves no cell out.
    cover = next(line for line in text.splitlines() if line.startswith("| office | low | 2 |"))
    assert cover.count("2/10") == 2 and cover.count("0/10") == 7
    assert f"{len(rows)} of {len(results_doc.planned_grid().cells) * 10} episodes have run" in text
    # One paired episode is not judged.
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows if r["episode"] == 0))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    assert f"| office N=2 low | {portal[0] - ffreplan[0]:+.1f} (1 episode) | not judged yet: 1 paired episode |" in text


def test_time_left_foresees_the_step_limit_rule(tmp_path):
    # One POMCP episode that ended at the limit: its cell will likely stop after LIMIT_STOP episodes, so
    # the second estimate leaves out its episodes from there on; the first counts all 9 still missing.
    folder = tmp_path / "paper"
    folder.mkdir()
    at_limit = dict(_episode("pomcp/0.25s", 0, 300, goal=False), wall_seconds=1000.0)
    (folder / "results.jsonl").write_text(json.dumps(at_limit) + "\n")

    def time_left() -> tuple[str, str]:
        text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
        row = next(line for line in text.splitlines() if line.startswith("| POMCP 0.25 s |"))
        upper, foreseen = (cell.strip() for cell in row.strip("|").split("|")[-2:])
        return upper, foreseen

    grid = results_doc.planned_grid()
    stop = grid.limit_stop
    assert stop and stop < 10
    cells = sum(1 for c in grid.cells if results_doc.short(c) == "POMCP 0.25 s")
    upper, foreseen = time_left()
    assert upper == results_doc.hours((cells * 10 - 1) * 1000.0 / results_doc.CORES)
    assert foreseen == results_doc.hours((cells * 10 - 1 - (10 - stop)) * 1000.0 / results_doc.CORES)
    # An episode that reached the goal keeps its cell out of the rule: both estimates agree.
    (folder / "results.jsonl").write_text(json.dumps(dict(at_limit, reached_goal=True, steps=120)) + "\n")
    upper, foreseen = time_left()
    assert upper == foreseen


def test_results_doc_judges_diminishing_returns_by_the_top_doubling_against_the_bottom(tmp_path):
    # The Time Comparison's office N=4 high at the four end budgets, two paired episodes.
    costs = {"0.125s": [60, 50], "0.25s": [40, 36], "1s": [35, 30], "2s": [34, 30]}
    folder = tmp_path / "paper"
    folder.mkdir()

    def claim_4() -> tuple[str, str]:
        rows = [dict(_episode(f"portal/{b}", i, c), cell=f"office/N4/high/portal/{b}/max300")
                for b, cs in costs.items() for i, c in enumerate(cs)]
        (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        lines = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False).splitlines()
        head = next(line for line in lines if line.startswith("### 4."))
        # The Time Comparison's row, the only one of its 12 columns.
        row = next(line for line in lines if line.startswith("| office N=4 high |") and line.count("|") == 13)
        return head, row

    flat = [(costs["1s"][i] - costs["2s"][i]) - (costs["0.125s"][i] - costs["0.25s"][i]) for i in range(2)]
    mean, se = statistics.fmean(flat), _sample_se(flat)
    assert mean + 2 * se < 0
    head, row = claim_4()
    assert "diminishing returns: holds (in the 1 of 6 settings judged so far)" in head
    assert row.endswith(f"| {mean:+.1f} ± {se:.1f} (2) | the top doubling saves less (≥ 2 SE) |")
    # The top doubling saving more than the bottom one, by 2 SE, is against the claim.
    costs["2s"] = [10, 10]
    head, row = claim_4()
    assert "diminishing returns: does not hold as stated" in head
    assert row.endswith("| the top doubling saves more (≥ 2 SE) |")
    # One episode at every end budget is not judged.
    costs = {b: cs[:1] for b, cs in costs.items()}
    head, row = claim_4()
    assert "diminishing returns: not judged yet" in head


def _cost_row(setting, variant, algo, expected, **more):
    return {"setting": setting, "variant": variant, "algo": algo, "expected": expected, "expected_steps": expected,
            "goals": 8, "worlds": 8, "seconds": 1.0, "command": "python -m bench.expected_steps", **more}


def test_limit_doc_takes_each_variant_once_the_newest(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    exact = [10.0, 20.0]
    older = [_cost_row("office:2:low", v, "exact", x, value=x, lower=x, upper=x, clairvoyant=x - 1, stopped_by=None)
             for v, x in enumerate(exact)] + [_cost_row("office:2:low", 0, "portal:100", 11.0)]
    newer = [_cost_row("office:2:low", 0, "portal:100", 12.0), _cost_row("office:2:low", 1, "portal:100", 21.0)]
    (results / "expected-cost-2026-01-01.jsonl").write_text("".join(json.dumps(r) + "\n" for r in older))
    (results / "expected-cost-2026-01-02.jsonl").write_text("".join(json.dumps(r) + "\n" for r in newer))
    blocks = limit_doc.blocks(results)

    diffs = [12.0 - exact[0], 21.0 - exact[1]]
    pct = statistics.fmean([100 * d / x for d, x in zip(diffs, exact)])
    want = (f"| office N2 low | POrTAL 100 it | 2 | {statistics.fmean(exact):.2f} ± {_sample_se(exact):.2f} | "
            f"{statistics.fmean(diffs):+.2f} ± {_sample_se(diffs):.2f} | {pct:.1f} % | 16/16 |")
    assert want in blocks["expected-cost against-exact"]
    targets = blocks["expected-cost targets"]  # 20 % and 5 % above: a mean of 12.5 %, over the 2 %
    assert "| office N2 low | POrTAL 100 it | 2 | 12.50 % | 20.00 % | at most 2 % | **missed** |" in targets
    assert "met in 0, missed in 1 of the 1 settings measured; 17 of the 18 not measured yet" in targets

    # A doc whose block the data no longer give is stale; --check says so with exit 1.
    begin = generated_doc.begin(limit_doc.MODULE, "expected-cost against-exact")
    others = "".join(f"more\n{generated_doc.begin(limit_doc.MODULE, name)}\n{generated_doc.END}\n"
                     for name in ("expected-cost targets", "expected-cost exact-solved",
                                  "expected-cost against-defaults"))
    doc = tmp_path / "limit.md"
    doc.write_text(f"prose\n{begin}\n{generated_doc.END}\n{others}")
    filled = generated_doc.fill_blocks(doc.read_text(), limit_doc.MODULE, blocks, "limit.md")
    assert filled.startswith("prose\n") and want in filled
    assert generated_doc.write_or_check(doc, filled, check=True) == 1
    generated_doc.write_or_check(doc, filled, check=False)
    assert generated_doc.write_or_check(doc, filled, check=True) == 0


def test_limit_doc_counts_a_setting_that_changes_no_decision_as_the_same_planner(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    rows = [_cost_row("elevator:2:low", 0, "exact", 10.0, value=10.0, lower=10.0, upper=10.0, clairvoyant=9.0,
                      stopped_by=None),
            _cost_row("elevator:2:low", 0, "hindsight:1:samples=16", 13.0),
            _cost_row("elevator:2:low", 0, "hindsight:1:samples=16,distances=state-space", 12.0),
            _cost_row("elevator:2:low", 0, "portal:100:inform=splits", 11.0)]
    (results / "expected-cost-2026-01-01.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    table = limit_doc.blocks(results)["expected-cost against-exact"]
    hindsight = [line for line in table.splitlines() if "hindsight" in line]
    assert len(hindsight) == 1 and "+2.00" in hindsight[0] and "distances" not in hindsight[0]
    assert "POrTAL 100 it, inform=splits" in table  # a setting that changes decisions stays in the name


def test_limit_doc_pairs_a_planners_settings_against_its_defaults(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    rows = [_cost_row("elevator:4:low", 0, "portal:100", 50.0), _cost_row("elevator:4:low", 1, "portal:100", 40.0),
            _cost_row("elevator:4:low", 2, "portal:100", 45.0),
            _cost_row("elevator:4:low", 0, "portal:100:approx_particle=sample", 49.0),
            _cost_row("elevator:4:low", 1, "portal:100:approx_particle=sample", 40.0),
            _cost_row("elevator:4:low", 3, "portal:100:approx_particle=sample", 1.0),  # no default row: unpaired
            _cost_row("elevator:4:low", 0, "portal:25:approx_particle=sample", 60.0)]  # its default never ran
    (results / "expected-cost-2026-01-01.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    table = limit_doc.blocks(results)["expected-cost against-defaults"]
    want = "| elevator N4 low | POrTAL 100 it, approx_particle=sample | POrTAL 100 it | 2 | -0.50 ± 0.50 | 1 / 1 / 0 | 0: -1.00, 1: +0.00 |"
    assert want in table
    assert "POrTAL 25 it" not in table


def test_generators_refuse_a_missing_folder_in_one_line(tmp_path):
    for module in ("bench.results_doc", "bench.limit_doc"):
        got = subprocess.run([sys.executable, "-m", module, "--check", "--results", str(tmp_path / "none")],
                             cwd=REPO, capture_output=True, text=True, timeout=120)
        assert got.returncode == 2, got.stderr
        assert len(got.stderr.strip().splitlines()) == 1 and "none" in got.stderr


def test_results_doc_judges_the_claims_over_every_world_from_the_newest_rows(tmp_path):
    folder = tmp_path / "paper"
    folder.mkdir()
    (folder / "results.jsonl").write_text("")  # no grid episode yet: the expected-cost rows beside it judge
    costs = {"ffreplan": [40.0, 44.5, 39.25], "portal:25": [36.0, 41.0, 38.5], "portal:100": [35.5, 41.0, 38.0],
             "pomcp:100:rollout=plan": [50.0, 55.25, 60.0]}
    high_pomcp, high_portal = [45.0, 47.5, 52.0], [39.0, 43.0, 40.5]
    rows = [_cost_row("office:2:low", v, algo, x) for algo, xs in costs.items() for v, x in enumerate(xs)]
    rows += [_cost_row("office:2:high", v, "pomcp:100:rollout=plan", x) for v, x in enumerate(high_pomcp)]
    rows += [_cost_row("office:2:high", v, "portal:100", x) for v, x in enumerate(high_portal)]
    (tmp_path / "expected-cost-2026-01-01.jsonl").write_text(json.dumps(_cost_row("office:2:low", 0, "portal:25", 99.0))
                                                             + "\n")
    (tmp_path / "expected-cost-2026-01-02.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    section = text[text.index(generated_doc.begin("bench.results_doc", "claims over every world")):]
    section = section[:section.index(generated_doc.END)]

    # Claim 1: POrTAL 25 it − FF-Replan paired by variant, the newer row of variant 0 (36, not 99).
    diffs = [a - b for a, b in zip(costs["portal:25"], costs["ffreplan"])]
    mean, se = statistics.fmean(diffs), _sample_se(diffs)
    assert mean + 2 * se < 0
    assert f"| office N2 low | {mean:+.2f} ± {se:.2f} (3) | POrTAL 25 it cheaper (≥ 2 SE) |" in section
    # Claim 2: POrTAL's margin over POMCP at low variance against high, their SEs in quadrature.
    low = [a - b for a, b in zip(costs["pomcp:100:rollout=plan"], costs["portal:100"])]
    high = [a - b for a, b in zip(high_pomcp, high_portal)]
    d, d_se = statistics.fmean(low) - statistics.fmean(high), math.hypot(_sample_se(low), _sample_se(high))
    assert f"| {d:+.2f} ± {d_se:.2f} | {'stronger at low' if d - 2 * d_se > 0 else 'within 2 SE'} |" in section

    # One variant is not judged.
    (tmp_path / "expected-cost-2026-01-02.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows
                                                                     if r["variant"] == 0))
    section = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    assert (f"| office N2 low | {costs['portal:25'][0] - costs['ffreplan'][0]:+.2f} (1 variant) | "
            "not judged yet: 1 paired variant |") in section


def test_hindsight_dithering_counts_moves_straight_back_where_hindsight_stopped(tmp_path):
    folder = tmp_path / "paper"
    folder.mkdir()
    stop = results_doc.planned_grid().limit_stop
    walk = ["(move h1 h2)", "(move h2 h1)"] * 150  # 299 moves straight back in 300 actions
    rows = [dict(_episode("hindsight/0.25s", i, 300, goal=False), actions=walk) for i in range(stop)]
    plan = ["(move h1 h2)", "(sense h2)", "(move h2 h1)", "(move h1 h2)"]  # one straight back in 4
    rows += [dict(_episode("portal/0.25s", i, 4), actions=plan) for i in range(2)]
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    line = next(line for line in text.splitlines() if line.startswith("- **Hindsight random-walks"))
    assert "stopped at the step limit are office N=2 low;" in line
    assert f"Hindsight 0.25 s 100 (goal 0/{stop})" in line and "POrTAL 0.25 s 25 (goal 2/2)" in line
    # One episode that reached the goal: the cell has not stopped, and the bullet is not written.
    rows[0] = dict(rows[0], reached_goal=True, steps=120, cost=120)
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    assert "Hindsight random-walks" not in text


def test_coverage_says_which_cells_are_partial_and_what_makes_them_costly(tmp_path):
    # POMCP 1 s: 2 of 10 episodes, one at the step limit: partial. POMCP 0.25 s: its first LIMIT_STOP
    # episodes at the limit: stopped, so not partial. FF-Replan whole: not partial either.
    folder = tmp_path / "paper"
    folder.mkdir()
    stop = results_doc.planned_grid().limit_stop
    rows = [dict(_episode("pomcp/1s", 0, 300, goal=False), wall_seconds=300.0),
            dict(_episode("pomcp/1s", 1, 80), wall_seconds=100.0)]
    rows += [_episode("pomcp/0.25s", i, 300, goal=False) for i in range(stop)]
    rows += [_episode("ffreplan/-", i, 20) for i in range(10)]
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    para = next(line for line in text.splitlines() if line.startswith("A cell with fewer than 10 episodes"))
    assert ("POMCP 1 s: 1 cell with 2 of 10 episodes, 1 of whose 2 ended at the step limit without the goal, "
            "200 s per episode") in para
    assert "POMCP 0.25 s" not in para and "FF-Replan" not in para
    # Once the partial cell is whole the paragraph goes.
    rows += [_episode("pomcp/1s", i, 80) for i in range(2, 10)]
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    text = results_doc.build(folder, tmp_path / "RESULTS.md", tmp_path, draw=False)
    assert "is partial:" not in text
