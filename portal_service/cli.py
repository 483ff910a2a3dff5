"""The ``portal`` command. Only this module prints, and turns errors into exit codes.

Exit codes: 0 success; 1 the episode ended without reaching the goal; 2 bad input (a one-line
message naming the file or value at fault, no traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from portal_service.errors import PlannerError, ProblemError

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


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {text!r}")
    return value


def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, not {text!r}")
    return value


def _add_problem_args(p: argparse.ArgumentParser, positional: bool) -> None:
    from portal_service.scenarios import MAX_LOCATIONS, MIN_LOCATIONS, VARIANCES

    if positional:
        p.add_argument("problem", help="a built-in scenario (office, elevator, teaser) or a problem folder")
    else:
        p.add_argument("--scenario", dest="problem", default="office",
                       help="a built-in scenario (office, elevator, teaser) or a problem folder")
    p.add_argument("--locations", type=int, default=4, choices=range(MIN_LOCATIONS, MAX_LOCATIONS + 1),
                   metavar="N", help=f"candidate locations per entity, built-ins ({MIN_LOCATIONS}-{MAX_LOCATIONS})")
    p.add_argument("--variance", default="low", choices=VARIANCES, help="built-ins: low, medium or high")
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="scenario variant, true world and solver RNG")


def _load(args):
    from portal_service import scenarios

    return scenarios.load(args.problem, args.locations, args.variance, args.seed)


def _add_budget_args(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--time-per-action", type=_positive_float, metavar="SECONDS",
                       help="planning time per action (the first action gets 5x)")
    group.add_argument("--iterations", type=_positive_int, metavar="N",
                       help="iterations per action, for reproducible runs (the first gets 5x)")


def _budget(args):
    from portal_service.solvers.base import Budget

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
    print("goal reachable in every world (delete-relaxed check): yes")
    if args.worlds:
        for index, p, _state in problem.iter_worlds():
            print(f"{index}\t{p:.6g}\t{' '.join(problem.world_facts(index))}")
    return EXIT_OK


def cmd_export(args) -> int:
    from portal_service import scenarios

    files = scenarios.problem_files(args.problem, args.locations, args.variance, args.seed)
    scenarios.Problem(files)  # validate before writing
    out = scenarios.write_folder(files, Path(args.out))
    print(f"wrote {out}/domain.pddl, problem.pddl, uncertainty.toml")
    return EXIT_OK


def cmd_run(args) -> int:
    from portal_service.runner import run_episode

    problem = _load(args)
    if args.world is not None and not 0 <= args.world < problem.n_worlds:
        raise UsageError(f"portal run: --world {args.world} is out of range 0..{problem.n_worlds - 1}")
    budget = _budget(args)

    def show(rec):
        info = " ".join(f"{k}={v}" for k, v in rec.info.items())
        print(f"{rec.step:3d}  {rec.action:32s} -> {rec.observation:40s} {info}", flush=True)

    result = run_episode(problem, args.algo, budget, args.seed, world=args.world, max_steps=args.max_steps,
                         planner_config=args.planner_config, on_step=None if args.quiet else show)
    outcome = "reached the goal" if result.reached_goal else "did NOT reach the goal"
    print(f"{args.algo}: {outcome} in {result.steps} steps ({result.seconds:.1f} s); "
          f"world {result.world}: {' '.join(result.world_facts)}")
    if args.json:
        summary = result.summary()
        summary.update({"scenario": problem.files.label, "budget": {"seconds": budget.seconds,
                                                                   "iterations": budget.iterations}})
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2))
    return EXIT_OK if result.reached_goal else EXIT_FAILED


def cmd_bounds(args) -> int:
    from portal_service.planning.fast_downward import FastDownward
    from portal_service.solvers import bounds

    problem = _load(args)
    planner = FastDownward(problem, "optimal")
    mean, _per_world = bounds.clairvoyant_bound(problem, planner)
    print(f"clairvoyant bound (expected optimal steps knowing the world): {mean:.4f}")
    result = bounds.exact_optimum(problem, planner, time_limit=args.time_limit)
    if result is None or not getattr(result, "solved", True):
        print(f"exact optimum: not found within {args.time_limit:g} s")
    else:
        value = getattr(result, "value", result)
        print(f"exact optimum (expected steps of the best policy): {float(value):.4f}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from portal_service.runner import ALGORITHMS, DEFAULT_MAX_STEPS
    from portal_service.planning.fast_downward import CONFIGS, DEFAULT_CONFIG

    parser = _Parser(prog="portal", description="POrTAL: anytime planning under partial observability")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("check", help="validate a problem folder or built-in scenario and summarise it")
    _add_problem_args(p, positional=True)
    p.add_argument("--worlds", action="store_true", help="list every possible world: index, probability, atoms")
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
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("bounds", help="clairvoyant bound and, where feasible, the exact optimum")
    _add_problem_args(p, positional=False)
    p.add_argument("--time-limit", type=_positive_float, default=120.0, help="seconds for the exact optimum")
    p.set_defaults(func=cmd_bounds)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                            format="%(levelname)s %(name)s: %(message)s")
        return args.func(args)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ProblemError as exc:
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
