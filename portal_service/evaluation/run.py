"""Run a grid: plan the missing episodes, run them in parallel processes (or on a dask cluster,
:mod:`portal_service.evaluation.cluster`), append each result.

The order is episode-major (episode 0 of every cell, its reference values, then episode 1 of
every cell, ...), so a run stopped early has covered every cell equally. Results already in
``<out>/results.jsonl`` (key: cell + episode) and ``<out>/bounds.jsonl`` (key: setting + seed)
are not run again: an interrupted run resumes, a finished run re-run runs nothing. The exception
is a references row made under an older rule, which lacks what the grid now asks for
(:func:`references_outdated`): it is run again and the new row supersedes it.

A cell whose first ``grid.limit_stop`` episodes all ended at the step limit without the goal
runs no more (:func:`stopped_at_limit`): that is checked when the run is planned and again as
each task is handed out, which is why tasks go out as slots free up rather than all at once.

This module never prints: progress goes to a callback (the CLI shows it).
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

from portal_service.errors import PortalError
from portal_service.evaluation import store
from portal_service.evaluation.cluster import ClusterError, ClusterPool, LocalPool
from portal_service.evaluation.grid import Cell, Grid, Setting

# A guess of an episode's length (steps) for the time-left estimate before anything has finished.
_GUESS_STEPS = 40


class EvaluationError(PortalError):
    """The evaluation cannot go on (a worker process died, the output folder is unusable, ...)."""


@dataclass(frozen=True)
class Task:
    kind: str  # "episode" or "references"
    setting: Setting
    episode: int  # the seed
    cell: Cell | None = None

    @property
    def key(self) -> str:
        if self.cell is not None:
            return f"{self.cell.key}#{self.episode}"
        return f"{self.setting.key}#{self.episode}"

    @property
    def group(self) -> str:
        """Tasks expected to take about as long as each other."""
        return self.cell.key if self.cell is not None else f"references/{self.setting.key}"

    @property
    def label(self) -> str:
        s = self.setting
        where = f"{s.domain} N={s.locations} {s.variance}"
        if self.cell is None:
            return f"{where} references #{self.episode}"
        return f"{where} {self.cell.algo} {self.cell.budget_label} #{self.episode}"

    def prior_seconds(self, grid: Grid) -> float:
        """A rough a-priori duration, only for the time-left estimate (calibrated as results come)."""
        if self.cell is None:
            worlds = self.setting.locations ** 3
            seconds = 0.5
            if worlds <= grid.clairvoyant_max_worlds:
                seconds += 0.25 * worlds
            if self.setting.locations <= grid.exact_max_locations:
                # 8 worlds are solved in about a second; from N = 4 on the search mostly runs to
                # its limit (the distances of every world included) and then, about a tenth more,
                # completes and values the best policy found.
                seconds += 1.0 if worlds <= 8 else 1.1 * grid.exact_time_limit
            return seconds
        c = self.cell
        factor = c.budget().first_action_factor
        if c.budget_seconds is not None:
            return 0.5 + c.budget_seconds * (factor + _GUESS_STEPS)
        if c.budget_iterations is not None:
            return 0.5 + 0.01 * c.budget_iterations * (factor + _GUESS_STEPS)
        return 0.5


# What an exact search that did not run, or ran under the rule before intervals, left behind.
_NO_INTERVAL = (None, "not attempted", "limit")


def predates_intervals(record: dict) -> bool:
    """Whether a references row was made before every exact search kept its optimum or
    [lower, upper]: the search was not attempted at its N ("not attempted"), or stopped without
    keeping bounds ("limit", or no ``exact_lower`` at all: a killed or failed one then). A solved
    row read through :func:`store.bounds_file` has its interval, [value, value]."""
    return record.get("exact_status") in _NO_INTERVAL or "exact_lower" not in record


def made_again(record: dict) -> bool:
    """Whether a run of the grid makes a references row again where it runs the exact search:
    a row from before intervals (:func:`predates_intervals`), or one whose search was killed. A
    kill says the machine gave no answer in time (a loaded one can), not that there is none; an
    "error" is the search's own and would come again, so it stays."""
    return predates_intervals(record) or record.get("exact_status") == "killed"


def references_outdated(record: dict, grid: Grid) -> bool:
    """Whether a references row lacks what ``grid`` asks of it, so a run makes it again: where
    the grid runs the exact search (N <= its ``exact_max_locations``), :func:`made_again`."""
    return record["locations"] <= grid.exact_max_locations and made_again(record)


def at_limit(record: dict, cell: Cell) -> bool:
    """Whether an episode ended at its cell's step limit without the goal."""
    return not record["reached_goal"] and int(record["steps"]) >= cell.max_steps


def stopped_at_limit(cell: Cell, episodes: Mapping[int, dict], limit_stop: int | None) -> bool:
    """Whether ``cell`` runs no more episodes: its first ``limit_stop`` (``episodes``: episode ->
    record) are all in and each ended at the step limit without the goal."""
    if not limit_stop:
        return False
    return all(i in episodes and at_limit(episodes[i], cell) for i in range(limit_stop))


def _stopped(task: Task, results: store.JsonLines, grid: Grid) -> bool:
    if task.cell is None or not grid.limit_stop or task.episode < grid.limit_stop:
        return False
    firsts = {i: results.records[k] for i in range(grid.limit_stop)
              if (k := f"{task.cell.key}#{i}") in results.records}
    return stopped_at_limit(task.cell, firsts, grid.limit_stop)


def tasks_for(grid: Grid, episodes: int) -> list[Task]:
    out = []
    for i in range(episodes):
        out += [Task("episode", cell.setting, i, cell) for cell in grid.cells]
        if grid.references:
            out += [Task("references", setting, i) for setting in grid.settings]
    return out


@dataclass
class Progress:
    """One finished task, and where the run stands."""

    done: int
    total: int
    elapsed: float
    left: float | None  # estimated seconds to go
    task: Task
    record: dict | None
    error: str | None


@dataclass
class RunPlan:
    grid: Grid
    out: Path
    episodes: int
    todo: list[Task]
    already: int  # tasks of this grid and episode count found done on disk
    total: int
    bad_lines: int  # unreadable lines in the JSONL files (a torn last line after a kill)
    stopped: list[Task] = field(default_factory=list)  # not run: their cell stopped at the step limit


@dataclass
class RunSummary:
    ran: int = 0
    failed: list[tuple[Task, str]] = field(default_factory=list)
    stopped: list[Task] = field(default_factory=list)  # left out during the run: their cell stopped at the limit
    seconds: float = 0.0
    interrupted: bool = False


def plan_run(grid: Grid, out: Path, episodes: int) -> RunPlan:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise EvaluationError(f"{out}: not a folder")
    results, bounds = store.results_file(out), store.bounds_file(out)
    tasks = tasks_for(grid, episodes)

    def done(t: Task) -> bool:
        if t.cell is not None:
            return t.key in results
        return t.key in bounds and not references_outdated(bounds.records[t.key], grid)

    missing = [t for t in tasks if not done(t)]
    cut = {t.key for t in missing if _stopped(t, results, grid)}
    stopped = [t for t in missing if t.key in cut]
    todo = [t for t in missing if t.key not in cut]
    return RunPlan(grid, out, episodes, todo, len(tasks) - len(missing), len(tasks),
                   results.bad_lines + bounds.bad_lines, stopped)


class _Clock:
    """Time left: remaining tasks' expected durations over the workers, calibrated as tasks finish.

    A task's expected duration is the mean of its group's finished tasks (same cell, or same
    setting's references) if there are any, else its prior times the observed/prior ratio so far.
    """

    def __init__(self, grid: Grid, tasks: list[Task], jobs: int):
        self.grid = grid
        self.jobs = jobs
        self.remaining = {t.key: t for t in tasks}
        self.observed: dict[str, list[float]] = {}
        self.prior_done = 0.0
        self.observed_done = 0.0

    def finished(self, task: Task, seconds: float) -> None:
        self.remaining.pop(task.key, None)
        self.observed.setdefault(task.group, []).append(seconds)
        self.prior_done += task.prior_seconds(self.grid)
        self.observed_done += seconds

    def left(self) -> float:
        ratio = self.observed_done / self.prior_done if self.prior_done > 0 else 1.0
        total = 0.0
        for t in self.remaining.values():
            seen = self.observed.get(t.group)
            total += sum(seen) / len(seen) if seen else t.prior_seconds(self.grid) * ratio
        return total / max(1, min(self.jobs, len(self.remaining)))


def _machine() -> dict:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"cpus": os.cpu_count(), "machine": platform.machine(), "system": platform.platform(),
            "processor": platform.processor() or None, "python": sys.version.split()[0], "commit": commit}


def connect(cluster: str | None, jobs: int) -> LocalPool | ClusterPool:
    """The local pool of ``jobs`` processes, or the dask cluster whose scheduler is at ``cluster``."""
    if cluster is None:
        return LocalPool(jobs)
    try:
        return ClusterPool(cluster)
    except ClusterError as exc:
        raise EvaluationError(str(exc)) from None


def execute(plan: RunPlan, jobs: int, progress: Callable[[Progress], None] | None = None,
            pool: LocalPool | ClusterPool | None = None) -> RunSummary:
    """Run ``plan.todo`` on ``pool`` (default: ``jobs`` local processes), appending each result
    as soon as it arrives. The pool is shut down at the end (a cluster is only disconnected)."""
    from portal_service.evaluation.episodes import run_task

    grid = plan.grid
    results, bounds = store.results_file(plan.out), store.bounds_file(plan.out)
    summary = RunSummary()
    started = time.perf_counter()
    stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    slots = pool.slots if pool is not None else jobs  # a LocalPool made below has ``jobs`` slots
    clock = _Clock(grid, plan.todo, slots)
    done = plan.already
    meta = {"grid": grid.name, "budget_scale": grid.budget_scale, "episodes": plan.episodes, "jobs": slots,
            "started": stamp, "to_run": len(plan.todo), "already_done": plan.already,
            "skipped_algorithms": grid.skipped}
    ok = False
    # From here on an interrupt is recorded: the machine's description runs `git`, and making the
    # pool starts processes, either of which a SIGTERM may arrive during.
    try:
        meta.update(_machine())
        if isinstance(pool, ClusterPool):
            meta["cluster"] = {"scheduler": pool.address, "workers": pool.workers,
                               "threads_per_worker": pool.threads_per_worker}
        if pool is None and plan.todo:
            pool = LocalPool(jobs)
        waiting = list(plan.todo)
        pending = {}
        finished = pool.as_completed() if pool is not None else iter(())

        def awaits_firsts(task: Task) -> bool:
            """A later episode of a cell whose first ones are still running waits for them."""
            if task.cell is None or not grid.limit_stop or task.episode < grid.limit_stop:
                return False
            running = {t.key for t, _ in pending.values()}
            return any(f"{task.cell.key}#{i}" in running for i in range(grid.limit_stop))

        def hand_out() -> None:
            # Twice the slots, so a slot that frees up has its next task waiting.
            i = 0
            while i < len(waiting) and len(pending) < 2 * slots:
                task = waiting[i]
                if _stopped(task, results, grid):
                    summary.stopped.append(waiting.pop(i))
                    clock.remaining.pop(task.key, None)
                    continue
                if awaits_firsts(task):
                    i += 1
                    continue
                waiting.pop(i)
                if task.cell is not None:
                    args = (task.cell, task.episode, grid.name)
                else:
                    args = (task.setting, task.episode, grid.clairvoyant_max_worlds, grid.exact_max_locations,
                            grid.exact_time_limit)
                future = pool.submit(run_task, task.kind, args)
                pending[future] = (task, time.perf_counter())
                finished.add(future)

        hand_out()
        for future in finished:
            task, _submitted = pending.pop(future)
            try:
                record = future.result()
            except BrokenProcessPool as exc:
                raise EvaluationError(f"a worker process died while running {task.label} ({exc})") from None
            except Exception as exc:  # a result that could not be sent back; a cluster's worker lost
                record = {"error": f"{type(exc).__name__}: {' '.join(str(exc).split())}"}
            error = record.get("error")
            done += 1
            summary.ran += 1
            seconds = record.get("wall_seconds", record.get("seconds", 0.0)) or 0.0
            clock.finished(task, seconds)
            if error is not None:
                summary.failed.append((task, error))
                record = None
            elif task.cell is not None:
                results.append(record)
            else:
                bounds.append(record)
            if progress is not None:
                progress(Progress(done, plan.total, time.perf_counter() - started, clock.left(), task,
                                  record, error))
            hand_out()
        ok = True
    except KeyboardInterrupt:
        summary.interrupted = True
        raise
    finally:
        if pool is not None:
            pool.shutdown(ok)
        summary.seconds = time.perf_counter() - started
        meta.update({"finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                     "ran": summary.ran, "failed": len(summary.failed),
                     "stopped_at_limit": len(plan.stopped) + len(summary.stopped), "interrupted": summary.interrupted,
                     "seconds": round(summary.seconds, 1)})
        store.append_run(plan.out, meta)
    return summary
