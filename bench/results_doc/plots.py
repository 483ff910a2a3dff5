"""The doc's plots: drawn beside it with the report's figures where there is data, and the
section that shows them."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from bench.results_doc.data import Data
from portal_service.evaluation import report
from portal_service.evaluation.run import EvaluationError

PLOTS = (("Algorithm Comparison", report.ALGORITHM_FIGURE), ("Time Comparison", report.TIME_FIGURE))


def has_plot_data(data: Data, name: str) -> bool:
    cells = data.grid.algorithm_comparison if name == report.ALGORITHM_FIGURE else data.grid.time_comparison
    return any(data.records(c) for c in cells)


def draw_plots(data: Data, figures: Path) -> None:
    """Draw the plots that have data; remove a plot left from data no longer there. Without
    matplotlib say so and leave the files as they are."""
    for _title, name in PLOTS:
        path = figures / name
        if not has_plot_data(data, name):
            if path.exists():
                path.unlink()
            continue
        try:
            if name == report.ALGORITHM_FIGURE:
                report.plot_algorithm_comparison(data.grid, data.cells, data.refs, path)
            else:
                report.plot_time_comparison(data.grid, data.cells, path)
        except EvaluationError as exc:
            print(f"note: {name} not drawn: {exc}", file=sys.stderr)
            return


def plots(data: Data, figures: Path, doc: Path) -> list[str]:
    lines = ["### Plots", ""]
    for title, name in PLOTS:
        path = figures / name
        if not has_plot_data(data, name):
            lines += [f"{title}: no episodes yet, so no plot.", ""]
        elif path.exists():
            lines += [f"![{title}]({os.path.relpath(path, doc.parent)})", ""]
        else:
            lines += [f"{title}: not drawn, matplotlib is not installed (the `bench` extra: "
                      "`scripts/setup.sh bench`, then `python -m bench.results_doc`).", ""]
    lines += ["The Algorithm Comparison: cost against N, one panel per domain and variance, bands of ±1 SE; the "
              "dashed line is the clairvoyant bound on the same worlds where references have run, a cross the exact "
              "optimal policy's cost on them where every search solved, and a grey bar the exact optimum's expected "
              "cost, [mean lower, mean upper], where some search stopped at the grid's limit.", ""]
    return lines
