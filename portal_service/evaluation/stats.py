"""The statistics of a grid's results: a mean with its standard error (:class:`Stat`), a cell's
episodes (:class:`CellResult`), a setting's reference values (:class:`References`), read from
the results files (:func:`collect`); and how cells group into a figure's lines and a table's
columns (:func:`line_key`, :func:`budget_x`).

Only the episodes 0..K-1 of the grid's cells count (K = the run's episodes per cell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from portal_service.evaluation import store
from portal_service.evaluation.grid import Cell, Grid, Setting
from portal_service.evaluation.run import made_again


@dataclass(frozen=True)
class Stat:
    n: int
    mean: float
    se: float  # standard error of the mean (sample s.d. / sqrt(n)); nan for n < 2

    @classmethod
    def of(cls, values: list[float]) -> "Stat":
        values = [float(v) for v in values if v is not None]
        n = len(values)
        if n == 0:
            return cls(0, math.nan, math.nan)
        mean = sum(values) / n
        if n < 2:
            return cls(n, mean, math.nan)
        var = sum((v - mean) ** 2 for v in values) / (n - 1)
        return cls(n, mean, math.sqrt(var / n))

    def text(self, digits: int = 1) -> str:
        if self.n == 0:
            return "-"
        se = "-" if math.isnan(self.se) else f"{self.se:.{digits}f}"
        return f"{self.mean:.{digits}f} ± {se}"


@dataclass
class CellResult:
    cell: Cell
    records: list[dict]

    @property
    def cost(self) -> Stat:
        return Stat.of([r["cost"] for r in self.records])

    @property
    def steps(self) -> Stat:
        return Stat.of([r["steps"] for r in self.records])

    @property
    def goal_rate(self) -> float:
        return sum(bool(r["reached_goal"]) for r in self.records) / len(self.records) if self.records else math.nan

    def mean_of(self, field: str) -> float:
        return Stat.of([r.get(field) for r in self.records]).mean


@dataclass
class References:
    """A setting's references rows (the newest of each variant). ``exact_wanted``: the grid runs
    the exact search at this N, so a row without its optimum or interval is to be run again."""

    setting: Setting
    records: list[dict]
    exact_wanted: bool = False

    @property
    def world_optimal(self) -> Stat:
        return Stat.of([r["world_optimal"] for r in self.records])

    @property
    def clairvoyant(self) -> Stat:
        return Stat.of([r["clairvoyant"] for r in self.records if r.get("clairvoyant") is not None])

    @property
    def outdated(self) -> list[dict]:
        """Rows a run of the grid makes again, made under an older rule or killed (their d* and
        clairvoyant values stand meanwhile: only the exact search is redone)."""
        if not self.exact_wanted:
            return []
        return [r for r in self.records if made_again(r)]

    @property
    def current(self) -> list[dict]:
        """Rows made under the grid's rule: what counts as done."""
        stale = {id(r) for r in self.outdated}
        return [r for r in self.records if id(r) not in stale]

    @property
    def exact_attempted(self) -> int:
        return sum(r.get("exact_status") not in (None, "not attempted") for r in self.current)

    @property
    def exact_solved(self) -> list[dict]:
        return [r for r in self.current if r.get("exact_status") == "solved"]

    @property
    def exact_value(self) -> Stat:
        return Stat.of([r["exact_value"] for r in self.exact_solved])

    @property
    def exact_policy_cost(self) -> Stat:
        return Stat.of([r["exact_policy_cost"] for r in self.exact_solved])

    @property
    def bounded(self) -> list[dict]:
        """Rows with the optimum or an interval around it (solved or stopped; not killed or failed)."""
        return [r for r in self.current if r.get("exact_lower") is not None and r.get("exact_upper") is not None]

    @property
    def exact_lower(self) -> Stat:
        return Stat.of([r["exact_lower"] for r in self.bounded])

    @property
    def exact_upper(self) -> Stat:
        return Stat.of([r["exact_upper"] for r in self.bounded])

    @property
    def stopped_by(self) -> dict[str, int]:
        """How many searches each limit stopped, and how many were killed or failed."""
        out: dict[str, int] = {}
        for r in self.current:
            status = r.get("exact_status")
            why = r.get("exact_stopped_by") if status == "stopped" else status
            if status not in ("solved", "not attempted", None):
                out[why or "?"] = out.get(why or "?", 0) + 1
        return out

    def interval_text(self, digits: int = 2) -> str:
        """Mean lower and mean upper bound of the optimum over the attempted variants, "[35.86,
        62.98]", with how many of them have bounds where a search was killed or failed."""
        if not self.bounded:
            return "-"
        text = f"[{self.exact_lower.mean:.{digits}f}, {self.exact_upper.mean:.{digits}f}]"
        if len(self.bounded) < self.exact_attempted:
            text += f" ({len(self.bounded)} of {self.exact_attempted})"
        return text

    def stopped_text(self) -> str:
        """The limits that stopped the attempted searches: "time 10", "none" (all solved)."""
        if not self.exact_attempted:
            return "-"
        return ", ".join(f"{why} {n}" for why, n in sorted(self.stopped_by.items())) or "none"


def collect(grid: Grid, out: Path, episodes: int) -> tuple[dict[str, CellResult], dict[str, References]]:
    results, bounds = store.results_file(out), store.bounds_file(out)
    cells = {c.key: CellResult(c, []) for c in grid.cells}
    for r in results.values():
        cr = cells.get(r.get("cell"))
        if cr is not None and int(r["episode"]) < episodes:
            cr.records.append(r)
    refs = {s.key: References(s, [], s.locations <= grid.exact_max_locations) for s in grid.settings}
    for r in bounds.values():
        ref = refs.get(r.get("setting"))
        if ref is not None and int(r["seed"]) < episodes:
            ref.records.append(r)
    for cr in cells.values():
        cr.records.sort(key=lambda r: r["episode"])
    for ref in refs.values():
        ref.records.sort(key=lambda r: r["seed"])
    return cells, refs


def line_key(cell: Cell) -> tuple:
    """What makes cells one line of a figure (one column of a table): algorithm, budget, settings."""
    return (cell.algo, cell.budget_seconds, cell.budget_iterations, cell.paper_seconds, cell.settings)


def budget_x(cell: Cell) -> float:
    """A cell's budget per action as a number: its seconds, else its iterations."""
    return cell.budget_seconds if cell.budget_seconds is not None else float(cell.budget_iterations or 0)
