"""Seeded episodes' actions, written as rows, so a change that must not change behaviour can be
checked: record before, record after, compare.

    python -m bench.same_actions --out before.jsonl              # record (the default set below)
    python -m bench.same_actions --out after.jsonl --compare before.jsonl

Each row is one seeded episode: how it ran (``run``: ``portal run`` in-process; ``every-world``:
the every-world runner, each world's actions; ``up``: ``portal up``, the coordinator and its
processes; ``serve``: ``portal up --robots 2``, two tasks of one ``portal serve``), the problem,
the solver, its budget and seed, and the actions. The distributed rows read their actions back
from the recordings. Iteration budgets only: a time budget's actions depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

# (scenario argv, algo, budget argv): small problems, every solver.
RUNS = [
    (["teaser"], "portal", ["--iterations", "25"]),
    (["office", "--locations", "2", "--variance", "low"], "portal", ["--iterations", "25"]),
    (["elevator", "--locations", "2", "--variance", "high"], "portal", ["--iterations", "25"]),
    (["ward", "--locations", "2", "--variance", "medium"], "portal", ["--iterations", "25"]),
    (["teaser"], "pomcp", ["--iterations", "300"]),
    (["office", "--locations", "2", "--variance", "low"], "pomcp", ["--iterations", "200"]),
    (["teaser"], "ffreplan", []),
    (["office", "--locations", "2", "--variance", "low"], "ffreplan", []),
    (["elevator", "--locations", "2", "--variance", "high"], "ffreplan", []),
    (["teaser"], "hindsight", []),
    (["office", "--locations", "2", "--variance", "low"], "hindsight", []),
    (["teaser"], "optimal", []),
]
SEEDS = (0, 1, 2)
EVERY_WORLD = [("office", 2, "low", "portal", 25), ("elevator", 2, "high", "ffreplan", None),
               ("teaser", 4, "low", "pomcp", 300)]
DISTRIBUTED = [(["teaser"], "portal", "10"), (["office", "--locations", "2", "--variance", "low"], "portal", "10")]


def _portal(*argv: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "portal_service.cli", *argv], capture_output=True, text=True,
                          timeout=timeout)


def run_rows(seeds=SEEDS):
    with tempfile.TemporaryDirectory() as tmp:
        for scenario, algo, budget in RUNS:
            for seed in seeds:
                out = Path(tmp) / "run.json"
                done = _portal("run", *scenario, "--algo", algo, *budget, "--seed", str(seed), "--json", str(out))
                if done.returncode not in (0, 1):
                    raise SystemExit(f"portal run failed: {done.stderr.strip().splitlines()[-1:]}")
                summary = json.loads(out.read_text())
                yield {"mode": "run", "scenario": " ".join(scenario), "algo": algo, "budget": " ".join(budget),
                       "seed": seed, "actions": summary["actions"]}


def every_world_rows(seeds=SEEDS[:1]):
    from portal_service import scenarios
    from portal_service.runner import run_every_world
    from portal_service.solvers.base import Budget

    for name, n, variance, algo, iterations in EVERY_WORLD:
        for seed in seeds:
            problem = scenarios.load(name, n, variance, seed)
            budget = Budget(iterations=iterations) if iterations else None
            runs = run_every_world(problem, algo, budget, seed)
            yield {"mode": "every-world", "scenario": f"{name} {n} {variance}", "algo": algo,
                   "budget": str(iterations or ""), "seed": seed,
                   "actions": {str(r.world): r.actions for r in runs}}


def _recorded_actions(path: Path) -> dict[str, list[str]]:
    from portal_service.transport import messages as m
    from portal_service.transport.mcap_reader import Recording

    out: dict[str, list[tuple[int, str]]] = {}
    for rec in Recording(str(path)).messages():
        if isinstance(rec.message, m.Action):
            out.setdefault(rec.message.episode, []).append((rec.message.seq, rec.message.action))
    return {episode: [a for _seq, a in sorted(set(steps))] for episode, steps in out.items()}


def distributed_rows(seeds=(0, 1)):
    with tempfile.TemporaryDirectory() as tmp:
        for index, (scenario, algo, iterations) in enumerate(DISTRIBUTED):
            for seed in seeds:
                for mode, extra in (("up", []), ("serve", ["--robots", "2"])):
                    out = Path(tmp) / f"{mode}-{seed}-{index}"
                    done = _portal("up", *scenario, "--algo", algo, "--iterations", iterations, "--seed", str(seed),
                                   "--workers", "1", "--out-dir", str(out), *extra)
                    if done.returncode not in (0, 1):
                        raise SystemExit(f"portal up failed: {done.stderr.strip().splitlines()[-1:]}")
                    actions = []
                    for path in sorted(out.glob("*.mcap")):
                        actions += sorted(_recorded_actions(path).values())
                    yield {"mode": mode, "scenario": " ".join(scenario), "algo": algo, "budget": iterations,
                           "seed": seed, "actions": actions}


def _key(row: dict) -> tuple:
    return row["mode"], row["scenario"], row["algo"], row["budget"], row["seed"]


def compare(rows: list[dict], before: list[dict]) -> list[str]:
    """One line per row whose actions differ from the row of the same key in ``before``."""
    old = {_key(r): r for r in before}
    out = []
    for row in rows:
        prior = old.get(_key(row))
        if prior is None:
            out.append(f"{_key(row)}: not in the earlier rows")
        elif prior["actions"] != row["actions"]:
            out.append(f"{_key(row)}: actions differ")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="JSONL file to write the rows to")
    parser.add_argument("--compare", help="JSONL rows of an earlier run: report every row whose actions differ")
    parser.add_argument("--only", choices=("run", "every-world", "distributed"), action="append",
                        help="record only these kinds (repeatable; default: all)")
    args = parser.parse_args(argv)
    kinds = args.only or ["run", "every-world", "distributed"]
    rows = []
    with open(args.out, "w") as f:
        for kind, rows_of in (("run", run_rows), ("every-world", every_world_rows),
                              ("distributed", distributed_rows)):
            if kind not in kinds:
                continue
            for row in rows_of():
                rows.append(row)
                f.write(json.dumps(row) + "\n")
                f.flush()
                print(f"{row['mode']:11} {row['scenario']:28} {row['algo']:9} seed {row['seed']}: "
                      f"{len(row['actions'])} {'worlds' if row['mode'] == 'every-world' else 'actions'}")
    if args.compare:
        before = [json.loads(line) for line in Path(args.compare).read_text().splitlines() if line.strip()]
        differ = compare(rows, before)
        for line in differ:
            print(line)
        print(f"{len(rows)} rows, {len(differ)} differ from {args.compare}")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
