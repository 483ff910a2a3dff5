"""The paper's four claims, checked on a `portal bench` results folder with paired episodes.

Episode i of a setting meets the same true world under every algorithm, so each comparison is
the mean of per-episode differences (cost of A minus cost of B) with its standard error, over
the episodes both cells have. An episode's cost is the sum of its executed actions' costs
(failed ones included), its steps where every action costs 1; the references are in cost too.
An episode that hit the step limit counts with what it spent until then, which favours the
algorithm that failed; the goal-reached rate says how often.

    python -m bench.claims bench/out/paper [--pair portal/100it,ffreplan/- ...]

``--pair A,B`` (repeatable) chooses the paired comparisons, cells named algo/budget as in the
results; the default is the paper grid's. ``--columns`` picks and orders the wide table's.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from portal_service.evaluation import store
from portal_service.evaluation.grid import Setting, make_grid
from portal_service.evaluation.report import References, Stat, exact_columns


PAPER_PAIRS = [("portal/0.25s", "ffreplan/-"), ("portal/1s", "ffreplan/-"), ("portal/0.25s", "pomcp/0.25s"),
               ("portal/0.25s", "pomcp/1s"), ("portal/1s", "portal/0.25s")]


def load(folder: Path) -> dict[str, dict[int, dict]]:
    """cell label ("office/N2/low/portal/0.25s") -> episode -> record (the store's first record wins)."""
    cells: dict[str, dict[int, dict]] = defaultdict(dict)
    for r in store.results_file(folder).values():
        if "cost" in r:  # the store gives a record written before action costs its steps
            cells[r["cell"].rsplit("/max", 1)[0]][r["episode"]] = r
    return cells


def load_references(folder: Path) -> dict[str, References]:
    """setting -> its References (the newest record of each variant). Whether a row made under
    an older rule counts as to rerun is the report's rule, for the grid the results name."""
    names = {r.get("grid") for r in store.results_file(folder).values()} - {None}
    exact_max = make_grid(names.pop()).exact_max_locations if len(names) == 1 else None
    out: dict[str, References] = {}
    for r in store.bounds_file(folder).values():
        setting = Setting(r["domain"], int(r["locations"]), r["variance"])
        ref = out.setdefault(setting.key, References(setting, [], exact_max is not None
                                                      and setting.locations <= exact_max))
        ref.records.append(r)
    for ref in out.values():
        ref.records.sort(key=lambda r: r["seed"])
    return out


def mean_se(xs: list[float]) -> tuple[float, float]:
    stat = Stat.of(xs)
    return stat.mean, stat.se


def stat_text(xs: list[float], digits: int = 1, sign: bool = False) -> str:
    """``mean ± SE`` to ``digits`` decimals (the mean with its sign if ``sign``, as for a
    difference), or the mean alone for one value (no SE)."""
    m, se = mean_se(xs)
    mean = f"{m:+.{digits}f}" if sign else f"{m:.{digits}f}"
    return f"{mean} ± {se:.{digits}f}" if len(xs) > 1 else mean


def plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


class PairedJudgement:
    """How a claim judges a paired difference A − B (negative: A cheaper): from 2 pairs on, A or
    B is cheaper where the mean is 2 SE or more from 0, else a tie. A subclass gives ``mean``,
    ``se`` and ``n``, the ``unit`` paired and the ``digits`` shown."""

    unit = "episode"
    digits = 1

    @property
    def judged(self) -> bool:
        return self.n >= 2

    @property
    def outcome(self) -> str | None:
        """"A" (A cheaper by 2 SE or more), "B", "tie" (within 2 SE), None (not judged)."""
        if not self.judged:
            return None
        if self.mean + 2 * self.se < 0:
            return "A"
        if self.mean - 2 * self.se > 0:
            return "B"
        return "tie"

    def text(self) -> str:
        d = self.digits
        if self.n == 0:
            return "-"
        if self.n == 1:
            return f"{self.mean:+.{d}f} (1 {self.unit})"
        return f"{self.mean:+.{d}f} ± {self.se:.{d}f} ({self.n})"

    def verdict(self, a_name: str, b_name: str) -> str:
        if not self.judged:
            return f"not judged yet: {plural(self.n, 'paired ' + self.unit)}"
        return {"A": f"{a_name} cheaper (≥ 2 SE)", "B": f"{b_name} cheaper (≥ 2 SE)", "tie": "within 2 SE"}[self.outcome]


def tally(judgements: list[PairedJudgement]) -> dict:
    """How the judged ones fell: "judged" (how many), "most" (pairs of the best covered), and the
    judged ones by outcome under "A", "B" and "tie"."""
    judged = [j for j in judgements if j.judged]
    return {"judged": len(judged), "most": max((j.n for j in judgements), default=0),
            **{side: [j for j in judged if j.outcome == side] for side in ("A", "B", "tie")}}


def paired(cells, a: str, b: str) -> tuple[float, float, int] | None:
    ea, eb = cells.get(a, {}), cells.get(b, {})
    common = sorted(set(ea) & set(eb))
    if not common:
        return None
    m, se = mean_se([ea[i]["cost"] - eb[i]["cost"] for i in common])
    return m, se, len(common)


def reversals(actions: list[str]) -> int:
    """Moves straight back where the robot came from: an action of two places, then the same action
    with them swapped, e.g. (move a b) then (move b a), or the ward's (walk a b) then (walk b a).
    Going by the schema, not by the name "move", counts every domain's moves."""
    count = 0
    for first, second in zip(actions, actions[1:]):
        f, g = first.strip("()").split(), second.strip("()").split()
        if len(f) == 3 and f[0] == g[0] and f[1] != f[2] and f[1:] == g[1:][::-1]:
            count += 1
    return count


def elevator_rides(actions: list[str]) -> int:
    """Rides from one floor to the other in the elevator domain (its shaft is the cells e0..e9)."""
    return sum(1 for a in actions if a in ("(move e8 e9)", "(move e1 e0)"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", type=Path)
    ap.add_argument("--pair", action="append", metavar="A,B",
                    help="a paired comparison A - B of two algo/budget cells (repeatable)")
    ap.add_argument("--columns", metavar="A;B;...",
                    help="the wide table's columns, in this order, separated by ';' (default: every cell)")
    args = ap.parse_args()
    cells = load(args.folder)
    settings = sorted({label.rsplit("/", 2)[0] for label in cells},
                      key=lambda s: (s.split("/")[0], int(s.split("/")[1][1:]), s.split("/")[2]))
    # Wide: a row per setting, a column per algorithm and budget (mean ± SE, goal rate if < 100%).
    labels = sorted({c.split("/", 3)[3] for c in cells}, key=lambda x: (x.split("/")[0], x))
    if args.columns:
        labels = args.columns.split(";")
    print("| setting | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * len(labels))
    for s in settings:
        row = []
        for lab in labels:
            recs = list(cells.get(f"{s}/{lab}", {}).values())
            if not recs:
                row.append("-")
                continue
            goal = sum(1 for r in recs if r["reached_goal"])
            text = stat_text([r["cost"] for r in recs])
            if goal < len(recs):
                text += f" (goal {goal}/{len(recs)})"
            row.append(text)
        print(f"| {s} | " + " | ".join(row) + " |")
    print()
    print("| setting | cell | episodes | mean cost ± SE | mean steps ± SE | goal reached "
          "| move reversals per episode | elevator rides per episode |")
    print("|---|---|---|---|---|---|---|---|")
    for s in settings:
        for label in sorted(c for c in cells if c.startswith(s + "/")):
            recs = list(cells[label].values())
            m, se = mean_se([r["cost"] for r in recs])
            sm, sse = mean_se([r["steps"] for r in recs])
            goal = sum(1 for r in recs if r["reached_goal"])
            rev = sum(reversals(r.get("actions", [])) for r in recs) / len(recs)
            rides = (f"{sum(elevator_rides(r.get('actions', [])) for r in recs) / len(recs):.1f}"
                     if s.startswith("elevator/") else "-")
            print(f"| {s} | {label[len(s) + 1:]} | {len(recs)} | {m:.1f} ± {se:.1f} | {sm:.1f} ± {sse:.1f} "
                  f"| {goal}/{len(recs)} | {rev:.1f} | {rides} |")
    print()
    print("| setting | comparison (A - B, paired) | mean difference ± SE | episodes |")
    print("|---|---|---|---|")
    pairs = [tuple(p.split(",", 1)) for p in args.pair] if args.pair else PAPER_PAIRS
    for s in settings:
        for a, b in pairs:
            got = paired(cells, f"{s}/{a}", f"{s}/{b}")
            if got is not None:
                print(f"| {s} | {a} - {b} | {got[0]:+.1f} ± {got[1]:.1f} | {got[2]} |")
    refs = load_references(args.folder)
    if refs:
        print()
        # The optimum's columns are over the solved variants only, the interval's over the
        # attempted ones (a solved one at its optimum at both ends): the report's columns.
        print("| setting | optimal plan's cost in the true world (clairvoyant, same worlds) | clairvoyant expectation "
              "over all worlds | exact: solved/attempted | exact optimum: expected cost | exact policy's cost in "
              "the true world | exact: [mean lower, mean upper] | exact: stopped by |")
        print("|---|---|---|---|---|---|---|---|")
        for s in settings:
            ref = refs.get(s)
            if ref is None or not ref.records:
                continue
            print(f"| {s} | {ref.world_optimal.text()} | {ref.clairvoyant.text()} | "
                  + " | ".join(exact_columns(ref)) + " |")
    budgets = ["0.125s", "0.25s", "0.5s", "1s", "2s"]
    rows = [(s, [cells.get(f"{s}/portal/{b}") for b in budgets]) for s in settings]
    rows = [(s, got) for s, got in rows if sum(1 for g in got if g) >= 3]
    if rows:
        print()
        print("| setting | " + " | ".join(f"POrTAL {b}" for b in budgets) + " |")
        print("|---|" + "---|" * len(budgets))
        for s, got in rows:
            cols = []
            for g in got:
                if not g:
                    cols.append("-")
                    continue
                m, se = mean_se([r["cost"] for r in g.values()])
                cols.append(f"{m:.1f} ± {se:.1f} ({len(g)})")
            print(f"| {s} | " + " | ".join(cols) + " |")


if __name__ == "__main__":
    main()
