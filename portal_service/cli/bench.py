"""bench: the paper's evaluation grid (or a smoke grid), run in parallel and resumable."""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
from pathlib import Path

from portal_service.cli.arguments import EXIT_FAILED, EXIT_OK, UsageError, positive_float, positive_int


def stopped_text(tasks, grid) -> str:
    """What a run leaves out because cells stopped at the step limit, in one line."""
    cells = list(dict.fromkeys(t.cell.key for t in tasks))
    shown = ", ".join(cells[:3]) + (f" and {len(cells) - 3} more" if len(cells) > 3 else "")
    episodes = f"{len(tasks)} episode{'' if len(tasks) == 1 else 's'}"
    of = f"{len(cells)} cell{'' if len(cells) == 1 else 's'}"
    return (f"{episodes} of {of} not run: each cell's first {grid.limit_stop} episodes ended at the step limit "
            f"without the goal ({shown})")


def interrupt_handler(bench_pid: int):
    """SIGTERM and Ctrl-C stop the bench process by KeyboardInterrupt, and only it.

    A worker is forked with the bench's handlers and sets its own in its initializer; a signal that
    lands before then would otherwise raise KeyboardInterrupt on the worker's copy of the bench's
    stack, outside multiprocessing's bootstrap, and the worker would run the bench's interrupt path
    and never exit, so the bench would wait for it forever. Such a worker ends at SIGTERM, as the
    default action would end it, and leaves Ctrl-C to the bench, which then ends it with SIGTERM.
    """
    def interrupt(signum, _frame) -> None:
        if os.getpid() != bench_pid:
            if signum == signal.SIGTERM:
                os._exit(128 + signum)
            return
        raise KeyboardInterrupt
    return interrupt


def cmd_bench(args) -> int:
    import time

    from portal_service import evaluation

    # `kill`, a batch system's time limit or a CI timeout sends SIGTERM: stop as Ctrl-C does, so the
    # worker processes are ended and runs.jsonl records the interrupted run, instead of dying mid-run.
    interrupt = interrupt_handler(os.getpid())
    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGINT, interrupt)
    # An interrupted bench that never exits is stuck where no Python handler runs (a lock, a join):
    # `kill -USR1` writes every thread's stack to stderr from the C signal handler.
    faulthandler.register(signal.SIGUSR1, all_threads=True)

    def hms(seconds: float) -> str:
        seconds = int(round(seconds))
        return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"

    grid = evaluation.make_grid(args.grid, args.budget_scale)
    from portal_service.solvers.registry import ALGORITHMS

    def listed(flag: str, text: str | None, choices, kind=str):
        if text is None:
            return None
        items = [t.strip() for t in text.split(",") if t.strip()]
        try:
            values = [kind(t) for t in items]
        except ValueError:
            raise UsageError(f"portal bench: {flag}: expected a comma-separated list, got {text!r}") from None
        bad = [v for v in values if v not in choices]
        if bad or not values:
            raise UsageError(f"portal bench: {flag}: unknown value {bad[0] if bad else text!r} "
                             f"(choose from {', '.join(map(str, choices))})")
        return tuple(values)

    grid = grid.select(
        algorithms=listed("--algos", args.algos, tuple(ALGORITHMS)),
        domains=listed("--domains", args.domains, tuple(dict.fromkeys(c.domain for c in grid.cells))),
        locations=listed("--locations", args.locations, tuple(dict.fromkeys(c.locations for c in grid.cells)), int),
        variances=listed("--variances", args.variances, tuple(dict.fromkeys(c.variance for c in grid.cells))),
        skip=tuple(args.skip))
    if not grid.cells:
        raise UsageError("portal bench: the filters leave no cell to run")
    if args.budget_scale is not None and grid.budget_scale is None:
        raise UsageError(f"portal bench: --budget-scale scales time budgets; grid {grid.name} has iteration budgets")
    episodes = args.episodes or grid.default_episodes
    cpus = os.cpu_count() or 1
    jobs = args.jobs or cpus
    out = Path(args.out or Path("bench/out") / grid.name)
    for algo, why in grid.skipped.items():
        print(f"bench: skipping {algo}: {why}", file=sys.stderr)
    if grid.budget_scale is not None and jobs > cpus:
        print(f"bench: warning: {jobs} jobs on {cpus} CPUs: time budgets would buy less than they say", file=sys.stderr)
    try:
        from portal_service.evaluation.report import check_plotting

        check_plotting()  # before the episodes run, not after
        plan = evaluation.plan_run(grid, out, episodes)
    except evaluation.EvaluationError as exc:
        raise UsageError(f"portal bench: {exc}") from None
    pool = None
    if args.cluster is not None and plan.todo:
        try:
            pool = evaluation.connect(args.cluster, jobs)
        except evaluation.EvaluationError as exc:
            raise UsageError(f"portal bench: --cluster: {exc}") from None
        if grid.budget_scale is not None and pool.threads_per_worker > 1:
            print(f"bench: warning: workers with {pool.threads_per_worker} threads: episodes sharing a process "
                  "would get less than their time budget (start workers with --nthreads 1)", file=sys.stderr)
    where = pool.where if pool is not None else f"{jobs} processes"
    scale = "iteration budgets" if grid.budget_scale is None else f"budget scale {grid.budget_scale:g}"
    refs = (f"the references of {len(grid.settings)} settings" if grid.references
            else "no references (skipped)")
    print(f"bench: grid {grid.name} ({scale}): {len(grid.cells)} cells x {episodes} episodes and {refs}: "
          f"{plan.total} tasks, {plan.already} already done, {len(plan.todo)} "
          f"to run on {where}; results in {out}", file=sys.stderr)
    if plan.bad_lines:
        print(f"bench: ignored {plan.bad_lines} unreadable lines in {out}/*.jsonl", file=sys.stderr)
    if plan.stopped:
        print(f"bench: {stopped_text(plan.stopped, grid)}", file=sys.stderr)

    def show(p) -> None:
        if p.error is not None:
            what = f"FAILED: {p.error}"
        elif p.task.cell is not None:
            r = p.record
            what = f"{r['steps']} steps{'' if r['reached_goal'] else ' (goal NOT reached)'}, {r['seconds']:.1f} s"
        else:
            r = p.record
            what = f"d*={r['world_optimal']}, clairvoyant {r['clairvoyant']}, exact {r['exact_status']}"
            if r.get("exact_status") == "stopped":
                what += f" by {r['exact_stopped_by']} in [{r['exact_lower']:.2f}, {r['exact_upper']:.2f}]"
        left = "?" if p.left is None else hms(p.left)
        print(f"[{p.done}/{p.total}] {hms(p.elapsed)} elapsed, ~{left} left  {p.task.label}: {what}",
              file=sys.stderr, flush=True)

    started = time.perf_counter()
    try:
        summary = evaluation.execute(plan, jobs, show, pool)
        paths = evaluation.write_report(grid, out, episodes)
    except evaluation.EvaluationError as exc:
        print(f"error: portal bench: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"bench: interrupted after {hms(time.perf_counter() - started)}; every finished task is in {out}, "
              "and the same command resumes from them", file=sys.stderr)
        raise
    for path in paths:
        print(path)
    print(f"bench: ran {summary.ran} tasks in {hms(time.perf_counter() - started)}", file=sys.stderr)
    if summary.stopped:
        print(f"bench: then {stopped_text(summary.stopped, grid)}", file=sys.stderr)
    if summary.failed:
        task, error = summary.failed[0]
        print(f"bench: {len(summary.failed)} tasks failed (they run again next time); first: {task.label}: {error}",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


# ---- parsers ------------------------------------------------------------------------------

def add_bench(sub) -> None:
    p = sub.add_parser("bench", help="the paper's evaluation grid (or a quick smoke grid): parallel episodes, "
                                     "resumable JSONL results, PNG plots and a markdown table")
    from portal_service.evaluation.grid import GRID_NAMES

    p.add_argument("--grid", required=True, choices=GRID_NAMES)
    p.add_argument("--episodes", type=positive_int, help="episodes per cell (default: paper 10, smoke 2)")
    p.add_argument("--algos", help="only these algorithms, comma-separated (a later full run resumes from them)")
    p.add_argument("--domains", help="only these domains, comma-separated")
    p.add_argument("--locations", help="only these numbers of candidate locations N, comma-separated")
    p.add_argument("--variances", help="only these variances, comma-separated")
    p.add_argument("--skip", action="append", default=[], metavar="ALGO/BUDGET",
                   help="leave out cells whose algo/budget label starts with this, e.g. pomcp/1s, or "
                        "'references' for the bounds (repeatable)")
    p.add_argument("--jobs", type=positive_int, help="parallel processes (default: the number of CPUs; "
                                                      "with --cluster the workers' threads decide)")
    p.add_argument("--cluster", metavar="tcp://HOST:8786",
                   help="run the episodes on this dask.distributed scheduler's workers instead of local "
                        "processes (needs the cluster extra; see README, Evaluation)")
    p.add_argument("--out", help="results folder (default bench/out/<grid>); a rerun resumes there")
    p.add_argument("--budget-scale", type=positive_float, metavar="S",
                   help="paper grid: seconds per action = the paper's x S (default 0.0625: 4 s -> 0.25 s)")
    p.set_defaults(func=cmd_bench)
