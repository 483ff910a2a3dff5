"""The results the doc is made from (:func:`load`), and how the doc names cells and settings."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bench import claims
from bench import generated_doc as gd
from portal_service.evaluation import report, store
from portal_service.evaluation.grid import PAPER_DOMAINS, PAPER_VARIANCES, Cell, Grid, Setting, paper_grid
from portal_service.evaluation.run import stopped_at_limit

RESUME = "portal bench --grid paper --episodes 10 --jobs 2 --out docs/results/paper"
CORES = 2  # the machine time left is said for this many parallel episodes (--jobs 2)
EVERY_ALGORITHM = ("portal", "pomcp", "ffreplan", "hindsight")
TUNED = ",exploration=auto"


def planned_grid() -> Grid:
    """The whole paper grid as planned, POMCP and hindsight included even where they do not import."""
    return paper_grid(algorithms=EVERY_ALGORITHM)


def label(cell: Cell) -> str:
    """The cell's name in :func:`bench.claims.load` (its key without the step limit)."""
    return cell.key.rsplit("/max", 1)[0]


def column(cell: Cell) -> str:
    """algo/budget, as the pairs name it: ``portal/0.25s``, ``pomcp/1s,exploration=auto``."""
    return f"{cell.algo}/{cell.budget_label}"


def short(cell: Cell) -> str:
    """The cell as a column header says it: ``POMCP (tuned c) 1 s``, ``FF-Replan``."""
    if cell.budget_seconds is None:
        return cell.name
    return f"{cell.name} {cell.budget_seconds:g} s"


def setting_text(s: Setting) -> str:
    return f"{s.domain} N={s.locations} {s.variance}"


def setting_order(s: Setting) -> tuple:
    return (PAPER_DOMAINS.index(s.domain) if s.domain in PAPER_DOMAINS else 9, s.domain,
            PAPER_VARIANCES.index(s.variance) if s.variance in PAPER_VARIANCES else 9, s.locations)


plural = claims.plural


def hours(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h"


# ---- the data ------------------------------------------------------------------------------

@dataclass
class Data:
    grid: Grid
    cells: dict[str, report.CellResult]  # grid cell key -> its episodes 0..K-1
    refs: dict[str, report.References]
    paired: dict[str, dict[int, dict]]  # claims' cells: label -> episode -> record
    outside: list[dict]  # records of cells that are not the grid's, or of episodes past K
    bad_lines: int
    runs: list[dict]

    def records(self, cell: Cell) -> list[dict]:
        return self.cells[cell.key].records

    def stopped(self, cell: Cell) -> bool:
        """Whether the cell runs no more episodes: its first ones all ended at the step limit."""
        return stopped_at_limit(cell, {r["episode"]: r for r in self.records(cell)}, self.grid.limit_stop)


def load(folder: Path) -> Data:
    if not (folder / store.RESULTS).is_file():
        raise gd.DocError(f"{folder / store.RESULTS}: no such file")
    grid = planned_grid()
    episodes = grid.default_episodes
    cells, refs = report.collect(grid, folder, episodes)
    results, bounds = store.results_file(folder), store.bounds_file(folder)
    keys = {c.key for c in grid.cells}
    outside = [r for r in results.values() if r["cell"] not in keys or int(r["episode"]) >= episodes]
    inside = {label(c) for c in grid.cells}
    paired = {k: {i: r for i, r in eps.items() if i < episodes}
              for k, eps in claims.load(folder).items() if k in inside}
    return Data(grid, cells, refs, paired, outside, results.bad_lines + bounds.bad_lines, store.read_runs(folder))
