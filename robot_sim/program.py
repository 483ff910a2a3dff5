"""``python -m robot_sim`` (what ``portal robot`` runs): the simulated robot as a process, until
SIGTERM or SIGINT. It prints ``READY robot`` once it serves and ``SENT <json>`` (its observations
and states sent, by key) when it stops, as every part of ``portal up`` does."""

from __future__ import annotations

from portal_service.cli import run
from portal_service.cli.arguments import EXIT_OK, UsageError, load_problem, robot_noise, zenoh_options
from portal_service.cli.distributed import announce, program_parser, report_sent, robot_flags
from portal_service.seeding import draw_world
from portal_service.service.processes import stop_on_signals
from portal_service.transport import keys
from robot_sim.robot import Robot


def serve(args) -> int:
    """The robot of ``args`` in its true world: ``--world``, else the one ``--seed`` draws. Its
    noise (``--miss`` and the others, default: its problem's) is drawn from ``--seed``'s stream."""
    problem = load_problem(args)
    world = draw_world(problem, args.seed) if args.world is None else args.world
    if not 0 <= world < problem.n_worlds:
        raise UsageError(f"portal robot: --world {world} is out of range 0..{problem.n_worlds - 1}")
    bot = Robot(problem, world, args.robot, zenoh_options(args), args.action_time, args.journal,
                robot_noise(args, problem), args.seed)
    stop = stop_on_signals()
    bot.serve(stop, ready=lambda: announce("robot"))
    report_sent({keys.observation_key(args.robot): bot.sent["observation"],
                 keys.state_key(args.robot): bot.sent["state"]})
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    return run(lambda: program_parser("robot", robot_flags, serve), argv)

