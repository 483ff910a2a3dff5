"""Figures and tables from the results files, in the paper's layout.

- ``algorithm_comparison.png``: one panel per (domain, variance), cost to the goal against
  the number of candidate locations N, one line per algorithm and budget with a band of one
  standard error of the mean; the dashed line is the clairvoyant bound on the same worlds
  (mean of d*(I_w) over the episodes' true worlds), crosses the exact optimum where known.
- ``time_comparison.png``: POrTAL's cost against its budget per action, one panel per
  domain, one line per N.
- ``results.md``: the run's budgets, scale and machine, then mean +- standard error per cell
  with the number of episodes and the goal rate, and the reference values (the exact optimum,
  or [lower, upper] around it where a limit stopped the search).

The measure is an episode's cost, the sum of its executed actions' costs (failed ones
included); where actions cost 1 it is its steps, and the tables give the steps beside it.
Only the episodes 0..K-1 of the grid's cells count (K = the run's episodes per cell). An
episode that did not reach the goal counts with what it spent until the step limit: the goal
rate says how often that happened.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from portal_service.evaluation import store
from portal_service.evaluation.grid import ALGORITHM_NAMES, Cell, Grid, Setting
from portal_service.evaluation.run import EvaluationError, made_again

ALGORITHM_FIGURE = "algorithm_comparison.png"
TIME_FIGURE = "time_comparison.png"
TABLE = "results.md"

_COLOURS = {"portal": ("#9ecae1", "#08519c"), "pomcp": ("#fdae6b", "#a63603"),
            "ffreplan": ("#31a354", "#31a354"), "hindsight": ("#9e9ac8", "#54278f")}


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


# ---- figures -------------------------------------------------------------------------------

def install_command(extra: str) -> str:
    """The command that installs the optional dependencies ``extra`` for this installation.

    In a checkout (``scripts/setup.sh`` beside the package) that is the setup script, which
    installs into the checkout's ``.venv`` and leaves other extras installed; elsewhere this
    interpreter's pip.
    """
    root = Path(__file__).resolve().parents[2]
    setup = root / "scripts" / "setup.sh"
    if setup.is_file() and (root / "pyproject.toml").is_file():
        return f"{os.path.relpath(setup)} {extra}"
    return f"{sys.executable} -m pip install 'portal-service[{extra}]'"


def check_plotting() -> None:
    """Raise EvaluationError, naming the install command, if the plots cannot be drawn."""
    _pyplot()


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise EvaluationError(f"the plots need matplotlib, in the bench extra: {install_command('bench')}") from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


LEGEND_COLUMNS = 3  # four of the grid's long labels side by side ran past the figure's edges


def _line_key(cell: Cell) -> tuple:
    return (cell.algo, cell.budget_seconds, cell.budget_iterations, cell.paper_seconds, cell.settings)


def _style(cell: Cell, budgets: list) -> dict:
    light, dark = _COLOURS.get(cell.algo, ("#777777", "#333333"))
    big = len(budgets) > 1 and cell.effort == max(budgets)
    # a variant of an algorithm (tuned POMCP, Algorithm 1 as printed) shares its colours: dashed
    return {"color": dark if big else light, "marker": "s" if big else "o", "linewidth": 1.8 if big else 1.4,
            "linestyle": "--" if cell.settings else "-"}


def plot_algorithm_comparison(grid: Grid, cells: dict[str, CellResult], refs: dict[str, References],
                              path: Path) -> Path | None:
    chosen = [c for c in grid.algorithm_comparison if cells[c.key].records]
    if not chosen:
        return None
    plt = _pyplot()
    domains = list(dict.fromkeys(c.domain for c in chosen))
    variances = {d: list(dict.fromkeys(c.variance for c in chosen if c.domain == d)) for d in domains}
    cols = max(len(v) for v in variances.values())
    fig, axes = plt.subplots(len(domains), cols, figsize=(max(4.2 * cols, 9.0), 3.4 * len(domains) + 0.8),
                             squeeze=False)
    handles: dict[str, object] = {}
    for row, domain in enumerate(domains):
        for col in range(cols):
            ax = axes[row][col]
            if col >= len(variances[domain]):
                ax.set_visible(False)
                continue
            variance = variances[domain][col]
            panel = [c for c in chosen if c.domain == domain and c.variance == variance]
            lines: dict[tuple, list[Cell]] = {}
            for c in panel:
                lines.setdefault(_line_key(c), []).append(c)
            for group in lines.values():
                group.sort(key=lambda c: c.locations)
                budgets = sorted({c.effort for c in panel if c.algo == group[0].algo})
                xs = [c.locations for c in group]
                stats = [cells[c.key].cost for c in group]
                ys = [s.mean for s in stats]
                lo = [s.mean - (0 if math.isnan(s.se) else s.se) for s in stats]
                hi = [s.mean + (0 if math.isnan(s.se) else s.se) for s in stats]
                style = _style(group[0], budgets)
                (h,) = ax.plot(xs, ys, label=group[0].line, markersize=4, **style)
                ax.fill_between(xs, lo, hi, color=style["color"], alpha=0.2, linewidth=0)
                handles.setdefault(group[0].line, h)
            settings = sorted({c.locations for c in panel})
            ref = [refs.get(Setting(domain, n, variance).key) for n in settings]
            pts = [(n, r.world_optimal.mean) for n, r in zip(settings, ref) if r is not None and r.records]
            if pts:
                (h,) = ax.plot([p[0] for p in pts], [p[1] for p in pts], "k--", marker="_", linewidth=1.2,
                               label="clairvoyant bound (same worlds)")
                handles.setdefault(h.get_label(), h)
            ex = [(n, r.exact_policy_cost.mean) for n, r in zip(settings, ref)
                  if r is not None and r.exact_solved and len(r.exact_solved) == len(r.current)]
            if ex:
                (h,) = ax.plot([p[0] for p in ex], [p[1] for p in ex], "kx", markersize=8, linestyle="none",
                               label="exact optimum (same worlds; every search solved)")
                handles.setdefault(h.get_label(), h)
            # Where some search stopped, the optimum is only bracketed: the bar is its expected
            # cost over all worlds, which the mean over sampled worlds estimates.
            iv = [(n, r.exact_lower.mean, r.exact_upper.mean) for n, r in zip(settings, ref)
                  if r is not None and r.bounded and len(r.exact_solved) < len(r.current)]
            if iv:
                h = ax.errorbar([p[0] for p in iv], [(p[1] + p[2]) / 2 for p in iv],
                                yerr=[(p[2] - p[1]) / 2 for p in iv], fmt="none", ecolor="0.35", elinewidth=2.5,
                                capsize=4, alpha=0.8, label="exact optimum's expected cost, [mean lower, mean upper]")
                handles.setdefault(h.get_label(), h)
            ax.set_title(f"{domain}, {variance} variance")
            ax.set_xticks(settings)
            ax.set_xlabel("candidate locations per entity (N)")
            ax.set_ylabel("cost to the goal")
            ax.grid(alpha=0.3)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center",
               ncol=min(LEGEND_COLUMNS, len(handles)), fontsize=8, frameon=False)
    fig.suptitle(f"Algorithm Comparison (grid {grid.name}; lower is better; bands: ±1 s.e.)", fontsize=11)
    rows_of_legend = math.ceil(len(handles) / LEGEND_COLUMNS)
    fig.tight_layout(rect=(0, 0.04 + 0.035 * rows_of_legend, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _budget_x(cell: Cell) -> float:
    return cell.budget_seconds if cell.budget_seconds is not None else float(cell.budget_iterations or 0)


def plot_time_comparison(grid: Grid, cells: dict[str, CellResult], path: Path) -> Path | None:
    chosen = [c for c in grid.time_comparison if cells[c.key].records]
    if not chosen:
        return None
    plt = _pyplot()
    domains = list(dict.fromkeys(c.domain for c in chosen))
    fig, axes = plt.subplots(1, len(domains), figsize=(max(4.6 * len(domains), 7.0), 3.8), squeeze=False)
    seconds = chosen[0].budget_seconds is not None
    for ax, domain in zip(axes[0], domains):
        panel = [c for c in chosen if c.domain == domain]
        for n in sorted({c.locations for c in panel}):
            group = sorted((c for c in panel if c.locations == n), key=_budget_x)
            xs = [_budget_x(c) for c in group]
            stats = [cells[c.key].cost for c in group]
            ys = [s.mean for s in stats]
            se = [0 if math.isnan(s.se) else s.se for s in stats]
            (h,) = ax.plot(xs, ys, marker="o", markersize=4, label=f"N = {n} ({group[0].variance} variance)")
            ax.fill_between(xs, [y - e for y, e in zip(ys, se)], [y + e for y, e in zip(ys, se)],
                            color=h.get_color(), alpha=0.2, linewidth=0)
        ticks = sorted({_budget_x(c) for c in panel})
        ax.set_xscale("log", base=2)
        ax.set_xticks(ticks)
        if seconds:
            paper = {c.budget_seconds: c.paper_seconds for c in panel}
            ax.set_xticklabels([f"{t:g}\n({paper[t]:g})" if paper.get(t) is not None else f"{t:g}" for t in ticks])
            ax.set_xlabel("seconds per action here (the paper's in brackets)")
        else:
            ax.set_xticklabels([f"{t:g}" for t in ticks])
            ax.set_xlabel("iterations per action")
        ax.minorticks_off()
        ax.set_ylabel("cost to the goal")
        ax.set_title(f"POrTAL, {domain}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Time Comparison (grid {grid.name}; lower is better; bands: ±1 s.e.)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---- the table -----------------------------------------------------------------------------

def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{100 * x:.0f}%"


def _num(x, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}f}"


def _budget_text(cell: Cell) -> str:
    parts = []
    if cell.budget_seconds is not None:
        parts.append(f"{cell.budget_seconds:g} s")
    elif cell.budget_iterations is not None:
        parts.append(f"{cell.budget_iterations} it")
    if cell.settings:
        parts.append(cell.settings_text)
    return " ".join(parts) or "-"


def _scale_text(grid: Grid) -> str:
    if grid.budget_scale is None:
        return ("iteration budgets per action (nothing scaled; reproducible), the first action "
                f"{grid.cells[0].budget().first_action_factor:g}x")
    pairs = sorted({(c.paper_seconds, c.budget_seconds) for c in grid.cells if c.paper_seconds is not None})
    shown = ", ".join(f"{p:g} s → {b:g} s" for p, b in pairs)
    return (f"the paper's seconds per action × {grid.budget_scale:g} ({shown}); the first action gets "
            f"{grid.cells[0].budget().first_action_factor:g}× (see portal_service/evaluation/grid.py for why)")


def _summary_cell(cr: CellResult, episodes: int) -> str:
    if not cr.records:
        return "-"
    text = cr.cost.text()
    notes = []
    if cr.goal_rate < 1:
        notes.append(f"goal {_pct(cr.goal_rate)}")
    if len(cr.records) < episodes:
        notes.append(f"n={len(cr.records)}")
    return text + (f" ({', '.join(notes)})" if notes else "")


def write_table(grid: Grid, cells: dict[str, CellResult], refs: dict[str, References], episodes: int,
                path: Path, run: dict | None = None, figures: list[Path] | None = None) -> Path:
    run = run or {}
    lines = [f"# Benchmark results: grid `{grid.name}`", ""]
    done = sum(len(cr.records) for cr in cells.values())
    total = len(grid.cells) * episodes
    lines += [f"- Budgets: {_scale_text(grid)}.",
              f"- Episodes: {episodes} per cell; episode i uses seed i for the scenario variant, the true world "
              "and the solver's RNG, so every algorithm meets the same worlds (paired).",
              f"- Done: {done} of {total} episodes ({len(grid.cells)} cells).",
              "- Cost: the sum of an episode's action costs (failed actions included; its steps where every "
              "action costs 1), mean ± standard error of the mean over episodes; an episode that did not reach "
              "the goal counts with what it spent until the step limit (goal rate below 100% says how often). "
              "The reference values are in cost too.",
              ]
    if run:
        lines.append(f"- Machine: {run.get('cpus')} CPUs, {run.get('system')}, Python {run.get('python')}, "
                     f"commit {run.get('commit')}; {run.get('jobs')} parallel episodes.")
    for algo, why in grid.skipped.items():
        lines.append(f"- Skipped {ALGORITHM_NAMES.get(algo, algo)}: {why}.")
    if figures:
        lines.append("- Figures: " + ", ".join(f"[{p.name}]({p.name})" for p in figures) + ".")
    lines.append("")

    # Algorithm Comparison, wide: one row per setting, one column per algorithm and budget.
    columns: dict[tuple, str] = {}
    for c in grid.algorithm_comparison:
        columns.setdefault(_line_key(c), c.line)
    lines += ["## Algorithm Comparison: cost to the goal", "",
              "| domain | variance | N | " + " | ".join(columns.values())
              + " | clairvoyant (same worlds) | clairvoyant (expectation) | exact optimum (same worlds) "
              "| exact optimum or [lower, upper] (expectation) |",
              "|" + "---|" * (3 + len(columns) + 4)]
    by_setting: dict[Setting, dict[tuple, CellResult]] = {}
    for c in grid.algorithm_comparison:
        by_setting.setdefault(c.setting, {})[_line_key(c)] = cells[c.key]
    for setting, row in by_setting.items():
        ref = refs.get(setting.key)
        values = [_summary_cell(row[k], episodes) if k in row else "" for k in columns]
        clair = ref.world_optimal.text() if ref and ref.records else "-"
        expect = ref.clairvoyant.text(2) if ref and ref.clairvoyant.n else "-"
        exact = interval = "-"
        if ref and ref.exact_attempted:
            solved = ref.exact_solved
            exact = (ref.exact_policy_cost.text() if solved else "not solved") + \
                f" ({len(solved)}/{ref.exact_attempted} solved)"
            interval = ref.exact_value.text(2) if len(solved) == ref.exact_attempted else ref.interval_text()
        elif ref and ref.outdated:
            exact = interval = f"pending rerun ({len(ref.outdated)} rows)"
        lines.append(f"| {setting.domain} | {setting.variance} | {setting.locations} | " + " | ".join(values)
                     + f" | {clair} | {expect} | {exact} | {interval} |")
    lines.append("")

    if grid.time_comparison:
        lines += ["## Time Comparison: POrTAL's cost to the goal against its budget", "",
                  "| domain | variance | N | budget | paper budget | episodes | goal rate | cost | steps |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for c in sorted(grid.time_comparison, key=lambda c: (c.domain, c.locations, _budget_x(c))):
            cr = cells[c.key]
            paper = f"{c.paper_seconds:g} s" if c.paper_seconds is not None else "-"
            lines.append(f"| {c.domain} | {c.variance} | {c.locations} | {_budget_text(c)} | {paper} | "
                         f"{len(cr.records)} | {_pct(cr.goal_rate)} | {cr.cost.text()} | {cr.steps.text()} |")
        lines.append("")

    lines += ["## Every cell", "",
              "Planner searches: Fast Downward searches actually run (not cache hits) per action; iterations: "
              "tree iterations per action (the first action's 5× included).", "",
              "| domain | variance | N | algorithm | budget | paper budget | episodes | goal rate | cost | steps | "
              "searches/action | iterations/action | seconds/episode |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in grid.cells:
        cr = cells[c.key]
        paper = f"{c.paper_seconds:g} s" if c.paper_seconds is not None else "-"
        lines.append(f"| {c.domain} | {c.variance} | {c.locations} | {c.name} | "
                     f"{_budget_text(c)} | {paper} | {len(cr.records)} | {_pct(cr.goal_rate)} | {cr.cost.text()} | "
                     f"{cr.steps.text()} | {_num(cr.mean_of('searches_per_action'), 2)} | "
                     f"{_num(cr.mean_of('iterations_per_action'))} | "
                     f"{_num(cr.mean_of('seconds'))} |")
    lines.append("")

    lines += ["## Reference values", "",
              "Per scenario variant (seed), in cost: d*(I_w) of the episode's true world (a lower bound on every "
              "policy's cost in that episode), the clairvoyant expectation over all worlds, and "
              + references_lead(grid), "",
              "| domain | variance | N | variants | clairvoyant (same worlds) | clairvoyant (expectation) | "
              "exact: solved/attempted | exact optimum: expected cost | exact optimum: cost in the same worlds | "
              "[mean lower, mean upper] | stopped by |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in grid.settings:
        ref = refs[s.key]
        lines.append(f"| {s.domain} | {s.variance} | {s.locations} | {len(ref.records)} | "
                     f"{ref.world_optimal.text()} | {ref.clairvoyant.text(2) if ref.clairvoyant.n else '-'} | "
                     + " | ".join(exact_columns(ref)) + " |")
    lines.append("")
    Path(path).write_text("\n".join(lines))
    return Path(path)


def references_lead(grid: Grid) -> str:
    """What the exact columns of a references table hold, as a sentence that ends the lead."""
    where = ("at every N" if grid.exact_max_locations >= max((s.locations for s in grid.settings), default=0)
             else f"for N ≤ {grid.exact_max_locations}")
    return (f"the exact search {where}, at most {grid.exact_time_limit:g} s per variant (the distances of every "
            "world included). Solved, it gives the exact optimum and its policy's cost in the episode's true "
            "world; stopped by a limit, an interval: the best lower bound it proved and, as the upper bound, the "
            "expected cost over every world of the best policy it found. [mean lower, mean upper] is over all "
            "attempted variants (a solved one at its optimum at both ends), beside the limits that stopped "
            "them. How wide an interval is depends on the machine's speed (a faster one gets further in the "
            "same seconds); its bounds hold regardless. A variant whose row was made before the exact search "
            "ran at every N is to rerun: until it is, its setting's interval is pending. Up to "
            f"{grid.clairvoyant_max_worlds} worlds the clairvoyant expectation is computed directly, beyond "
            "that it is the exact search's own (the same sum).")


def exact_columns(ref: References) -> list[str]:
    """solved/attempted, mean optimum and its policy's cost (solved variants), [mean lower, mean
    upper] and the limits (attempted variants). Rows of an older rule count as to rerun."""
    solved = ref.exact_solved
    count = f"{len(solved)}/{ref.exact_attempted}" + (f" ({len(ref.outdated)} to rerun)" if ref.outdated else "")
    if not ref.exact_attempted and ref.outdated:
        return [count, "-", "-", "pending rerun", "-"]
    return [count, ref.exact_value.text(2) if solved else "-", ref.exact_policy_cost.text() if solved else "-",
            ref.interval_text(), ref.stopped_text()]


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
