"""The limit under noise: the interval [lower, upper] on the optimal expected cost, and its width,
per small noisy problem (``limit.noisy.noisy_bounds``, as ``portal bounds`` computes it).

    python -m bench.limit_noise [--variants teaser office:2:low:1 ...] [--miss 0.1 0.3]
        [--false-alarm 0] [--fail 0] [--time-limit 60] [--jsonl PATH]

Each variant is grounded afresh and bounded within the time limit (grounding not included in
it); one JSON line per (variant, noise): lower and upper end, width (upper - lower) / lower,
whether the ends met or what stopped the deepening, the largest k whose relaxation J_k was
solved, J_0 (the noise-free optimum, when solved), the clairvoyant bound, seconds, expansions.
``python -m bench.limit_doc`` makes docs/limit.md's table of them.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from bench import machine

from portal_service.limit.noisy import noisy_bounds
from portal_service.scenarios import Noise
from portal_service.scenarios.reference import ProblemRef

DEFAULT_VARIANTS = ("teaser", "office:2:low:1", "office:2:high:2", "elevator:2:low:1", "elevator:2:high:2",
                    "ward:2:low:1", "ward:2:high:2")


def reference(label: str, noise: Noise) -> ProblemRef:
    if label == "teaser":
        return ProblemRef.builtin("teaser", noise=noise)
    domain, n, variance, seed = label.split(":")
    return ProblemRef.named(domain, int(n), variance, int(seed), noise=noise)


def _figure(x: float) -> float | None:
    return None if x == float("inf") else round(x, 6)


def _significant(x: float) -> float | None:
    """Six significant digits: a width far below the ends' own rounding is still seen."""
    return None if x == float("inf") else float(f"{x:.6g}")


def measure(label: str, noise: Noise, time_limit: float) -> dict:
    started = time.perf_counter()
    problem = reference(label, noise).load()
    grounded = time.perf_counter() - started
    result = noisy_bounds(problem, time_limit=time_limit)
    first = result.deepening[0] if result.deepening else {}
    return {"variant": label, "miss": noise.miss, "false_alarm": noise.false_alarm, "fail": noise.fail,
            "worlds": problem.n_worlds, "solved": result.solved, "lower": _figure(result.lower),
            "upper": _figure(result.upper), "width": _significant(result.width), "stopped_by": result.stopped_by,
            "budget": result.budget, "noise_free": _figure(first["lower"]) if first.get("lower") else None,
            "clairvoyant": _figure(result.clairvoyant), "seconds": round(result.seconds, 3),
            "grounding_seconds": round(grounded, 3), "expansions": result.expansions,
            "distances": result.distances.get("method"), "time_limit": time_limit,
            "load_average": [round(x, 2) for x in os.getloadavg()]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS),
                    help="teaser or DOMAIN:N:VARIANCE:SEED (default: %(default)s)")
    ap.add_argument("--miss", nargs="+", type=float, default=[0.1, 0.3])
    ap.add_argument("--false-alarm", type=float, default=0.0)
    ap.add_argument("--fail", type=float, default=0.0)
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per problem (default 60)")
    ap.add_argument("--jsonl", metavar="PATH", help="append one JSON line per problem")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    started = machine.machine()
    rows = []
    for label in args.variants:
        for miss in args.miss:
            row = measure(label, Noise(miss, args.false_alarm, args.fail), args.time_limit)
            row["command"] = " ".join(["python -m bench.limit_noise", f"--variants {label}", f"--miss {miss:g}",
                                       f"--false-alarm {args.false_alarm:g}", f"--fail {args.fail:g}",
                                       f"--time-limit {args.time_limit:g}"])
            rows.append(row)
            ends = f"{row['lower']}, {row['upper']}"
            how = "closed" if row["solved"] else f"stopped by {row['stopped_by']}"
            print(f"{label} miss {miss:g}: [{ends}] width {row['width']} ({how}, k = {row['budget']}, "
                  f"{row['seconds']:.2f} s)", flush=True)
            if args.jsonl:
                with open(args.jsonl, "a") as f:
                    f.write(json.dumps(row) + "\n")
    machine.write("limit_noise", {"time_limit": args.time_limit, "rows": rows}, started, args.json)


if __name__ == "__main__":
    main()
