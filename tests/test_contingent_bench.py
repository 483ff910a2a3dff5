"""bench.contingent_bench's reading of `portal bounds`, on a real run of it: the exact optimum of
unix1 (a file in one of four leaf directories) and its clairvoyant bound, as numbers in the row."""

from bench.contingent_bench import BENCHMARKS, run_bounds


def test_the_exact_optimum_and_the_clairvoyant_bound_are_read_from_portal_bounds():
    row = run_bounds(BENCHMARKS / "clg" / "unix" / "unix1", 60)
    assert row["rc"] == 0
    # knowing the world saves the search of the other leaves, so the bound is well below the optimum
    assert row["clairvoyant"] == 4.0
    assert row["value"] == row["lower"] == row["upper"] == 9.25
    assert row["stopped_by"] is None
