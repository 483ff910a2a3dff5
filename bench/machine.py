"""What every benchmark records beside its figures: the machine it ran on, and where the JSON goes.

Figures from this shared, noisy 2-core machine are only comparable within one run, so each
script measures its contenders side by side and is judged by their ratio; the machine block
(cores, CPU model, load average before and after) says how busy the run was.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    return {"nproc": os.cpu_count(), "cpu_model": cpu_model(), "python": platform.python_version(),
            "load_average_start": [round(x, 2) for x in os.getloadavg()]}


def write(name: str, result: dict, started: dict, path: str | None = None) -> Path:
    """Write ``result`` with the machine block (``started``: :func:`machine` at the start) and the
    command as JSON, print it, and return the path."""
    result = {"benchmark": name, "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "command": " ".join(["python", *sys.argv]), **result, "machine": dict(started)}
    result["machine"]["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    out = Path(path) if path else RESULTS / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    print(f"written to {out}", file=sys.stderr)
    return out
