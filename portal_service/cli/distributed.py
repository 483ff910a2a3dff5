"""The distributed episode's parts, each a process: up (starts them all), coordinator, worker,
robot, record, and router."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import threading
from pathlib import Path
from typing import NoReturn

from portal_service.cli.arguments import (EXIT_FAILED, EXIT_OK, Parser, UsageError, add_budget_args, add_problem_args,
                                          add_robot_noise_args, budget_from_args, nonnegative_float,
                                          nonnegative_int, positive_float, positive_int, problem_argv, problem_ref,
                                          resolve_problem, robot_noise_argv, settings_from_args,
                                          zenoh_options)


def announce(role: str) -> None:
    """A part's ``READY <role>`` line: what ``portal up`` (and the tests) wait for."""
    print(f"READY {role}", flush=True)


def report_sent(sent: dict) -> None:
    """A part's ``SENT <json>`` line when it stops: its messages sent, by key."""
    print("SENT " + json.dumps(sent, sort_keys=True), flush=True)


LIVE_VIEW_WAIT = 30.0  # seconds the live view has to start listening


@contextlib.contextmanager
def live_view(options, port: int | None):
    """``--foxglove [PORT]``: the live view (``transport.foxglove_live.serve_foxglove``) on a
    thread of this process, on loopback, port ``port`` (0: a free one), printed as
    ``FOXGLOVE ws://127.0.0.1:<port>`` once it listens; stopped when the block ends. ``port``
    None: no live view. A port that cannot be served raises its SessionError (one line, exit 2)."""
    if port is None:
        yield None
        return
    from portal_service.transport.foxglove_live import serve_foxglove

    stop, listening = threading.Event(), threading.Event()
    state: dict = {}

    def ready(bound: int) -> None:
        state["port"] = bound
        listening.set()

    def run() -> None:
        try:
            state["forwarded"] = serve_foxglove(options, port, stop, ready=ready)
        except Exception as exc:  # handed to the command's thread, which says it in one line
            state["error"] = exc
        finally:
            listening.set()

    thread = threading.Thread(target=run, name="foxglove-live", daemon=True)
    thread.start()
    try:
        if not listening.wait(LIVE_VIEW_WAIT):
            raise UsageError(f"--foxglove {port}: the live view did not start within {LIVE_VIEW_WAIT:g} s")
        if "error" in state:
            raise state["error"]
        print(f"FOXGLOVE ws://127.0.0.1:{state['port']}", flush=True)
        yield state["port"]
    finally:
        stop.set()
        thread.join(LIVE_VIEW_WAIT)


def add_foxglove_flag(p) -> None:
    p.add_argument("--foxglove", type=nonnegative_int, nargs="?", const=0, default=None, metavar="PORT",
                   help="serve every robot's pictures and the service's status live over the Foxglove WebSocket "
                        "protocol on 127.0.0.1:PORT (no PORT: a free one; printed as FOXGLOVE ws://...)")


def hand_over(args) -> NoReturn:
    """``portal worker|robot ...``: become ``python -m workers|robot_sim ...`` with the same
    arguments (already checked here with the same flags), in this process, so signals, stdout and
    the exit code are the program's own."""
    from portal_service.service.processes import PROGRAMS

    rest = args.argv[args.argv.index(args.command) + 1:]
    if getattr(args, "verbose", False):
        os.environ["PORTAL_LOG_LEVEL"] = "DEBUG"
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, [sys.executable, "-m", PROGRAMS[args.command], *rest])


def cmd_record(args) -> int:
    from portal_service.service.processes import run_recorder

    def started(path) -> None:
        print(f"RECORDING {path}", flush=True)
        announce("recorder")

    recorded = run_recorder(args.robot, zenoh_options(args, role="hub"), args.out_dir, args.path, started,
                            control=sys.stdin if args.stop_on_expect else None)
    print("RECORDED " + json.dumps(recorded.counts, sort_keys=True), flush=True)
    print(f"RECORDER_CPU {recorded.cpu_seconds:.3f}", flush=True)
    return EXIT_OK


def cmd_coordinator(args) -> int:
    from portal_service.service.coordinator import Coordinator, EpisodeAborted
    from portal_service.service.processes import stop_on_signals

    ref = problem_ref(args)
    problem = ref.load()
    coordinator = Coordinator(problem, args.robot, zenoh_options(args), args.algo,
                              budget_from_args(args, "coordinator"), args.seed, ref,
                              planner_config=args.planner_config, max_steps=args.max_steps,
                              job_timeout=args.job_timeout, action_timeout=args.action_timeout,
                              settings=settings_from_args(args, "coordinator", args.solver_settings),
                              setting_texts=tuple(args.setting or ()))
    stop = stop_on_signals()
    announce("coordinator")
    try:
        result = coordinator.run(stop)
    except EpisodeAborted as exc:
        print(f"error: coordinator: {exc}", file=sys.stderr)
        return EXIT_FAILED
    report_sent(result.get("sent", {}))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
    outcome = "reached the goal" if result["reached_goal"] else "did NOT reach the goal"
    print(f"{args.algo}: {outcome} in {result['steps']} steps, cost {result['cost']} ({result['seconds']:.1f} s)")
    return EXIT_OK if result["reached_goal"] else EXIT_FAILED


def cmd_up(args) -> int:
    from portal_service.service.processes import free_port
    from portal_service.transport.session import ZenohOptions

    # Parsed and refused here, before any process starts; the coordinator gets the record.
    settings = settings_from_args(args, "up")
    budget = budget_from_args(args, "up")
    args.hub_port = args.hub_port or free_port()  # the live view connects to the hub before it listens
    with live_view(ZenohOptions(connect=(f"tcp/127.0.0.1:{args.hub_port}",)), args.foxglove):
        if args.robots > 1:
            return _up_many(args, settings, budget)
        return _up_one(args, settings, budget)


def _up_one(args, settings, budget) -> int:
    from portal_service.service.processes import up
    from portal_service.solvers.registry import settings_json

    coordinator_args = ["--algo", args.algo, "--planner-config", args.planner_config,
                        "--max-steps", str(args.max_steps), "--job-timeout", str(args.job_timeout),
                        "--action-timeout", str(args.action_timeout), "--solver-settings", settings_json(settings)]
    for text in args.setting or []:
        coordinator_args += ["--setting", text]  # recorded as given, beside the record
    if budget is not None and budget.iterations is not None:
        coordinator_args += ["--iterations", str(budget.iterations)]
    elif budget is not None:
        coordinator_args += ["--time-per-action", str(budget.seconds)]
    result = up(problem_argv(args), args.robot, args.workers, coordinator_args, args.action_time, args.world,
                args.out_dir, args.json, args.planner_config, args.hub_port, robot_args=robot_noise_argv(args))
    outcome = "reached the goal" if result.get("reached_goal") else "did NOT reach the goal"
    per_worker = result.get("jobs_per_worker")
    jobs = ("; jobs per worker: " + ", ".join(f"{w} {n}" for w, n in per_worker.items())) if per_worker else ""
    print(f"{args.algo}: {outcome} in {result.get('steps', 0)} steps, cost {result.get('cost', 0)} "
          f"({result.get('seconds', 0.0):.1f} s, {args.workers} workers{jobs})")
    if per_worker and not getattr(settings, "pipeline", False) and 0 in per_worker.values():
        print("(without --setting pipeline=true each job is awaited, for reproducible runs, so one worker can "
              "take them all)")
    if result.get("actions"):
        print("actions: " + " ".join(result["actions"]))
    print(f"recording: {result.get('recording')}")
    return EXIT_OK if result.get("reached_goal") else EXIT_FAILED


def _up_many(args, settings, budget) -> int:
    """``portal up --robots N``: N robots, each its own variant and true world (seeds S, S+1,
    ...), served at once by one ``portal serve``, to which a task client submits their tasks."""
    from portal_service.client import TaskClient
    from portal_service.scenarios import BUILTINS
    from portal_service.service.processes import up_many
    from portal_service.solvers.registry import settings_json

    if args.world is not None:
        raise UsageError("portal up: --world applies to one robot; with --robots each robot draws its own")
    resolve_problem(args)
    robots = [f"robot{i + 1}" for i in range(args.robots)]
    argvs, submits = [], []
    for i in range(args.robots):
        seed = args.seed + i
        if args.problem in BUILTINS:
            argvs.append(["--scenario", args.problem, "--locations", str(args.locations), "--variance",
                          args.variance, "--seed", str(seed)])
            problem = dict(problem=args.problem, locations=args.locations, variance=args.variance, problem_seed=seed)
        else:  # a folder: the same files for every robot, each its own world
            argvs.append(["--scenario", str(Path(args.problem).resolve()), "--seed", str(seed)])
            problem = dict(problem=str(Path(args.problem).resolve()))
        submits.append({**problem, "algo": args.algo, "settings": json.loads(settings_json(settings)),
                        "iterations": budget.iterations or 0 if budget else 0,
                        "seconds": float(budget.seconds or 0.0) if budget else 0.0,
                        "seed": seed, "max_steps": args.max_steps})

    def run_tasks(endpoint: str) -> list:
        with TaskClient(connect=endpoint) as client:
            handles = [client.submit(robot, **submit) for robot, submit in zip(robots, submits)]
            return [(h.task, h.result()) for h in handles]

    result = up_many(argvs, robots, args.workers, run_tasks, args.action_time, args.out_dir, args.json,
                     args.planner_config, args.hub_port, args.action_timeout)
    for robot, r in result["robots"].items():
        jobs = ", ".join(f"{w} {n}" for w, n in r["jobs_per_worker"].items())
        print(f"{robot}: {r['outcome']} in {r['steps']} steps, cost {r['cost']:g} ({r['seconds']:.1f} s; "
              f"jobs per worker: {jobs}); "
              f"recording: {r['recording']}")
    print(f"{args.algo}: {'every robot reached its goal' if result['reached_goal'] else 'NOT every robot reached its goal'}"
          f" ({result['seconds']:.1f} s for {args.robots} robots served at once)")
    return EXIT_OK if result["reached_goal"] else EXIT_FAILED


def cmd_router(args) -> int:
    import threading

    from portal_service.service.processes import stop_on_signals
    from portal_service.transport.session import run_router

    stop = stop_on_signals()
    ready = threading.Event()
    thread = threading.Thread(target=run_router, args=(zenoh_options(args), stop, ready), daemon=True)
    thread.start()
    if ready.wait(10):
        announce("router")
    thread.join()
    return EXIT_OK


# ---- parsers ------------------------------------------------------------------------------

def _robot_flag(p) -> None:
    p.add_argument("--robot", default="robot1", help="robot name: the key namespace portal/<robot>/...")


def _coordinator_flags(p) -> None:
    from portal_service import defaults
    from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG
    from portal_service.runner import DEFAULT_MAX_STEPS
    from portal_service.solvers.registry import ALGORITHMS

    add_problem_args(p, positional=False)
    p.add_argument("--algo", default="portal", choices=ALGORITHMS)
    add_budget_args(p)
    p.add_argument("--max-steps", type=positive_int, default=DEFAULT_MAX_STEPS)
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--job-timeout", type=positive_float, default=defaults.JOB_TIMEOUT,
                   help="re-send a planning job not answered within this many seconds")
    p.add_argument("--action-timeout", type=positive_float, default=defaults.ACTION_TIMEOUT,
                   help="re-send an action (same seq) the robot has not answered within this many seconds")
    p.add_argument("--json", metavar="PATH", help="write the episode's summary")
    p.add_argument("--setting", action="append", metavar="NAME=VALUE",
                   help="a solver setting, e.g. choose=value (repeatable; see README, Solver settings)")


def add_up(sub) -> None:
    p = sub.add_parser("up", help="coordinator, workers, robot and recorder as processes; one episode")
    _coordinator_flags(p)
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--robots", type=positive_int, default=1,
                   help="simulated robots robot1..N, each its own task and world, served at once by portal serve")
    p.add_argument("--world", type=nonnegative_int, help="fix the true world")
    p.add_argument("--action-time", type=nonnegative_float, default=0.0, help="seconds the robot takes per action")
    p.add_argument("--out-dir", default="logs", help="where the MCAP recording goes")
    p.add_argument("--hub-port", type=positive_int, help="loopback port of the hub (default: a free one), "
                                                          "for parts started by hand to --connect to")
    add_robot_noise_args(p)
    add_foxglove_flag(p)
    _robot_flag(p)
    p.set_defaults(func=cmd_up)


def add_coordinator(sub) -> None:
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("coordinator", help="the coordinator alone (owns the tree; talks to robot and workers)")
    _coordinator_flags(p)
    p.add_argument("--solver-settings", metavar="JSON",
                   help="the solver's whole settings record, as JSON of its fields (what portal up sends)")
    _robot_flag(p)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_coordinator)


def program_parser(command: str, flags, serve) -> Parser:
    """The parser of a part that is a program of its own (``python -m workers``): the flags of
    ``portal <command>``, running ``serve(args)``."""
    parser = Parser(prog=f"portal {command}", description=PROGRAM_HELP[command])
    flags(parser)
    parser.set_defaults(func=serve, command=command)
    return parser


PROGRAM_HELP = {"worker": "a Fast Downward planning worker, shared by every robot",
                "robot": "the simulated robot holding the true world"}


def add_worker(sub) -> None:
    p = sub.add_parser("worker", help=PROGRAM_HELP["worker"])
    worker_flags(p)
    p.set_defaults(func=hand_over)


def worker_flags(p) -> None:
    """``portal worker``'s flags, which ``python -m workers`` parses too."""
    from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG
    from portal_service.transport.session import add_argparse_flags

    add_problem_args(p, positional=False)  # optional: a task to translate before the first job
    p.add_argument("--id", required=True, help="unique worker id")
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--max-tasks", type=positive_int, default=8,
                   help="translated tasks kept (least recently used first out; others are fetched by query)")
    p.add_argument("--robot", help="only a label: the robot it was started for (portal up names it, so its "
                                   "processes can be found); a worker serves every robot's jobs")
    add_argparse_flags(p)


def add_robot(sub) -> None:
    p = sub.add_parser("robot", help=PROGRAM_HELP["robot"])
    robot_flags(p)
    p.set_defaults(func=hand_over)


def robot_flags(p) -> None:
    """``portal robot``'s flags, which ``python -m robot_sim`` parses too."""
    from portal_service.transport.session import add_argparse_flags

    add_problem_args(p, positional=False)
    p.add_argument("--world", type=nonnegative_int, help="fix the true world (else drawn from --seed)")
    p.add_argument("--action-time", type=nonnegative_float, default=0.0, help="seconds per action")
    p.add_argument("--journal", help="file of executed actions: a restarted robot resumes from it")
    add_robot_noise_args(p)
    _robot_flag(p)
    add_argparse_flags(p)


def add_record(sub) -> None:
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("record", help="record every message of a robot's namespace to MCAP")
    p.add_argument("--out-dir", default="logs")
    p.add_argument("--path", help="exact file to write (default: logs/<robot>-<UTC time>.mcap)")
    p.add_argument("--stop-on-expect", action="store_true",
                   help="also stop once an 'EXPECT <json counts by key>' line on stdin is recorded (portal up "
                        "sends it when the other parts have stopped, with what they sent)")
    _robot_flag(p)
    add_argparse_flags(p)
    p.set_defaults(func=cmd_record)


def add_router(sub) -> None:
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("router", help="run a Zenoh router from the Python package (no zenohd needed)")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_router, mode="router")
