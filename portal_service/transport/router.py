"""A Zenoh router run from the Python package (``portal router``; the pip package has no zenohd).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import replace

from .zenoh_options import ZenohOptions
from .lifecycle import close_session, open_session

log = logging.getLogger(__name__)


def run_router(opts: ZenohOptions, stop_event: threading.Event,
               ready: threading.Event | None = None) -> None:
    """Run a Zenoh router until ``stop_event`` is set (``portal router``).

    ``opts.mode`` is forced to ``"router"``; with no ``listen`` it listens on
    :data:`DEFAULT_ROUTER_ENDPOINT`.  ``ready`` is set once it listens.
    Raises :class:`SessionError` if the router cannot start.
    """
    opts = replace(opts, mode="router")
    session = open_session(opts)
    try:
        log.info("zenoh router %s listening on %s", session.zid(), list(opts.resolved_listen()))
        if ready is not None:
            ready.set()
        while not stop_event.wait(0.5):
            pass
    finally:
        close_session(session)
        log.info("zenoh router stopped")
