"""Fast Downward, wrapped once: the search binary and driver that ``up-fast-downward`` installs.

A planning job is cheap because the task is translated to SAS+ once per problem
(:class:`~portal_service.planning.determinize.SasTemplate`); each job swaps in the particle's
initial state and runs only the compiled ``downward`` search, in its own process with its own
(anonymous) log and plan files, with a time and memory limit. That process is started after the
previous job and waits for its task on a pipe, so its start-up is not part of the job. Plans are cached by determinized state. When
the fast path cannot serve (the state does not fit the template, or its plan does not check out
in the simulator), the job falls back to the full ``fast-downward.py`` driver on a written PDDL
problem.

"No plan exists" is a :class:`PlanStatus`, not an exception.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import resource
import select
import signal
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path

from portal_service.defaults import PLANNER_TIME_LIMIT
from portal_service.errors import PlannerError
from portal_service.model.grounding import normal_action_name
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.determinize import FastPathUnavailable, SasTemplate, pddl_problem_text
from portal_service.planning.plan_cache import PlanCache
from portal_service.planning.result import SearchResult, PlanStatus

log = logging.getLogger(__name__)

def _downward_root() -> Path:
    # Located, not imported: importing up_fast_downward pulls in unified-planning, which we
    # do not need; we use only the files it ships.
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise PlannerError("up-fast-downward is not installed (pip install up-fast-downward)")
    return Path(list(spec.submodule_search_locations)[0]) / "downward"


DOWNWARD_ROOT = _downward_root()
SEARCH_BINARY = DOWNWARD_ROOT / "builds" / "release" / "bin" / "downward"
DRIVER = DOWNWARD_ROOT / "fast-downward.py"


def _job_root() -> str | None:
    # Job files go to a RAM file system when there is one: removing a folder that held a 40 KB
    # SAS+ task cost about 2 ms on this machine's ext4 (mounted with discard), a fifth of a job.
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK | os.X_OK) else None


JOB_ROOT = _job_root()

# Search configurations, as data (like Fast Downward's aliases), chosen by the features of the
# translated task, because a heuristic refuses or mis-handles what it does not support (Fast
# Downward's documentation of each heuristic's "supported language features"; a user never picks
# a heuristic). Every search uses the real action costs (cost_type=normal, the default of each).
# "satisficing" (A* with the inadmissible FF heuristic) is the default: on sampled worlds of
# office and elevator its plans were as short as A*/LM-cut's, about 4x faster (bench/planning_job.py
# prints both). Plan length matters here: POrTAL inserts whole plans into its tree and FF-Replan
# executes them, so a detour in a plan is a detour of the robot. FF supports conditional effects;
# with axioms it over-approximates the negated ones (approximate_negative), so a dead end it reports
# is one. "optimal" guarantees cheapest plans (the bounds and hindsight optimization use it):
# LM-cut where it can, which supports neither conditional effects nor axioms; hmax (admissible,
# supports conditional effects) with conditional effects; blind search with axioms, for which
# the documentation promises no relaxation heuristic admissible.
SEARCHES: dict[tuple[str, str], tuple[str, ...]] = {
    ("satisficing", "strips"): ("--search", "astar(ff())"),
    ("satisficing", "conditional effects"): ("--search", "astar(ff())"),
    ("satisficing", "axioms"): ("--search", "astar(ff(axioms=approximate_negative))"),
    ("optimal", "strips"): ("--search", "astar(lmcut())"),
    ("optimal", "conditional effects"): ("--search", "astar(hmax())"),
    ("optimal", "axioms"): ("--search", "astar(blind())"),
}
CONFIGS = ("satisficing", "optimal")
DEFAULT_CONFIG = "satisficing"


# Exit codes of the search component and driver (Fast Downward's driver/returncodes.py).
_EXIT_STATUS = {0: PlanStatus.PLAN, 10: PlanStatus.UNSOLVABLE, 11: PlanStatus.UNSOLVABLE,
                12: PlanStatus.UNSOLVABLE, 23: PlanStatus.TIMEOUT, 24: PlanStatus.TIMEOUT,
                21: PlanStatus.TIMEOUT}


class _SearchProcess:
    """One fast job's ``downward`` process, which can be started before its task is known.

    It reads the task from a pipe, so it can be started right after the previous job and wait:
    starting the binary (exec, loading, set-up; 2-3 ms here) then overlaps the caller's own
    work instead of being part of the next job. Its log and plan go to anonymous files (the
    plan through ``/dev/fd/N``), so there is no folder to remove and none is left behind when
    the owner dies: the pipe closes then, and the process, reading end of file, exits.
    """

    def __init__(self, cmd: list[str], spawn):
        self.owner = os.getpid()  # a forked child must not feed or end its parent's process
        self.log = tempfile.TemporaryFile(dir=JOB_ROOT)
        self.plan = tempfile.TemporaryFile(dir=JOB_ROOT)
        try:
            fd = self.plan.fileno()
            self.proc: subprocess.Popen = spawn([*cmd, "--internal-plan-file", f"/dev/fd/{fd}"],
                                                subprocess.PIPE, self.log, (fd,),
                                                JOB_ROOT or tempfile.gettempdir())
        except BaseException:
            self.log.close()
            self.plan.close()
            raise

    def waiting(self) -> bool:
        return self.owner == os.getpid() and self.proc.poll() is None

    def feed(self, sas: bytes) -> bool:
        """Give it its task; False if it is gone."""
        try:
            self.proc.stdin.write(sas)
            self.proc.stdin.close()
            return True
        except (BrokenPipeError, ValueError):
            return False

    @staticmethod
    def _text(file) -> str:
        file.seek(0)
        return file.read().decode(errors="replace")

    def log_text(self) -> str:
        return self._text(self.log)

    def plan_text(self) -> str:
        return self._text(self.plan)

    def end(self) -> None:
        if self.owner != os.getpid():
            return
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        for file in (self.proc.stdin, self.log, self.plan):
            try:
                file.close()
            except OSError:  # a pipe whose reader is gone
                pass


def _end_all(processes: list[_SearchProcess]) -> None:
    while processes:
        processes.pop().end()


def wait_for_exit(proc: subprocess.Popen, timeout: float) -> bool:
    """Wait until ``proc`` ends or ``timeout`` seconds pass; True if it ended (and is reaped).

    ``Popen.wait(timeout)`` polls, sleeping 0.5, 1, 2, 4, 8, 16 ms...: a search that ends at
    8 ms is noticed at 15.5 ms, which was about half of a fast job. A pidfd becomes readable the
    moment the process ends, so the wait costs nothing past the search.
    """
    try:
        pidfd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):  # not Linux >= 5.3: the polling wait still works
        try:
            proc.wait(timeout=timeout)
            return True
        except subprocess.TimeoutExpired:
            return False
    try:
        poller = select.poll()
        poller.register(pidfd, select.POLLIN)
        if not poller.poll(timeout * 1000):
            return False
    finally:
        os.close(pidfd)
    proc.wait()
    return True


class FastDownward:
    """Plans for determinized particles of one problem. Not thread-safe: one per thread/process."""

    def __init__(self, problem: Problem, config: str = DEFAULT_CONFIG, time_limit: float = PLANNER_TIME_LIMIT,
                 memory_limit_mb: int = 2048, cache_size: int = 200_000, fast_path: bool = True,
                 standby: bool = True):
        if config not in CONFIGS:
            raise ValueError(f"unknown planner configuration {config!r} (choose from {', '.join(CONFIGS)})")
        if not SEARCH_BINARY.is_file():
            raise PlannerError(f"Fast Downward search binary not found at {SEARCH_BINARY}")
        self.problem = problem
        self.sim = Simulator(problem)
        self.config = config
        self.time_limit = time_limit
        self.memory_limit_mb = memory_limit_mb
        self.fast_path = fast_path
        self.standby = standby
        # The search process started for the next fast job (see _SearchProcess); a list, so the
        # finalizer that ends it holds no reference to the planner.
        self._next: list[_SearchProcess] = []
        weakref.finalize(self, _end_all, self._next)
        self._template: SasTemplate | None = None
        self._search_args: tuple[str, ...] | None = None
        self.cache = PlanCache(self.sim, cache_size)
        self.stats = {"calls": 0, "cache_hits": 0, "fast": 0, "driver": 0, "fallbacks": 0,
                      "search_seconds": 0.0}

    @property
    def template(self) -> SasTemplate:
        if self._template is None:
            self._template = SasTemplate(self.problem)
        return self._template

    @property
    def features(self) -> str:
        """What of the translated task decides the search: "axioms", "conditional effects" or "strips"."""
        if self.template.has_axioms:
            return "axioms"
        return "conditional effects" if self.template.has_conditional_effects else "strips"

    @property
    def search_args(self) -> tuple[str, ...]:
        """The search configuration chosen for this task (see SEARCHES)."""
        if self._search_args is None:
            self._search_args = SEARCHES[self.config, self.features]
            log.info("planner %s for a task with %s: %s", self.config, self.features, self._search_args[-1])
        return self._search_args

    @property
    def chosen_config(self) -> str:
        """One line for people: which search, and why."""
        return f"{self.config}: {self.search_args[-1]} (task with {self.features})"

    # ---- the one entry point ------------------------------------------------------------

    def plan(self, state: int) -> SearchResult:
        """A plan from ``state`` to the goal (cached by state, with the suffixes of every plan)."""
        self.stats["calls"] += 1
        hit = self.cache.get(state)
        if hit is not None:
            self.stats["cache_hits"] += 1
            return hit
        if self.sim.is_goal(state):
            result = SearchResult(PlanStatus.PLAN, (), 0.0, False, "fast", cost=0)
        else:
            result = None
            if self.fast_path:
                try:
                    result = self.plan_fast(state)
                except FastPathUnavailable as exc:
                    log.debug("fast path unavailable: %s", exc)
                if result is not None and result.status is PlanStatus.PLAN and not self._valid(state, result.plan):
                    log.warning("fast-path plan does not reach the goal in the simulator; using the driver")
                    result = None
                if result is None:
                    self.stats["fallbacks"] += 1
            if result is None:
                result = self.plan_driver(state)
        self.cache.put(state, result)
        return result

    def _valid(self, state: int, plan: tuple[int, ...]) -> bool:
        final, ok = self.sim.run_plan(state, list(plan))
        return ok and self.sim.is_goal(final)

    # ---- the fast path: search only, on the swapped SAS+ task ---------------------------

    def plan_fast(self, state: int) -> SearchResult:
        sas = self.template.sas_text(state).encode()
        job = self._search_process()
        try:
            start = time.perf_counter()
            if not job.feed(sas):
                # It died while waiting (killed from outside): this job starts its own.
                job.end()
                job = self._start_search()
                start = time.perf_counter()
                if not job.feed(sas):
                    raise PlannerError(f"{SEARCH_BINARY.name} exited before reading its task: "
                                       f"{job.log_text().strip()[-300:]}")
            result = self._finish(job.proc, start, job.log_text, job.plan_text)
        finally:
            job.end()
        if self.standby:
            self._next.append(self._start_search())
        self.stats["fast"] += 1
        return SearchResult(result.status, result.plan, result.search_time, False, "fast", result.detail, result.cost)

    def _start_search(self) -> "_SearchProcess":
        return _SearchProcess([str(SEARCH_BINARY), *self.search_args], self._spawn)

    def _search_process(self) -> "_SearchProcess":
        """The process started after the previous job, if it is still waiting; else a new one."""
        while self._next:
            job = self._next.pop()
            if job.waiting():
                return job
            job.end()
        return self._start_search()

    def close(self) -> None:
        """End the search process kept waiting for the next job (also done when collected)."""
        _end_all(self._next)

    # ---- the full driver: translate + search from a written PDDL problem ----------------

    def plan_driver(self, state: int) -> SearchResult:
        with tempfile.TemporaryDirectory(prefix="portal-fd-", dir=JOB_ROOT) as tmp:
            problem_file = Path(tmp) / "problem.pddl"
            problem_file.write_text(pddl_problem_text(self.problem, state))
            plan_file = Path(tmp) / "sas_plan"
            cmd = [sys.executable, str(DRIVER), "--plan-file", str(plan_file),
                   "--sas-file", str(Path(tmp) / "output.sas"),
                   str(Path(self.problem.files.domain).resolve()), str(problem_file), *self.search_args]
            result = self._run(cmd, tmp, plan_file)
        self.stats["driver"] += 1
        return SearchResult(result.status, result.plan, result.search_time, False, "driver", result.detail, result.cost)

    def _run(self, cmd: list[str], cwd: str, plan_file: Path) -> SearchResult:
        """Run the driver in the job folder ``cwd``, no input, with the limits."""
        start = time.perf_counter()
        job = Path(cwd)

        def plan_text() -> str | None:
            for path in (plan_file, Path(str(plan_file) + ".1")):
                if path.exists():
                    return path.read_text()
            return None

        with open(job / "planner.log", "wb") as out:
            proc = self._spawn(cmd, subprocess.DEVNULL, out, (), cwd)
        return self._finish(proc, start, lambda: (job / "planner.log").read_text(errors="replace"), plan_text)

    def _spawn(self, cmd: list[str], stdin, out, pass_fds: tuple[int, ...], cwd: str | None = None
               ) -> subprocess.Popen:
        """Start a planner process, its output to ``out``, with the memory limit.

        The output goes to a file (no pipe to pump), and the memory limit is applied with
        prlimit after the spawn rather than in a preexec function, which would force Python's
        slow fork path: together about a third of a fast job's time.
        """
        log.debug("running %s", " ".join(cmd))
        try:
            # Its own session, so a timeout kills the driver's translate/search children too.
            proc = subprocess.Popen(cmd, cwd=cwd, stdin=stdin, stdout=out, stderr=subprocess.STDOUT,
                                    pass_fds=pass_fds, start_new_session=True)
        except OSError as exc:
            raise PlannerError(f"could not run {cmd[0]}: {exc}") from exc
        limit = self.memory_limit_mb * 1024 * 1024
        try:
            resource.prlimit(proc.pid, resource.RLIMIT_AS, (limit, limit))
        except (ProcessLookupError, PermissionError, OSError):
            pass  # it already ended, or the platform refuses: the time limit still holds
        return proc

    def _finish(self, proc: subprocess.Popen, start: float, log_text, plan_text) -> SearchResult:
        """Wait for a started job within the time limit; its status and plan.

        ``log_text()`` gives the planner's output, ``plan_text()`` its plan file (None if none).
        """
        if not wait_for_exit(proc, max(0.0, self.time_limit - (time.perf_counter() - start))):
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            elapsed = time.perf_counter() - start
            self.stats["search_seconds"] += elapsed
            return SearchResult(PlanStatus.TIMEOUT, (), elapsed, detail=f"over {self.time_limit}s")
        elapsed = time.perf_counter() - start
        self.stats["search_seconds"] += elapsed
        status = _EXIT_STATUS.get(proc.returncode, PlanStatus.ERROR)
        if status is not PlanStatus.PLAN:
            lines = log_text().strip().splitlines() or [""]
            return SearchResult(status, (), elapsed, detail=f"exit code {proc.returncode}: {lines[-1]}"[:300])
        text = plan_text()
        if not text:
            return SearchResult(PlanStatus.ERROR, (), elapsed, detail="planner wrote no plan file")
        plan = self.parse_plan(text)
        return SearchResult(PlanStatus.PLAN, plan, elapsed, cost=self.sim.plan_cost(plan))

    def parse_plan(self, text: str) -> tuple[int, ...]:
        index = self.problem.task.action_index
        plan = []
        for line in text.splitlines():
            line = line.strip().lower()
            if not line or line.startswith(";"):
                continue
            line = normal_action_name(line)
            if line not in index:
                raise PlannerError(f"plan names an unknown action {line!r}")
            plan.append(index[line])
        return tuple(plan)

    def action_names(self, plan: tuple[int, ...]) -> list[str]:
        return [self.problem.task.actions[a].name for a in plan]


def planner_available() -> bool:
    return SEARCH_BINARY.is_file() and os.access(SEARCH_BINARY, os.X_OK) and DRIVER.is_file()
