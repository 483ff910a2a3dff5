"""The report's markdown, ``results.md``: the run's budgets, scale and machine, then mean ±
standard error per cell with the number of episodes and the goal rate, and the reference values
(the exact optimum, or [lower, upper] around it where a limit stopped the search).

The measure is an episode's cost, the sum of its executed actions' costs (failed ones
included); where actions cost 1 it is its steps, and the tables give the steps beside it. An
episode that did not reach the goal counts with what it spent until the step limit: the goal
rate says how often that happened.
"""

from __future__ import annotations

import math
from pathlib import Path

from portal_service.evaluation.grid import ALGORITHM_NAMES, Cell, Grid, Setting
from portal_service.evaluation.stats import CellResult, References, budget_x, line_key

TABLE = "results.md"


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


def summary_cell(cr: CellResult, episodes: int) -> str:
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
        columns.setdefault(line_key(c), c.line)
    lines += ["## Algorithm Comparison: cost to the goal", "",
              "| domain | variance | N | " + " | ".join(columns.values())
              + " | clairvoyant (same worlds) | clairvoyant (expectation) | exact optimum (same worlds) "
              "| exact optimum or [lower, upper] (expectation) |",
              "|" + "---|" * (3 + len(columns) + 4)]
    by_setting: dict[Setting, dict[tuple, CellResult]] = {}
    for c in grid.algorithm_comparison:
        by_setting.setdefault(c.setting, {})[line_key(c)] = cells[c.key]
    for setting, row in by_setting.items():
        ref = refs.get(setting.key)
        values = [summary_cell(row[k], episodes) if k in row else "" for k in columns]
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
        for c in sorted(grid.time_comparison, key=lambda c: (c.domain, c.locations, budget_x(c))):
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
