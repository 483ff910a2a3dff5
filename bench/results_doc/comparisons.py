"""Paired comparisons of two cells (A − B over the episodes both have), their tallies over
settings and the words their verdicts are said in."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bench import claims
from bench import generated_doc as gd
from bench.results_doc.data import Data, plural, setting_order, setting_text
from portal_service.evaluation.grid import Setting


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



def headline(t: dict, holds: bool, fails: bool) -> str:
    if not t["judged"]:
        if not t["most"]:
            return "not judged yet: no paired episode"
        return f"not judged yet: at most {plural(t['most'], 'paired episode')} per setting"
    part = f" (in the {t['judged']} of {t['all']} settings judged so far)"
    if fails:
        return "does not hold as stated" + part
    return ("holds" if holds else "undecided") + part
