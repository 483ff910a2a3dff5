"""POrTAL in-process against distributed at the same time budget, and what recording costs.

Runs `portal run` (in-process) and `portal up --workers 2` (separate processes over Zenoh) on
the same scenario, seed and seconds per action, one after the other in one run, and prints mean
POrTAL iterations per action for both, the recording's bytes per step, and the recorder's CPU
seconds against the episode's wall time.

    python -m bench.distributed [--time-per-action 0.5] [--seeds 1 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def portal(*args):
    proc = subprocess.run([sys.executable, "-m", "portal_service.cli", *args], capture_output=True, text=True)
    if proc.returncode not in (0, 1):
        raise SystemExit(proc.stderr)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-per-action", type=float, default=0.5)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--locations", type=int, default=4)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            scen = ["--scenario", "office", "--locations", str(args.locations), "--variance", "low",
                    "--seed", str(seed), "--time-per-action", str(args.time_per_action)]
            portal("run", *scen, "--quiet", "--json", f"{tmp}/run{seed}.json")
            portal("up", *scen, "--workers", "2", "--out-dir", f"{tmp}/logs", "--json", f"{tmp}/up{seed}.json")
            run = json.loads(Path(f"{tmp}/run{seed}.json").read_text())
            up = json.loads(Path(f"{tmp}/up{seed}.json").read_text())
            it_run = statistics.mean(t["info"]["iterations"] for t in run["trace"][1:])
            it_up = statistics.mean(t["info"]["iterations"] for t in up["trace"][1:])
            ponder = statistics.mean(t["info"].get("pondered", 0) for t in up["trace"][1:])
            size = os.path.getsize(up["recording"])
            rows.append({"seed": seed, "steps_in_process": run["steps"], "steps_distributed": up["steps"],
                         "iterations_per_action_in_process": round(it_run, 1),
                         "iterations_per_action_distributed": round(it_up, 1),
                         "pondered_per_action_distributed": round(ponder, 1),
                         "recording_bytes_per_step": round(size / max(1, up["steps"])),
                         "recorder_cpu_share_of_wall": round(up["recorder_cpu_seconds"] / up["seconds"], 4)})
    print(json.dumps({"time_per_action": args.time_per_action, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
