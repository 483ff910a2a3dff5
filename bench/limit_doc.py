"""docs/limit.md's tables, made from the committed rows: the prose is hand-written, every table of
numbers is this script's (between the markers of :mod:`bench.generated_doc`).

    python -m bench.limit_doc [--check] [--doc docs/limit.md] [--results docs/results]

Blocks, each named in its marker:

- ``LIMIT-TIMES N=K`` (one per file ``limit-times*.jsonl`` and N in it; the teaser counts as
  N = 2): the exact search's time per setting (solved fraction, median and largest time of the
  solved variants) and per variant (value or [lower, upper] and what stopped it);
- ``expected-cost against-exact``: from ``expected-cost-*.jsonl``, each planner's prior-weighted
  expected cost minus the exact optimum, per setting and algorithm, paired by variant over the
  variants whose optimum was solved: mean ± SE, mean percentage, variants, goals reached;
- ``expected-cost targets``: POrTAL at 100 iterations against 2 % above the optimum and at 400
  against 1 %, per setting of office, elevator and ward at N = 2 and 4, with the count met;
- ``expected-cost exact-solved``: how often and how fast the exact optimum solved there, per
  domain, N and variance;
- ``expected-cost against-defaults``: each planner run with settings (``portal:100:inform=splits``)
  against the same planner and budget with the defaults (``portal:100``), paired by the variants
  both ran: mean ± SE of the difference in expected cost, and per variant;
- ``convergence``: from ``convergence-*.jsonl`` (``bench.convergence``), POrTAL's gap to the exact
  optimum per setting and widening, at each iteration budget: the mean over the variants of
  (expected cost - optimum) / optimum in percent, the largest, and how many variants are at 0;
- ``lost-steps NAME`` (one per file ``lost-steps-NAME.jsonl``): where a planner lost its steps
  against the exact optimum, :func:`bench.lost_steps.markdown`'s tables of that file's rows;
- ``noise``: from ``limit-noise-*.jsonl`` (``python -m bench.limit_noise``), the interval on the
  optimal expected cost under a noisy model per variant and noise: lower, upper, width, and
  whether the ends met or what stopped the deepening.

A (setting, variant, algo) row that appears more than once (a later run adding variants, or
rerunning some) counts once: the newest, files in name order (their names carry the date) and
lines in order.
"""

from __future__ import annotations

import re
import statistics
from collections import defaultdict
from pathlib import Path

from bench import generated_doc as gd
from bench.claims import stat_text
from bench.labels import label_parts
from bench.lost_steps import markdown as lost_steps_markdown
from portal_service.solvers.registry import SOLVERS

MODULE = "bench.limit_doc"
VARIANCES = ("low", "medium", "high")
ALGO_ORDER = ("ffreplan", "portal", "hindsight", "pomcp")
ALGO_NAMES = {"ffreplan": "FF-Replan", "portal": "POrTAL", "hindsight": "hindsight", "pomcp": "POMCP"}


# ---- limit-times --------------------------------------------------------------------------

def _variant_parts(label: str) -> tuple[str, int, str, int]:
    """("office", 2, "low", 1) of "office:2:low:1"; the teaser is N = 2 with variance "fixed"."""
    if label == "teaser":
        return ("teaser", 2, "fixed", 0)
    try:
        domain, n, variance, seed = label.split(":")
        return (domain, int(n), variance, int(seed))
    except ValueError:
        raise gd.DocError(f"variant {label!r} is not DOMAIN:N:VARIANCE:SEED") from None


def _setting_name(domain: str, n: int, variance: str) -> str:
    return "teaser" if domain == "teaser" else f"{domain} N{n} {variance}"


def _order(domain: str, n: int, variance: str) -> tuple:
    rank = {"teaser": 0, "office": 1, "elevator": 2}
    return (rank.get(domain, 3), domain, n, VARIANCES.index(variance) if variance in VARIANCES else -1)


def times_blocks(path: Path) -> dict[str, str]:
    rows: dict[str, dict] = {}
    for r in gd.read_rows(path):
        for field in ("variant", "worlds", "solved", "lower", "upper", "clairvoyant", "seconds", "expansions"):
            if field not in r:
                raise gd.DocError(f"{path.name}: a row has no {field!r}")
        rows[r["variant"]] = r  # the newest row of a variant wins
    by_n: dict[int, list[dict]] = defaultdict(list)
    for r in rows.values():
        by_n[_variant_parts(r["variant"])[1]].append(r)
    return {f"{path.stem} N={n}": _times_block(sorted(rs, key=lambda r: _order(*_variant_parts(r["variant"])[:3])
                                                      + (_variant_parts(r["variant"])[3],)))
            for n, rs in sorted(by_n.items())}


def _times_block(rows: list[dict]) -> str:
    settings: dict[str, list[dict]] = {}
    for r in rows:
        d, n, v, _ = _variant_parts(r["variant"])
        settings.setdefault(_setting_name(d, n, v), []).append(r)
    # The teaser is one variant of its own: the sentence is about the settings' variants.
    variants = [r for r in rows if r["variant"] != "teaser"]
    solved = [r["seconds"] for r in variants if r["solved"]]
    limits = sorted({r["time_limit"] for r in rows if r.get("time_limit") is not None})
    aside = " (the teaser aside)" if len(variants) < len(rows) else ""
    lines = [f"{len(solved)} of the {len(variants)} variants{aside} solved"
             + (f", each in at most {max(solved):.2f} s (median {statistics.median(solved):.2f} s over the "
                f"{len(solved)})" if solved else "")
             + (f"; time limit {', '.join(f'{t:g}' for t in limits)} s" if limits else "") + ".", ""]
    summary = []
    for name, rs in settings.items():
        secs = [r["seconds"] for r in rs if r["solved"]]
        summary.append([name, f"{len(secs)}/{len(rs)}", gd.fmt(statistics.median(secs), 2) if secs else "-",
                        gd.fmt(max(secs), 2) if secs else "-"])
    lines += gd.table(["setting", "solved", "median s (solved)", "max s (solved)"], summary) + [""]
    per = []
    for r in rows:
        if r["solved"]:
            value = f"{r['upper']:.4f}"
        else:
            value = f"[{r['lower']:.2f}, {r['upper']:.2f}] (stopped by {r.get('stopped_by') or 'a limit'})"
        per.append([r["variant"], str(r["worlds"]), value, f"{r['clairvoyant']:.2f}", f"{r['seconds']:.2f}",
                    str(r["expansions"]), (r.get("distances") or {}).get("method", "-")])
    lines += gd.table(["variant", "worlds", "exact optimum (or interval)", "clairvoyant", "seconds", "expansions",
                       "distances"], per)
    return "\n".join(lines)


# ---- expected cost against the exact optimum -----------------------------------------------

def planner_of(algo: str) -> str:
    """The label ``ALGO[:ITERATIONS[:NAME=VALUE,...]]`` without the settings that change no
    decision (``SolverSpec.same_decisions``): hindsight with d* from the state space is the
    same planner as with d* from Fast Downward."""
    name, iterations, settings = label_parts(algo)
    if not settings or name not in SOLVERS:
        return algo
    kept = [s for s in settings.split(",") if s.partition("=")[0] not in SOLVERS[name].same_decisions]
    return ":".join([name, iterations] + ([",".join(kept)] if kept else []))


def newest_rows(paths: list[Path]) -> dict[tuple[str, int, str], dict]:
    """(setting, variant, planner) -> its newest row, over ``paths`` in name order (the planner
    as :func:`planner_of` names it)."""
    out: dict[tuple[str, int, str], dict] = {}
    for path in sorted(paths, key=lambda p: p.name):
        for r in gd.read_rows(path):
            try:
                out[(r["setting"], int(r["variant"]), planner_of(r["algo"]))] = r
            except (KeyError, TypeError, ValueError):
                raise gd.DocError(f"{path.name}: a row lacks setting, variant or algo") from None
    return out


EXPECTED_COST = "expected-cost-*.jsonl"


def expected_rows(results: Path) -> dict[tuple[str, int, str], dict]:
    """The expected-cost rows of the folder ``results``, each (setting, variant, algo) its newest."""
    return newest_rows(sorted(results.glob(EXPECTED_COST)))


def setting_key(setting: str) -> tuple:
    try:
        domain, n, variance = setting.split(":")
        return _order(domain, int(n), variance)
    except ValueError:
        raise gd.DocError(f"setting {setting!r} is not DOMAIN:N:VARIANCE") from None


def setting_label(setting: str) -> str:
    domain, n, variance = setting.split(":")
    return _setting_name(domain, int(n), variance)


def algo_key(algo: str) -> tuple:
    name, iterations, settings = label_parts(algo)
    rank = ALGO_ORDER.index(name) if name in ALGO_ORDER else len(ALGO_ORDER)
    return (rank, name, int(iterations) if iterations.isdigit() else 0, settings)


def algo_label(algo: str) -> str:
    """"POrTAL 100 it", "POMCP 100 it, rollout=plan", "hindsight, samples=16", "FF-Replan"."""
    name, iterations, settings = label_parts(algo)
    text = ALGO_NAMES.get(name, name)
    # FF-Replan and hindsight do not consult an iteration budget; saying one would mislead.
    if iterations and name not in ("ffreplan", "hindsight"):
        text += f" {iterations} it"
    if settings:
        text += ", " + settings.replace(",", ", ")
    return text


def against_exact(rows: dict[tuple[str, int, str], dict]) -> list[dict]:
    """Per (setting, algo): the paired differences from the exact optimum, as numbers."""
    exact = {(s, v): r["value"] for (s, v, a), r in rows.items() if a == "exact" and r.get("value") is not None}
    out = []
    for setting in sorted({s for s, _, _ in rows}, key=setting_key):
        for algo in sorted({a for s, _, a in rows if s == setting and a != "exact"}, key=algo_key):
            variants = sorted(v for s, v, a in rows if s == setting and a == algo)
            paired = [v for v in variants if (setting, v) in exact]
            mine = [rows[(setting, v, algo)] for v in paired]
            out.append({"setting": setting, "algo": algo, "variants": len(variants), "paired": len(paired),
                        "exact": [exact[(setting, v)] for v in paired],
                        "diff": [r["expected"] - exact[(setting, v)] for v, r in zip(paired, mine)],
                        "percent": [100 * (r["expected"] - exact[(setting, v)]) / exact[(setting, v)]
                                    for v, r in zip(paired, mine)],
                        "goals": sum(r["goals"] for r in mine), "worlds": sum(r["worlds"] for r in mine)})
    return out


def against_exact_block(rows) -> str:
    lines = []
    for g in against_exact(rows):
        variants = str(g["paired"]) if g["paired"] == g["variants"] else f"{g['paired']} of {g['variants']}"
        if g["paired"]:
            exact, diff = stat_text(g["exact"], 2), stat_text(g["diff"], 2, sign=True)
            pct = f"{statistics.fmean(g['percent']):.1f} %"
            goals = f"{g['goals']}/{g['worlds']}"
        else:
            exact = diff = pct = goals = "-"
        lines.append([setting_label(g["setting"]), algo_label(g["algo"]), variants, exact, diff, pct, goals])
    return "\n".join(gd.table(["setting", "algorithm", "variants (paired with a solved optimum)",
                               "exact optimum", "algorithm - exact", "mean %", "goals reached (worlds)"], lines))


TARGETS = (("portal:100", 2.0), ("portal:400", 1.0))  # (planner, most % above the exact optimum)
TARGET_SETTINGS = tuple(f"{d}:{n}:{v}" for d in ("office", "elevator", "ward") for n in (2, 4)
                        for v in ("low", "medium", "high"))


def targets_block(rows) -> str:
    """The optimality targets: POrTAL at 100 iterations at most 2 % above the exact optimum and at
    400 at most 1 %, in every setting of office, elevator and ward at N = 2 and 4 (the setting's
    mean over its variants paired with a solved optimum)."""
    found = {(g["setting"], g["algo"]): g for g in against_exact(rows) if g["paired"]}
    lines, verdicts = [], []
    for algo, most in TARGETS:
        met = missed = 0
        for setting in TARGET_SETTINGS:
            g = found.get((setting, algo))
            if g is None:
                continue
            mean = statistics.fmean(g["percent"])
            ok = mean <= most
            met, missed = met + ok, missed + (not ok)
            lines.append([setting_label(setting), algo_label(algo), f"{g['paired']}", f"{mean:.2f} %",
                          f"{max(g['percent']):.2f} %", f"at most {most:g} %", "met" if ok else "**missed**"])
        untried = len(TARGET_SETTINGS) - met - missed
        verdicts.append(f"- {algo_label(algo)} at most {most:g} % above the optimum: met in {met}, missed in "
                        f"{missed} of the {met + missed} settings measured" + (f"; {untried} of the "
                        f"{len(TARGET_SETTINGS)} not measured yet" if untried else "") + ".")
    return "\n".join(gd.table(["setting", "algorithm", "variants", "mean % above", "largest % above", "target",
                               "verdict"], lines) + [""] + verdicts)


def _defaults_of(algo: str) -> str | None:
    """``portal:100`` of ``portal:100:inform=splits,approx_particle=sample``; None without settings."""
    name, iterations, settings = label_parts(algo)
    return f"{name}:{iterations}" if settings else None


def against_defaults(rows: dict[tuple[str, int, str], dict]) -> list[dict]:
    """Per (setting, algo with settings): its expected cost minus that of the same algorithm and
    budget with the default settings, paired by the variants both ran."""
    out = []
    for setting in sorted({s for s, _, _ in rows}, key=setting_key):
        for algo in sorted({a for s, _, a in rows if s == setting and _defaults_of(a)}, key=algo_key):
            base = _defaults_of(algo)
            paired = sorted(v for s, v, a in rows if s == setting and a == algo and (s, v, base) in rows)
            if paired:
                out.append({"setting": setting, "algo": algo, "base": base, "variants": paired,
                            "diff": [rows[(setting, v, algo)]["expected"] - rows[(setting, v, base)]["expected"]
                                     for v in paired]})
    return out


def against_defaults_block(rows) -> str:
    lines = []
    for g in against_defaults(rows):
        better = sum(d < -1e-9 for d in g["diff"])
        worse = sum(d > 1e-9 for d in g["diff"])
        lines.append([setting_label(g["setting"]), algo_label(g["algo"]), algo_label(g["base"]),
                      str(len(g["variants"])), stat_text(g["diff"], 2, sign=True),
                      f"{better} / {len(g['diff']) - better - worse} / {worse}",
                      ", ".join(f"{v}: {d:+.2f}" for v, d in zip(g["variants"], g["diff"]))])
    return "\n".join(gd.table(["setting", "algorithm", "against", "variants (both ran)", "difference",
                               "fewer / same / more", "per variant"], lines))


def _exact_limit(command: str | None) -> str | None:
    m = re.search(r"--exact-seconds\s+(\S+)", command or "")
    return m.group(1) if m else None


def exact_solved_block(rows) -> str:
    lines = []
    for setting in sorted({s for s, _, a in rows if a == "exact"}, key=setting_key):
        mine = [r for (s, _, a), r in sorted(rows.items()) if s == setting and a == "exact"]
        solved = [r for r in mine if r.get("value") is not None]
        secs = [r["seconds"] for r in solved]
        stopped = [r for r in mine if r.get("value") is None]
        why = ", ".join(f"[{r['lower']:.2f}, {r['upper']:.2f}] by {r.get('stopped_by') or 'a limit'}" for r in stopped)
        limits = sorted({x for x in (_exact_limit(r.get("command")) for r in mine) if x}, key=float)
        lines.append([setting_label(setting), f"{len(solved)}/{len(mine)}",
                      gd.fmt(statistics.median(secs), 2) if secs else "-", gd.fmt(max(secs), 2) if secs else "-",
                      ", ".join(limits) or "-", why or "-"])
    return "\n".join(gd.table(["setting", "exact optimum solved", "median s (solved)", "max s (solved)",
                               "time limit s", "stopped (interval, by)"], lines))


def convergence_rows(results: Path) -> dict[tuple, dict]:
    """(setting, variant, widening, iterations) -> the newest row of ``convergence-*.jsonl``, where
    the widening is (widen, widen_after), and (0, 0) when off."""
    out: dict[tuple, dict] = {}
    for path in sorted(results.glob("convergence-*.jsonl")):
        for row in gd.read_rows(path):
            widening = (row["widen"], row.get("widen_after", 0)) if row["widen"] else (0, 0)
            out[(row["setting"], row["variant"], widening, row["iterations"])] = row
    return out


def widening_label(widening: tuple) -> str:
    widen, after = widening
    return f"widen={widen:g}, after {after} visits" if widen else "off"


def convergence_block(rows: dict[tuple, dict]) -> str:
    budgets = sorted({k[3] for k in rows})
    lines = []
    for setting, widening in sorted({(k[0], k[2]) for k in rows}, key=lambda sw: (setting_key(sw[0]), sw[1])):
        cells = []
        for budget in budgets:
            mine = [r for k, r in sorted(rows.items()) if (k[0], k[2], k[3]) == (setting, widening, budget)]
            if not mine:
                cells.append("-")
                continue
            gaps = [round(100 * r["gap"], 2) + 0.0 for r in mine]  # + 0.0: no "-0.00" for a float's dust
            at_zero = sum(abs(g) < 1e-6 for g in gaps)
            missed = "" if all(r["goal_in_every_world"] for r in mine) else ", goal missed"
            mean = round(statistics.fmean(gaps), 2) + 0.0
            cells.append(f"{mean:+.2f} (max {max(gaps):+.2f}; {at_zero}/{len(gaps)} at 0{missed})")
        unsolved = sum(not r["exact_solved"] for k, r in rows.items() if (k[0], k[2]) == (setting, widening))
        label = setting_label(setting)
        lines.append([label + (" (optimum not closed: gap to its upper bound)" if unsolved else ""),
                      widening_label(widening)] + cells)
    return "\n".join(gd.table(["setting", "widening", *(f"{b} it: gap % (max; variants at 0)" for b in budgets)],
                               lines))


# ---- the limit under noise ------------------------------------------------------------------

LIMIT_NOISE = "limit-noise-*.jsonl"
NOISE_FIELDS = ("variant", "miss", "false_alarm", "fail", "worlds", "solved", "lower", "upper", "width",
                "stopped_by", "budget", "noise_free", "clairvoyant", "seconds", "time_limit")


def noise_rows(results: Path) -> list[dict]:
    """The rows of ``limit-noise-*.jsonl``, each (variant, noise) its newest, in table order."""
    rows: dict[tuple, dict] = {}
    for path in sorted(results.glob(LIMIT_NOISE), key=lambda p: p.name):
        for r in gd.read_rows(path):
            for name in NOISE_FIELDS:
                if name not in r:
                    raise gd.DocError(f"{path.name}: a row has no {name!r}")
            rows[(r["variant"], r["miss"], r["false_alarm"], r["fail"])] = r
    return sorted(rows.values(), key=lambda r: _order(*_variant_parts(r["variant"])[:3])
                  + (_variant_parts(r["variant"])[3], r["miss"], r["false_alarm"], r["fail"]))


def _noise_text(r: dict) -> str:
    parts = [f"miss {r['miss']:g}"]
    parts += [f"false alarm {r['false_alarm']:g}"] if r["false_alarm"] else []
    parts += [f"fail {r['fail']:g}"] if r["fail"] else []
    return ", ".join(parts)


def _ends(x: float | None) -> str:
    return "inf" if x is None else f"{x:.4f}"


def _width_text(width: float, solved: bool = False) -> str:
    """A width as a percentage; an open one too small for two decimals says so."""
    return "< 0.01 %" if not solved and width < 5e-5 else f"{100 * width:.2f} %"


def noise_block(rows: list[dict]) -> str:
    closed = [r for r in rows if r["solved"]]
    open_ = [r for r in rows if not r["solved"]]
    widths = [r["width"] for r in open_ if r["width"] is not None]
    limits = sorted({r["time_limit"] for r in rows})
    line = f"{len(closed)} of the {len(rows)} problems closed (lower = upper)"
    if open_:
        line += f"; the other {len(open_)} stopped"
        if len(widths) < len(open_):
            line += f", {len(open_) - len(widths)} of them with no upper end"
        if widths:
            line += f", {'the rest' if len(widths) < len(open_) else 'all'} with a width of at most " \
                    f"{_width_text(max(widths))}"
    line += f"; time limit {', '.join(f'{t:g}' for t in limits)} s per problem."
    table = []
    for r in rows:
        if r["solved"]:
            status = f"closed at k = {r['budget']}"
        elif r["stopped_by"] == "budget":
            status = f"open at the last budget, k = {r['budget']}"
        elif r["budget"] < 0:
            status = f"open: stopped by the {r['stopped_by']} limit before J_0 was solved"
        else:
            status = f"open: stopped by the {r['stopped_by']} limit (J_k solved to k = {r['budget']})"
        width = "-" if r["width"] is None else _width_text(r["width"], r["solved"])
        table.append([r["variant"], str(r["worlds"]), _noise_text(r), _ends(r["noise_free"]), _ends(r["lower"]),
                      _ends(r["upper"]), width, status, f"{r['seconds']:.2f}"])
    return "\n".join([line, ""] + gd.table(["variant", "worlds", "noise", "noise-free optimum", "lower",
                                            "upper", "width", "ends", "seconds"], table))


def blocks(results: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    for path in sorted(results.glob("limit-times*.jsonl")):
        out.update(times_blocks(path))
    for path in sorted(results.glob("lost-steps*.jsonl")):
        out[f"lost-steps {path.stem.removeprefix('lost-steps-')}"] = lost_steps_markdown(str(path))
    rows = expected_rows(results)
    if rows:
        out["expected-cost against-exact"] = against_exact_block(rows)
        out["expected-cost targets"] = targets_block(rows)
        out["expected-cost exact-solved"] = exact_solved_block(rows)
        out["expected-cost against-defaults"] = against_defaults_block(rows)
    convergence = convergence_rows(results)
    if convergence:
        out["convergence"] = convergence_block(convergence)
    noisy = noise_rows(results)
    if noisy:
        out["noise"] = noise_block(noisy)
    return out


def main() -> int:
    return gd.blocks_main(__doc__.split("\n\n")[0], MODULE, gd.REPO / "docs" / "limit.md", blocks)


if __name__ == "__main__":
    gd.run(main)
