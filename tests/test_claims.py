"""bench.claims reads a results folder's references by the report's rule, not one of its own."""

from __future__ import annotations

import json

from bench import claims
from portal_service.evaluation.report import exact_columns


def _bounds(setting: str, seed: int, status: str, **extra) -> dict:
    domain, n, variance = setting.split("/")
    return {"setting": setting, "seed": seed, "episode": seed, "domain": domain, "locations": int(n[1:]),
            "variance": variance, "world_optimal": 30.0 + seed, "clairvoyant": 31.0, "exact_status": status,
            **extra}


def _write(folder, results: list[dict], bounds: list[dict]) -> None:
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in results))
    (folder / "bounds.jsonl").write_text("".join(json.dumps(r) + "\n" for r in bounds))


def test_a_killed_search_is_to_rerun_on_the_paper_grid(tmp_path):
    setting = "office/N4/low"
    _write(tmp_path,
           [{"grid": "paper", "cell": f"{setting}/ffreplan/-/max300", "episode": 0, "steps": 40, "cost": 40}],
           [_bounds(setting, 0, "solved", exact_value=41.5, exact_policy_cost=40.0),
            _bounds(setting, 1, "stopped", exact_lower=38.0, exact_upper=47.0, exact_stopped_by="time"),
            _bounds(setting, 2, "killed")])
    ref = claims.load_references(tmp_path)[setting]
    assert [r["seed"] for r in ref.records] == [0, 1, 2]
    assert [r["seed"] for r in ref.outdated] == [2]
    # Solved 1 of the 2 current searches; the interval is over the two with bounds.
    assert exact_columns(ref) == ["1/2 (1 to rerun)", "41.50 ± -", "40.0 ± -", "[39.75, 44.25]", "time 1"]


def test_without_a_named_grid_no_row_is_to_rerun(tmp_path):
    setting = "elevator/N2/high"
    _write(tmp_path, [], [_bounds(setting, 0, "killed")])
    ref = claims.load_references(tmp_path)[setting]
    assert ref.outdated == []
    assert exact_columns(ref)[0] == "0/1"


def test_a_reversal_is_any_two_place_action_undone_at_once():
    # The ward moves by walk and pass-door; a counter that knew only "move" saw none of its reversals.
    assert claims.reversals(["(move a b)", "(move b a)", "(move a b)"]) == 2
    assert claims.reversals(["(walk h1 h2)", "(walk h2 h1)", "(pass-door h1 r1)", "(pass-door r1 h1)"]) == 2
    # Not a reversal: going on, a different action back, one place, or the same action twice.
    assert claims.reversals(["(move a b)", "(move b c)", "(walk c b)", "(sense c)", "(sense c)"]) == 0
    assert claims.reversals(["(walk a b)", "(pass-door b a)", "(ride e e)", "(ride e e)"]) == 0
