"""The grid's references with real Fast Downward: the exact optimum where the search finishes, its
[lower, upper] interval where a limit stops it."""

from __future__ import annotations

import pytest

from portal_service.evaluation import grid as grids
from portal_service.evaluation.episodes import compute_references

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
