"""The fallback: the full ``fast-downward.py`` driver (translate and search) on a PDDL problem
written for the state, in a job folder of its own that is removed afterwards.

A job falls back here when the fast path cannot serve: the state does not fit the translated
template, or the fast path's plan does not check out in the simulator.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from portal_service.planning import planner_process
from portal_service.planning.downward_install import DRIVER
from portal_service.planning.planner_process import Ended


def search_with_driver(domain_file: str | Path, problem_text: str, search_args: tuple[str, ...],
                       time_limit: float, memory_limit_mb: int) -> Ended:
    """One run of the driver on ``domain_file`` and the problem ``problem_text``, with the limits."""
    with tempfile.TemporaryDirectory(prefix="portal-fd-", dir=planner_process.JOB_ROOT) as tmp:
        job = Path(tmp)
        problem_file = job / "problem.pddl"
        problem_file.write_text(problem_text)
        plan_file = job / "sas_plan"
        cmd = [sys.executable, str(DRIVER), "--plan-file", str(plan_file), "--sas-file", str(job / "output.sas"),
               str(Path(domain_file).resolve()), str(problem_file), *search_args]
        start = time.perf_counter()

        def plan_text() -> str | None:
            for path in (plan_file, Path(str(plan_file) + ".1")):
                if path.exists():
                    return path.read_text()
            return None

        with open(job / "planner.log", "wb") as out:
            proc = planner_process.spawn(cmd, subprocess.DEVNULL, out, (), tmp, memory_limit_mb)
        return planner_process.finish(proc, start, time_limit,
                                      lambda: (job / "planner.log").read_text(errors="replace"), plan_text)
