"""The report's figures, in the paper's layout (matplotlib, from the ``bench`` extra).

- ``algorithm_comparison.png``: one panel per (domain, variance), cost to the goal against
  the number of candidate locations N, one line per algorithm and budget with a band of one
  standard error of the mean; the dashed line is the clairvoyant bound on the same worlds
  (mean of d*(I_w) over the episodes' true worlds), crosses the exact optimum where known.
- ``time_comparison.png``: POrTAL's cost against its budget per action, one panel per
  domain, one line per N.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from portal_service.evaluation.grid import Cell, Grid, Setting
from portal_service.evaluation.run import EvaluationError
from portal_service.evaluation.stats import CellResult, References, budget_x, line_key

ALGORITHM_FIGURE = "algorithm_comparison.png"
TIME_FIGURE = "time_comparison.png"

_COLOURS = {"portal": ("#9ecae1", "#08519c"), "pomcp": ("#fdae6b", "#a63603"),
            "ffreplan": ("#31a354", "#31a354"), "hindsight": ("#9e9ac8", "#54278f")}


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
                lines.setdefault(line_key(c), []).append(c)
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
            group = sorted((c for c in panel if c.locations == n), key=budget_x)
            xs = [budget_x(c) for c in group]
            stats = [cells[c.key].cost for c in group]
            ys = [s.mean for s in stats]
            se = [0 if math.isnan(s.se) else s.se for s in stats]
            (h,) = ax.plot(xs, ys, marker="o", markersize=4, label=f"N = {n} ({group[0].variance} variance)")
            ax.fill_between(xs, [y - e for y, e in zip(ys, se)], [y + e for y, e in zip(ys, se)],
                            color=h.get_color(), alpha=0.2, linewidth=0)
        ticks = sorted({budget_x(c) for c in panel})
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
