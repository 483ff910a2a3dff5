"""replay: print, re-publish or verify an MCAP recording (``service.replay`` does the work)."""

from __future__ import annotations


def cmd_replay(args) -> int:
    from portal_service.service import replay

    return replay.main(args)
