"""The Algorithm Comparison marks the exact optimum where every search solved and brackets it
with [mean lower, mean upper] where some search stopped."""

from __future__ import annotations

import pytest

from portal_service.evaluation import report
from portal_service.evaluation.grid import Cell, Grid, Setting

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
from matplotlib.axes import Axes  # noqa: E402  (after the backend is chosen)


def _ref(setting: Setting, rows: list[dict]) -> report.References:
    return report.References(setting, [{"seed": i, "world_optimal": 30.0, "clairvoyant": 31.0, **r}
                                       for i, r in enumerate(rows)], exact_wanted=True)


def test_bars_where_a_search_stopped_and_a_cross_where_all_solved(tmp_path, monkeypatch):
    cells = (Cell("office", 2, "low", "ffreplan", max_steps=300), Cell("office", 4, "low", "ffreplan", max_steps=300))
    grid = Grid("test", cells, (), 2, None, 20.0)
    results = {c.key: report.CellResult(c, [{"cost": 40 + i, "steps": 40 + i, "reached_goal": True}
                                            for i in range(2)]) for c in cells}
    solved = {"exact_status": "solved", "exact_value": 36.0, "exact_lower": 36.0, "exact_upper": 36.0,
              "exact_policy_cost": 35.0}
    refs = {Setting("office", 2, "low").key: _ref(Setting("office", 2, "low"), [solved, solved]),
            Setting("office", 4, "low").key: _ref(Setting("office", 4, "low"), [
                solved, {"exact_status": "stopped", "exact_lower": 40.0, "exact_upper": 50.0,
                         "exact_stopped_by": "time"}])}
    bars, crosses = [], []
    errorbar, plot = Axes.errorbar, Axes.plot

    def seen_errorbar(ax, x, y, yerr=None, **kw):
        bars.append((list(x), [a - b for a, b in zip(y, yerr)], [a + b for a, b in zip(y, yerr)]))
        return errorbar(ax, x, y, yerr=yerr, **kw)

    def seen_plot(ax, *args, **kw):
        if kw.get("label", "").startswith("exact optimum"):
            crosses.append((list(args[0]), list(args[1])))
        return plot(ax, *args, **kw)

    monkeypatch.setattr(Axes, "errorbar", seen_errorbar)
    monkeypatch.setattr(Axes, "plot", seen_plot)
    path = report.plot_algorithm_comparison(grid, results, refs, tmp_path / "figure.png")

    assert path is not None and path.stat().st_size > 0
    # N = 2: both solved, a cross at the policy's mean cost; N = 4: one stopped, a bar over the
    # means of both rows' bounds ([36, 36] and [40, 50]) and no cross from the one solved row.
    assert crosses == [([2], [35.0])]
    assert bars == [([4], [38.0], [43.0])]
