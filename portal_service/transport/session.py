"""Zenoh configuration, sessions, liveliness tokens and the worker roster.

How processes find each other (verified with real processes, zenoh 1.10.2)
--------------------------------------------------------------------------
Multicast scouting is off by default (``ZenohOptions.multicast_scouting``),
so discovery is explicit and works on a machine without multicast and
without a router:

* One process is the **hub**: it listens on the fixed loopback endpoint
  ``tcp/127.0.0.1:7450`` (:data:`DEFAULT_HUB_ENDPOINT`; 7447 is zenohd's port
  and 7446 multicast scouting's, so we stay off both).  The coordinator or
  ``portal up`` is the hub (:func:`hub_options`).
* Every other process is a **member** (the default ``ZenohOptions()``): a peer
  that connects to the hub and itself listens on ``tcp/127.0.0.1:0``.  Gossip
  scouting (on by default in peer mode, kept on here) tells members about each
  other through the hub and they connect directly, so the peers form a full
  mesh.  In ``peer_to_peer`` routing a peer does *not* forward data between
  two other peers, which is why members must listen: a member with no listen
  endpoint only ever talks to the hub.  Once meshed, the members keep talking
  if the hub dies.
* A member started before the hub is not an error: ``zenoh.open`` returns
  (after ~0.5 s) and the connection is retried in the background.
  A *client* (``mode="client"``) instead fails to open if nothing listens.
* ``mode="router"`` (see :func:`run_router`) makes a session a router, which
  does forward between the peers/clients connected to it; the pip package has
  no ``zenohd`` binary, so ``portal router`` runs one this way.

Liveliness (verified): a worker's token disappears at the coordinator ~2 ms
after the worker is SIGKILLed (the kernel closes its TCP links); a worker that
hangs without closing its sockets (SIGSTOP, frozen host) is dropped when its
*own* announced lease expires: ``transport/link/tx/lease`` in milliseconds
(default 10000), which :data:`WORKER_LEASE_MS` shortens to 1000 ms (measured:
gone after ~1.0 s instead of ~10 s).  Two sessions declaring the same token key
give one PUT and one DELETE after the *last* of them goes: worker ids must be
unique.

Shutdown (verified): a subscriber with a Python callback runs it on a
non-daemon thread that lives until its session closes, so a process that
forgets to close such a session hangs at exit.  :func:`open_session` closes
sessions it opened from a hook that runs before the interpreter joins threads.

Authentication: ``transport/auth/usrpwd``.  Because members accept links from
each other (the gossip mesh), *every* process needs the user, the password and
the dictionary file of allowed ``user:password`` lines; a process without the
dictionary refuses incoming mesh links.  The access-controlled deployment
(``deploy/README.md``, :mod:`portal_service.transport.acl`) is different:
one router holds the dictionary and the ACL, every part is a *client* of it
and needs only its own user and password.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import stat
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping

import zenoh

from .errors import SessionError, ZenohConfigError
from .keys import alive_key, alive_pattern, parse_key

__all__ = [
    "DEFAULT_HUB_PORT",
    "DEFAULT_HUB_ENDPOINT",
    "DEFAULT_ROUTER_ENDPOINT",
    "LOOPBACK_EPHEMERAL",
    "WORKER_LEASE_MS",
    "MODES",
    "ZenohOptions",
    "hub_options",
    "make_config",
    "open_session",
    "close_session",
    "add_argparse_flags",
    "options_from_args",
    "read_password_file",
    "run_router",
    "declare_token",
    "declare_worker_token",
    "LivelinessRoster",
    "RosterChange",
    "worker_roster",
]

log = logging.getLogger(__name__)

DEFAULT_HUB_PORT = 7450
DEFAULT_HUB_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_HUB_PORT}"
DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
LOOPBACK_EPHEMERAL = "tcp/127.0.0.1:0"
WORKER_LEASE_MS = 1000
MODES = ("peer", "client", "router")

_ENDPOINT_RE = re.compile(r"[A-Za-z0-9_-]+/\S+")


def _check_endpoint(endpoint: object) -> str:
    if not isinstance(endpoint, str) or _ENDPOINT_RE.fullmatch(endpoint) is None:
        raise ZenohConfigError(
            f"invalid endpoint {endpoint!r}: expected <protocol>/<address>, e.g. tcp/127.0.0.1:7450"
        )
    return endpoint


@dataclass(frozen=True)
class ZenohOptions:
    """How to open a Zenoh session.

    Empty ``connect`` and ``listen`` mean *member of the default hub* (see
    the module docstring); ``listen`` without ``connect`` means *hub or
    standalone* (connect nowhere); ``connect`` without ``listen`` listens on
    ``tcp/127.0.0.1:0`` in peer mode.  ``lease_ms`` sets
    ``transport/link/tx/lease`` (how long others wait before declaring this
    process dead when it stops answering).  ``access_control`` is inserted
    as the config's ``access_control`` section (a router's ACL, see
    :mod:`portal_service.transport.acl`).
    """

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    username: str | None = None
    password: str | None = field(default=None, repr=False)
    multicast_scouting: bool = False
    lease_ms: int | None = None
    auth_dictionary_file: str | None = None
    access_control: Mapping[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ZenohConfigError(f"invalid mode {self.mode!r}: expected one of {', '.join(MODES)}")
        for name in ("connect", "listen"):
            value = getattr(self, name)
            if isinstance(value, str):
                value = (value,)
            object.__setattr__(self, name, tuple(_check_endpoint(e) for e in value))
        if (self.username is None) != (self.password is None):
            raise ZenohConfigError("username and password must be given together")
        if self.username is not None and not self.username:
            raise ZenohConfigError("username must not be empty")
        if self.lease_ms is not None:
            if isinstance(self.lease_ms, bool) or not isinstance(self.lease_ms, int) or self.lease_ms < 100:
                raise ZenohConfigError(f"lease_ms must be an int >= 100, got {self.lease_ms!r}")
        if self.access_control is not None and not isinstance(self.access_control, Mapping):
            raise ZenohConfigError(f"access_control must be a mapping, got {type(self.access_control).__name__}")

    def resolved_listen(self) -> tuple[str, ...]:
        """The listen endpoints make_config will use."""
        if self.listen:
            return self.listen
        if self.mode == "router":
            return (DEFAULT_ROUTER_ENDPOINT,)
        if self.mode == "peer":
            return (LOOPBACK_EPHEMERAL,)
        return ()

    def resolved_connect(self) -> tuple[str, ...]:
        """The connect endpoints make_config will use."""
        if self.connect:
            return self.connect
        if self.listen or self.mode == "router":
            return ()
        return (DEFAULT_HUB_ENDPOINT,)


def hub_options(port: int = DEFAULT_HUB_PORT, **kwargs: Any) -> ZenohOptions:
    """Options of the hub process: a peer listening on ``tcp/127.0.0.1:<port>``."""
    return ZenohOptions(listen=(f"tcp/127.0.0.1:{int(port)}",), **kwargs)


def _insert(config: zenoh.Config, key: str, value: Any) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as exc:
        raise ZenohConfigError(f"zenoh refused {key}={value!r}: {exc}") from None


def make_config(opts: ZenohOptions) -> zenoh.Config:
    """Build the ``zenoh.Config`` for ``opts`` (see :class:`ZenohOptions`)."""
    config = zenoh.Config()
    _insert(config, "mode", opts.mode)
    _insert(config, "listen/endpoints", list(opts.resolved_listen()))
    _insert(config, "connect/endpoints", list(opts.resolved_connect()))
    _insert(config, "scouting/multicast/enabled", bool(opts.multicast_scouting))
    _insert(config, "scouting/gossip/enabled", True)
    if opts.lease_ms is not None:
        _insert(config, "transport/link/tx/lease", int(opts.lease_ms))
    if opts.username is not None:
        _insert(config, "transport/auth/usrpwd/user", opts.username)
        _insert(config, "transport/auth/usrpwd/password", opts.password)
        if opts.auth_dictionary_file is not None:
            _insert(config, "transport/auth/usrpwd/dictionary_file", opts.auth_dictionary_file)
        elif opts.mode != "client":
            log.warning("zenoh credentials without a dictionary file: this %s will refuse "
                        "incoming links from other authenticated processes", opts.mode)
    elif opts.auth_dictionary_file is not None:
        _insert(config, "transport/auth/usrpwd/dictionary_file", opts.auth_dictionary_file)
    if opts.access_control is not None:
        _insert(config, "access_control", dict(opts.access_control))
    return config


# --------------------------------------------------------------------------
# sessions
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------


class _RefuseInlinePassword(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[override]
        parser.error("passwords are not accepted on the command line (other users can see "
                     "them); put it in a file and pass --password-file PATH")


def add_argparse_flags(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``--mode --connect --listen --user --password-file`` and friends."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--mode", choices=MODES, default="peer",
                       help="zenoh mode (default: peer)")
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help=f"endpoint to connect to, repeatable (default: {DEFAULT_HUB_ENDPOINT} "
                            "unless --listen is given)")
    group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                       help=f"endpoint to listen on, repeatable (default: {LOOPBACK_EPHEMERAL})")
    group.add_argument("--user", default=None, help="zenoh user name (needs --password-file)")
    group.add_argument("--password-file", default=None, metavar="PATH",
                       help="file whose first line is the zenoh password")
    # Explicitly refused, so that argparse's prefix matching cannot turn
    # "--password SECRET" into "--password-file SECRET".
    group.add_argument("--password", action=_RefuseInlinePassword, nargs="?", help=argparse.SUPPRESS)
    group.add_argument("--auth-dictionary-file", default=None, metavar="PATH",
                       help="file of user:password lines accepted from other processes")
    group.add_argument("--multicast-scouting", action="store_true",
                       help="also discover peers by UDP multicast (off by default)")
    return parser


def read_password_file(path: str) -> str:
    """First line of ``path``, stripped; warns if others may read the file."""
    try:
        with open(path, encoding="utf-8") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            line = fh.readline().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ZenohConfigError(f"cannot read password file {path!r}: {exc}") from None
    if not line:
        raise ZenohConfigError(f"password file {path!r} is empty")
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("password file %s is accessible by group/others (chmod 600 it)", path)
    return line


def options_from_args(args: argparse.Namespace, *, role: str = "member",
                      lease_ms: int | None = None) -> ZenohOptions:
    """ZenohOptions from flags added by :func:`add_argparse_flags`.

    ``role="hub"`` makes a process given neither ``--listen`` nor ``--connect``
    listen on :data:`DEFAULT_HUB_ENDPOINT` (the coordinator / ``portal up``).
    """
    if role not in ("member", "hub"):
        raise ValueError(f"role must be 'member' or 'hub', got {role!r}")
    listen = tuple(args.listen or ())
    connect = tuple(args.connect or ())
    if role == "hub" and not listen and not connect and args.mode == "peer":
        listen = (DEFAULT_HUB_ENDPOINT,)
    user = getattr(args, "user", None)
    password_file = getattr(args, "password_file", None)
    if (user is None) != (password_file is None):
        raise ZenohConfigError("--user and --password-file must be given together")
    password = read_password_file(password_file) if password_file else None
    return ZenohOptions(
        mode=args.mode,
        connect=connect,
        listen=listen,
        username=user,
        password=password,
        multicast_scouting=bool(getattr(args, "multicast_scouting", False)),
        lease_ms=lease_ms,
        auth_dictionary_file=getattr(args, "auth_dictionary_file", None),
    )


# --------------------------------------------------------------------------
# router
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# liveliness
# --------------------------------------------------------------------------


def declare_token(session: zenoh.Session, key: str) -> zenoh.LivelinessToken:
    """Declare a liveliness token on ``key`` (undeclare it or close the session to drop it)."""
    return session.liveliness().declare_token(key)


def declare_worker_token(session: zenoh.Session, robot: str, worker_id: str) -> zenoh.LivelinessToken:
    """Declare ``portal/<robot>/worker/<worker_id>/alive``.

    The session should have been opened with ``lease_ms=WORKER_LEASE_MS`` so a
    hung worker disappears within about a second.
    """
    return declare_token(session, alive_key(robot, worker_id))


@dataclass(frozen=True)
class RosterChange:
    """One roster change: ``member`` appeared (``alive``) or disappeared."""

    member: str
    alive: bool
    monotonic: float


class LivelinessRoster:
    """The set of live members under a liveliness key expression.

    The Zenoh callback only updates a set and a bounded change log under a
    lock and notifies a condition; it never blocks, calls user code or
    touches sessions.  Use :meth:`alive`, :meth:`wait_for` and
    :meth:`drain_changes` from your own threads.  Tokens already alive when
    the roster starts are reported too (``history=True``), asynchronously.
    """

    def __init__(self, session: zenoh.Session, key_expr: str,
                 member_of: Callable[[str], str | None], max_changes: int = 10_000) -> None:
        self._key_expr = key_expr
        self._member_of = member_of
        self._cond = threading.Condition(threading.Lock())
        self._alive: set[str] = set()
        self._changes: list[RosterChange] = []
        self._max_changes = max_changes
        self._lost_changes = 0
        self._subscriber = session.liveliness().declare_subscriber(
            key_expr, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        member = self._member_of(str(sample.key_expr))
        if member is None:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._cond:
            if alive == (member in self._alive):
                return
            if alive:
                self._alive.add(member)
            else:
                self._alive.discard(member)
            if len(self._changes) < self._max_changes:
                self._changes.append(RosterChange(member, alive, time.monotonic()))
            else:
                self._lost_changes += 1
            self._cond.notify_all()

    @property
    def key_expr(self) -> str:
        return self._key_expr

    def alive(self) -> frozenset[str]:
        """Members alive now."""
        with self._cond:
            return frozenset(self._alive)

    def drain_changes(self) -> list[RosterChange]:
        """Changes since the last call, oldest first."""
        with self._cond:
            changes, self._changes = self._changes, []
            if self._lost_changes:
                log.warning("roster %s: %d changes were not kept (drain more often)",
                            self._key_expr, self._lost_changes)
                self._lost_changes = 0
            return changes

    def wait_for(self, predicate: Callable[[frozenset[str]], bool],
                 timeout: float | None = None) -> bool:
        """Wait until ``predicate(alive set)`` is true; False on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not predicate(frozenset(self._alive)):
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return False
                self._cond.wait(remaining)
            return True

    def wait_alive(self, member: str, timeout: float | None = None) -> bool:
        return self.wait_for(lambda s: member in s, timeout)

    def wait_gone(self, member: str, timeout: float | None = None) -> bool:
        return self.wait_for(lambda s: member not in s, timeout)

    def close(self) -> None:
        """Undeclare the liveliness subscriber (call from your thread, not a callback)."""
        try:
            self._subscriber.undeclare()
        except zenoh.ZError as exc:
            log.debug("roster undeclare: %s", exc)

    def __enter__(self) -> "LivelinessRoster":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _worker_of(key: str) -> str | None:
    info = parse_key(key)
    if info is None or info.kind != "alive":
        return None
    return info.worker_id


def worker_roster(session: zenoh.Session, robot: str) -> LivelinessRoster:
    """Roster of the workers of ``robot`` (``portal/<robot>/worker/*/alive``)."""
    return LivelinessRoster(session, alive_pattern(robot), _worker_of)
