"""``python -m workers`` (what ``portal worker`` runs): one planning worker as a process, until
SIGTERM or SIGINT. It prints ``READY worker <id>`` once it serves and ``SENT <json>`` (its results
sent, by key) when it stops, as every part of ``portal up`` does."""

from __future__ import annotations

from portal_service.cli import run
from portal_service.cli.arguments import EXIT_OK, load_problem, zenoh_options
from portal_service.cli.distributed import announce, program_parser, report_sent, worker_flags
from portal_service.service.processes import stop_on_signals
from portal_service.transport import keys
from workers.worker import Worker


def serve(args) -> int:
    """The worker of ``args``; a problem named there is translated before the first job."""
    given = args.problem is not None or args.scenario is not None
    worker = Worker(args.id, zenoh_options(args), load_problem(args) if given else None, args.planner_config,
                    args.max_tasks)
    stop = stop_on_signals()
    worker.serve(stop, ready=lambda: announce(f"worker {args.id}"))
    report_sent({keys.result_key(args.id): worker.sent})
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    return run(lambda: program_parser("worker", worker_flags, serve), argv)

