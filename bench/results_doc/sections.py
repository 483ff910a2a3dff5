"""The doc's sections but the claims: what changed, what was run, the coverage and the time left,
the result tables, and what the earlier runs taught. Prose templates; every number comes from the
data or the grid module."""

from __future__ import annotations

import math
from fractions import Fraction

from bench import claims
from bench import generated_doc as gd
from bench.results_doc.data import (CORES, RESUME, Data, column, hours, plural, setting_order, setting_text,
                                    short)
from portal_service.evaluation import report
from portal_service.evaluation.grid import Cell
from portal_service.evaluation.run import Task, at_limit
from portal_service.solvers.hindsight import HindsightSettings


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
