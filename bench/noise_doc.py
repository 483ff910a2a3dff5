"""docs/NOISE.md from the noise grid's records: what a sensor that misses costs each planner.

    python -m bench.noise_doc [--results docs/results/noise] [--expected docs/results] [--check]

Two sources, each optional, and the page says which verdict rests on which:

- the expected cost over every world and several draws of the robot's noise
  (``bench.noise_expected``'s rows, every ``noise-expected-*.jsonl`` in ``--expected``): variant i
  is scored by E_i = sum_w P(w) mean_k cost_i(w, k), and planners are compared by the paired
  difference of E_i over the variants;
- the noise grid's sampled episodes (`portal bench --grid noise`, ``results.jsonl`` in
  ``--results``): episode i of every cell of a setting is the same variant, the same true world
  and the same robot noise stream (seed i), so costs are compared pair by pair.

The document, its verdicts and its plots (``docs/figures/noise-*.png``) are made from those
records alone; ``--check`` fails when the committed document is not what the committed records
give.
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from pathlib import Path

from bench.generated_doc import REPO, DocError, fmt, run, table, write_or_check
from bench.noise_expected import key as row_key
from portal_service.evaluation.store import results_file
from portal_service.journal_lines import read_lines

DOC = REPO / "docs" / "NOISE.md"
RESULTS = REPO / "docs" / "results" / "noise"
EXPECTED = REPO / "docs" / "results"
FIGURES = REPO / "docs" / "figures"
ALGOS = (("portal", "POrTAL"), ("pomcp", "POMCP (tuned c)"), ("ffreplan", "FF-Replan"), ("hindsight", "Hindsight"))
# A cliff: one 0.1 step of the miss rate raising POrTAL's mean cost by more than this share of
# its cost with a perfect sensor.
CLIFF = 0.30


def load(folder: Path) -> list[dict]:
    """The grid's records in ``folder`` (its results.jsonl as the grid reads it when it resumes:
    the first record of each cell and episode, a torn line skipped)."""
    return list(results_file(folder).values())


def _noise(rec: dict) -> tuple[float, float, float]:
    return tuple(rec.get("noise") or (0.0, 0.0, 0.0))


def _robot(rec: dict):
    robot = rec.get("robot_noise")
    return tuple(robot) if robot else None


def mean_se(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return math.nan, math.nan
    if len(xs) == 1:
        return xs[0], math.nan
    return statistics.fmean(xs), statistics.stdev(xs) / math.sqrt(len(xs))


def cell_text(recs: list[dict]) -> str:
    if not recs:
        return "-"
    m, se = mean_se([r["cost"] for r in recs])
    goals = sum(r["reached_goal"] for r in recs)
    return f"{goals}/{len(recs)}: {fmt(m, 1)} ± {fmt(se, 1)}"


def group(records: list[dict]):
    """(domain, N, noise, robot noise) -> algo -> episode -> record (POMCP: the tuned c only)."""
    out: dict = defaultdict(lambda: defaultdict(dict))
    for r in records:
        if r["algo"] == "pomcp" and r.get("settings", {}).get("exploration") != "auto":
            continue
        out[(r["domain"], r["locations"], _noise(r), _robot(r))][r["algo"]][r["episode"]] = r
    return out


def paired(a: dict, b: dict) -> tuple[float, float, int]:
    """Mean and SE of cost(a) - cost(b) over the episodes both ran."""
    both = sorted(set(a) & set(b))
    m, se = mean_se([a[e]["cost"] - b[e]["cost"] for e in both])
    return m, se, len(both)


def noise_label(noise, robot) -> str:
    miss, fa, fail = noise
    parts = [f"miss {miss:g}"]
    if fa:
        parts.append(f"false alarm {fa:g}")
    if fail:
        parts.append(f"fail {fail:g}")
    if robot:
        parts.append(f"robot's miss {robot[0]:g}")
    return ", ".join(parts)


def verdicts(groups) -> list[str]:
    lines = []
    # 1. POrTAL reaches the goal in every episode at miss <= 0.3.
    portal = [(k, r) for k, by in groups.items() for r in by.get("portal", {}).values() if k[3] is None]
    missed = [(k, r) for k, r in portal if not r["reached_goal"]]
    where = "; ".join(f"{k[0]} N={k[1]} {noise_label(k[2], None)} episode {r['episode']}" for k, r in missed[:6])
    lines.append(f"1. **POrTAL reaches the goal in every episode at miss <= 0.3**: "
                 f"{'holds' if portal and not missed else 'does not hold' if portal else 'not judged (no episodes)'}"
                 f" ({len(portal) - len(missed)} of {len(portal)} episodes{'; missed: ' + where if missed else ''}).")
    # 2. Its cost grows smoothly with the miss rate.
    cliffs, judged = [], 0
    for domain, n in sorted({(k[0], k[1]) for k in groups}):
        series = []
        for miss in (0.0, 0.1, 0.2, 0.3):
            recs = list(groups.get((domain, n, (miss, 0.0, 0.0), None), {}).get("portal", {}).values())
            series.append(mean_se([r["cost"] for r in recs])[0] if recs else None)
        if any(s is None for s in series) or not series[0]:
            continue
        judged += 1
        for lo, hi, miss in zip(series, series[1:], (0.1, 0.2, 0.3)):
            if hi - lo > CLIFF * series[0]:
                cliffs.append(f"{domain} N={n} at miss {miss:g} (+{hi - lo:.1f} on {series[0]:.1f})")
    lines.append(f"2. **POrTAL's cost grows smoothly with the miss rate** (no 0.1 step raises its mean cost by more "
                 f"than {CLIFF:.0%} of its cost with a perfect sensor): "
                 + ("not judged (no setting has all four miss rates)" if not judged else
                    "holds" if not cliffs else "does not hold") + f" ({judged} settings judged"
                 + (f"; cliffs: {'; '.join(cliffs)}" if cliffs else "") + ").")
    # 3 and 4. Cheaper than FF-Replan and POMCP by 2 SE in most settings.
    for number, (other, name) in enumerate((("ffreplan", "FF-Replan"), ("pomcp", "POMCP (tuned c)")), 3):
        better = worse = within = 0
        for k, by in groups.items():
            if k[3] is not None or "portal" not in by or other not in by:
                continue
            m, se, count = paired(by["portal"], by[other])
            if count < 2 or math.isnan(se):
                continue
            if m < -2 * se:
                better += 1
            elif m > 2 * se:
                worse += 1
            else:
                within += 1
        total = better + worse + within
        word = "not judged" if not total else "holds" if better > total / 2 else "does not hold"
        lines.append(f"{number}. **POrTAL is cheaper than {name} by 2 SE in most settings**: {word} (cheaper in {better}, "
                     f"within 2 SE in {within}, dearer in {worse} of {total} settings).")
    # 5. A robot noisier than its model.
    noisier = [r for k, by in groups.items() if k[3] is not None for r in by.get("portal", {}).values()]
    reached = sum(r["reached_goal"] for r in noisier)
    lines.append(f"5. **With the robot's sensor noisier than the model (0.3 against 0.1) POrTAL still reaches the "
                 f"goal**: {'holds' if noisier and reached == len(noisier) else 'does not hold' if noisier else 'not judged (no episodes)'}"
                 f" ({reached} of {len(noisier)} episodes).")
    return lines


def tables(groups) -> list[str]:
    out = []
    present = [a for a in ALGOS if any(a[0] in by for by in groups.values())]
    for domain in sorted({k[0] for k in groups}):
        out += ["", f"#### {domain}", ""]
        rows = []
        for k in sorted((k for k in groups if k[0] == domain), key=lambda k: (k[1], k[3] is not None, k[2])):
            by = groups[k]
            row = [str(k[1]), noise_label(k[2], k[3])] + [cell_text(list(by.get(a, {}).values())) for a, _ in present]
            diff = paired(by.get("portal", {}), by.get("ffreplan", {}))
            row.append("-" if diff[2] < 2 else f"{fmt(diff[0], 1, True)} ± {fmt(diff[1], 1)}")
            rows.append(row)
        out += table(["N", "noise"] + [n for _a, n in present] + ["POrTAL - FF-Replan"], rows)
    return out


def draw(groups, folder: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise DocError("the plots need matplotlib: scripts/setup.sh bench") from None
    domains = sorted({k[0] for k in groups})
    if not domains:
        return None
    fig, axes = plt.subplots(2, len(domains), figsize=(4 * len(domains), 6), squeeze=False)
    styles = {2: "-", 4: "--", 6: ":"}
    for col, domain in enumerate(domains):
        for algo, name in ALGOS:
            for n in sorted({k[1] for k in groups if k[0] == domain}):
                xs, costs, goals = [], [], []
                for miss in (0.0, 0.1, 0.2, 0.3):
                    recs = list(groups.get((domain, n, (miss, 0.0, 0.0), None), {}).get(algo, {}).values())
                    if recs:
                        xs.append(miss)
                        costs.append(mean_se([r["cost"] for r in recs])[0])
                        goals.append(sum(r["reached_goal"] for r in recs) / len(recs))
                if xs:
                    color = f"C{[a for a, _ in ALGOS].index(algo)}"
                    axes[0][col].plot(xs, costs, styles.get(n, "-"), color=color, marker="o",
                                      label=f"{name} N={n}")
                    axes[1][col].plot(xs, goals, styles.get(n, "-"), color=color, marker="o")
        axes[0][col].set_title(domain)
        axes[0][col].set_ylabel("mean cost")
        axes[1][col].set_ylabel("goal rate")
        axes[1][col].set_xlabel("sensor miss rate")
        axes[1][col].set_ylim(-0.05, 1.05)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / FIGURE
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


FIGURE = "noise-cost-and-goal.png"


def load_expected(folder: Path) -> list[dict]:
    """Every row of every ``noise-expected-*.jsonl`` in ``folder``, in file and line order; a row
    repeated (a resumed run) counts once."""
    rows, seen = [], set()
    for path in sorted(folder.glob("noise-expected-*.jsonl")):
        for row in read_lines(path).entries:
            key = row_key(row)
            if key not in seen:
                seen.add(key)
                rows.append(row)
    return rows


def expected_groups(rows: list[dict]):
    """(setting, miss, robot's miss or -1: the model's) -> algo label -> variant -> row."""
    out: dict = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        out[(r["setting"], r["miss"], r.get("robot_miss", -1))][r["algo"]][r["variant"]] = r
    return out


def miss_text(miss: float, robot: float) -> str:
    """The model's miss rate, and the robot's where it is another (-1: the model's)."""
    return f"{miss:g}" if robot < 0 else f"{miss:g} (robot's {robot:g})"


def _paired_expected(a: dict, b: dict) -> tuple[float, float, int]:
    both = sorted(set(a) & set(b))
    m, se = mean_se([a[v]["expected"] - b[v]["expected"] for v in both])
    return m, se, len(both)


def expected_section(rows: list[dict]) -> list[str]:
    if not rows:
        return ["No expected-cost rows are committed yet (run `python -m bench.noise_expected --rows "
                "docs/results/noise-expected-<date>.jsonl`)."]
    groups = expected_groups(rows)
    algos = sorted({r["algo"] for r in rows}, key=lambda a: (not a.startswith("portal"), a))
    portal = next((a for a in algos if a.startswith("portal")), None)
    others = [a for a in algos if a != portal]
    draws = sorted({r["draws"] for r in rows})
    episodes = sum(r["episodes"] for r in rows)
    out = [f"`python -m bench.noise_expected` ({len(rows)} rows, {episodes} episodes; "
           f"{', '.join(str(d) for d in draws)} noise draws per world): each variant i of a setting is run in "
           "every one of its worlds w with solver seed i and the robot's noise drawn from each of the draws' "
           "streams, and scored by its expected cost E_i = sum_w P(w) mean_k cost_i(w, k). A cell reads "
           "`mean E over the variants ± SE (goals/episodes)`; a difference is paired by variant. "
           "Iteration budgets make every row the same on any machine.", ""]
    header = ["setting", "miss"] + algos + [f"{portal} - {o}" for o in others if portal]
    body = []
    verdict_rows = {o: [0, 0, 0] for o in others}  # cheaper, within, dearer
    missed = []
    noisier = []  # (setting, miss text, goals, episodes) of POrTAL on a robot noisier than its model
    for (setting, miss, robot) in sorted(groups):
        by = groups[(setting, miss, robot)]
        row = [setting, miss_text(miss, robot)]
        for a in algos:
            recs = list(by.get(a, {}).values())
            if not recs:
                row.append("-")
                continue
            m, se = mean_se([r["expected"] for r in recs])
            goals, eps = sum(r["goals"] for r in recs), sum(r["episodes"] for r in recs)
            row.append(f"{fmt(m, 2)} ± {fmt(se, 2)} ({goals}/{eps})")
            if a == portal and goals < eps:
                missed.append(f"{setting} miss {miss_text(miss, robot)}: {eps - goals} of {eps}")
            if a == portal and robot > miss:
                noisier.append((setting, miss_text(miss, robot), goals, eps))
        for o in others:
            if not portal:
                continue
            m, se, count = _paired_expected(by.get(portal, {}), by.get(o, {}))
            row.append("-" if count < 2 else f"{fmt(m, 2, True)} ± {fmt(se, 2)}")
            if count >= 2 and not math.isnan(se):
                verdict_rows[o][0 if m < -2 * se else 2 if m > 2 * se else 1] += 1
        body.append(row)
    out += table(header, body)
    out += ["", "Verdicts from the expectation:", ""]
    if portal:
        eps = sum(r["episodes"] for r in rows if r["algo"] == portal)
        out.append(f"- **{portal} reaches the goal in every world and noise draw**: "
                   + ("holds" if not missed else "does not hold") + f" ({eps} episodes"
                   + (f"; missed: {'; '.join(missed)}" if missed else "") + ").")
        for o in others:
            better, within, worse = verdict_rows[o]
            total = better + within + worse
            out.append(f"- **{o} is never cheaper than {portal} in expectation by 2 SE**: "
                       + ("not judged" if not total else "holds" if not worse else "does not hold")
                       + f" ({portal} cheaper by 2 SE in {better}, within 2 SE in {within}, dearer by 2 SE in "
                       f"{worse} of {total} settings).")
        if noisier:
            goals, eps = sum(n[2] for n in noisier), sum(n[3] for n in noisier)
            out.append(f"- **{portal} reaches the goal on a robot noisier than its model**: "
                       + ("holds" if goals == eps else "does not hold")
                       + f" ({goals} of {eps} episodes in {len(noisier)} settings: "
                       + "; ".join(f"{n[0]} miss {n[1]}" for n in noisier) + ").")
    return out


def coverage(records: list[dict]) -> str:
    """What the grid's records hold so far, per planner: its episodes and the Ns they are at."""
    parts = []
    for algo, name in ALGOS:
        mine = [r for r in records if r["algo"] == algo]
        if mine:
            ns = ", ".join(str(n) for n in sorted({r["locations"] for r in mine}))
            parts.append(f"{name} {len(mine)} (N = {ns})")
    return "By planner: " + "; ".join(parts) + "."


def document(records: list[dict], expected: list[dict]) -> str:
    groups = group(records)
    episodes = len(records)
    lines = ["# Imperfect sensing: what a sensor that misses costs", "",
             "<!-- generated by python -m bench.noise_doc from docs/results/noise-expected-*.jsonl and "
             "docs/results/noise: do not edit -->", "",
             "Two kinds of evidence, kept apart: the expected cost over every world and several draws of the "
             "robot's noise (which decides), and the noise grid's sampled episodes (which only illustrate: a "
             "few draws of a heavy-tailed difference decide nothing).", "",
             "## Expected cost over every world and noise draw", ""]
    lines += expected_section(expected)
    lines += ["", "## Sampled episodes (the noise grid)", ""]
    if not records:
        lines += ["No grid records are committed (run `portal bench --grid noise --out docs/results/noise`, "
                  "resumable: office, elevator and ward at N = 2, 4 and 6, medium variance, miss 0 to 0.3, at "
                  "N = 4 also a 5% false alarm, a 10% slipping grasp and a robot noisier than its model)."]
        return "\n".join(lines) + "\n"
    lines += ["The noise grid (`portal bench --grid noise --out docs/results/noise`, resumable): office, elevator "
              "and ward at N = 2, 4 and 6 candidate locations, "
              "medium variance, a sensor that misses 0, 10, 20 or 30% of what it should see (at N = 4 also a 5% "
              "false alarm, a 10% slipping grasp, and a robot whose sensor misses 30% planned as if it missed 10%), "
              "each planner at 0.25 s per action (FF-Replan and hindsight take no budget), 300 steps at most. "
              "Episode i of every cell is the same variant, world and robot noise stream (seed i), so differences "
              "are paired. A cell reads `goals/episodes: mean cost ± SE`; a planner's column is empty where it "
              "has not run yet.", "",
              f"Records: {episodes} episodes of {len({r['cell'] for r in records})} cells. " + coverage(records), "",
              "### Verdicts (from the sampled episodes)", ""]
    lines += verdicts(groups)
    lines += ["", "Where a difference is within 2 SE, ten sampled episodes decide nothing: their SE is mostly which "
              "world each drew. The verdicts that decide are the expectation's, above."]
    lines += ["", "### Per setting"]
    lines += tables(groups)
    lines += ["", "### Plots", "", f"![mean cost and goal rate against the miss rate](figures/{FIGURE})"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default=str(RESULTS))
    parser.add_argument("--expected", default=str(EXPECTED), help="folder of noise-expected-*.jsonl rows")
    parser.add_argument("--check", action="store_true", help="compare with the committed doc instead of writing")
    args = parser.parse_args(argv)
    records = load(Path(args.results))
    text = document(records, load_expected(Path(args.expected)))
    if records and not args.check:
        draw(group(records), FIGURES)
    return write_or_check(DOC, text, args.check)


if __name__ == "__main__":
    run(main)
