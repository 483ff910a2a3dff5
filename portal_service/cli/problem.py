"""Commands on one problem, in this process: check, export, run (one episode) and bounds."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from portal_service.cli.arguments import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, UsageError, add_budget_args,
                                          add_problem_args, budget_from_args, load_problem, nonnegative_int,
                                          positive_float, positive_int, problem_ref, resolve_problem, settings_from_args,
                                          add_robot_noise_args, robot_noise)
from portal_service.errors import ProblemError

# Seconds past --time-limit that portal bounds gives the completion of its best policy (whose
# value is the interval's upper end).
COMPLETION_GRACE = 2.0


def cmd_check(args) -> int:
    from portal_service.admission import describe_within, load_within_limits

    # The same limits as portal serve's: parsed and grounded first in a child process with a
    # time and a memory limit, then refused if its grounded size or memory estimate is over one.
    problem, sizes = load_within_limits(problem_ref(args))
    d = problem.describe()
    print(f"problem      {problem.files.label}")
    print(f"domain       {d['domain']}")
    print(f"objects      {d['objects']}")
    print(f"fluent atoms {d['fluent_atoms']}")
    print(f"ground actions {d['ground_actions']}")
    print("uncertain entities " + ", ".join(f"{e['name']} ({e['candidates']} candidates)"
                                            for e in d["uncertain_entities"]))
    print(f"possible worlds {d['worlds']}")
    print(f"within limits: {describe_within(sizes)} (the limits of portal serve)")
    from portal_service.model.modelling_checks import noise_lines

    for line in noise_lines(problem):
        print(line)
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

    resolve_problem(args)
    ref = problem_ref(args)
    ref.load()  # validate before writing
    out = scenarios.write_folder(ref.given_files(Path(args.out)), Path(args.out))
    print(f"wrote {out}/domain.pddl, problem.pddl, uncertainty.toml")
    return EXIT_OK


def cmd_run(args) -> int:
    from portal_service.runner import run_episode
    from portal_service.solvers.registry import settings_fields

    problem = load_problem(args)
    if args.world is not None and not 0 <= args.world < problem.n_worlds:
        raise UsageError(f"portal run: --world {args.world} is out of range 0..{problem.n_worlds - 1}")
    budget = budget_from_args(args, "run")
    if args.no_shaping and args.algo != "pomcp":
        raise UsageError("portal run: --no-shaping is a POMCP setting (use it with --algo pomcp)")
    if args.policy and args.algo != "optimal":
        raise UsageError("portal run: --policy is the optimal solver's (use it with --algo optimal)")
    fields = {"shaping": False} if args.no_shaping else {}
    if args.policy:
        fields["policy"] = args.policy
    settings = settings_from_args(args, "run", **fields)

    def show(rec):
        info = " ".join(f"{k}={v}" for k, v in rec.info.items() if isinstance(v, (int, float, str, bool)))
        print(f"{rec.step:3d}  {rec.action:32s} -> {rec.observation:40s} {info}", flush=True)

    result = run_episode(problem, args.algo, budget, args.seed, world=args.world, max_steps=args.max_steps,
                         planner_config=args.planner_config, on_step=None if args.quiet else show,
                         settings=settings, world_noise=robot_noise(args, problem))
    outcome = "reached the goal" if result.reached_goal else "did NOT reach the goal"
    print(f"{args.algo}: {outcome} in {result.steps} steps, cost {result.cost} ({result.seconds:.1f} s); "
          f"world {result.world}: {' '.join(result.world_facts)}")
    if args.json:
        summary = result.summary()
        summary.update({"scenario": problem.files.label,
                        "budget": {"seconds": budget.seconds if budget else None,
                                   "iterations": budget.iterations if budget else None},
                        "settings": settings_fields(settings)})
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2))
    return EXIT_OK if result.reached_goal else EXIT_FAILED


def cmd_bounds(args) -> int:
    from portal_service.limit.interval import METHOD_NAMES, bounds

    problem = load_problem(args)
    noisy = problem.noise is not None and not problem.noise.silent
    if noisy:
        _refuse_under_noise(args)

    def say_clairvoyant(value: float, worlds: int) -> None:
        if worlds == problem.n_worlds:
            slips = noisy and any(problem.noise.fail)
            knowing = "knowing the world, a slipped action repeated" if slips else "knowing the world"
            print(f"clairvoyant bound (expected optimal cost {knowing}): {value:.4f}", flush=True)
        else:
            print(f"clairvoyant bound: at least {value:.4f} (the distances of {worlds} of {problem.n_worlds} "
                  f"worlds were had within the time limit)", flush=True)

    if noisy:
        return _noisy_bounds(args, problem, say_clairvoyant)
    result = bounds(problem, args.search, time_limit=args.time_limit, max_nodes=args.max_nodes,
                    memory_limit=args.memory_limit, max_states=args.max_states, on_clairvoyant=say_clairvoyant,
                    completion_grace=COMPLETION_GRACE)
    distances = f"distances by {result.distances.get('method', 'none')}"
    if result.solved:
        others = [r for r in result.runs if r.method != result.method]
        beside = "".join(f"; {r.name}, run beside it, was then at [{r.lower:.4f}, {_end(r.upper)}]" for r in others)
        if args.search == "auto" and not others:
            beside = "; " + " and ".join(name for m, name in METHOD_NAMES.items() if m != result.method) + \
                     ", run beside it, was stopped then"
        print(f"exact optimum (expected cost of the best policy): {result.upper:.4f} (closed by "
              f"{METHOD_NAMES.get(result.method, result.method)} in {_run_of(result).seconds:.2f} s, "
              f"{result.expansions} expansions, {distances}{beside})")
    else:
        limit = {"time": f"the time limit of {args.time_limit:g} s", "nodes": f"the limit of {args.max_nodes} "
                 "expansions", "memory": f"the memory limit of {args.memory_limit:g} MB"}[result.stopped_by]
        each = "; ".join(f"{r.name}: [{r.lower:.4f}, {_end(r.upper)}], {r.expansions} expansions"
                         + (f" (failed: {r.error})" if r.error else "") for r in result.runs)
        tail = ("the upper end is the best policy found, evaluated over every world" if result.policy is not None
                else "no policy was completed within the time limit, so there is no upper end")
        print(f"exact optimum: in [{result.lower:.4f}, {_end(result.upper)}] (stopped by {limit}; raise it with "
              f"{result.flag}; {result.seconds:.2f} s; {each}; {distances}); {tail}")
    if args.policy:
        from portal_service.model.simulator import Simulator

        if result.policy is None:
            raise UsageError(f"portal bounds: no policy to write to {args.policy}: none was completed within the "
                             f"time limit (raise --time-limit)")
        result.policy.write(args.policy, problem, Simulator(problem), lower=result.lower)
        print(f"wrote the {'optimal' if result.solved else 'best-found'} policy to {args.policy} "
              f"({len(result.policy.nodes)} nodes)")
    return EXIT_OK


def _refuse_under_noise(args) -> None:
    """What has no meaning under a noisy model: a search method, a policy tree file."""
    if args.search != "auto":
        raise UsageError(f"portal bounds: --search {args.search}: {args.problem} has a noisy model (miss, false "
                         "alarm or fail), whose interval has one method; --search applies without noise")
    if args.policy:
        raise UsageError(f"portal bounds: --policy {args.policy}: {args.problem} has a noisy model (miss, false "
                         "alarm or fail), whose best policy is not a tree that file can hold")


def _noisy_bounds(args, problem, say_clairvoyant) -> int:
    from portal_service.limit.noisy import noisy_bounds
    from portal_service.limit.stopping import LIMIT_FLAGS

    result = noisy_bounds(problem, time_limit=args.time_limit, max_nodes=args.max_nodes,
                          memory_limit=args.memory_limit, max_states=args.max_states,
                          on_clairvoyant=say_clairvoyant, completion_grace=COMPLETION_GRACE)
    k = result.budget
    if k > 0:
        lower = f"lower: J_{k}, the optimum if the noise acted only on the first {k} noisy actions of each branch"
    elif k == 0:
        lower = "lower: J_0, the noise-free optimum"
    else:
        lower = "lower: the clairvoyant bound (no relaxation closed in time)"
    upper = ("upper: the exact value, over every world and noise outcome, of the best policy found"
             if result.upper < float("inf") else "no policy was evaluated within the time limit, so no upper end")
    figures = f"{result.seconds:.2f} s, {result.expansions} expansions, distances by " \
              f"{result.distances.get('method', 'none')}"
    if result.solved:
        print(f"optimal expected cost under the noisy model: {result.upper:.4f} (the ends met: {lower}; "
              f"{upper}; {figures})")
        return EXIT_OK
    if result.stopped_by == "budget":
        why = f"the relaxation's deepening reached its last budget, k = {k}"
    else:
        limit = {"time": f"the time limit of {args.time_limit:g} s", "nodes": f"the limit of {args.max_nodes} "
                 "expansions", "memory": f"the memory limit of {args.memory_limit:g} MB"}[result.stopped_by]
        why = f"stopped by {limit}; raise it with {LIMIT_FLAGS[result.stopped_by]}"
    width = "inf" if result.width == float("inf") else f"{100 * result.width:.2f} %"
    print(f"optimal expected cost under the noisy model: in [{result.lower:.4f}, {_end(result.upper)}], width "
          f"{width} of the lower end ({lower}; {upper}; {why}; {figures})")
    return EXIT_OK


def _end(value: float) -> str:
    return "inf" if value == float("inf") else f"{value:.4f}"


def _run_of(result):
    return next((r for r in result.runs if r.method == result.method), result)


# ---- parsers ------------------------------------------------------------------------------

def add_check(sub) -> None:
    p = sub.add_parser("check", help="validate a problem folder or built-in scenario and summarise it (within "
                                     "the limits portal serve applies to a task's problem)")
    add_problem_args(p, positional=True)
    p.add_argument("--worlds", action="store_true", help="list every possible world: index, probability, atoms")
    p.add_argument("--strict", action="store_true", help="exit 2 if there is any modelling warning")
    p.add_argument("--max-worlds", type=positive_int, default=256,
                   help="plan from at most this many worlds to check the goal is reachable (default 256)")
    p.set_defaults(func=cmd_check)


def add_export(sub) -> None:
    p = sub.add_parser("export", help="write a built-in scenario variant as a folder you can edit")
    add_problem_args(p, positional=True)
    p.add_argument("--out", required=True, help="folder to write")
    p.set_defaults(func=cmd_export)


def add_run(sub) -> None:
    from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG
    from portal_service.runner import DEFAULT_MAX_STEPS
    from portal_service.solvers.registry import ALGORITHMS

    p = sub.add_parser("run", help="run one episode in-process")
    add_problem_args(p, positional=False)
    p.add_argument("--algo", default="portal", choices=ALGORITHMS)
    add_budget_args(p)
    p.add_argument("--world", type=nonnegative_int, help="fix the true world (index from 'portal check --worlds')")
    p.add_argument("--max-steps", type=positive_int, default=DEFAULT_MAX_STEPS)
    p.add_argument("--planner-config", default=DEFAULT_CONFIG, choices=sorted(CONFIGS))
    p.add_argument("--json", metavar="PATH", help="write a summary (steps, reached_goal, actions, ...)")
    p.add_argument("--quiet", action="store_true", help="print only the outcome")
    add_robot_noise_args(p)
    p.add_argument("--no-shaping", action="store_true", help="POMCP: reward -1 per step only, no [shaping]")
    p.add_argument("--policy", metavar="FILE",
                   help="--algo optimal: execute this policy file of 'portal bounds --policy' (without it, "
                        "the policy is computed first)")
    p.add_argument("--setting", action="append", metavar="NAME=VALUE",
                   help="a solver setting, e.g. choose=value (repeatable; see README, Solver settings)")
    p.set_defaults(func=cmd_run)


def add_bounds(sub) -> None:
    p = sub.add_parser("bounds", help="clairvoyant bound and, where feasible, the exact optimum")
    add_problem_args(p, positional=False)
    p.add_argument("--time-limit", type=positive_float, default=120.0, help="seconds for the exact optimum")
    p.add_argument("--max-nodes", type=positive_int, default=10_000_000,
                   help="A* expansions for the exact optimum (default 10000000)")
    p.add_argument("--memory-limit", type=positive_float, default=4096.0,
                   help="peak resident memory in MB for the exact optimum (default 4096)")
    p.add_argument("--max-states", type=positive_int, default=150_000,
                   help="enumerate a known world's state space up to this many states for its distances; "
                        "beyond, Fast Downward computes them (default 150000)")
    p.add_argument("--policy", metavar="FILE", help="write the optimal (or best-found) policy tree as JSON")
    p.add_argument("--search", choices=("auto", "exact", "beliefs"), default="auto",
                   help="exact: the A* search per level; beliefs: value iteration over the reachable belief "
                        "graph; auto (default): both at once, in two processes, the first to close wins")
    p.set_defaults(func=cmd_bounds)
