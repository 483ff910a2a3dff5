"""The task service: serve (one long-running coordinator for many robots' tasks), and task
(submit, cancel or list its tasks)."""

from __future__ import annotations

import argparse
import json
import sys

from portal_service.cli.arguments import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, _settings, _zenoh


def cmd_serve(args) -> int:
    from portal_service.service.processes import announce, stop_on_signals
    from portal_service.service.serve import TaskServer, summary_json

    server = TaskServer(_zenoh(args), args.journal, planner_config=args.planner_config,
                        job_timeout=args.job_timeout, action_timeout=args.action_timeout)
    stop = stop_on_signals()
    summary = server.serve(stop, ready=lambda: announce("serve"))
    print("SERVED " + summary_json(summary), flush=True)
    return EXIT_OK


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

    with TaskClient(_zenoh(args), timeout=args.timeout) as client:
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

        settings = _settings(args, "task submit")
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
