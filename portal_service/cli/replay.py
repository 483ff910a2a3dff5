"""replay: print, re-publish or verify an MCAP recording (``service.replay`` does the work)."""

from __future__ import annotations

from portal_service.cli.arguments import positive_float


def cmd_replay(args) -> int:
    from portal_service.service import replay

    return replay.main(args)


# ---- parsers ------------------------------------------------------------------------------

def add_replay(sub) -> None:
    from portal_service.transport.session import add_argparse_flags

    p = sub.add_parser("replay", help="print, re-publish or verify an MCAP recording")
    p.add_argument("file")
    p.add_argument("--publish", action="store_true", help="send the recorded traffic again over Zenoh")
    p.add_argument("--speed", type=positive_float, default=1.0)
    p.add_argument("--verify", action="store_true", help="re-run the coordinator against the recorded observations")
    add_argparse_flags(p)
    p.set_defaults(func=cmd_replay)
