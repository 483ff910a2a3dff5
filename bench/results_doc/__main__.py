"""``python -m bench.results_doc [--check] ...``: see the package's docstring."""

from __future__ import annotations

import argparse
from pathlib import Path

import bench.results_doc as package
from bench import generated_doc as gd
from bench.results_doc.document import build


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.results_doc", description=package.__doc__.split("\n\n")[0])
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
