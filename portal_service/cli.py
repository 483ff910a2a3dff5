"""The ``portal`` command. Only this module prints, and turns errors into exit codes.

Exit codes: 0 success; 1 the episode ended without reaching the goal; 2 bad input (a one-line
message naming the file or value at fault, no traceback). ``replay --verify``: 0 verified, 1 the
re-run diverged, 2 bad input, 3 could not verify (``service.replay.Verdict``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from portal_service.errors import PlannerError, ProblemError
from portal_service.transport.errors import TransportError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class UsageError(Exception):
    """A command-line value is wrong."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage too)
        raise UsageError(f"{self.prog}: {message}")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text!r}")
    return value


def _nonnegative_float(text: str) -> float:
    if text.strip() in ("0", "0.0"):
        return 0.0
    return _positive_float(text)


def _int_at_least(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, not {text!r}")
        return value
    return parse


_positive_int = _int_at_least(1)
_nonnegative_int = _int_at_least(0)


def _add_problem_args(p: argparse.ArgumentParser, positional: bool) -> None:
    """PROBLEM (a built-in name or a folder), given as the first argument or as --scenario.

    Every command that takes a problem takes both forms; ``positional`` commands (check,
    export) require one, the others default to office.
    """
    from portal_service.scenarios import BUILTINS, MAX_LOCATIONS, MIN_LOCATIONS, VARIANCES

    what = f"a built-in scenario ({', '.join(BUILTINS)}) or a problem folder"
    p.add_argument("problem", nargs="?", metavar="PROBLEM", help=what)
    p.add_argument("--scenario", metavar="PROBLEM", help=f"the same as PROBLEM: {what}")
    p.add_argument("--locations", type=int, choices=range(MIN_LOCATIONS, MAX_LOCATIONS + 1), metavar="N",
                   help=f"built-ins: candidate locations per entity ({MIN_LOCATIONS}-{MAX_LOCATIONS}, default 4)")
    p.add_argument("--variance", choices=VARIANCES, help="built-ins: low (default), medium or high")
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="scenario variant, true world and solver RNG")
    p.set_defaults(problem_required=positional)


def _resolve_problem(args) -> None:
    """Settle args.problem (one name, either form) and the generator options it allows."""
    from portal_service.scenarios import BUILTINS

    if getattr(args, "problem_resolved", False):
        return
    command = f"portal {args.command}"
    if args.problem is not None and args.scenario is not None and args.problem != args.scenario:
        raise UsageError(f"{command}: two problems given ({args.problem!r} and --scenario {args.scenario!r}); "
                         "name one")
    name = args.problem if args.problem is not None else args.scenario
    if name is None:
        if args.problem_required:
            raise UsageError(f"{command}: name a problem: a built-in ({', '.join(BUILTINS)}) or a folder")
        name = "office"
    if name not in BUILTINS:
        given = [flag for flag, value in (("--locations", args.locations), ("--variance", args.variance))
                 if value is not None]
        if given:
            raise UsageError(f"{command}: {' and '.join(given)}: generator options apply to built-in scenarios "
                             f"only; {name} is a folder, whose uncertainty.toml says what is hidden")
    args.problem = name
    args.locations = 4 if args.locations is None else args.locations
    args.variance = "low" if args.variance is None else args.variance
    args.problem_resolved = True


def _load(args):
    from portal_service import scenarios

    _resolve_problem(args)
    return scenarios.load(args.problem, args.locations, args.variance, args.seed)


def _add_budget_args(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--time-per-action", type=_positive_float, metavar="SECONDS",
                       help="planning time per action (the first action gets 5x)")
    group.add_argument("--iterations", type=_positive_int, metavar="N",
                       help="iterations per action, for reproducible runs (the first gets 5x)")


def _budget(args, command: str):
    """The budget of --iterations or --time-per-action (default 1 s); an option the solver does
    not consult is refused, by the registry's one rule for every solver."""
    from portal_service.solvers.base import Budget
    from portal_service.solvers.registry import ITERATIONS, SECONDS, refused_budget

    given = ITERATIONS if args.iterations is not None else SECONDS if args.time_per_action is not None else None
    why = refused_budget(args.algo, given) if given else None
    if why:
        flag = "--iterations" if given == ITERATIONS else "--time-per-action"
        raise UsageError(f"portal {command}: {flag}: {why}")
    if args.iterations is not None:
        return Budget(iterations=args.iterations)
    return Budget(seconds=args.time_per_action if args.time_per_action is not None else 1.0)


# ---- commands ----------------------------------------------------------------------------

def cmd_check(args) -> int:
    problem = _load(args)
    d = problem.describe()
    print(f"problem      {problem.files.label}")
    print(f"domain       {d['domain']}")
    print(f"objects      {d['objects']}")
    print(f"fluent atoms {d['fluent_atoms']}")
    print(f"ground actions {d['ground_actions']}")
    print("uncertain entities " + ", ".join(f"{e['name']} ({e['candidates']} candidates)"
                                            for e in d["uncertain_entities"]))
    print(f"possible worlds {d['worlds']}")
    from portal_service.planning.checks import unreachable_world, worlds_to_check
    from portal_service.planning.fast_downward import FastDownward

    bad = unreachable_world(problem, FastDownward(problem), args.max_worlds)
    if bad is not None:
        raise ProblemError(problem.files.problem, f"the goal is unreachable in world {bad} "
                                                  f"({' '.join(problem.world_facts(bad))}): Fast Downward finds no plan")
    checked = len(worlds_to_check(problem, args.max_worlds))
    print(f"goal reachable: yes (delete-relaxed in every world; Fast Downward plans from {checked} worlds)")
    if args.worlds:
        for index, p, _state in problem.iter_worlds():
            print(f"{index}\t{p:.6g}\t{' '.join(problem.world_facts(index))}")
    from portal_service.model.modelling_checks import modelling_warnings

    warnings = modelling_warnings(problem)
    print(f"modelling warnings {len(warnings)}")
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    return EXIT_BAD_INPUT if warnings and args.strict else EXIT_OK


def cmd_export(args) -> int:
    from portal_service import scenarios

    _resolve_problem(args)
    files = scenarios.problem_files(args.problem, args.locations, args.variance, args.seed)
    scenarios.Problem(files)  # validate before writing
    out = scenarios.write_folder(files, Path(args.out))
    print(f"wrote {out}/domain.pddl, problem.pddl, uncertainty.toml")
    return EXIT_OK


def cmd_run(args) -> int:
    from portal_service.runner import run_episode
    from portal_service.solvers.registry import settings_fields

    problem = _load(args)
    if args.world is not None and not 0 <= args.world < problem.n_worlds:
        raise UsageError(f"portal run: --world {args.world} is out of range 0..{problem.n_worlds - 1}")
    budget = _budget(args, "run")
    if args.no_shaping and args.algo != "pomcp":
        raise UsageError("portal run: --no-shaping is a POMCP setting (use it with --algo pomcp)")
    if args.policy and args.algo != "optimal":
        raise UsageError("portal run: --policy is the optimal solver's (use it with --algo optimal)")
    fields = {"shaping": False} if args.no_shaping else {}
    if args.policy:
        fields["policy"] = args.policy
    settings = _settings(args, "run", **fields)

    def show(rec):
        info = " ".join(f"{k}={v}" for k, v in rec.info.items())
        print(f"{rec.step:3d}  {rec.action:32s} -> {rec.observation:40s} {info}", flush=True)

    result = run_episode(problem, args.algo, budget, args.seed, world=args.world, max_steps=args.max_steps,
                         planner_config=args.planner_config, on_step=None if args.quiet else show,
                         settings=settings)
    outcome = "reached the goal" if result.reached_goal else "did NOT reach the goal"
    print(f"{args.algo}: {outcome} in {result.steps} steps, cost {result.cost} ({result.seconds:.1f} s); "
          f"world {result.world}: {' '.join(result.world_facts)}")
    if args.json:
        summary = result.summary()
        summary.update({"scenario": problem.files.label, "budget": {"seconds": budget.seconds,
                                                                   "iterations": budget.iterations},
                        "settings": settings_fields(settings)})
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2))
    return EXIT_OK if result.reached_goal else EXIT_FAILED


def _settings(args, command: str, record: str | None = None, **fields):
    """--algo's settings record: ``--solver-settings`` (the record a parent process sent), or
    ``--setting NAME=VALUE`` (repeatable) and ``fields`` over its defaults; parsed here, once."""
    from portal_service.solvers.registry import parse_settings, settings_from_json, settings_record

    try:
        if record:
            return settings_from_json(args.algo, record)
        return settings_record(args.algo, {**parse_settings(args.algo, args.setting or []), **fields})
    except ValueError as exc:
        raise UsageError(f"portal {command}: --setting: {exc}") from None


def cmd_bounds(args) -> int:
    from portal_service.limit.exact import optimum

    problem = _load(args)
    result = optimum(problem, max_nodes=args.max_nodes, time_limit=args.time_limit,
                     memory_limit=args.memory_limit, max_states=args.max_states)
    print(f"clairvoyant bound (expected optimal cost knowing the world): {result.clairvoyant:.4f}")
    how = (f"{result.seconds:.2f} s, {result.expansions} expansions, distances by "
           f"{result.distances['method']}")
    if result.solved:
        print(f"exact optimum (expected cost of the best policy): {result.upper:.4f} ({how})")
    else:
        limit = {"time": f"the time limit of {args.time_limit:g} s", "nodes": f"the limit of {args.max_nodes} "
                 "expansions", "memory": f"the memory limit of {args.memory_limit:g} MB"}[result.stopped_by]
        print(f"exact optimum: in [{result.lower:.4f}, {result.upper:.4f}] (stopped by {limit}; raise it with "
              f"{result.flag}; {how}); the upper end is the best policy found, evaluated over every world")
    if args.policy:
        from portal_service.model.simulator import Simulator

        result.policy.write(args.policy, problem, Simulator(problem), lower=result.lower)
        print(f"wrote the {'optimal' if result.solved else 'best-found'} policy to {args.policy} "
              f"({len(result.policy.nodes)} nodes)")
    return EXIT_OK


def _zenoh(args, role: str = "member"):
    from portal_service.transport.session import options_from_args

    return options_from_args(args, role=role)


def _problem_argv(args) -> list[str]:
    """The problem arguments of a child process: the same problem, named as the user named it."""
    from portal_service.scenarios import BUILTINS

    _resolve_problem(args)
    if args.problem not in BUILTINS:  # a folder: no generator options; its path from any cwd
        return ["--scenario", str(Path(args.problem).resolve()), "--seed", str(args.seed)]
    return ["--scenario", args.problem, "--locations", str(args.locations), "--variance", args.variance,
            "--seed", str(args.seed)]


def cmd_worker(args) -> int:
    from portal_service.service.processes import run_worker

    given = args.problem is not None or args.scenario is not None
    return run_worker(_load(args) if given else None, args.id, _zenoh(args), args.planner_config, args.max_tasks)


def cmd_robot(args) -> int:
    from portal_service.seeding import draw_world
    from portal_service.service.processes import run_robot

    problem = _load(args)
    world = draw_world(problem, args.seed) if args.world is None else args.world
    if not 0 <= world < problem.n_worlds:
        raise UsageError(f"portal robot: --world {world} is out of range 0..{problem.n_worlds - 1}")
    return run_robot(problem, args.robot, world, _zenoh(args), args.action_time, args.journal)


def cmd_record(args) -> int:
    from portal_service.service.processes import run_recorder

    return run_recorder(args.robot, _zenoh(args, role="hub"), args.out_dir, args.path)


def cmd_coordinator(args) -> int:
    from portal_service.service.coordinator import Coordinator, EpisodeAborted
    from portal_service.service.processes import announce, report_sent, stop_on_signals

    from portal_service import scenarios

    problem = _load(args)
    spec = scenarios.problem_spec(args.problem, args.locations, args.variance, problem)
    coordinator = Coordinator(problem, args.robot, _zenoh(args), args.algo, _budget(args, "coordinator"), args.seed,
                              spec, planner_config=args.planner_config, max_steps=args.max_steps,
                              job_timeout=args.job_timeout, action_timeout=args.action_timeout,
                              settings=_settings(args, "coordinator", args.solver_settings),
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


def cmd_up(args) -> int:
    from portal_service.service.processes import up
    from portal_service.solvers.registry import settings_json

    # Parsed and refused here, before any process starts; the coordinator gets the record.
    settings = _settings(args, "up")
    budget = _budget(args, "up")
    if args.robots > 1:
        return _up_many(args, settings, budget)
    coordinator_args = ["--algo", args.algo, "--planner-config", args.planner_config,
                        "--max-steps", str(args.max_steps), "--job-timeout", str(args.job_timeout),
                        "--action-timeout", str(args.action_timeout), "--solver-settings", settings_json(settings)]
    for text in args.setting or []:
        coordinator_args += ["--setting", text]  # recorded as given, beside the record
    if args.iterations is not None:
        coordinator_args += ["--iterations", str(budget.iterations)]
    elif args.time_per_action is not None:
        coordinator_args += ["--time-per-action", str(budget.seconds)]
    result = up(_problem_argv(args), args.robot, args.workers, coordinator_args, args.action_time, args.world,
                args.out_dir, args.json, args.planner_config, args.hub_port)
    outcome = "reached the goal" if result.get("reached_goal") else "did NOT reach the goal"
    per_worker = result.get("jobs_per_worker")
    jobs = ("; jobs per worker: " + ", ".join(f"{w} {n}" for w, n in per_worker.items())) if per_worker else ""
    print(f"{args.algo}: {outcome} in {result.get('steps', 0)} steps, cost {result.get('cost', 0)} "
          f"({result.get('seconds', 0.0):.1f} s, {args.workers} workers{jobs})")
    if per_worker and args.iterations is not None and 0 in per_worker.values():
        print("(an iteration budget awaits each job, for reproducible runs, so one worker can take them all)")
    if result.get("actions"):
        print("actions: " + " ".join(result["actions"]))
    print(f"recording: {result.get('recording')}")
    return EXIT_OK if result.get("reached_goal") else EXIT_FAILED


def _up_many(args, settings, budget) -> int:
    """``portal up --robots N``: N robots, each its own variant and true world (seeds S, S+1,
    ...), served at once by one ``portal serve``."""
    from portal_service.scenarios import BUILTINS
    from portal_service.service.processes import up_many
    from portal_service.solvers.registry import settings_json

    if args.world is not None:
        raise UsageError("portal up: --world applies to one robot; with --robots each robot draws its own")
    _resolve_problem(args)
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
                        "iterations": budget.iterations or 0, "seconds": float(budget.seconds or 0.0),
                        "seed": seed, "max_steps": args.max_steps})
    result = up_many(argvs, robots, args.workers, submits, args.action_time, args.out_dir, args.json,
                     args.planner_config, args.hub_port, args.action_timeout)
    for robot, r in result["robots"].items():
        jobs = ", ".join(f"{w} {n}" for w, n in r["jobs_per_worker"].items())
        print(f"{robot}: {r['outcome']} in {r['steps']} steps, cost {r['cost']:g} ({r['seconds']:.1f} s; "
              f"jobs per worker: {jobs}); "
              f"recording: {r['recording']}")
    print(f"{args.algo}: {'every robot reached its goal' if result['reached_goal'] else 'NOT every robot reached its goal'}"
          f" ({result['seconds']:.1f} s for {args.robots} robots served at once)")
    return EXIT_OK if result["reached_goal"] else EXIT_FAILED


def cmd_replay(args) -> int:
    from portal_service.service import replay

    return replay.main(args)


def cmd_router(args) -> int:
    import threading

    from portal_service.service.processes import announce, stop_on_signals
    from portal_service.transport.session import run_router

    stop = stop_on_signals()
    ready = threading.Event()
    thread = threading.Thread(target=run_router, args=(_zenoh(args), stop, ready), daemon=True)
    thread.start()
    if ready.wait(10):
        announce("router")
    thread.join()
    return EXIT_OK


def cmd_bench(args) -> int:
    import os
    import time

    from portal_service import evaluation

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

    def show(p) -> None:
        if p.error is not None:
            what = f"FAILED: {p.error}"
        elif p.task.cell is not None:
            r = p.record
            what = f"{r['steps']} steps{'' if r['reached_goal'] else ' (goal NOT reached)'}, {r['seconds']:.1f} s"
        else:
            r = p.record
            what = f"d*={r['world_optimal']}, clairvoyant {r['clairvoyant']}, exact {r['exact_status']}"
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
    for path in paths:
        print(path)
    print(f"bench: ran {summary.ran} tasks in {hms(time.perf_counter() - started)}", file=sys.stderr)
    if summary.failed:
        task, error = summary.failed[0]
        print(f"bench: {len(summary.failed)} tasks failed (they run again next time); first: {task.label}: {error}",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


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


if __name__ == "__main__":
    sys.exit(main())
