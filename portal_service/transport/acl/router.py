"""Running the access-controlled router from Python (``portal acl router``)."""

from __future__ import annotations

import threading

import zenoh

from ..router import run_router
from ..zenoh_options import ZenohOptions


def run_acl_router(opts: ZenohOptions, stop: threading.Event, ready: threading.Event | None = None) -> None:
    """Run the router of ``opts`` (:func:`.config.router_options`) until ``stop`` is set;
    ``ready`` is set once it listens. Raises :class:`SessionError` if it cannot start.

    Refusals are logged by the router at TRACE level only, and only if asked:
    ``RUST_LOG=zenoh::net::routing::interceptor::access_control=trace``, which this reads. (Never
    run with ``RUST_LOG=debug`` in production: zenoh logs its config, passwords too.)
    """
    zenoh.try_init_log_from_env()
    run_router(opts, stop, ready)
