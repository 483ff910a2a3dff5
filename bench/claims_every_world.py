"""The paper's four claims judged on the expected-cost rows, until the paper grid is whole: a
section of docs/RESULTS.md, made by :mod:`bench.results_doc`.

A row of ``expected-cost-*.jsonl`` (made by ``python -m bench.expected_steps``) is one planner run
in every world of one scenario variant, scored by the prior-weighted expected cost, at an
iteration budget per action: the world draw is no longer noise, and the row is the same on any
machine under any load. The rows are read as :mod:`bench.limit_doc` reads them (each setting,
variant and algorithm once, the newest row). Every comparison is paired by variant: the mean of
the per-variant differences A − B with its standard error; fewer than 2 paired variants is not
judged. The verdicts' rules are templates here; their numbers are the rows'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from bench import claims, limit_doc
from bench import generated_doc as gd
from bench.claims import PairedJudgement, mean_se, plural

BLOCK = "claims over every world"
FFREPLAN, SMALL, LARGE = "ffreplan", "portal:25", "portal:100"
POMCP = "pomcp:100:rollout=plan"  # not the paper's POMCP: new nodes valued by the particle's plan
EXACT = "exact"
# The settings Section IV names for claim 3: (domain, variance).
CLAIM_3_SETTINGS = (("office", "low"), ("elevator", "low"), ("office", "medium"), ("office", "high"))

Rows = dict[tuple[str, int, str], dict]


def parts(setting: str) -> tuple[str, int, str]:
    domain, n, variance = setting.split(":")
    return domain, int(n), variance


def name(algo: str) -> str:
    return limit_doc.algo_label(algo)


def value(row: dict) -> float | None:
    """A planner's expected cost; the exact optimum's only where its search solved it."""
    return row.get("value") if row["algo"] == EXACT else row["expected"]


@dataclass(frozen=True)
class Diff(PairedJudgement):
    """A − B in expected cost over the variants both have (negative: A cheaper)."""

    unit = "variant"
    digits = 2

    setting: str
    a: str
    b: str
    values: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float:
        return mean_se(list(self.values))[0] if self.values else math.nan

    @property
    def se(self) -> float:
        return mean_se(list(self.values))[1] if self.n > 1 else math.nan



def diff(rows: Rows, setting: str, a: str, b: str) -> Diff:
    variants = sorted({v for s, v, _ in rows if s == setting})
    got = []
    for v in variants:
        ra, rb = rows.get((setting, v, a)), rows.get((setting, v, b))
        if ra is None or rb is None or value(ra) is None or value(rb) is None:
            continue
        got.append(value(ra) - value(rb))
    return Diff(setting, a, b, tuple(got))


def settings_of(rows: Rows, domains=None, variances=None) -> list[str]:
    out = {s for s, _, _ in rows if (domains is None or parts(s)[0] in domains)
           and (variances is None or parts(s)[2] in variances)}
    return sorted(out, key=limit_doc.setting_key)


def where(diffs: list[Diff]) -> str:
    return ", ".join(limit_doc.setting_label(d.setting) for d in diffs) or "none"


def tally(diffs: list[Diff]) -> dict:
    """How the judged ones fell; "all" counts the settings with a paired variant (the others lack
    one of the two algorithms' rows, and the tables say which)."""
    return {"all": sum(1 for d in diffs if d.n), **claims.tally(diffs)}


def tally_text(t: dict, a_name: str, b_name: str) -> str:
    """How the judged settings fell; ``a_name`` is the side that is cheaper when A − B < 0."""
    if not t["judged"]:
        if not t["all"]:
            return "not judged yet: no paired variant"
        return (f"not judged yet: at most {plural(t['most'], 'paired variant')} in each of its "
                f"{plural(t['all'], 'setting')} with one")
    text = (f"judged in {t['judged']} of the {plural(t['all'], 'setting')} with a paired variant: {a_name} cheaper by 2 SE or more in "
            f"{len(t['A'])}, within 2 SE in {len(t['tie'])}, {b_name} cheaper in {len(t['B'])}")
    for side, who in (("A", a_name), ("B", b_name)):
        if t[side] and len(t[side]) < t["judged"]:  # name the settings unless it is all of them
            text += f"; {who} cheaper in {where(t[side])}"
    return text


def table(rows: Rows, settings: list[str], pairs: list[tuple[str, str, str, str]]) -> list[str]:
    """One row per setting with any paired variant: for each pair (a, b, a_name, b_name) A − B and its verdict."""
    header = ["setting"]
    for _a, _b, an, bn in pairs:
        header += [f"{an} − {bn} (variants)", "verdict"]
    out, empty = [], []
    for s in settings:
        diffs = [diff(rows, s, a, b) for a, b, _an, _bn in pairs]
        if not any(d.n for d in diffs):
            empty.append(s)
            continue
        row = [limit_doc.setting_label(s)]
        for d, (_a, _b, an, bn) in zip(diffs, pairs):
            row += [d.text(), d.verdict(an, bn)]
        out.append(row)
    lines = gd.table(header, out) if out else ["No setting has a paired variant for these algorithms yet."]
    if empty and out:
        lines += ["", f"Not in the table, no paired variant yet: {', '.join(map(limit_doc.setting_label, empty))}."]
    return lines


def headline(t: dict, holds: bool, fails: bool) -> str:
    if not t["judged"]:
        return f"not judged yet: at most {plural(t['most'], 'paired variant')} per setting"
    part = f" (judged in {t['judged']} of the {plural(t['all'], 'setting')} with a paired variant)"
    return ("does not hold as stated" if fails else "holds" if holds else "undecided") + part


# ---- the section ---------------------------------------------------------------------------

def what_the_rows_hold(rows: Rows) -> list[str]:
    algos = sorted({a for _, _, a in rows if a != EXACT}, key=limit_doc.algo_key)
    out = []
    for s in settings_of(rows):
        mine = {a: [r for (ss, _, aa), r in rows.items() if ss == s and aa == a] for a in algos + [EXACT]}
        worlds = sorted({r["worlds"] for rs in mine.values() for r in rs if "worlds" in r})
        solved = sum(1 for r in mine[EXACT] if value(r) is not None)
        out.append([limit_doc.setting_label(s), ", ".join(map(str, worlds)) or "-"]
                   + [str(len(mine[a])) if mine[a] else "-" for a in algos]
                   + [f"{solved}/{len(mine[EXACT])}" if mine[EXACT] else "-"])
    lines = gd.table(["setting", "worlds per variant"] + [f"{name(a)}: variants" for a in algos]
                     + ["exact optimum: solved/variants"], out) + [""]
    missed: dict[tuple[str, str], list[dict]] = {}
    for (s, _v, a), r in rows.items():
        if a != EXACT and r.get("goals", 0) < r.get("worlds", 0):
            missed.setdefault((s, a), []).append(r)
    if missed:
        said = [f"{limit_doc.setting_label(s)}, {name(a)}: goal in {sum(r['goals'] for r in rs)} of "
                f"{sum(r['worlds'] for r in rs)} worlds over the {plural(len(rs), 'variant')} with a miss"
                for (s, a), rs in sorted(missed.items(), key=lambda kv: (limit_doc.setting_key(kv[0][0]),
                                                                         limit_doc.algo_key(kv[0][1])))]
        lines += ["Where a planner ran to the step limit without the goal in some world (that world counts with "
                  "what it spent, which favours the planner that failed): " + "; ".join(said) + ".", ""]
    else:
        lines += ["Every planner reached the goal in every world of every row.", ""]
    return lines


def claim_1(rows: Rows) -> list[str]:
    settings = settings_of(rows)
    verdicts = []
    for mine in (SMALL, LARGE):
        diffs = [diff(rows, s, mine, FFREPLAN) for s in settings]
        verdicts.append((mine, tally(diffs), tally([d for d in diffs if parts(d.setting)[0] == "elevator"])))
    fails = any(t["B"] for _, t, _ in verdicts)
    holds = all(t["judged"] and e["judged"] and len(e["A"]) == e["judged"] for _, t, e in verdicts)
    lines = [f"#### 1. POrTAL is at least as good as FF-Replan everywhere, clearly better in elevator — "
             f"**{headline(verdicts[0][1], holds, fails)}**", "",
             "Rule: it fails where FF-Replan is cheaper by 2 SE or more at either POrTAL budget; it holds where "
             "that happens nowhere and POrTAL is cheaper by 2 SE or more in every elevator setting judged, at both "
             "budgets.", ""]
    for mine, t, elev in verdicts:
        lines.append(f"- {name(mine)} − FF-Replan: {tally_text(t, 'POrTAL', 'FF-Replan')}. Elevator: "
                     + (f"POrTAL cheaper by 2 SE or more in {len(elev['A'])} of {elev['judged']} judged"
                        if elev["judged"] else "not judged yet") + ".")
    lines += ["", "Paired differences in expected cost (negative: POrTAL cheaper), mean ± SE (variants):", ""]
    lines += table(rows, settings, [(SMALL, FFREPLAN, name(SMALL), "FF-Replan"),
                                    (LARGE, FFREPLAN, name(LARGE), "FF-Replan")]) + [""]
    return lines


def claim_2(rows: Rows) -> list[str]:
    lines = ["#### 2. POrTAL beats POMCP more strongly at low variance than at high; POMCP overtakes it only as N "
             "grows", "",
             f"POMCP − POrTAL at equal iterations, {name(POMCP)} against {name(LARGE)} (positive: POrTAL cheaper, "
             "its margin). This POMCP values each new node by Fast Downward's plan for its particle, not by the "
             "paper's random rollout, and runs at 100 iterations: a verdict here is on it, not on the paper's POMCP "
             "(the grid's sections judge that one). Rule: the first half holds where the margin at low variance "
             "exceeds the margin at high by 2 SE of their difference or more, for the same domain and N, and fails "
             "where it falls short by as much (the variances' variants differ, so the SEs add in quadrature). The "
             "second half fails where POMCP is cheaper by 2 SE at low variance, or at high variance at an N no larger "
             "than one where POrTAL is cheaper by 2 SE; it needs high variance judged at 2 N of a domain.", ""]
    trend, stronger_low, stronger_high, most = [], [], [], 0
    second_fails, overtakes, high_ns = [], [], {}
    for domain in dict.fromkeys(parts(s)[0] for s in settings_of(rows)):
        ns = sorted({parts(s)[1] for s in settings_of(rows, [domain])})
        for n in ns:
            by_var = {v: diff(rows, f"{domain}:{n}:{v}", POMCP, LARGE) for v in limit_doc.VARIANCES}
            lo, hi = by_var["low"], by_var["high"]
            most = max(most, min(lo.n, hi.n))
            if not any(d.n for d in by_var.values()):
                continue
            if lo.judged and hi.judged:
                d, se = lo.mean - hi.mean, math.hypot(lo.se, hi.se)
                word = ("stronger at low" if d - 2 * se > 0 else "stronger at high" if d + 2 * se < 0
                        else "within 2 SE")
                (stronger_low if word == "stronger at low" else stronger_high if word == "stronger at high"
                 else []).append(f"{domain} N={n}")
                trend_cols = [f"{d:+.2f} ± {se:.2f}", word]
            else:
                trend_cols = ["-", "not judged yet: low and high need 2 paired variants each"]
            trend.append([f"{domain} N={n}"] + [by_var[v].text() for v in limit_doc.VARIANCES] + trend_cols)
        lows = [diff(rows, s, POMCP, LARGE) for s in settings_of(rows, [domain], ["low"])]
        highs = [diff(rows, s, POMCP, LARGE) for s in settings_of(rows, [domain], ["high"])]
        second_fails += [d for d in lows if d.outcome == "A"]
        pomcp_wins = [parts(d.setting)[1] for d in highs if d.outcome == "A"]
        portal_wins = [parts(d.setting)[1] for d in highs if d.outcome == "B"]
        if pomcp_wins and portal_wins and min(pomcp_wins) <= max(portal_wins):
            second_fails += [d for d in highs if d.outcome == "A" and parts(d.setting)[1] <= max(portal_wins)]
        overtakes += [d for d in highs if d.outcome == "A"]
        high_ns[domain] = [parts(d.setting)[1] for d in highs if d.judged]
    judged = len(stronger_low) + len(stronger_high) + sum(1 for r in trend if r[-1] == "within 2 SE")
    if not judged:
        first = ("not judged yet: no domain and N has 2 paired variants at both low and high variance "
                 + (f"(at most {plural(most, 'paired variant')} at both)" if most else "(none has one at both)"))
    elif stronger_high:
        first = f"does not hold as stated (stronger at high in {', '.join(stronger_high)})"
    elif stronger_low:
        first = f"holds (stronger at low in {len(stronger_low)} of {plural(judged, 'domain and N')} judged)"
    else:
        first = f"undecided (within 2 SE in all {plural(judged, 'domain and N')} judged)"
    if second_fails:
        second = f"does not hold as stated (POMCP cheaper by 2 SE in {where(second_fails)})"
    elif not any(len(ns) >= 2 for ns in high_ns.values()):
        said = "; ".join(f"{d}: " + (f"N = {', '.join(map(str, ns))}" if ns else "none") for d, ns in high_ns.items())
        second = f"not judged yet: high variance judged at fewer than 2 N in every domain ({said or 'no rows'})"
    elif overtakes:
        second = f"holds (POMCP cheaper by 2 SE only at the larger N: {where(overtakes)})"
    else:
        second = "not contradicted: POMCP overtakes POrTAL nowhere judged at high variance"
    lines += [f"**First half: {first}. Second half: {second}.**", ""]
    diffs = [diff(rows, s, POMCP, LARGE) for s in settings_of(rows)]
    lines += [f"- {name(POMCP)} − {name(LARGE)} per setting: {tally_text(tally(diffs), 'POMCP', 'POrTAL')}.", ""]
    if trend:
        lines += ["Margin per variance and the trend low → high (POMCP − POrTAL, mean ± SE (variants)):", ""]
        lines += gd.table(["domain and N", "low", "medium", "high", "low − high", "margin"], trend) + [""]
    else:
        lines += ["No setting has a paired variant of these two yet.", ""]
    return lines


def claim_3(rows: Rows) -> list[str]:
    lines = ["#### 3. POrTAL with the small budget beats POMCP with the large one (office and elevator at low "
             "variance, office at medium, much of office at high)", "",
             f"{name(POMCP)} − {name(SMALL)} (positive: POrTAL cheaper), the paper's 1:4 (4 s against 16 s) in "
             "iterations; this is the plan-rollout POMCP of claim 2, not the paper's. Rule: it fails where POMCP is "
             "cheaper by 2 SE or more in a judged office or elevator low or office medium setting, or in half or "
             "more of the judged office high ones; it holds where POrTAL is cheaper by 2 SE or more in every judged "
             "office and elevator low and office medium setting, and in more than half of the judged office high "
             "ones.", ""]
    groups = {(d, v): tally([diff(rows, s, POMCP, SMALL) for s in settings_of(rows, [d], [v])])
              for d, v in CLAIM_3_SETTINGS}
    judged = sum(t["judged"] for t in groups.values())
    most = max(t["most"] for t in groups.values())
    high = groups[("office", "high")]
    # "A substantial portion" of office high: POMCP winning some of it is allowed, winning half is not.
    fails = (any(t["A"] for g, t in groups.items() if g != ("office", "high"))
             or (high["judged"] and 2 * len(high["A"]) >= high["judged"]))
    strict = all(len(t["B"]) == t["judged"] for g, t in groups.items() if g != ("office", "high"))
    holds = judged and strict and (not high["judged"] or 2 * len(high["B"]) > high["judged"])
    if not judged:
        head = f"not judged yet: at most {plural(most, 'paired variant')} per named setting"
    else:
        head = ("does not hold as stated" if fails else "holds where judged" if holds else "undecided") + \
            f" (judged in {judged} of the {plural(sum(t['all'] for t in groups.values()), 'named setting')} with a " \
            "paired variant)"
        unjudged = [f"{d} {v}" for (d, v), t in groups.items() if not t["judged"]]
        if unjudged:
            head += f"; not judged yet in {', '.join(unjudged)}"
    lines += [f"**{head}.**", ""]
    for (d, v), t in groups.items():
        lines.append(f"- {d}, {v} variance: {tally_text(t, 'POMCP', 'POrTAL')}.")
    others = tally([diff(rows, s, POMCP, SMALL) for s in settings_of(rows)
                    if (parts(s)[0], parts(s)[2]) not in CLAIM_3_SETTINGS])
    lines += [f"- The other settings (not named by the claim): {tally_text(others, 'POMCP', 'POrTAL')}.", "",
              "Paired differences per setting (positive: POrTAL cheaper):", ""]
    lines += table(rows, settings_of(rows), [(POMCP, SMALL, name(POMCP), name(SMALL))]) + [""]
    return lines


def claim_4(rows: Rows) -> list[str]:
    settings = settings_of(rows)
    diffs = [diff(rows, s, SMALL, LARGE) for s in settings]
    t = tally(diffs)
    head = headline(t, bool(t["B"]) and not t["A"], bool(t["A"]))
    lines = ["#### 4. POrTAL improves with more time, with diminishing returns — "
             f"**more time: {head}; diminishing returns: not judged here (two budgets)**", "",
             f"{name(SMALL)} − {name(LARGE)} (positive: the larger budget cheaper), and each against the exact "
             "optimum over the variants whose optimum was solved. Rule: it fails where the larger budget costs more "
             "by 2 SE or more; it holds where the larger budget is cheaper by 2 SE or more somewhere and dearer "
             "nowhere. Two budgets are one step, so diminishing returns are not judged here (the grid's Time "
             "Comparison has five); the gap to the optimum says how much was left to gain.", ""]
    lines.append(f"- {name(SMALL)} − {name(LARGE)}: {tally_text(t, 'the smaller budget', 'the larger')}.")
    gaps = []
    for s in settings:
        small, large = diff(rows, s, SMALL, EXACT), diff(rows, s, LARGE, EXACT)
        if small.n or large.n:
            gaps.append((s, small, large))
    judged = [(s, g) for s, _, g in gaps if g.judged]
    if judged:
        within = [s for s, g in judged if g.outcome == "tie"]
        s_max, g_max = max(judged, key=lambda sg: sg[1].mean)
        optimum = [value(r) for (ss, _, a), r in rows.items() if ss == s_max and a == EXACT and value(r) is not None]
        pct = 100 * g_max.mean / mean_se(optimum)[0]
        lines.append(f"- {name(LARGE)} − exact optimum: within 2 SE of it in {len(within)} of {len(judged)} settings "
                     f"judged, above it by 2 SE in {len(judged) - len(within)}; the largest mean gap is "
                     f"{g_max.mean:+.2f} ± {g_max.se:.2f} ({limit_doc.setting_label(s_max)}, {pct:.1f} % of its "
                     "optimum).")
    else:
        lines.append(f"- {name(LARGE)} − exact optimum: not judged yet, no setting has 2 variants paired with a "
                     "solved optimum.")
    lines += ["", "Paired differences per setting (variants):", ""]
    rows_out = []
    for s in settings:
        d = diff(rows, s, SMALL, LARGE)
        small, large = next(((a, b) for ss, a, b in gaps if ss == s), (None, None))
        if not d.n and small is None:
            continue
        closed = "-"
        if small is not None and small.n and large.n and small.n == large.n and small.mean > 0:
            closed = f"{100 * (small.mean - large.mean) / small.mean:.0f} %"
        rows_out.append([limit_doc.setting_label(s), d.text(), d.verdict(name(SMALL), name(LARGE)),
                         small.text() if small else "-", large.text() if large else "-", closed])
    lines += gd.table(["setting", f"{name(SMALL)} − {name(LARGE)}", "verdict", f"{name(SMALL)} − exact",
                       f"{name(LARGE)} − exact", "share of the gap the larger budget closed"], rows_out) + [""]
    return lines


def section(costs: Path) -> list[str]:
    """The section, between :mod:`bench.generated_doc`'s markers so it reads as the generated block it is."""
    rows = limit_doc.expected_rows(costs)
    lines = [gd.begin("bench.results_doc", BLOCK),
             "## The claims over every world, at iteration budgets", "",
             "The grid's episodes above meet one sampled world each at a wall-clock budget. Beside them, the four "
             "claims are judged here on the rows of "
             f"`docs/results/{limit_doc.EXPECTED_COST}` (made by `python -m bench.expected_steps`, its command in "
             "each row; docs/limit.md sets the same rows beside the exact optimum). A row is one planner run in "
             "every world of one scenario variant, scored by the prior-weighted expected cost Σ_w P(w) cost(w), at "
             "an iteration budget per action: which world a draw picks adds no noise, and a row is the same on any "
             "machine under any load. Each setting, variant and algorithm counts once, its newest row. A comparison is the "
             "mean of the per-variant differences A − B with its standard error over the variants both have; "
             "\"by 2 SE\" means the mean is at least two standard errors from 0; fewer than 2 paired variants is "
             "not judged yet, and with few variants an SE is itself rough (2 SE is then well short of a 95 % "
             "interval), so a verdict on a handful of variants is a first reading. POrTAL runs at 25 and 100 iterations per action (the paper's 1:4), POMCP at 100. "
             "Iterations are not seconds (a POrTAL iteration may call Fast Downward), so equal iterations is not "
             "equal time. **The POMCP here is not the paper's**: `pomcp:100:rollout=plan` values each new node by "
             "Fast Downward's plan for its particle instead of a random rollout.", ""]
    if not rows:
        return lines + [f"No expected-cost rows yet (`{limit_doc.EXPECTED_COST}` beside the grid's folder): every "
                        "claim here is not judged yet.", gd.END, ""]
    lines += ["### What the rows hold", ""] + what_the_rows_hold(rows)
    lines += ["### The four claims", ""]
    lines += claim_1(rows) + claim_2(rows) + claim_3(rows) + claim_4(rows)
    return lines + [gd.END, ""]
