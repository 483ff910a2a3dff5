"""replay: print, re-publish or verify an MCAP recording (``service.replay`` does the work)."""

from __future__ import annotations

from portal_service.cli.arguments import UsageError, positive_float


def cmd_replay(args) -> int:
    from portal_service.service import replay

    if args.plot:
        from portal_service.service.episode_plot import plot_recording
        from portal_service.viz.plot import PlotUnavailable

        try:
            png, episode, count = plot_recording(args.file, args.plot)
        except PlotUnavailable as exc:
            raise UsageError(f"portal replay --plot: {exc}") from None
        more = f" (the first of {count} episodes)" if count > 1 else ""
        print(f"plot of episode {episode.episode}{more}: {png}")
        return 0
    return replay.main(args)


# ---- parsers ------------------------------------------------------------------------------

def add_replay(sub) -> None:
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("replay", help="print, re-publish or verify an MCAP recording")
    p.add_argument("file")
    p.add_argument("--publish", action="store_true", help="send the recorded traffic again over Zenoh")
    p.add_argument("--speed", type=positive_float, default=1.0)
    p.add_argument("--verify", action="store_true", help="re-run the coordinator against the recorded observations")
    p.add_argument("--plot", metavar="OUT.png",
                   help="draw the episode: the map with the path taken, the belief and the planning work per step")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_replay)
