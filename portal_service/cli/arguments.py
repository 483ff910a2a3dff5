"""What every ``portal`` command shares: exit codes, the one-line usage error, argument types, and
the problem, budget, solver-settings and Zenoh arguments turned into what the commands use."""

from __future__ import annotations

import argparse
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class UsageError(Exception):
    """A command-line value is wrong."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage too)
        raise UsageError(f"{self.prog}: {message}")


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text!r}")
    return value


def probability(text: str) -> float:
    """A noise figure: a probability in [0, 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"must be a probability in [0, 1), not {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    if text.strip() in ("0", "0.0"):
        return 0.0
    return positive_float(text)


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


positive_int = _int_at_least(1)
nonnegative_int = _int_at_least(0)


def add_problem_args(p: argparse.ArgumentParser, positional: bool) -> None:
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
    p.add_argument("--miss", type=probability, help="built-ins: every sensor misses an atom that holds with this "
                                                    "probability (default 0)")
    p.add_argument("--false-alarm", type=probability, help="built-ins: every sensor reports an atom that does not "
                                                           "hold with this probability (default 0)")
    p.add_argument("--fail", type=probability, help="built-ins: a grasp has no effect with this probability "
                                                    "(default 0)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="scenario variant, true world and solver RNG")
    p.set_defaults(problem_required=positional)


def add_robot_noise_args(p: argparse.ArgumentParser) -> None:
    """The simulated robot's own sensor and grasps, where they are not what the model says (to
    measure a planner against a robot noisier than its model)."""
    p.add_argument("--robot-miss", type=probability, help="the simulated robot's sensor misses with this "
                                                          "probability (default: as the model says)")
    p.add_argument("--robot-false-alarm", type=probability, help="its sensor's false-alarm probability "
                                                                 "(default: as the model says)")
    p.add_argument("--robot-fail", type=probability, help="its grasps' probability of having no effect "
                                                          "(default: as the model says)")


def robot_noise_argv(args) -> list[str]:
    """The robot-noise options again, for the robot process a command starts."""
    out = []
    for name in ("miss", "false_alarm", "fail"):
        value = getattr(args, f"robot_{name}", None)
        if value is not None:
            out += [f"--robot-{name.replace('_', '-')}", repr(value)]
    return out


def robot_noise(args, problem):
    """The simulated robot's figures (a GroundNoise), or None: the model's."""
    from portal_service.scenarios import SLIP_ACTIONS

    given = {name: getattr(args, f"robot_{name}", None) for name in ("miss", "false_alarm", "fail")}
    if all(v is None for v in given.values()):
        return None
    slips = SLIP_ACTIONS.get(args.problem, ())
    if given["fail"] is not None and not slips and not problem.uncertainty.failures:
        raise UsageError(f"portal {args.command}: --robot-fail: {args.problem}'s uncertainty.toml names no action "
                         "that can fail ([[action]] with a fail figure)")
    return problem.ground_noise(given["miss"], given["false_alarm"], given["fail"], slips)


def resolve_problem(args) -> None:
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
        given = [flag for flag, value in (("--locations", args.locations), ("--variance", args.variance),
                                          ("--miss", args.miss), ("--false-alarm", args.false_alarm),
                                          ("--fail", args.fail)) if value is not None]
        if given:
            raise UsageError(f"{command}: {' and '.join(given)}: generator options apply to built-in scenarios "
                             f"only; {name} is a folder, whose uncertainty.toml says what is hidden")
    args.problem = name
    args.locations = 4 if args.locations is None else args.locations
    args.variance = "low" if args.variance is None else args.variance
    args.miss, args.false_alarm, args.fail = (0.0 if v is None else v for v in (args.miss, args.false_alarm, args.fail))
    args.problem_resolved = True


def problem_ref(args):
    """The problem the arguments name (:class:`~portal_service.scenarios.reference.ProblemRef`):
    a built-in with its generator options and ``--seed``, or a folder."""
    from portal_service.scenarios.reference import ProblemRef

    from portal_service.scenarios import Noise

    resolve_problem(args)
    return ProblemRef.named(args.problem, args.locations, args.variance, args.seed,
                            noise=Noise(args.miss, args.false_alarm, args.fail))


def load_problem(args):
    return problem_ref(args).load()


def add_budget_args(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--time-per-action", type=positive_float, metavar="SECONDS",
                       help="planning time per action (the first action gets 5x)")
    group.add_argument("--iterations", type=positive_int, metavar="N",
                       help="iterations per action, for reproducible runs (the first gets 5x)")


def budget_from_args(args, command: str):
    """The budget of --iterations or --time-per-action (default 1 s), or None for a solver that
    takes none; an option the solver does not consult is refused, by the registry's one rule for
    every solver."""
    from portal_service.solvers.base import Budget
    from portal_service.solvers.registry import ITERATIONS, SECONDS, refused_budget, spec

    given = ITERATIONS if args.iterations is not None else SECONDS if args.time_per_action is not None else None
    why = refused_budget(args.algo, given) if given else None
    if why:
        flag = "--iterations" if given == ITERATIONS else "--time-per-action"
        raise UsageError(f"portal {command}: {flag}: {why}")
    if not spec(args.algo).budgets:
        return None
    if args.iterations is not None:
        return Budget(iterations=args.iterations)
    return Budget(seconds=args.time_per_action if args.time_per_action is not None else 1.0)


def settings_from_args(args, command: str, record: str | None = None, **fields):
    """--algo's settings record: ``--solver-settings`` (the record a parent process sent), or
    ``--setting NAME=VALUE`` (repeatable) and ``fields`` over its defaults; parsed here, once."""
    from portal_service.solvers.registry import parse_settings, settings_from_json, settings_record

    try:
        if record:
            return settings_from_json(args.algo, record)
        return settings_record(args.algo, {**parse_settings(args.algo, args.setting or []), **fields})
    except ValueError as exc:
        raise UsageError(f"portal {command}: --setting: {exc}") from None


def zenoh_options(args, role: str = "member"):
    from portal_service.transport.session import options_from_args

    return options_from_args(args, role=role)


def problem_argv(args) -> list[str]:
    """The problem arguments of a child process: the same problem, and the same seed."""
    return [*problem_ref(args).argv(), "--seed", str(args.seed)]
