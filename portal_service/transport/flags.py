"""The command line's Zenoh flags (``--mode``, ``--connect``, ``--listen``, user and password
files) and the options they make.
"""

from __future__ import annotations

import logging
import argparse
import os
import stat

from .errors import ZenohConfigError
from .zenoh_options import DEFAULT_HUB_ENDPOINT, LOOPBACK_EPHEMERAL, MODES, ZenohOptions

log = logging.getLogger(__name__)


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
