"""The ``portal`` command: its parser and ``main``. Only this package prints, and turns errors into
exit codes; its commands are in one module per group (``problem``, ``distributed``, ``tasks``,
``replay``, ``acl``, ``bench``), their shared arguments in ``arguments``.

Exit codes: 0 success; 1 the episode ended without reaching the goal; 2 bad input (a one-line
message naming the file or value at fault, no traceback); 141 its output's reader closed the
pipe (as a Unix tool ended by SIGPIPE, silently). ``replay --verify``: 0 verified, 1 the
re-run diverged, 2 bad input, 3 could not verify (``service.replay.Verdict``).
"""

from __future__ import annotations

import argparse
import logging
import os
import select
import sys
from typing import Callable

from portal_service.cli import acl, bench, distributed, imports, problem, replay, status, tasks
from portal_service.cli.arguments import EXIT_BAD_INPUT, EXIT_FAILED, Parser, UsageError
from portal_service.errors import LimitError, PartError, PlannerError, ProblemError
from portal_service.transport.errors import TransportError


EXIT_BROKEN_PIPE = 128 + 13
"""What a shell reports for a command ended by SIGPIPE: the exit of a Unix tool whose reader closed."""


def _output_closed() -> bool:
    """Whether the reader of stdout or stderr has closed it (a pipe's write end then polls as an error)."""
    poller = select.poll()
    for stream in (sys.stdout, sys.stderr):
        try:
            poller.register(stream.fileno(), select.POLLOUT)
        except (OSError, ValueError):
            return True  # already closed
    return any(event & select.POLLERR for _fd, event in poller.poll(0))


def _silence_output() -> None:
    """Point stdout and stderr at /dev/null, so the interpreter's last flush of what is still
    buffered for the closed pipe raises nothing at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError):
            pass
    os.close(devnull)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="portal", description="POrTAL: anytime planning under partial observability")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    # portal --help lists the commands in this order.
    for add in (problem.add_check, problem.add_export, problem.add_run, problem.add_bounds, distributed.add_up,
                tasks.add_serve, tasks.add_task, status.add_status, distributed.add_coordinator,
                distributed.add_worker, distributed.add_robot, distributed.add_record, replay.add_replay,
                distributed.add_router, acl.add_acl, bench.add_bench, imports.add_import):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    return run(build_parser, argv)


def run(build: Callable[[], argparse.ArgumentParser], argv: list[str] | None = None) -> int:
    """Parse ``argv`` with the parser ``build()`` makes and run its command, turning errors into
    the exit codes above: ``portal``'s main, and the worker's and the robot's (``python -m
    workers``, ``python -m robot_sim``)."""
    try:
        parser = build()
        args = parser.parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # what a part handed to its own program gets
        # PORTAL_LOG_LEVEL reaches the parts that portal up starts, which have no -v of their own.
        level = "DEBUG" if getattr(args, "verbose", False) else os.environ.get("PORTAL_LOG_LEVEL", "WARNING").upper()
        logging.basicConfig(level=getattr(logging, level, logging.WARNING),
                            format="%(levelname)s %(name)s: %(message)s")
        code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except BrokenPipeError:
        if not _output_closed():  # another pipe than ours (a child's): not the reader's doing
            raise
        _silence_output()  # the reader went away (`portal check --worlds | head`): stop quietly
        return EXIT_BROKEN_PIPE
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ProblemError, LimitError) as exc:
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
