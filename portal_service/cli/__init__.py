"""The ``portal`` command: its parser and ``main``. Only this package prints, and turns errors into
exit codes; its commands are in one module per group (``problem``, ``distributed``, ``tasks``,
``replay``, ``bench``), their shared arguments in ``arguments``.

Exit codes: 0 success; 1 the episode ended without reaching the goal; 2 bad input (a one-line
message naming the file or value at fault, no traceback). ``replay --verify``: 0 verified, 1 the
re-run diverged, 2 bad input, 3 could not verify (``service.replay.Verdict``).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from portal_service.cli.arguments import (EXIT_BAD_INPUT, EXIT_FAILED, UsageError, _add_budget_args,
                                          _add_problem_args, _nonnegative_float, _nonnegative_int, _Parser,
                                          _positive_float, _positive_int)
from portal_service.cli.bench import cmd_bench
from portal_service.cli.distributed import cmd_coordinator, cmd_record, cmd_robot, cmd_router, cmd_up, cmd_worker
from portal_service.cli.problem import cmd_bounds, cmd_check, cmd_export, cmd_run
from portal_service.cli.replay import cmd_replay
from portal_service.cli.tasks import _request_id, cmd_serve, cmd_task
from portal_service.errors import PlannerError, ProblemError
from portal_service.transport.errors import TransportError


def build_parser() -> argparse.ArgumentParser:
    from portal_service import defaults
    from portal_service.runner import DEFAULT_MAX_STEPS
    from portal_service.solvers.registry import ALGORITHMS
    from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG

    parser = _Parser(prog="portal", description="POrTAL: anytime planning under partial observability")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("check", help="validate a problem folder or built-in scenario and summarise it")
    _add_problem_args(p, positional=True)
    p.add_argument("--worlds", action="store_true", help="list every possible world: index, probability, atoms")
    p.add_argument("--strict", action="store_true", help="exit 2 if there is any modelling warning")
    p.add_argument("--max-worlds", type=_positive_int, default=256,
                   help="plan from at most this many worlds to check the goal is reachable (default 256)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("export", help="write a built-in scenario variant as a folder you can edit")
    _add_problem_args(p, positional=True)
    p.add_argument("--out", required=True, help="folder to write")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("run", help="run one episode in-process")
    _add_problem_args(p, positional=False)
    p.add_argument("--algo", default="portal", choices=ALGORITHMS)
    _add_budget_args(p)
    p.add_argument("--world", type=_nonnegative_int, help="fix the true world (index from 'portal check --worlds')")
    p.add_argument("--max-steps", type=_positive_int, default=DEFAULT_MAX_STEPS)
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--json", metavar="PATH", help="write a summary (steps, reached_goal, actions, ...)")
    p.add_argument("--quiet", action="store_true", help="print only the outcome")
    p.add_argument("--no-shaping", action="store_true", help="POMCP: reward -1 per step only, no [shaping]")
    p.add_argument("--policy", metavar="FILE",
                   help="--algo optimal: execute this policy file of 'portal bounds --policy' (without it, "
                        "the policy is computed first)")
    p.add_argument("--setting", action="append", metavar="NAME=VALUE",
                   help="a solver setting, e.g. choose=value (repeatable; see README, Solver settings)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("bounds", help="clairvoyant bound and, where feasible, the exact optimum")
    _add_problem_args(p, positional=False)
    p.add_argument("--time-limit", type=_positive_float, default=120.0, help="seconds for the exact optimum")
    p.add_argument("--max-nodes", type=_positive_int, default=10_000_000,
                   help="A* expansions for the exact optimum (default 10000000)")
    p.add_argument("--memory-limit", type=_positive_float, default=4096.0,
                   help="peak resident memory in MB for the exact optimum (default 4096)")
    p.add_argument("--max-states", type=_positive_int, default=150_000,
                   help="enumerate a known world's state space up to this many states for its distances; "
                        "beyond, Fast Downward computes them (default 150000)")
    p.add_argument("--policy", metavar="FILE", help="write the optimal (or best-found) policy tree as JSON")
    p.set_defaults(func=cmd_bounds)

    from portal_service.transport.session import add_argparse_flags

    def robot_flag(p):
        p.add_argument("--robot", default="robot1", help="robot name: the key namespace portal/<robot>/...")

    def coordinator_flags(p):
        _add_problem_args(p, positional=False)
        p.add_argument("--algo", default="portal", choices=ALGORITHMS)
        _add_budget_args(p)
        p.add_argument("--max-steps", type=_positive_int, default=DEFAULT_MAX_STEPS)
        p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
        p.add_argument("--job-timeout", type=_positive_float, default=defaults.JOB_TIMEOUT,
                       help="re-send a planning job not answered within this many seconds")
        p.add_argument("--action-timeout", type=_positive_float, default=defaults.ACTION_TIMEOUT,
                       help="re-send an action (same seq) the robot has not answered within this many seconds")
        p.add_argument("--json", metavar="PATH", help="write the episode's summary")
        p.add_argument("--setting", action="append", metavar="NAME=VALUE",
                       help="a solver setting, e.g. choose=value (repeatable; see README, Solver settings)")

    p = sub.add_parser("up", help="coordinator, workers, robot and recorder as processes; one episode")
    coordinator_flags(p)
    p.add_argument("--workers", type=_positive_int, default=2)
    p.add_argument("--robots", type=_positive_int, default=1,
                   help="simulated robots robot1..N, each its own task and world, served at once by portal serve")
    p.add_argument("--world", type=_nonnegative_int, help="fix the true world")
    p.add_argument("--action-time", type=_nonnegative_float, default=0.0, help="seconds the robot takes per action")
    p.add_argument("--out-dir", default="logs", help="where the MCAP recording goes")
    p.add_argument("--hub-port", type=_positive_int, help="loopback port of the hub (default: a free one), "
                                                          "for parts started by hand to --connect to")
    robot_flag(p)
    p.set_defaults(func=cmd_up)

    p = sub.add_parser("serve", help="one long-running coordinator: tasks of many robots over Zenoh, one at a time each")
    p.add_argument("--journal", required=True, help="file of accepted tasks, actions and observations: "
                                                    "a serve restarted on it resumes every open task")
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--job-timeout", type=_positive_float, default=defaults.JOB_TIMEOUT)
    p.add_argument("--action-timeout", type=_positive_float, default=defaults.ACTION_TIMEOUT)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("task", help="submit, cancel or list the tasks of portal serve")
    tasks = p.add_subparsers(dest="task_command", required=True)
    t = tasks.add_parser("submit", help="submit a task for a robot (--wait: print its feedback and result)")
    t.add_argument("problem", help="a built-in scenario, or a folder (its three files are sent inline)")
    t.add_argument("--robot", required=True)
    t.add_argument("--locations", type=_positive_int)
    t.add_argument("--variance", choices=("low", "medium", "high"))
    t.add_argument("--problem-seed", type=_nonnegative_int, default=0, help="the built-in generator's seed")
    t.add_argument("--init", action="append", metavar="FACT",
                   help='a fact overriding :init, e.g. "(robot-at kitchen)" (repeatable; replaces every '
                        ':init fact of its predicate)')
    t.add_argument("--algo", default="portal", choices=ALGORITHMS)
    t.add_argument("--setting", action="append", metavar="NAME=VALUE")
    _add_budget_args(t)
    t.add_argument("--seed", type=_nonnegative_int, default=0, help="the solver's seed")
    t.add_argument("--max-steps", type=_positive_int, default=DEFAULT_MAX_STEPS)
    t.add_argument("--preempt", action="store_true", help="cancel the robot's running task instead of being refused")
    t.add_argument("--wait", action="store_true", help="print each step's feedback and the result")
    t.add_argument("--request", type=_request_id, metavar="ID",
                   help="the submit's request id (default: a new one); a script that retries a submit whose "
                        "answer it never saw passes the same ID, and serve answers with the same task")
    t = tasks.add_parser("cancel", help="cancel a task: its robot gets no further action of it")
    t.add_argument("id")
    t.add_argument("--robot", required=True)
    tasks.add_parser("list", help="serve's tasks and its refusal counts")
    for t in tasks.choices.values():
        t.add_argument("--timeout", type=_positive_float, default=30.0, help="seconds to wait for serve's answer")
        add_argparse_flags(t)
    p.set_defaults(func=cmd_task)

    p = sub.add_parser("coordinator", help="the coordinator alone (owns the tree; talks to robot and workers)")
    coordinator_flags(p)
    p.add_argument("--solver-settings", metavar="JSON",
                   help="the solver's whole settings record, as JSON of its fields (what portal up sends)")
    robot_flag(p)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_coordinator)

    p = sub.add_parser("worker", help="a Fast Downward planning worker, shared by every robot")
    _add_problem_args(p, positional=False)  # optional: a task to translate before the first job
    p.add_argument("--id", required=True, help="unique worker id")
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--max-tasks", type=_positive_int, default=8,
                   help="translated tasks kept (least recently used first out; others are fetched by query)")
    p.add_argument("--robot", help="only a label: the robot it was started for (portal up names it, so its "
                                   "processes can be found); a worker serves every robot's jobs")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_worker)

    p = sub.add_parser("robot", help="the simulated robot holding the true world")
    _add_problem_args(p, positional=False)
    p.add_argument("--world", type=_nonnegative_int, help="fix the true world (else drawn from --seed)")
    p.add_argument("--action-time", type=_nonnegative_float, default=0.0, help="seconds per action")
    p.add_argument("--journal", help="file of executed actions: a restarted robot resumes from it")
    robot_flag(p)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_robot)

    p = sub.add_parser("record", help="record every message of a robot's namespace to MCAP")
    p.add_argument("--out-dir", default="logs")
    p.add_argument("--path", help="exact file to write (default: logs/<robot>-<UTC time>.mcap)")
    robot_flag(p)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="print, re-publish or verify an MCAP recording")
    p.add_argument("file")
    p.add_argument("--publish", action="store_true", help="send the recorded traffic again over Zenoh")
    p.add_argument("--speed", type=_positive_float, default=1.0)
    p.add_argument("--verify", action="store_true", help="re-run the coordinator against the recorded observations")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("router", help="run a Zenoh router from the Python package (no zenohd needed)")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_router, mode="router")

    p = sub.add_parser("bench", help="the paper's evaluation grid (or a quick smoke grid): parallel episodes, "
                                     "resumable JSONL results, PNG plots and a markdown table")
    from portal_service.evaluation.grid import GRID_NAMES

    p.add_argument("--grid", required=True, choices=GRID_NAMES)
    p.add_argument("--episodes", type=_positive_int, help="episodes per cell (default: paper 10, smoke 2)")
    p.add_argument("--algos", help="only these algorithms, comma-separated (a later full run resumes from them)")
    p.add_argument("--domains", help="only these domains, comma-separated")
    p.add_argument("--locations", help="only these numbers of candidate locations N, comma-separated")
    p.add_argument("--variances", help="only these variances, comma-separated")
    p.add_argument("--skip", action="append", default=[], metavar="ALGO/BUDGET",
                   help="leave out cells whose algo/budget label starts with this, e.g. pomcp/1s, or "
                        "'references' for the bounds (repeatable)")
    p.add_argument("--jobs", type=_positive_int, help="parallel processes (default: the number of CPUs; "
                                                      "with --cluster the workers' threads decide)")
    p.add_argument("--cluster", metavar="tcp://HOST:8786",
                   help="run the episodes on this dask.distributed scheduler's workers instead of local "
                        "processes (needs the cluster extra; see README, Evaluation)")
    p.add_argument("--out", help="results folder (default bench/out/<grid>); a rerun resumes there")
    p.add_argument("--budget-scale", type=_positive_float, metavar="S",
                   help="paper grid: seconds per action = the paper's x S (default 0.0625: 4 s -> 0.25 s)")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        # PORTAL_LOG_LEVEL reaches the parts that portal up starts, which have no -v of their own.
        level = "DEBUG" if args.verbose else os.environ.get("PORTAL_LOG_LEVEL", "WARNING").upper()
        logging.basicConfig(level=getattr(logging, level, logging.WARNING),
                            format="%(levelname)s %(name)s: %(message)s")
        return args.func(args)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ProblemError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except TransportError as exc:  # bad Zenoh flags, unreadable password file, bad recording
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PlannerError as exc:
        print(f"error: planner: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
