"""The paper's four claims (Section IV), each judged on the grid's paired episodes by its stated
rule, with its numbers."""

from __future__ import annotations

import math
from collections import defaultdict

from bench import claims
from bench import generated_doc as gd
from bench.results_doc.comparisons import (compare, comparison_table, flattening, headline, settings_of, tally,
                                           tally_text, where)
from bench.results_doc.data import TUNED, Data, plural, setting_order, setting_text
from portal_service.evaluation.grid import Setting

PORTAL_S, PORTAL_L = "portal/0.25s", "portal/1s"
POMCPS = (("pomcp/0.25s", "pomcp/1s", "POMCP"), (f"pomcp/0.25s{TUNED}", f"pomcp/1s{TUNED}", "POMCP (tuned c)"))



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
