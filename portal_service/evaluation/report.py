"""Figures and tables from the results files, in the paper's layout: :func:`write_report` writes
both figures (:mod:`.plots`) and ``results.md`` (:mod:`.tables`) from the grid's statistics
(:mod:`.stats`), and this module is the one import for the three.

Only the episodes 0..K-1 of the grid's cells count (K = the run's episodes per cell).
"""

from __future__ import annotations

from pathlib import Path

from portal_service.evaluation import store
from portal_service.evaluation.grid import Grid
from portal_service.evaluation.plots import (ALGORITHM_FIGURE, TIME_FIGURE, check_plotting, install_command,
                                             plot_algorithm_comparison, plot_time_comparison)
from portal_service.evaluation.stats import CellResult, References, Stat, collect
from portal_service.evaluation.tables import TABLE, exact_columns, references_lead, summary_cell, write_table

__all__ = ["write_report", "ALGORITHM_FIGURE", "TIME_FIGURE", "TABLE", "Stat", "CellResult", "References",
           "collect", "check_plotting", "install_command", "plot_algorithm_comparison", "plot_time_comparison",
           "exact_columns", "references_lead", "summary_cell", "write_table"]


def write_report(grid: Grid, out: Path, episodes: int, run: dict | None = None) -> list[Path]:
    """Both figures (where there is data) and the table; the paths written.

    ``run`` describes the machine and the run (default: the last line of ``<out>/runs.jsonl``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if run is None:
        runs = store.read_runs(out)
        run = runs[-1] if runs else None
    cells, refs = collect(grid, out, episodes)
    figures = [p for p in (plot_algorithm_comparison(grid, cells, refs, out / ALGORITHM_FIGURE),
                           plot_time_comparison(grid, cells, out / TIME_FIGURE)) if p is not None]
    table = write_table(grid, cells, refs, episodes, out / TABLE, run, figures)
    return figures + [table]
