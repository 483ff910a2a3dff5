"""Opening and closing Zenoh sessions; sessions left open are closed before the interpreter
joins threads (a callback subscriber's thread would otherwise hang the exit).
"""

from __future__ import annotations

import logging
import threading

import zenoh

from .errors import SessionError
from .zenoh_options import ZenohOptions, make_config

log = logging.getLogger(__name__)


_open_lock = threading.Lock()
_open_sessions: dict[int, zenoh.Session] = {}
_hook_installed = False


def _close_all_at_exit() -> None:
    with _open_lock:
        sessions = list(_open_sessions.values())
        _open_sessions.clear()
    for session in sessions:
        try:
            session.close()
        except Exception:  # at interpreter exit nothing can be done about it
            log.debug("closing a zenoh session at exit failed", exc_info=True)


def _install_exit_hook() -> None:
    global _hook_installed
    if _hook_installed:
        return
    # threading._register_atexit hooks run *before* threading._shutdown joins
    # non-daemon threads (zenoh's callback threads end only when the session
    # closes); atexit would run too late.  Private but stable since 3.9.
    register = getattr(threading, "_register_atexit", None)
    if register is not None:
        register(_close_all_at_exit)
    else:  # pragma: no cover - other interpreters
        import atexit

        atexit.register(_close_all_at_exit)
    _hook_installed = True


def open_session(opts: ZenohOptions | None = None) -> zenoh.Session:
    """Open a Zenoh session for ``opts``; raises :class:`SessionError` on failure.

    The session is closed automatically at interpreter exit if the caller has
    not closed it (use :func:`close_session` or ``session.close()``).
    """
    opts = opts or ZenohOptions()
    config = make_config(opts)
    try:
        session = zenoh.open(config)
    except zenoh.ZError as exc:
        raise SessionError(f"cannot open zenoh session ({opts.mode}, listen="
                           f"{list(opts.resolved_listen())}, connect="
                           f"{list(opts.resolved_connect())}): {exc}") from None
    with _open_lock:
        _install_exit_hook()
        _open_sessions[id(session)] = session
    log.info("zenoh %s session %s open: listen=%s connect=%s", opts.mode, session.zid(),
             list(opts.resolved_listen()), list(opts.resolved_connect()))
    return session


def close_session(session: zenoh.Session) -> None:
    """Close ``session`` (idempotent) and forget it."""
    with _open_lock:
        _open_sessions.pop(id(session), None)
    try:
        session.close()
    except zenoh.ZError as exc:
        log.warning("closing zenoh session failed: %s", exc)
