"""docs/RESULTS.md, made whole from the paper grid's committed results: what was run, how much of
it, the tables and plots, and a verdict on each of the paper's four claims.

    python -m bench.results_doc [--check] [--results docs/results/paper] [--doc docs/RESULTS.md]
        [--figures docs/results] [--costs docs/results]

The data are ``results.jsonl`` (one record per episode) and, when present, ``bounds.jsonl`` (the
references per scenario variant) and ``runs.jsonl`` (each run's machine) of the results folder;
the grid is :func:`portal_service.evaluation.grid.paper_grid` with every algorithm, whether or
not it imports here. Until the grid is whole, a section of its own judges the claims on the
expected-cost rows of ``--costs`` (``expected-cost-*.jsonl``: every world of each variant, at
iteration budgets; :mod:`bench.claims_every_world`). The prose is written here as templates; every number in the doc comes from
the data or from the grid module. A comparison with fewer than 2 paired episodes is not judged.

The plots (PNG beside the doc's folder) need matplotlib, in the ``bench`` extra; without it the
doc is still written and the plots are left as they are, with a note. ``--check`` writes nothing
and exits 1 if the committed doc is not what the data give (the plots are not compared: their
bytes depend on the matplotlib version).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections import defaultdict
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from bench import claims, claims_every_world, limit_doc
from bench import generated_doc as gd
from portal_service.evaluation import report, store
from portal_service.evaluation.grid import (PAPER_DOMAINS, PAPER_VARIANCES, Cell, Grid, Setting, paper_grid)
from portal_service.evaluation.run import EvaluationError, Task, at_limit, stopped_at_limit
from portal_service.solvers.hindsight import HindsightSettings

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


# ---- comparisons ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Comparison(claims.PairedJudgement):
    """A − B over the episodes both cells have, in cost (negative: A cheaper)."""

    setting: Setting
    a: str
    b: str
    mean: float
    se: float
    n: int



def compare(data: Data, setting: Setting, a: str, b: str) -> Comparison:
    got = claims.paired(data.paired, f"{setting.key}/{a}", f"{setting.key}/{b}")
    if got is None:
        return Comparison(setting, a, b, math.nan, math.nan, 0)
    m, se, n = got
    return Comparison(setting, a, b, m, se, n)


@dataclass(frozen=True)
class Flattening(claims.PairedJudgement):
    """What the top doubling of the budget saves minus what the bottom one saves, per episode run at
    all four budgets: (c(1 s) − c(2 s)) − (c(0.125 s) − c(0.25 s)). Negative: the top doubling saves
    less, as diminishing returns say; it is paired like a difference of costs, "A" being that."""

    setting: Setting
    mean: float
    se: float
    n: int

    def verdict(self, a_name: str = "", b_name: str = "") -> str:
        if not self.judged:
            return super().verdict(a_name, b_name)
        return {"A": "the top doubling saves less (≥ 2 SE)", "B": "the top doubling saves more (≥ 2 SE)",
                "tie": "within 2 SE"}[self.outcome]


def flattening(data: Data, setting: Setting, budgets: list[float]) -> Flattening:
    """:class:`Flattening` over ``budgets`` (ascending): their first two against their last two."""
    ends = [data.paired.get(f"{setting.key}/portal/{b:g}s", {}) for b in (*budgets[:2], *budgets[-2:])]
    common = sorted(set.intersection(*(set(e) for e in ends)))
    if not common:
        return Flattening(setting, math.nan, math.nan, 0)
    lo, lo2, hi, hi2 = ends
    m, se = claims.mean_se([(hi[i]["cost"] - hi2[i]["cost"]) - (lo[i]["cost"] - lo2[i]["cost"]) for i in common])
    return Flattening(setting, m, se, len(common))


def settings_of(data: Data, domains=None, variances=None) -> list[Setting]:
    out = [s for s in data.grid.settings if (domains is None or s.domain in domains)
           and (variances is None or s.variance in variances)]
    return sorted(out, key=setting_order)


def tally(comparisons: list[Comparison]) -> dict:
    return {"all": len(comparisons), **claims.tally(comparisons)}


def where(comparisons: list[Comparison]) -> str:
    return ", ".join(setting_text(c.setting) for c in comparisons) or "none"


def tally_text(t: dict, a_name: str, b_name: str) -> str:
    if not t["judged"]:
        if not t["most"]:
            return f"not judged yet: no paired episode in any of its {t['all']} settings"
        return (f"not judged yet: at most {plural(t['most'], 'paired episode')} in each of the "
                f"{t['all']} settings")
    text = (f"judged in {t['judged']} of {t['all']} settings: {a_name} cheaper by 2 SE or more in "
            f"{len(t['A'])}, within 2 SE in {len(t['tie'])}, {b_name} cheaper in {len(t['B'])}")
    if t["B"]:
        text += f" ({where(t['B'])})"
    return text


def comparison_table(data: Data, settings: list[Setting], pairs: list[tuple[str, str, str, str]]) -> list[str]:
    """One row per setting, for each pair (a, b, a_name, b_name) its A − B and verdict."""
    header = ["setting"]
    for a, b, an, bn in pairs:
        header += [f"{an} − {bn} (episodes)", "verdict"]
    rows, empty = [], 0
    for s in settings:
        row = [setting_text(s)]
        comps = [compare(data, s, a, b) for a, b, _an, _bn in pairs]
        if not any(c.n for c in comps):
            empty += 1  # said below the table, so no setting is left out silently
            continue
        for c, (_a, _b, an, bn) in zip(comps, pairs):
            row += [c.text(), c.verdict(an, bn)]
        rows.append(row)
    out = gd.table(header, rows) if rows else []
    if empty:
        out += ["", f"Not in the table: {empty} of the {len(settings)} settings, where no pair has a paired episode "
                "yet (not judged yet: 0 paired episodes; the coverage table says which)."]
    return out


# ---- sections ------------------------------------------------------------------------------

def what_changed() -> list[str]:
    return ["## What changed since the last RESULTS.md, and why", "",
            "The previous RESULTS.md was written by hand from an earlier, partial run whose results "
            "are not in the repo; its numbers are replaced here, not updated. What is different:", "",
            "- **POrTAL's root choice**: the default is now `choose=visits` (the most visited root action) "
            "instead of Algorithm 1's `choose=value` (argmax V), which the earlier run used. Fresh branches "
            "carry their plan's optimistic determinized value and won the argmax, one cause of the move "
            "reversals that run showed (README, \"POrTAL's choices\").",
            "- **POMCP tuned**: beside the paper's c = 0.1, POMCP runs with `exploration=auto`, labelled "
            "\"POMCP (tuned c)\": c is calibrated from the range of returns seen in a short c = 0 phase, as "
            "Silver and Veness set it. Under c = 0.1 against returns of tens it is nearly greedy, the first "
            "noisy rollout decides and more budget barely helps; a baseline that fails for that reason says "
            "little about POrTAL, so claims 2 and 3 are judged against both.",
            "- **The whole grid**: medium variance, N = 6 and 10, the ward domain (conditional effects and "
            "action costs, not in the paper), hindsight optimization, POMCP at the large budget, and 10 "
            "episodes per cell, as the paper ran; the earlier run had low and high variance, N = 2, 4, 8, "
            "office and elevator, 5 episodes, and no POMCP at 1 s.",
            "- **Budgets as before**: the paper's seconds per action times the same scale.",
            "- **Results are data**: every episode is a line of `docs/results/paper/results.jsonl`, so a "
            "run resumes from them on any machine, and this doc is generated from them.", ""]


def what_was_run(data: Data, folder_name: str) -> list[str]:
    g = data.grid
    scale = Fraction(g.budget_scale).limit_denominator(1000)
    pairs = sorted({(c.paper_seconds, c.budget_seconds) for c in g.cells if c.paper_seconds is not None})
    first = g.cells[0].budget().first_action_factor
    steps = sorted({c.max_steps for c in g.cells})
    per_setting = [c for c in g.algorithm_comparison if c.setting == g.settings[0]]
    shared = len(g.algorithm_comparison) + len(g.time_comparison) - len(g.cells)
    time_settings = sorted({(c.domain, c.locations, c.variance) for c in g.time_comparison})
    lines = ["## What was run", "",
             f"- **The grid** (`portal_service/evaluation/grid.py`, `--grid paper`): domains "
             f"{', '.join(dict.fromkeys(s.domain for s in g.settings))}; N = "
             f"{', '.join(str(n) for n in sorted({s.locations for s in g.settings}))} candidate locations per "
             f"entity; {', '.join(dict.fromkeys(s.variance for s in g.settings))} variance: "
             f"{len(g.settings)} settings. *Algorithm Comparison*: in each setting "
             f"{', '.join(short(c) for c in per_setting)} ({len(per_setting)} cells per setting, "
             f"{len(g.algorithm_comparison)} in all). *Time Comparison*: POrTAL at "
             f"{', '.join(f'{b:g} s' for b in sorted({c.budget_seconds for c in g.time_comparison}))} per "
             f"action in {len(time_settings)} settings ("
             + ", ".join(f"{d} N={n} {v}" for d, n, v in time_settings)
             + f"), {len(g.time_comparison)} cells of which {shared} are Algorithm Comparison cells already. "
             f"{len(g.cells)} distinct cells x {g.default_episodes} episodes = "
             f"{len(g.cells) * g.default_episodes} episodes, and the references of each setting's "
             f"{g.default_episodes} scenario variants.",
             f"- **Budgets**: the paper's seconds per action times {scale} ("
             + ", ".join(f"{p:g} s → {b:g} s" for p, b in pairs)
             + f"); every algorithm gets {first:g}x its budget for the first action, as in the paper. "
             "FF-Replan has no budget: it plans when surprised. Hindsight does not consult its budget "
             f"either (it is not anytime: its work per decision is its sampled worlds, {HindsightSettings().samples} by "
             "default); its cell "
             "is named by the paper's budget, and it takes d* from each world's state space where that "
             "closes (ward, elevator), Fast Downward's where it does not (office): the same decisions "
             "either way (`python -m bench.hindsight_distances`). Why this scale is fair: every algorithm "
             "gets the same wall clock, so the comparison at equal budget and the paper's 1:4 and 1:2:4:8:16 "
             "ratios are kept; the scale moves only the absolute level. A straightforward implementation "
             "calling the `fast-downward.py` driver at about 0.27 s per call would have afforded about 15 "
             "calls in the paper's 4 s, so at this scale POrTAL gets, if anything, less planning per action "
             "than the paper's did (the grid module gives the measurements; the table below gives the work "
             "per action measured in these episodes).",
             "- **Episodes**: episode i of a setting uses seed i for the scenario variant (which candidate "
             "locations, from the uncertainty generator), the true world and the solver's RNG, so every "
             "algorithm meets the same worlds and differences are paired. The measure is the episode's cost "
             "(the sum of its actions' costs, its steps where every action costs 1). The step limit is "
             f"{', '.join(map(str, steps))}; an episode that hits it counts with what it spent until then, "
             "which favours the algorithm that failed, and the goal column says how often.",
             f"- **The command**, which runs only what is missing from `docs/results/{folder_name}/`: `{RESUME}` "
             "(or with `--cluster tcp://HOST:8786`, README \"On a cluster\"). Then `python -m "
             "bench.results_doc` rewrites this doc and its plots.", ""]
    if data.runs:
        lines += ["Runs recorded in `runs.jsonl` (a run writes its line when it finishes or is interrupted; one "
                  "killed outright writes none, its episodes are in the results all the same):", ""]
        ended = {True: "interrupted", False: "finished"}
        rows = [[str(r.get("started", "-"))[:10], str(r.get("cpus", "-")), str(r.get("jobs", "-")),
                 str(r.get("commit", "-")), str(r.get("ran", "-")), str(r.get("seconds", "-")),
                 ended.get(r.get("interrupted"), "-")] for r in data.runs]
        lines += gd.table(["started", "CPUs", "parallel episodes", "commit", "tasks run", "seconds", "ended"],
                          rows) + [""]
    else:
        lines += ["The results folder has no `runs.jsonl` (each run's machine, date and commit, written by "
                  "`portal bench`): the first episodes were measured on 2 cores with `--jobs 2` and committed "
                  "on 2026-12-15 without it. Commit it with the results so this doc can say where and when "
                  "each run ran.", ""]
    if data.outside:
        kinds = sorted({r["cell"].rsplit("/max", 1)[0] for r in data.outside})
        lines += [f"Not counted: {plural(len(data.outside), 'record')} of cells or episodes outside the grid "
                  f"as planned (e.g. another budget scale): {', '.join(kinds[:6])}"
                  + (" ..." if len(kinds) > 6 else "") + ".", ""]
    if data.bad_lines:
        lines += [f"{plural(data.bad_lines, 'unreadable line')} in the JSONL files skipped (a torn last line "
                  "after a kill).", ""]
    return lines


def _by_column(data: Data) -> dict[str, list[Cell]]:
    out: dict[str, list[Cell]] = {}
    for c in data.grid.cells:
        out.setdefault(column(c), []).append(c)
    return out


def coverage(data: Data) -> list[str]:
    g = data.grid
    k = g.default_episodes
    cols = _by_column(data)
    done = sum(len(data.records(c)) for c in g.cells)
    refs_done = sum(len(r.current) for r in data.refs.values())
    refs_again = sum(len(r.outdated) for r in data.refs.values())
    again = (f" ({refs_again} more were made before the exact search ran at every N and kept its interval, and "
             "are to rerun: \"k to rerun\" below)") if refs_again else ""
    lines = ["## Coverage: what has run, against the plan", "",
             f"{done} of {len(g.cells) * k} episodes have run ({sum(1 for c in g.cells if data.records(c))} of "
             f"{len(g.cells)} cells have at least one), and {refs_done} of {len(g.settings) * k} scenario "
             f"variants' references{again}. Every cell of the grid is in the table below, with its episodes run of "
             f"{k} (blank: the cell is not in that setting's plan).", ""]
    header = ["domain", "variance", "N"] + [short(cs[0]) for cs in cols.values()] + ["references"]
    stopped = {c.key for c in g.cells if len(data.records(c)) < k and data.stopped(c)}
    rows = []
    for s in sorted(g.settings, key=setting_order):
        row = [s.domain, s.variance, str(s.locations)]
        for cs in cols.values():
            mine = [c for c in cs if c.setting == s]
            row.append((f"{len(data.records(mine[0]))}/{k}" + (" (stopped)" if mine[0].key in stopped else ""))
                       if mine else "")
        ref = data.refs[s.key]
        row.append(f"{len(ref.current)}/{k}" + (f" ({len(ref.outdated)} to rerun)" if ref.outdated else ""))
        rows.append(row)
    lines += gd.table(header, rows) + [""]
    if g.limit_stop:
        limits = ", ".join(map(str, sorted({c.max_steps for c in g.cells})))
        lines += [f"(stopped): the cell's first {g.limit_stop} episodes all ended at the {limits}-step limit "
                  f"without the goal, so the rest are not run (`LIMIT_STOP_EPISODES` in "
                  "`portal_service/evaluation/grid.py`): each would cost (5 + limit) x its budget and most likely "
                  f"end at the limit again. {plural(len(stopped), 'cell')} stopped so far.", ""]
    lines += _partial(data, cols, stopped)

    # Time per episode and the machine time left.
    foresee = bool(g.limit_stop)  # a second estimate that assumes the step-limit rule will stop more cells
    lines += ["Measured wall seconds per episode, per algorithm and budget, and the machine time the rest "
              f"needs on {CORES} cores (`--jobs {CORES}`): the missing episodes of each algorithm/budget times its "
              "measured mean, or, where none has run, the run's a-priori guess (`Task.prior_seconds` in "
              "`portal_service/evaluation/run.py`: about (5 + 40 steps) x the budget, references by their "
              "number of worlds and the exact search's time limit). A missing episode counts at the mean of "
              "its own cell's episodes, else of its domain's in that column, else of the column's: where the "
              "episodes so far ran in only some settings (see the coverage table) the estimate is rough; "
              "POMCP's episodes that run to the "
              f"{', '.join(map(str, sorted({c.max_steps for c in g.cells})))}-step limit take about "
              "(5 + limit) x its budget. Cells stopped at the step limit need nothing more."
              + (f" The last column foresees the rule: a cell whose episodes so far all ended at the limit "
                 f"runs only its first {g.limit_stop}, as it will if the next ones end there too; so the "
                 "machine time left lies between the two columns." if foresee else ""), ""]

    def mean(xs: list[float]) -> float | None:
        return sum(xs) / len(xs) if xs else None

    rows, total, total_if_stopping = [], 0.0, 0.0
    for col, cs in cols.items():
        recs = [r for c in cs for r in data.records(c)]
        secs = _wall_seconds(recs)
        missing = [(c, i) for c in cs if c.key not in stopped
                   for i in range(k) if i not in {r["episode"] for r in data.records(c)}]
        # The episodes the step-limit rule would leave out if the cell's next ones end at the limit too.
        at_limit_so_far = {c.key for c in cs if foresee and data.records(c)
                           and all(at_limit(r, c) for r in data.records(c))}
        spared = {(c.key, i) for c, i in missing if c.key in at_limit_so_far and i >= g.limit_stop}
        if secs:
            each = mean(secs)
            by_domain = {d: mean(_wall_seconds([r for c in cs if c.domain == d for r in data.records(c)])) or each
                         for d in {c.domain for c in cs}}
            by_cell = {c.key: mean(_wall_seconds(data.records(c))) or by_domain[c.domain] for c in cs}
            seconds = {(c.key, i): by_cell[c.key] for c, i in missing}
            basis = f"measured, {plural(len(secs), 'episode')}"
        else:
            seconds = {(c.key, i): Task("episode", c.setting, i, c).prior_seconds(g) for c, i in missing}
            each = sum(seconds.values()) / len(missing) if missing else math.nan
            basis = "a-priori guess"
        left = sum(seconds.values())
        left_if_stopping = sum(v for key, v in seconds.items() if key not in spared)
        limit = sum(1 for r in recs if not r["reached_goal"])
        total += left
        total_if_stopping += left_if_stopping
        rows.append([short(cs[0]), f"{len(recs)}/{len(cs) * k}", gd.fmt(each, 1), basis,
                     f"{limit}/{len(recs)}" if recs else "-", hours(left / CORES)]
                    + ([hours(left_if_stopping / CORES)] if foresee else []))
    ref_missing = [(s, i) for s in g.settings for i in range(k)
                   if i not in {int(r["seed"]) for r in data.refs[s.key].current}]
    ref_left = sum(Task("references", s, i).prior_seconds(g) for s, i in ref_missing)
    total += ref_left
    total_if_stopping += ref_left
    rows.append(["references", f"{refs_done}/{len(g.settings) * k}", "-", "a-priori guess", "-",
                 hours(ref_left / CORES)] + ([hours(ref_left / CORES)] if foresee else []))
    rows.append(["**all**", f"{done + refs_done}/{(len(g.cells) + len(g.settings)) * k}", "", "", "",
                 f"**{hours(total / CORES)}**"] + ([f"**{hours(total_if_stopping / CORES)}**"] if foresee else []))
    lines += gd.table(["algorithm and budget", "episodes run", "wall s per episode", "basis",
                       "episodes that missed the goal", f"machine time left on {CORES} cores"]
                      + ([f"if the cells at the limit so far stop at {g.limit_stop}"] if foresee else []),
                      rows) + [""]
    return lines


def _wall_seconds(records: list[dict]) -> list[float]:
    return [x for x in (r.get("wall_seconds", r.get("seconds")) for r in records) if x is not None]


def _partial(data: Data, cols: dict[str, list[Cell]], stopped: set[str]) -> list[str]:
    """Why some cells hold fewer episodes than planned and are not stopped: which columns, how many
    episodes each has, and how many of theirs ran to the step limit (the cost that left them partial)."""
    k = data.grid.default_episodes
    parts = []
    for cs in cols.values():
        partial = [c for c in cs if 0 < len(data.records(c)) < k and c.key not in stopped]
        if not partial:
            continue
        runs = sorted(len(data.records(c)) for c in partial)
        recs = [(r, c) for c in partial for r in data.records(c)]
        limit = sum(1 for r, c in recs if at_limit(r, c))
        wall = _wall_seconds([r for r, _ in recs])
        spread = f"{runs[0]}" if runs[0] == runs[-1] else f"{runs[0]} to {runs[-1]}"
        parts.append(f"{short(cs[0])}: {plural(len(partial), 'cell')} with {spread} of {k} episodes, "
                     f"{limit} of whose {len(recs)} ended at the step limit without the goal"
                     + (f", {gd.fmt(sum(wall) / len(wall), 0)} s per episode" if wall else ""))
    if not parts:
        return []
    limits = ", ".join(map(str, sorted({c.max_steps for c in data.grid.cells})))
    return ["A cell with fewer than "
            f"{k} episodes and no \"(stopped)\" is partial: the runs go episode by episode (every cell's i-th "
            "before any cell's (i + 1)-th) and were stopped before the rest. The partial cells, and what "
            f"makes them costly: {'; '.join(parts)}. An episode at the {limits}-step limit takes about "
            "(5 + limit) x its budget, so these are the cells too costly to finish in the machine time the grid "
            "has had; the table below gives the machine time they still need, and the grid's command resumes "
            "them. Each comparison below uses the paired episodes both cells have and says how many.", ""]


def _cell_text(recs: list[dict], field: str = "cost") -> str:
    if not recs:
        return "-"
    goal = sum(1 for r in recs if r["reached_goal"])
    return f"{claims.stat_text([r[field] for r in recs])} (goal {goal}/{len(recs)})"


def result_tables(data: Data) -> list[str]:
    g = data.grid
    cols = {col: cs for col, cs in _by_column(data).items() if any(data.records(c) for c in cs)}
    ran = [s for s in sorted(g.settings, key=setting_order) if any(data.records(c) for c in g.cells if c.setting == s)]
    lines = ["## The figures", ""]
    if not ran:
        return lines + ["No episodes have run yet.", ""]
    lines += ["Cost to the goal per setting (its steps where every action costs 1), mean ± standard error over "
              "the episodes run (the mean alone for one episode), and how many reached the goal within the step "
              "limit. Settings with no episode yet are left out here; the coverage table above lists them.", ""]

    def wide(field: str) -> list[str]:
        rows = []
        for s in ran:
            row = [setting_text(s)]
            for cs in cols.values():
                mine = [c for c in cs if c.setting == s]
                row.append(_cell_text(data.records(mine[0]), field) if mine else "")
            rows.append(row)
        return gd.table(["setting"] + [short(cs[0]) for cs in cols.values()], rows)

    lines += wide("cost") + [""]
    if any(r["cost"] != r["steps"] for c in g.cells for r in data.records(c)):
        lines += ["Steps (the ward's actions have costs, so its steps differ from its cost):", ""] + wide("steps") + [""]

    lines += ["Every cell that has run, with its work per action (Fast Downward searches actually run, not "
              "cache hits, and tree iterations, the first action's included), move reversals (a move straight "
              "back where the robot came from) and elevator rides (one floor to the other) per episode:", ""]
    rows = []
    for s in ran:
        for c in (c for c in g.cells if c.setting == s):
            recs = data.records(c)
            if not recs:
                continue
            n = len(recs)
            rides = (f"{sum(claims.elevator_rides(r.get('actions', [])) for r in recs) / n:.1f}"
                     if s.domain == "elevator" else "-")
            cr = data.cells[c.key]
            rows.append([setting_text(s), short(c), str(n), claims.stat_text([r["cost"] for r in recs]),
                         claims.stat_text([r["steps"] for r in recs]),
                         f"{sum(1 for r in recs if r['reached_goal'])}/{n}",
                         f"{sum(claims.reversals(r.get('actions', [])) for r in recs) / n:.1f}", rides,
                         gd.fmt(cr.mean_of("searches_per_action"), 2), gd.fmt(cr.mean_of("iterations_per_action"), 0),
                         gd.fmt(cr.mean_of("wall_seconds"), 1)])
    lines += gd.table(["setting", "cell", "episodes", "cost", "steps", "goal", "reversals", "elevator rides",
                       "searches/action", "iterations/action", "wall s/episode"], rows) + [""]

    refs = [(s, data.refs[s.key]) for s in sorted(g.settings, key=setting_order) if data.refs[s.key].records]
    lines += ["### References", ""]
    if not refs:
        lines += [f"No reference values yet (`bounds.jsonl` has none of the {len(g.settings) * g.default_episodes} "
                  "planned): they run after each round of episodes.", ""]
    else:
        lines += ["Per scenario variant, in cost: the optimal plan in the true world (a clairvoyant robot, a lower "
                  "bound per episode), the clairvoyant expectation over all worlds, and "
                  + report.references_lead(g), ""]
        rows = [[setting_text(s), str(len(r.records)), r.world_optimal.text(),
                 r.clairvoyant.text(2) if r.clairvoyant.n else "-", *report.exact_columns(r)] for s, r in refs]
        lines += gd.table(["setting", "variants", "optimal plan in the true world", "clairvoyant expectation",
                           "exact: solved/attempted", "exact optimum: expected", "exact policy in the true world",
                           "[mean lower, mean upper]", "stopped by"], rows) + [""]
        lines += ["The grid's variant i is scenario seed i, as it is in `bench/expected_steps.py`'s rows, so the "
                  "office and elevator N = 4 optima that [limit.md](limit.md) searched without the grid's limit "
                  "(10 to 20 minutes a variant at most) are those of the same problems as the intervals above.", ""]
    return lines


# ---- plots ---------------------------------------------------------------------------------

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


# ---- the claims ----------------------------------------------------------------------------

PORTAL_S, PORTAL_L = "portal/0.25s", "portal/1s"
POMCPS = (("pomcp/0.25s", "pomcp/1s", "POMCP"), (f"pomcp/0.25s{TUNED}", f"pomcp/1s{TUNED}", "POMCP (tuned c)"))


def headline(t: dict, holds: bool, fails: bool) -> str:
    if not t["judged"]:
        if not t["most"]:
            return "not judged yet: no paired episode"
        return f"not judged yet: at most {plural(t['most'], 'paired episode')} per setting"
    part = f" (in the {t['judged']} of {t['all']} settings judged so far)"
    if fails:
        return "does not hold as stated" + part
    return ("holds" if holds else "undecided") + part


def claim_1(data: Data) -> list[str]:
    settings = settings_of(data)
    lines = []
    verdicts = []
    for budget, name in ((PORTAL_S, "POrTAL 0.25 s"), (PORTAL_L, "POrTAL 1 s")):
        comps = [compare(data, s, budget, "ffreplan/-") for s in settings]
        t = tally(comps)
        elev = tally([c for c in comps if c.setting.domain == "elevator"])
        verdicts.append((name, t, elev))
    fails = any(t["B"] for _, t, _ in verdicts)
    holds = all(t["judged"] and not t["B"] and e["judged"] and len(e["A"]) == e["judged"] for _, t, e in verdicts)
    lines += [f"### 1. POrTAL is at least as good as FF-Replan in every setting, and clearly better in the elevator "
              f"domain — **{headline(verdicts[0][1], holds, fails)}**", "",
              "Rule: the claim fails where FF-Replan is cheaper by 2 SE or more; its second half holds where "
              "POrTAL is cheaper by 2 SE or more in every elevator setting judged.", ""]
    for name, t, elev in verdicts:
        lines.append(f"- {name} − FF-Replan: {tally_text(t, 'POrTAL', 'FF-Replan')}; elevator: "
                     + (f"POrTAL cheaper by 2 SE or more in {len(elev['A'])} of {elev['judged']} judged"
                        if elev["judged"] else "not judged yet") + ".")
    lines += ["", "Paired differences in cost (negative: POrTAL cheaper), mean ± SE (paired episodes):", ""]
    lines += comparison_table(data, settings, [(PORTAL_S, "ffreplan/-", "POrTAL 0.25 s", "FF-Replan"),
                                               (PORTAL_L, "ffreplan/-", "POrTAL 1 s", "FF-Replan")]) + [""]
    return lines


def claim_2(data: Data) -> list[str]:
    lines = ["### 2. POrTAL beats POMCP more strongly at low variance than at high; at high variance POMCP "
             "overtakes it only as the number of locations grows", "",
             "Judged against the paper's POMCP (c = 0.1) and the tuned one, at equal budget. Rule: the first half "
             "holds where POrTAL's margin (POrTAL − POMCP) at low variance is below its margin at high variance by "
             "2 SE of the difference or more, for the same domain, N and budget; it fails where it is above by as "
             "much. The second half fails where POMCP is cheaper by 2 SE at low variance, or, at high variance, at "
             "an N no larger than one where POrTAL is cheaper by 2 SE.", ""]
    for small, large, pname in POMCPS:
        trend_rows, better, worse, most = [], 0, 0, 0
        second_fails = []
        for domain in dict.fromkeys(s.domain for s in data.grid.settings):
            for n in sorted({s.locations for s in data.grid.settings}):
                for mine, theirs, bname in ((PORTAL_S, small, "0.25 s"), (PORTAL_L, large, "1 s")):
                    lo = compare(data, Setting(domain, n, "low"), mine, theirs)
                    hi = compare(data, Setting(domain, n, "high"), mine, theirs)
                    most = max(most, min(lo.n, hi.n))
                    if lo.judged and hi.judged:
                        d, se = lo.mean - hi.mean, math.hypot(lo.se, hi.se)
                        word = "stronger at low" if d + 2 * se < 0 else "stronger at high" if d - 2 * se > 0 else "within 2 SE"
                        better += word == "stronger at low"
                        worse += word == "stronger at high"
                        trend_rows.append([f"{domain} N={n}", bname, lo.text(), hi.text(), f"{d:+.1f} ± {se:.1f}", word])
            for mine, theirs in ((PORTAL_S, small), (PORTAL_L, large)):
                lows = [compare(data, s, mine, theirs) for s in settings_of(data, [domain], ["low"])]
                highs = [compare(data, s, mine, theirs) for s in settings_of(data, [domain], ["high"])]
                second_fails += [c for c in lows if c.outcome == "B"]
                pomcp_wins = [c.setting.locations for c in highs if c.outcome == "B"]
                portal_wins = [c.setting.locations for c in highs if c.outcome == "A"]
                if pomcp_wins and portal_wins and min(pomcp_wins) <= max(portal_wins):
                    second_fails += [c for c in highs if c.outcome == "B"]
        judged = len(trend_rows)
        if not judged:
            head = ("not judged yet: no domain and N has 2 paired episodes at both low and high variance "
                    f"(at most {plural(most, 'paired episode')} at both)")
        elif worse or second_fails:
            head = "does not hold as stated"
        elif better:
            head = "holds"
        else:
            head = "undecided"
        lines += [f"**Against {pname}: {head}.**", ""]
        comps = [compare(data, s, m, t) for s in settings_of(data) for m, t in ((PORTAL_S, small), (PORTAL_L, large))]
        t = tally(comps)
        lines.append(f"- POrTAL − {pname} at equal budget, over settings and both budgets: "
                     f"{tally_text(t, 'POrTAL', pname).replace('settings', 'comparisons')}.")
        if judged:
            lines.append(f"- Margin at low against high variance: stronger at low in {better} of {judged}, "
                         f"stronger at high in {worse}.")
            if second_fails:
                lines.append(f"- POMCP cheaper where the second half says it should not be: {where(second_fails)}.")
            lines += ["", *gd.table(["domain and N", "budget", "low: POrTAL − POMCP", "high: POrTAL − POMCP",
                                     "low − high", "margin"], trend_rows)]
        lines.append("")
    lines += ["Paired differences per setting (negative: POrTAL cheaper):", ""]
    lines += comparison_table(data, settings_of(data),
                              [(PORTAL_S, POMCPS[0][0], "POrTAL 0.25 s", "POMCP 0.25 s"),
                               (PORTAL_L, POMCPS[0][1], "POrTAL 1 s", "POMCP 1 s"),
                               (PORTAL_S, POMCPS[1][0], "POrTAL 0.25 s", "POMCP (tuned c) 0.25 s"),
                               (PORTAL_L, POMCPS[1][1], "POrTAL 1 s", "POMCP (tuned c) 1 s")]) + [""]
    return lines


# The settings Section IV names for claim 3: (domain, variance).
CLAIM_3_SETTINGS = (("office", "low"), ("elevator", "low"), ("office", "medium"), ("office", "high"))


def claim_3(data: Data) -> list[str]:
    lines = ["### 3. POrTAL with the small budget beats POMCP with the large one (office and elevator at low "
             "variance, office at medium, much of office at high)", "",
             "POrTAL at 0.25 s (the paper's 4 s) against POMCP at 1 s (16 s). Rule: it fails where POMCP is cheaper "
             "by 2 SE or more in a named setting; it holds where POrTAL is cheaper by 2 SE or more in every judged "
             "office and elevator low and office medium setting and in most judged office high ones.", ""]
    for _small, large, pname in POMCPS:
        groups = {(d, v): tally([compare(data, s, PORTAL_S, large) for s in settings_of(data, [d], [v])])
                  for d, v in CLAIM_3_SETTINGS}
        judged = sum(t["judged"] for t in groups.values())
        most = max(t["most"] for t in groups.values())
        fails = any(t["B"] for t in groups.values())
        strict = all(len(t["A"]) == t["judged"] for (d, v), t in groups.items() if (d, v) != ("office", "high"))
        high = groups[("office", "high")]
        holds = judged and strict and (not high["judged"] or 2 * len(high["A"]) > high["judged"])
        if not judged:
            head = f"not judged yet: at most {plural(most, 'paired episode')} per setting"
        else:
            head = "does not hold as stated" if fails else "holds where judged" if holds else "undecided"
        lines += [f"**Against {pname} at 1 s: {head}.**", ""]
        for (d, v), t in groups.items():
            lines.append(f"- {d}, {v} variance: {tally_text(t, 'POrTAL 0.25 s', pname + ' 1 s')}.")
        others = tally([compare(data, s, PORTAL_S, large) for s in settings_of(data)
                        if (s.domain, s.variance) not in CLAIM_3_SETTINGS])
        lines += [f"- The other settings (not named by the claim): {tally_text(others, 'POrTAL 0.25 s', pname + ' 1 s')}.",
                  ""]
    lines += ["Paired differences per setting (negative: POrTAL cheaper):", ""]
    lines += comparison_table(data, settings_of(data),
                              [(PORTAL_S, POMCPS[0][1], "POrTAL 0.25 s", "POMCP 1 s"),
                               (PORTAL_S, POMCPS[1][1], "POrTAL 0.25 s", "POMCP (tuned c) 1 s")]) + [""]
    return lines


def claim_4(data: Data) -> list[str]:
    g = data.grid
    settings = settings_of(data)
    pairs = [(PORTAL_L, PORTAL_S, "POrTAL"), (POMCPS[0][1], POMCPS[0][0], "POMCP"),
             (POMCPS[1][1], POMCPS[1][0], "POMCP (tuned c)")]
    tallies = [(name, tally([compare(data, s, big, small) for s in settings])) for big, small, name in pairs]
    t = tallies[0][1]
    head = headline(t, bool(t["A"]) and not t["B"], bool(t["B"]))
    budgets = sorted({c.budget_seconds for c in g.time_comparison})
    groups = sorted({c.setting for c in g.time_comparison}, key=setting_order)
    flat = {s: flattening(data, s, budgets) for s in groups}
    ft = tally(list(flat.values()))
    flat_head = headline(ft, bool(ft["A"]) and not ft["B"], bool(ft["B"]))
    bottom, top = f"{budgets[0]:g} → {budgets[1]:g} s", f"{budgets[-2]:g} → {budgets[-1]:g} s"
    lines = ["### 4. POrTAL improves with more time, with diminishing returns at the top of the range — "
             f"**more time: {head}; diminishing returns: {flat_head}**", "",
             "Rule for more time: it fails where the larger budget costs more by 2 SE or more; it holds where the "
             "larger budget is cheaper by 2 SE or more somewhere and dearer nowhere. The paper says the same of "
             "POMCP; its figures are beside. Rule for diminishing returns, in the Time Comparison's settings: per "
             f"episode run at all four end budgets, what the top doubling ({top}) saves minus what the bottom one "
             f"({bottom}) saves; they hold where that is negative by 2 SE or more somewhere and positive by as "
             "much nowhere, and fail where it is positive by 2 SE.", ""]
    for name, tt in tallies:
        lines.append(f"- {name} 1 s − 0.25 s: {tally_text(tt, 'the larger budget', 'the smaller')}.")
    if ft["judged"]:
        lines.append(f"- POrTAL's top doubling against its bottom one: judged in {ft['judged']} of {ft['all']} "
                     f"settings: the top saves less by 2 SE or more in {len(ft['A'])}, within 2 SE in "
                     f"{len(ft['tie'])}, the top saves more in {len(ft['B'])}"
                     + (f" ({where(ft['B'])})" if ft["B"] else "") + ".")
    else:
        lines.append(f"- POrTAL's top doubling against its bottom one: {tally_text(ft, '', '')}.")
    lines += ["", "Paired differences per setting (negative: more time cheaper):", ""]
    lines += comparison_table(data, settings, [(big, small, f"{name} 1 s", "0.25 s") for big, small, name in pairs])
    lines += ["", "**The Time Comparison**: POrTAL's cost at each budget (mean ± SE, episodes), each doubling's "
              "paired difference (negative: the doubling helped), and the top doubling's saving minus the bottom "
              "one's (negative: diminishing returns).", ""]
    rows, steps_seen = [], defaultdict(list)
    for s in groups:
        by_budget = {c.budget_seconds: c for c in g.time_comparison if c.setting == s}
        row = [setting_text(s)]
        for b in budgets:
            recs = data.records(by_budget[b]) if b in by_budget else []
            row.append(f"{claims.stat_text([r['cost'] for r in recs])} ({len(recs)})" if recs else "-")
        for lo, hi in zip(budgets, budgets[1:]):
            c = compare(data, s, f"portal/{hi:g}s", f"portal/{lo:g}s")
            row.append(c.text() if c.n else "-")
            if c.judged:
                steps_seen[(lo, hi)].append(c)
        row += [flat[s].text(), flat[s].verdict()]
        rows.append(row)
    lines += gd.table(["setting"] + [f"{b:g} s" for b in budgets]
                      + [f"{lo:g} → {hi:g} s" for lo, hi in zip(budgets, budgets[1:])]
                      + ["top − bottom saving (episodes)", "verdict"], rows) + [""]
    if steps_seen:
        gains = [f"{lo:g} → {hi:g} s: mean {sum(c.mean for c in cs) / len(cs):+.1f} over {plural(len(cs), 'setting')}"
                 for (lo, hi), cs in sorted(steps_seen.items())]
        lines += ["Each doubling judged so far (mean of the settings' paired differences): "
                  + "; ".join(gains) + ".", ""]
    else:
        lines += ["No doubling has 2 paired episodes in any setting yet.", ""]
    return lines


def hindsight_dithering(data: Data) -> list[str]:
    """Hindsight's cells stopped at the step limit, and how often a move there goes straight back,
    beside the other algorithms in the same settings: the random walk its docstring predicts
    (``portal_service/solvers/hindsight.py``) where the posterior is split."""
    g = data.grid
    settings = sorted({c.setting for c in g.cells if c.algo == "hindsight" and data.stopped(c)}, key=setting_order)
    if not settings:
        return []
    per_column: dict[str, list[int]] = {}  # column -> [reversals, actions, goals, episodes]
    for c in g.cells:
        if c.setting in settings:
            tally = per_column.setdefault(short(c), [0, 0, 0, 0])
            for r in data.records(c):
                tally[0] += claims.reversals(r.get("actions", []))
                tally[1] += len(r.get("actions", []))
                tally[2] += bool(r["reached_goal"])
                tally[3] += 1
    shares = [f"{name} {100 * rev / acts:.0f} (goal {goals}/{n})"
              for name, (rev, acts, goals, n) in per_column.items() if acts]
    return ["- **Hindsight random-walks where the posterior is split.** It values acting as if the world were "
            "revealed after one step, so a sense is never worth its step, and with fresh samples each decision "
            "the mean distance's best move flips back and forth (`portal_service/solvers/hindsight.py`). Its "
            f"cells stopped at the step limit are {', '.join(setting_text(s) for s in settings)}; there, moves "
            "straight back per 100 actions: " + "; ".join(shares) + "."]


def mechanisms(data: Data) -> list[str]:
    return ["## What the earlier runs taught, still true", "",
            "- **POMCP with c = 0.1 is nearly greedy here.** Returns are near -30 and UCB1's bonus with c = 0.1 is "
            "tiny beside them, so after the first noisy rollouts one root action takes almost every simulation; "
            "its random rollouts rarely carry an item to its goal, and its episodes are dithering walks (the "
            "reversals column). The tuned c (`exploration=auto`) sets c from the range of returns, as Silver "
            "and Veness did; the paper's shaping and c = 0.1 are kept in the other POMCP cells.",
            "- **POrTAL's reversals** (a move straight back) come from optimistic young branches: a branch "
            "inserted by one plan carries that plan's determinized cost, one explored further has planned for its "
            "surprises and looks worse, so under `choose=value` fresh branches won the root's argmax. More time "
            "helped exactly there. `choose=visits`, the default now, chooses the most visited root action "
            "instead; the reversals column says how often it still happens."] + hindsight_dithering(data) + [""]


def build(folder: Path, doc: Path, figures: Path, draw: bool, costs: Path | None = None) -> str:
    """The doc; ``costs`` holds the expected-cost rows (by default the results folder's parent,
    where ``docs/results/paper`` has them)."""
    data = load(folder)
    if draw:
        draw_plots(data, figures)
    lines = [f"<!-- generated by python -m bench.results_doc from docs/results/{folder.name}/ and "
             f"docs/results/{limit_doc.EXPECTED_COST}: do not edit; "
             "edit the script's templates or add data, then rerun it -->",
             "# Results: the paper's evaluation, rerun on this machine", "",
             "What was run, how much of it so far, what it found, and a verdict on each of the paper's four claims "
             "(Section IV) with its numbers. Everything below is generated by `python -m bench.results_doc` from "
             f"the results committed under `docs/results/{folder.name}/` and the expected-cost rows beside it; "
             "a verdict's words are a template, its "
             "numbers are the data's, and a comparison with fewer than 2 paired episodes is not judged.", ""]
    lines += what_changed() + what_was_run(data, folder.name) + coverage(data) + result_tables(data)
    lines += plots(data, figures, doc)
    lines += claims_every_world.section(costs if costs is not None else folder.parent)
    lines += ["## The paper's claims, one by one, on the grid's episodes", "",
              "Each comparison is the mean of per-episode differences in cost, A − B, with its standard error, over "
              "the episodes both cells have (episode i meets the same world in both); \"cheaper by 2 SE\" means the "
              "mean is at least two standard errors from 0. An episode at the step limit counts with what it spent.", "",
              "Read a verdict with its counts. The rules are strict: one setting of 45 beyond 2 SE the wrong way is "
              "enough for \"does not hold as stated\". Where two algorithms are in truth equal, a comparison still "
              "lands beyond 2 SE on a given side by chance, about 4 % of the time with 10 paired episodes and 9 % "
              "with 3 (Student's t with 9 and 2 degrees of freedom), so among 45 settings one or two such settings "
              "are what noise alone gives; the counts beside each verdict say how many went each way.", ""]
    lines += claim_1(data) + claim_2(data) + claim_3(data) + claim_4(data) + mechanisms(data)
    return "\n".join(lines).rstrip("\n") + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the doc differs from what the data give")
    ap.add_argument("--results", type=Path, default=gd.REPO / "docs" / "results" / "paper")
    ap.add_argument("--doc", type=Path, default=gd.REPO / "docs" / "RESULTS.md")
    ap.add_argument("--figures", type=Path, default=gd.REPO / "docs" / "results")
    ap.add_argument("--costs", type=Path, default=gd.REPO / "docs" / "results",
                    help="the folder of the expected-cost-*.jsonl rows")
    args = ap.parse_args()
    if not args.results.is_dir():
        raise gd.DocError(f"{args.results}: no such folder")
    if not args.costs.is_dir():
        raise gd.DocError(f"{args.costs}: no such folder")
    text = build(args.results, args.doc, args.figures, draw=not args.check, costs=args.costs)
    return gd.write_or_check(args.doc, text, args.check)


if __name__ == "__main__":
    gd.run(main)
