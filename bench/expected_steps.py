"""Expected cost over every world: each planner run in all worlds of a scenario variant, weighted
by the prior, so that which world the draw picked stops being the noise of the comparison.

A sampled episode measures a planner in one world; at 2 locations the eight worlds' steps differ
by 20 or more, so 10 sampled episodes leave an SE of 2 steps that is mostly the world draw.
Here variant i (scenario seed i) is run in each of its worlds w, with solver seed i, and scored

    E_i = sum_w P(w) * cost_i(w)

where cost_i(w) is the sum of the costs of the actions the episode executed, failed ones
included (its steps in a domain without action costs). That is the quantity the exact optimum
and the clairvoyant bound are in, so it is the one to set beside them; the expected steps
sum_w P(w) * steps_i(w) are reported too. The table gives the mean ± SE of E_i over the
variants, the paired difference of each planner against the first, and, with
``--exact-seconds``, the exact optimum's expected cost where it is solved in time and the
clairvoyant bound (the difference to the optimum is paired over the solved variants only; a
stopped search's interval is in the JSON rows).

    python -m bench.expected_steps [--settings office:2:low ward:2:high ...] [--variants 10]
        [--algos ffreplan portal:25 portal:100 'portal:25:approx=siblings,choose=value' ...]
        [--first-variant 0] [--max-steps 300] [--exact-seconds 120] [--references OUT/bounds.jsonl] [--json PATH]
        [--rows docs/results/expected-cost-DATE.jsonl]

An algorithm is ``ALGO[:ITERATIONS[:NAME=VALUE,...]]``; the settings are typed and checked as
``--setting`` is. One Fast Downward planner serves every run on a variant: its plans depend on
the state alone, so sharing the plan cache changes no action under an iteration budget. The
worlds of a variant run together as a tree of histories (``runner.run_every_world``: one solver
per group of worlds that have observed the same, forked where they observe differently), the
same actions in each world as one episode per world, in far fewer decisions.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass

from bench import machine
from bench.claims import stat_text
from bench.labels import label_parts
from portal_service import scenarios
from portal_service.defaults import MAX_STEPS
from portal_service.planning.fast_downward import FastDownward
from portal_service.runner import run_every_world
from portal_service.solvers.registry import needs_planner, parse_settings
from portal_service.solvers.base import Budget


@dataclass(frozen=True)
class Contender:
    label: str
    algo: str
    iterations: int | None
    settings: dict


def parse_contender(text: str) -> Contender:
    algo, iterations, settings = label_parts(text)
    if iterations and not iterations.isdigit():
        raise ValueError(f"{text!r}: the iterations after {algo}: must be a whole number")
    return Contender(text, algo, int(iterations) if iterations else None,
                     parse_settings(algo, [s for s in settings.split(",") if s]))


def prior_weighted(episodes) -> dict:
    """{"expected": sum_w P(w) cost(w), "expected_steps": sum_w P(w) steps(w), "goals", "worlds"}
    of ``(P(w), run)`` pairs, one per world (a run has ``cost``, ``steps`` and ``reached_goal``)."""
    expected, expected_steps, goals, worlds = 0.0, 0.0, 0, 0
    for p, r in episodes:
        expected += p * r.cost
        expected_steps += p * r.steps
        goals += r.reached_goal
        worlds += 1
    return {"expected": expected, "expected_steps": expected_steps, "goals": goals, "worlds": worlds}


def expected_cost(problem, contender: Contender, seed: int, planner, max_steps: int) -> dict:
    # FF-Replan and hindsight do not consult their budget; any iteration count will do for them.
    budget = Budget(iterations=contender.iterations or 1)
    shared = planner if needs_planner(contender.algo, contender.settings) else None
    runs = run_every_world(problem, contender.algo, budget, seed, max_steps=max_steps, settings=contender.settings,
                           planner=shared)
    return prior_weighted((run.probability, run) for run in runs)


def exact_value(problem, seconds: float) -> dict:
    """The exact optimum's expected cost (``value``, None if the search was stopped), its interval
    [lower, upper] (equal when solved) and the clairvoyant bound, all in cost, by
    ``limit.exact.optimum`` within ``seconds``."""
    from portal_service.limit.exact import optimum

    started = time.perf_counter()
    result = optimum(problem, time_limit=seconds)
    return {"value": result.value, "lower": result.lower, "upper": result.upper,
            "clairvoyant": result.clairvoyant, "stopped_by": result.stopped_by,
            "seconds": round(time.perf_counter() - started, 2)}


def known_references(path: str) -> dict[tuple[str, int], dict]:
    """(setting as domain:N:variance, seed) -> {"exact": expected cost or None, "clairvoyant":
    the clairvoyant bound's expectation over all worlds or None}, from a grid's bounds.jsonl
    (both in cost since action costs are in the model; in a unit-cost domain cost = steps)."""
    out: dict[tuple[str, int], dict] = {}
    with open(path) as f:
        for line in f:
            row = json.loads(line)
            key = (f"{row['domain']}:{row['locations']}:{row['variance']}", int(row["seed"]))
            ref = out.setdefault(key, {"exact": None, "clairvoyant": None})
            for name, field in (("exact", "exact_value"), ("clairvoyant", "clairvoyant")):
                if row.get(field) is not None:
                    ref[name] = row[field]
    return out


def measured_args(argv: list[str], outputs: tuple[str, ...] = ("--json", "--rows")) -> list[str]:
    """The arguments that say what was measured: the output files (``outputs``) dropped, so a
    kept row's command names no path of the machine it ran on."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
        elif arg in outputs:
            skip = True
        elif not arg.startswith(tuple(f"{o}=" for o in outputs)):
            out.append(arg)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settings", nargs="+", default=["office:2:low", "office:2:high", "elevator:2:low",
                                                       "elevator:2:high"])
    ap.add_argument("--variants", type=int, default=10)
    ap.add_argument("--first-variant", type=int, default=0,
                    help="start at this variant (to add variants to rows already kept)")
    ap.add_argument("--algos", nargs="+", default=["ffreplan", "portal:25", "portal:100"])
    ap.add_argument("--max-steps", type=int, default=MAX_STEPS)
    ap.add_argument("--max-worlds", type=int, default=64, help="skip variants with more worlds than this")
    ap.add_argument("--exact-seconds", type=float, default=0.0,
                    help="also the exact optimum (limit.exact), at most this long per variant")
    ap.add_argument("--references", metavar="BOUNDS_JSONL",
                    help="the exact optima and clairvoyant bounds a grid run already found")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--rows", metavar="JSONL",
                    help="append each row, with its command, to this file as soon as it is measured "
                         "(a stopped run keeps what it measured; docs/results/expected-cost-*.jsonl are such files)")
    args = ap.parse_args()
    found = known_references(args.references) if args.references else {}
    try:
        contenders = [parse_contender(a) for a in args.algos]
    except ValueError as exc:
        ap.error(f"--algos: {exc}")
    started = machine.machine()
    command = " ".join(["python", "-m", "bench.expected_steps", *measured_args(sys.argv[1:])])
    rows, table = [], []

    def keep(row: dict) -> None:
        rows.append(row)
        if args.rows:
            with open(args.rows, "a") as f:
                f.write(json.dumps({**row, "command": command}) + "\n")

    for spec in args.settings:
        domain, n, variance = spec.split(":")
        scores: dict[str, list[float]] = {c.label: [] for c in contenders}
        steps: dict[str, list[float]] = {c.label: [] for c in contenders}
        exact: dict[int, float] = {}
        clairvoyant: list[float] = []
        for seed in range(args.first_variant, args.variants):
            problem = scenarios.load(domain, int(n), variance, seed)
            if problem.n_worlds > args.max_worlds:
                ap.error(f"{spec} has {problem.n_worlds} worlds, more than --max-worlds {args.max_worlds}")
            planner = FastDownward(problem)
            for c in contenders:
                t = time.perf_counter()
                got = expected_cost(problem, c, seed, planner, args.max_steps)
                scores[c.label].append(got["expected"])
                steps[c.label].append(got["expected_steps"])
                keep({"setting": spec, "variant": seed, "algo": c.label, **got,
                      "seconds": round(time.perf_counter() - t, 2)})
                print(f"{spec} variant {seed} {c.label}: E[cost] = {got['expected']:.2f}, "
                      f"E[steps] = {got['expected_steps']:.2f} "
                      f"(goal in {got['goals']}/{got['worlds']} worlds)", flush=True)
            planner.close()
            ref = found.get((spec, seed), {})
            if ref.get("clairvoyant") is not None:
                clairvoyant.append(ref["clairvoyant"])
            if ref.get("exact") is not None:
                exact[seed] = ref["exact"]
            elif args.exact_seconds > 0:
                got = exact_value(problem, args.exact_seconds)
                if got["value"] is not None:
                    exact[seed] = got["value"]
                if ref.get("clairvoyant") is None:
                    clairvoyant.append(got["clairvoyant"])
                keep({"setting": spec, "variant": seed, "algo": "exact", "expected": got["value"], **got})
                what = (f"{got['value']:.2f}" if got["value"] is not None else
                        f"[{got['lower']:.2f}, {got['upper']:.2f}] (stopped by {got['stopped_by']})")
                print(f"{spec} variant {seed} exact: {what} in {got['seconds']} s", flush=True)
        base = contenders[0].label
        line = {"setting": spec}
        if exact:
            line["exact"] = stat_text(list(exact.values()), 2) + f" ({len(exact)} solved)"
        if len(clairvoyant) == args.variants - args.first_variant:
            line["clairvoyant"] = stat_text(clairvoyant, 2)
        for c in contenders:
            mine = scores[c.label]
            line[c.label] = stat_text(mine, 2)
            if steps[c.label] != mine:  # a domain with action costs: its expected steps beside
                line[f"{c.label} steps"] = stat_text(steps[c.label], 2)
            if c.label != base:
                line[f"{c.label} - {base}"] = stat_text([x - y for x, y in zip(mine, scores[base])], 2, sign=True)
            if exact:
                gap = [mine[s - args.first_variant] - v for s, v in exact.items()]  # mine[0] is the first variant
                line[f"{c.label} - exact"] = stat_text(gap, 2, sign=True) + f" ({len(exact)} solved)"
        table.append(line)
    print()
    columns = list(dict.fromkeys(k for line in table for k in line))
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for line in table:
        print("| " + " | ".join(line.get(k, "") for k in columns) + " |")
    machine.write("expected_steps", {"variants": args.variants, "first_variant": args.first_variant,
                                    "max_steps": args.max_steps,
                                    "table": table, "rows": rows}, started, args.json)


if __name__ == "__main__":
    main()
