"""status: what a running ``portal serve`` is doing (``transport.status_messages`` asks it)."""

from __future__ import annotations

import sys
import time

from portal_service.cli.arguments import EXIT_OK, positive_float


def status_lines(status) -> list[str]:
    """A ServiceStatus as the lines ``portal status`` prints."""
    in_flight = sum(int(n) for n in status.workers.values())
    lines = [f"service: up {status.uptime:.0f} s; {len(status.workers)} workers alive, {in_flight} jobs in flight, "
             f"{status.queued} queued, {status.jobs_per_second:.2f} jobs/s (last {status.window:g} s)"]
    lines.append("robots:" if status.robots else "robots: none")
    for robot, row in status.robots.items():
        task, state, step = (list(row) + ["", "", ""])[:3]
        lines.append(f"  {robot}  task {task}  {state}  step {step}")
    workers = sorted(set(status.workers) | set(status.jobs_done))
    lines.append("workers:" if workers else "workers: none")
    for worker in workers:
        alive = "alive" if worker in status.workers else "gone "
        lines.append(f"  {worker}  {alive}  {int(status.workers.get(worker, 0))} in flight  "
                     f"{int(status.jobs_done.get(worker, 0))} done")
    return lines


def cmd_status(args) -> int:
    from portal_service.transport.session import close_session, open_session, options_from_args
    from portal_service.transport.status_messages import query_status

    session = open_session(options_from_args(args))
    try:
        while True:
            status = query_status(session, timeout=args.timeout)  # StatusUnavailable: one line, exit 2
            if args.watch is not None and sys.stdout.isatty():
                print("\x1b[H\x1b[2J", end="")  # a terminal shows the latest only
            elif args.watch is not None:
                print(f"-- {time.strftime('%H:%M:%S')}")
            print("\n".join(status_lines(status)), flush=True)
            if args.watch is None:
                return EXIT_OK
            time.sleep(args.watch)
    except KeyboardInterrupt:
        return EXIT_OK
    finally:
        close_session(session)


def add_status(sub) -> None:
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("status", help="robots, tasks, workers, queue and jobs per second of a running portal serve")
    p.add_argument("--watch", type=positive_float, nargs="?", const=1.0, default=None, metavar="SECONDS",
                   help="ask again every SECONDS (1) until Ctrl-C")
    p.add_argument("--timeout", type=positive_float, default=5.0, help="seconds to wait for serve's answer")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_status)
