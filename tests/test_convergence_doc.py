"""limit_doc's convergence table: the gap per setting, widening and budget, from bench.convergence's rows."""

import json

from bench.limit_doc import convergence_block, convergence_rows


def row(variant, widen, after, iterations, gap, goal=True):
    return {"setting": "ward:2:low", "variant": variant, "widen": widen, "widen_after": after,
            "iterations": iterations, "gap": gap, "goal_in_every_world": goal, "exact_solved": True}


def test_the_table_averages_the_variants_and_counts_those_at_the_optimum(tmp_path):
    rows = [row(0, 0, 1000, 400, 0.0), row(1, 0, 1000, 400, 0.0365),
            row(0, 0, 50, 6400, -1e-12), row(1, 0, 50, 6400, 0.0365),  # off is off, whatever widen_after says
            row(0, 1, 50, 400, 0.0), row(1, 1, 50, 400, 0.0365),
            row(0, 1, 50, 6400, -1e-12), row(1, 1, 50, 6400, 0.0, goal=False)]
    (tmp_path / "convergence-x.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    table = convergence_block(convergence_rows(tmp_path)).splitlines()
    off = next(line for line in table if "| off |" in line)
    widened = next(line for line in table if "widen=1, after 50 visits" in line)
    assert "+1.82 (max +3.65; 1/2 at 0)" in off  # the mean of the rounded gaps 0.00 and 3.65
    assert off.count("1/2 at 0") == 2  # 400 and 6400: the two widen 0 rows make one line
    assert "+0.00 (max +0.00; 2/2 at 0, goal missed)" in widened
    assert "-0.00" not in "\n".join(table)
    assert len([line for line in table if line.startswith("| ward")]) == 2
