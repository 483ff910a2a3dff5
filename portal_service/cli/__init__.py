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

from portal_service.cli import bench, distributed, imports, problem, replay, tasks
from portal_service.cli.arguments import EXIT_BAD_INPUT, EXIT_FAILED, Parser, UsageError
from portal_service.errors import PartError, PlannerError, ProblemError
from portal_service.transport.errors import TransportError


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="portal", description="POrTAL: anytime planning under partial observability")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    # portal --help lists the commands in this order.
    for add in (problem.add_check, problem.add_export, problem.add_run, problem.add_bounds, distributed.add_up,
                tasks.add_serve, tasks.add_task, distributed.add_coordinator, distributed.add_worker,
                distributed.add_robot, distributed.add_record, replay.add_replay, distributed.add_router,
                bench.add_bench, imports.add_import):
        add(sub)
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
    except PartError as exc:  # portal up: a part could not start; its own exit code says why
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT if exc.code == EXIT_BAD_INPUT else EXIT_FAILED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
