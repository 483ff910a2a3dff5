"""The task service: serve (one long-running coordinator for many robots' tasks), and task
(submit, cancel or list its tasks)."""

from __future__ import annotations

import argparse
import json
import sys

from portal_service.cli.arguments import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, add_budget_args, nonnegative_int,
                                          positive_float, positive_int, settings_from_args, zenoh_options)


def cmd_serve(args) -> int:
    from portal_service.cli.distributed import announce, live_view
    from portal_service.service.processes import stop_on_signals
    from portal_service.service.serve import TaskServer, summary_json

    options = zenoh_options(args)
    server = TaskServer(options, args.journal, planner_config=args.planner_config,
                        job_timeout=args.job_timeout, action_timeout=args.action_timeout)
    stop = stop_on_signals()
    with live_view(_live_options(options), args.foxglove):
        summary = server.serve(stop, ready=lambda: announce("serve"))
    print("SERVED " + summary_json(summary), flush=True)
    return EXIT_OK


def _live_options(options):
    """The live view's own session, beside serve's: connected where serve connects, or to where
    it listens (serve as the hub); in peer mode unless serve is a router's client."""
    import dataclasses

    mode = "client" if options.mode == "client" else "peer"
    return dataclasses.replace(options, mode=mode, listen=(), connect=options.connect or options.listen)


def _print_feedback(step) -> None:
    belief = "; ".join(f"{entity}: " + ", ".join(c for c in cands) for entity, cands in step.belief.items())
    seen = " ".join(step.facts) if step.facts else ("failed" if step.failed else "nothing")
    print(f"step {step.seq}: {step.action} -> {seen}"
          f" (iterations {step.stats.get('iterations', '-')}, tree {step.stats.get('tree_nodes', '-')})"
          + (f" belief {belief}" if belief else ""), flush=True)


def _request_id(text: str) -> str:
    from portal_service.transport.task_messages import MAX_REQUEST_LEN

    if not 1 <= len(text) <= MAX_REQUEST_LEN:
        raise argparse.ArgumentTypeError(f"a request id is 1..{MAX_REQUEST_LEN} characters")
    return text


def cmd_task(args) -> int:
    try:
        return _task(args)
    except TimeoutError as exc:
        print(f"error: portal task {args.task_command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _task(args) -> int:
    from portal_service.client import TaskClient, TaskRefused

    with TaskClient(zenoh_options(args), timeout=args.timeout) as client:
        if args.task_command == "list":
            listing = client.list()
            for task, (robot, status, steps, outcome) in listing.tasks.items():
                print(f"{task} {robot} {status} {steps} steps {outcome}".rstrip())
            print("refused: " + ", ".join(f"{k} {v}" for k, v in listing.refused.items()))
            return EXIT_OK
        if args.task_command == "cancel":
            reply = client.cancel(args.robot, args.id)
            print(f"cancelled {reply.task}" if reply.accepted else f"refused: {reply.reason}")
            return EXIT_OK if reply.accepted else EXIT_BAD_INPUT
        from portal_service.solvers.registry import settings_json

        settings = settings_from_args(args, "task submit")
        try:
            handle = client.submit(args.robot, args.problem, locations=args.locations or 0,
                                   variance=args.variance or "", problem_seed=args.problem_seed,
                                   init=tuple(args.init or ()), algo=args.algo,
                                   settings=json.loads(settings_json(settings)),
                                   iterations=args.iterations or 0, seconds=args.time_per_action or 0.0,
                                   seed=args.seed, max_steps=args.max_steps, preempt=args.preempt,
                                   request=args.request)
        except TaskRefused as exc:
            print(f"refused: {exc.reason}")
            return EXIT_BAD_INPUT
        print(f"accepted {handle.task}", flush=True)
        if not args.wait:
            handle.close()
            return EXIT_OK
        for step in handle.feedback():
            _print_feedback(step)
        result = handle.result()
        print(f"result: {result.outcome} in {result.steps} steps, cost {result.cost:g} ({result.seconds:.1f} s)"
              + (f": {result.reason}" if result.reason else ""))
        return EXIT_OK if result.outcome == "goal" else EXIT_FAILED


# ---- parsers ------------------------------------------------------------------------------

def add_serve(sub) -> None:
    from portal_service import defaults
    from portal_service.cli.distributed import add_foxglove_flag
    from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("serve", help="one long-running coordinator: tasks of many robots over Zenoh, one at a time each")
    p.add_argument("--journal", required=True, help="file of accepted tasks, actions and observations: "
                                                    "a serve restarted on it resumes every open task")
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--job-timeout", type=positive_float, default=defaults.JOB_TIMEOUT)
    p.add_argument("--action-timeout", type=positive_float, default=defaults.ACTION_TIMEOUT)
    add_foxglove_flag(p)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_serve)


def add_task(sub) -> None:
    from portal_service.runner import DEFAULT_MAX_STEPS
    from portal_service.solvers.registry import ALGORITHMS
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("task", help="submit, cancel or list the tasks of portal serve")
    tasks = p.add_subparsers(dest="task_command", required=True)
    t = tasks.add_parser("submit", help="submit a task for a robot (--wait: print its feedback and result)")
    t.add_argument("problem", help="a built-in scenario, or a folder (its three files are sent inline)")
    t.add_argument("--robot", required=True)
    t.add_argument("--locations", type=positive_int)
    t.add_argument("--variance", choices=("low", "medium", "high"))
    t.add_argument("--problem-seed", type=nonnegative_int, default=0, help="the built-in generator's seed")
    t.add_argument("--init", action="append", metavar="FACT",
                   help='a fact overriding :init, e.g. "(robot-at kitchen)": it replaces the :init facts of '
                        'its mutex groups (the robot\'s other cells); "not FACT" removes one (repeatable)')
    t.add_argument("--algo", default="portal", choices=ALGORITHMS)
    t.add_argument("--setting", action="append", metavar="NAME=VALUE")
    add_budget_args(t)
    t.add_argument("--seed", type=nonnegative_int, default=0, help="the solver's seed")
    t.add_argument("--max-steps", type=positive_int, default=DEFAULT_MAX_STEPS)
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
        t.add_argument("--timeout", type=positive_float, default=30.0, help="seconds to wait for serve's answer")
        add_argparse_flags(t)
    p.set_defaults(func=cmd_task)
