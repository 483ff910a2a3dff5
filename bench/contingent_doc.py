"""docs/BENCHMARKS.md's tables, made from the committed rows of the contingent benchmarks: the prose
is hand-written, every table of numbers is this script's (between the markers of
:mod:`bench.generated_doc`).

    python -m bench.contingent_doc [--check] [--doc docs/BENCHMARKS.md] [--rows docs/results/contingent-DATE.jsonl]

Blocks, each named in its marker:

- ``actions``: per suite, domain and instance, the worlds and how they were scored, the exact
  optimum (or the interval its search stopped at), and per contender the actions executed (mean
  over the worlds run, ± SE where sampled) with the goal rate where it is not 1;
- ``gap``: POrTAL's actions above the exact optimum, where the optimum closed;
- ``time``: seconds per decision per contender, and what the exact search took or what stopped it.

Rows come from ``bench.contingent_bench`` (algos portal, ffreplan, pomcp, exact) and
``bench.cpor_plans`` (algo cpor-plan).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench import generated_doc as gd

MODULE = "bench.contingent_doc"
ROWS = gd.REPO / "docs" / "results" / "contingent-2026-12-25.jsonl"
CONTENDERS = ("portal", "ffreplan", "pomcp", "cpor-plan")
HEADS = {"portal": "POrTAL", "ffreplan": "FF-Replan", "pomcp": "POMCP", "cpor-plan": "CPOR's plan"}
SUITE_ORDER = {"clg": 0, "cpor": 1}


def read_rows(path: Path) -> list[dict]:
    if not path.is_file():
        raise gd.DocError(f"{path}: no such file")
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except ValueError:
            raise gd.DocError(f"{path.name} line {i}: not JSON") from None
        missing = [k for k in ("suite", "domain", "instance", "algo", "worlds") if k not in row]
        if missing:
            raise gd.DocError(f"{path.name} line {i}: no {', '.join(missing)}")
        rows.append(row)
    return rows


def _instances(rows: list[dict]) -> dict[tuple, dict[str, dict]]:
    """(suite, domain, instance) -> algo -> its row (the last one, a rerun replacing)."""
    out: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        out.setdefault((r["suite"], r["domain"], r["instance"]), {})[r["algo"]] = r
    return dict(sorted(out.items(), key=lambda kv: (SUITE_ORDER.get(kv[0][0], 9), kv[0][1], _natural(kv[0][2]))))


def _natural(name: str) -> tuple:
    """doors5 before doors11."""
    import re
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name))


def _how(by: dict[str, dict]) -> str:
    hows = {r.get("how") for a, r in by.items() if a in ("portal", "ffreplan", "pomcp") and "actions_mean" in r} - {None}
    return "/".join(sorted(hows)) or "-"


def exact_text(r: dict | None) -> str:
    if r is None:
        return "-"
    if r.get("value") is not None:
        return gd.fmt(r["value"], 2)
    if r.get("lower") is not None:
        upper = gd.fmt(r["upper"], 2) if r.get("upper") is not None else "∞"
        return f"[{gd.fmt(r['lower'], 2)}, {upper}]"
    if r.get("clairvoyant") is not None:
        return f"≥ {gd.fmt(r['clairvoyant'], 2)} (clairvoyant only)"
    return "no answer"


def actions_text(r: dict | None) -> str:
    if r is None:
        return "-"
    if r.get("gave_up_after") is not None:
        return f"killed after {r['gave_up_after']:.0f} s"
    text = gd.fmt(r["actions_mean"], 2)
    if r.get("actions_se") is not None:
        text += f" ± {gd.fmt(r['actions_se'], 2)}"
    if r.get("goal_rate", 1.0) < 1.0:
        text += f" (goal {100 * r['goal_rate']:.0f}%)"
    return text


def actions_block(rows: list[dict]) -> str:
    body = []
    for (suite, domain, instance), by in _instances(rows).items():
        body.append([suite, domain, instance, str(next(iter(by.values()))["worlds"]), _how(by),
                     exact_text(by.get("exact"))] + [actions_text(by.get(a)) for a in CONTENDERS])
    return "\n".join(gd.table(["suite", "domain", "instance", "worlds", "scored over", "exact optimum"]
                              + [HEADS[a] for a in CONTENDERS], body))


def gap_block(rows: list[dict]) -> str:
    body = []
    for (suite, domain, instance), by in _instances(rows).items():
        exact, portal = by.get("exact"), by.get("portal")
        if exact is None or exact.get("value") is None or portal is None or portal.get("how") != "every world":
            continue
        gap = portal["actions_mean"] - exact["value"]
        if abs(gap) < 5e-4:  # bounds prints four decimals: 7.8182 is 86/11, which POrTAL met
            gap = 0.0
        pct = 100 * gap / exact["value"] if exact["value"] else 0.0
        body.append([f"{domain}/{instance}", gd.fmt(exact["value"], 2), gd.fmt(portal["actions_mean"], 2),
                     gd.fmt(gap, 2, sign=True), f"{pct:+.1f}%"])
    return "\n".join(gd.table(["instance", "exact optimum", "POrTAL", "above it", "%"], body))


def time_block(rows: list[dict]) -> str:
    body = []
    for (suite, domain, instance), by in _instances(rows).items():
        cells = [gd.fmt(by[a].get("seconds_per_action"), 3) if a in by and by[a].get("gave_up_after") is None
                 else "-" for a in ("portal", "ffreplan", "pomcp")]
        exact = by.get("exact")
        if exact is None:
            search = "-"
        elif exact.get("value") is not None and exact.get("stopped_by") is None:
            search = f"closed ({gd.fmt(exact.get('wall_seconds'), 1)} s)"
        elif exact.get("value") is not None:
            search = f"stopped by its {gd.fmt(exact.get('time_limit'), 0)} s limit with the ends met " \
                     f"({gd.fmt(exact.get('wall_seconds'), 1)} s)"
        elif exact.get("lower") is not None:
            search = f"stopped by its {gd.fmt(exact.get('time_limit'), 0)} s limit " \
                     f"({gd.fmt(exact.get('wall_seconds'), 1)} s)"
        elif exact.get("rc") is None:
            search = f"nothing printed in {gd.fmt(exact.get('wall_seconds'), 0)} s with a " \
                     f"{gd.fmt(exact.get('time_limit'), 0)} s limit (killed)"
        else:
            search = f"exit {exact['rc']}, nothing parsed"
        body.append([f"{domain}/{instance}"] + cells + [search])
    return "\n".join(gd.table(["instance", "POrTAL s/decision", "FF-Replan s/decision", "POMCP s/decision",
                               "exact search"], body))


def blocks(rows: list[dict]) -> dict[str, str]:
    return {"actions": actions_block(rows), "gap": gap_block(rows), "time": time_block(rows)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the doc differs from what the rows give")
    ap.add_argument("--doc", type=Path, default=gd.REPO / "docs" / "BENCHMARKS.md")
    ap.add_argument("--rows", type=Path, default=ROWS)
    args = ap.parse_args()
    if not args.doc.is_file():
        raise gd.DocError(f"{args.doc}: no such file")
    text = gd.fill_blocks(args.doc.read_text(), MODULE, blocks(read_rows(args.rows)), args.doc.name)
    return gd.write_or_check(args.doc, text, args.check)


if __name__ == "__main__":
    gd.run(main)
