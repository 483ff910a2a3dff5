"""The admission memory estimate beside the memory a problem really takes to build.

For each problem (the built-ins at their largest variant, and the large-in-one-dimension
problems of ``portal_service/testing/large_problems.py``: many ground actions, many worlds) it
builds the problem, its simulator and its exact world filter under ``tracemalloc`` and prints
the grounded sizes, the traced peak, the estimate of ``admission/sizes.py`` and their ratio.
The estimate is meant to stay above the peak (ratio above 1) without being far above it. Also
printed: the wall seconds of the build untraced, which is what the parent pays again after the
child process found the problem within the limits.

    python -m bench.admission_memory [--hop 6 8 10 12] [--items 4x10 5x10 6x8]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

from portal_service import scenarios
from portal_service.admission import memory_estimate, sizes_of
from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.problem import load_problem
from portal_service.model.simulator import Simulator
from portal_service.testing.large_problems import hop_problem, items_problem


def measure(label: str, build) -> None:
    started = time.perf_counter()
    build()
    seconds = time.perf_counter() - started
    tracemalloc.start()
    try:
        problem = build()
        WorldBelief(problem, ObservationModel(Simulator(problem)))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    sizes = sizes_of(problem)
    estimate = memory_estimate(sizes)
    print(f"{label:22s} {sizes.ground_actions:>8d} {sizes.fluent_atoms:>6d} {sizes.worlds:>9d} {seconds:>8.2f} "
          f"{peak / 2**20:>10.1f} {estimate / 2**20:>10.1f} {estimate / peak:>6.2f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hop", type=int, nargs="*", default=[6, 8, 10, 12], help="cells of the hop problem")
    parser.add_argument("--items", nargs="*", default=["4x10", "5x10", "6x8"], help="ITEMSxCELLS problems")
    args = parser.parse_args()
    scenarios.load("teaser")  # imports and one-time set-up outside the measurements
    print(f"{'problem':22s} {'actions':>8s} {'atoms':>6s} {'worlds':>9s} {'build s':>8s} {'peak MiB':>10s} "
          f"{'est. MiB':>10s} {'ratio':>6s}")
    for name in scenarios.BUILTINS:
        measure(f"{name} N={scenarios.MAX_LOCATIONS}", lambda: scenarios.load(name, scenarios.MAX_LOCATIONS))
    with tempfile.TemporaryDirectory(prefix="admission-memory-") as tmp:
        for cells in args.hop:
            folder = hop_problem(Path(tmp) / f"hop{cells}", cells)
            measure(f"hop {cells} cells", lambda: load_problem(folder))
        for spec in args.items:
            items, cells = (int(x) for x in spec.split("x"))
            folder = items_problem(Path(tmp) / f"items{spec}", items, cells)
            measure(f"items {spec}", lambda: load_problem(folder))


if __name__ == "__main__":
    main()
