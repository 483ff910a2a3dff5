"""Zenoh access control for a POrTAL deployment: who may publish and subscribe what.

The deployment (``deploy/README.md``)
-------------------------------------
One Zenoh **router** holds the user/password dictionary and the ACL built by
:func:`acl_config`; every part (coordinator, robot, workers, recorder) is a
Zenoh **client** of that router, authenticated by ``transport/auth/usrpwd``.
Clients only ever link to the router, so every message crosses it and the
router's ACL decides, per link, from the *authenticated user name* of the
client at the other end (never its zenoh id, which anyone can choose).

Why a router and not ACL in every peer (verified with zenoh 1.10.2)
-------------------------------------------------------------------
``usrpwd`` authenticates one way: the side that *accepts* a link checks the
user and password of the side that *opens* it; the opener learns nothing
verified about the acceptor.  Zenoh's ACL matches subjects against those
authenticated ids, so a peer's ACL recognises only the peers that connected
*to* it.  In the gossip mesh of :mod:`portal_service.transport.session`
links open in whatever direction discovery happens to take, and on a link a
peer opened itself its ACL sees an anonymous remote and applies
``default_permission`` (``deny``: nothing passes; ``allow``: anything does).
With a router that accepts every link, every remote is authenticated.

What each role may do (``portal/<robot>/...``, the shared ``portal/workers/...`` and ``portal/tasks/...``)
--------------------------------------------------------------------------------------------------------
=============== ======================================== ============================================
role            publishes (``put``)                      subscribes to
=============== ======================================== ============================================
coordinator     ``robot/action``, ``workers/*/job``,     ``robot/observation``, ``robot/state``,
                ``coordinator/stats``, ``coordinator/    ``workers/*/result``; watches the liveliness
                event``; answers queries on              tokens ``workers/*/alive``
                ``tasks/*/definition``
robot           ``robot/observation``, ``robot/state``   ``robot/action``
worker          ``workers/*/result``; token              ``workers/*/job``; queries
                ``workers/*/alive``                      ``tasks/*/definition``
worker:<id>     ``workers/<id>/result``; token           ``workers/<id>/job``; queries
                ``workers/<id>/alive``                   ``tasks/*/definition``
recorder        nothing                                  ``<robot>/**`` and ``workers/**``
client          nothing; queries ``tasks/submit``,       ``task/feedback``, ``task/result``
                ``tasks/cancel``, ``tasks/list``
=============== ======================================== ============================================

``portal serve`` logs in as the coordinator: the coordinator also publishes
``task/feedback`` and ``task/result``, answers queries on ``tasks/submit``,
``tasks/cancel`` and ``tasks/list``, and may declare its one subscriber to
every robot's state (``portal/*/robot/state``), of which the router passes it
only this robot's.  The robot submits no task: a program on the robot that
does logs in as a client.

Every role is also told which subscriptions exist in the robot's namespace
(without that a Zenoh client does not even send its puts).  Everything else
is refused (``default_permission: deny``): deletes, queries, replies and
queryables other than the task definitions' and serve's, any key outside the grants, any key of another robot,
and every message of an authenticated user who has no role.  A subscription
must be *included* in a granted key expression: the coordinator may declare
``workers/*/result`` or ``workers/w1/result``, but not ``workers/**``.

How a refusal looks: the router drops the message (and logs it at TRACE
level, see :func:`main`).  The sender's ``put`` still returns normally (Zenoh
has no negative acknowledgement); a refused subscription or liveliness token
is declared locally but never reaches anyone.  A session's own subscribers
still get its own puts: that delivery is local and never crosses the router.
A client with a wrong or missing password cannot open its session at all
(``SessionError``); a *peer* without one opens, but never gets a link.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import secrets
import shlex
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import zenoh

from .errors import SessionError, ZenohConfigError
from .keys import (NAME_PATTERN, action_key, alive_key, alive_pattern, all_keys, definitions_pattern, event_key,
                   job_key, jobs_pattern, observation_key, result_key, results_pattern, state_key,
                   stats_key, validate_robot, validate_worker, workers_keys)
from .task_keys import ALL_ROBOT_STATES, CANCEL, LIST, SUBMIT, feedback_key
from .task_keys import result_key as task_result_key
from .session import DEFAULT_ROUTER_ENDPOINT, ZenohOptions, close_session, open_session

__all__ = [
    "ROLES",
    "DEFAULT_USERS",
    "Grants",
    "grants",
    "acl_config",
    "router_config",
    "router_options",
    "client_options",
    "dictionary_users",
    "write_credentials",
    "main",
]

log = logging.getLogger(__name__)

ROLES = ("coordinator", "robot", "worker", "recorder", "client")
"""The plain roles; ``"worker:<id>"`` is a worker bound to one worker id."""

DEFAULT_USERS: Mapping[str, str] = {role: role for role in ROLES}
"""User name -> role of the default deployment: one user per role, named after it."""


@dataclass(frozen=True)
class Grants:
    """What one role may do, as key expressions.

    ``publish``: keys it may ``put`` on; ``subscribe``: key expressions it may
    subscribe to (and receive samples on); ``tokens``: liveliness tokens it may
    declare; ``watch``: liveliness key expressions it may subscribe to or query
    (and whose tokens it is told about); ``query``: key expressions it may query
    (and get replies on); ``answer``: key expressions it may declare a queryable on
    (and reply to queries of); ``subscribe_wide``: key expressions it may
    declare a subscriber on though it receives only what ``subscribe`` grants
    (serve's one subscription to every robot's state: the router passes it
    this robot's).
    """

    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    tokens: tuple[str, ...] = ()
    watch: tuple[str, ...] = ()
    query: tuple[str, ...] = ()
    answer: tuple[str, ...] = ()
    subscribe_wide: tuple[str, ...] = ()


def _check_role(role: object) -> str:
    if role in ROLES:
        return role  # type: ignore[return-value]
    if isinstance(role, str) and role.startswith("worker:"):
        try:
            validate_worker(role[len("worker:"):])
        except ValueError:
            pass
        else:
            return role
    raise ZenohConfigError(f"invalid role {role!r}: expected one of {', '.join(ROLES)} "
                           "or worker:<worker id>")


def grants(robot: str, role: str) -> Grants:
    """The :class:`Grants` of ``role`` in ``portal/<robot>/...`` and the shared worker keys."""
    robot = validate_robot(robot)
    role = _check_role(role)
    if role == "coordinator":  # portal coordinator, or portal serve (which answers the task queries)
        return Grants(
            publish=(action_key(robot), jobs_pattern(), stats_key(robot), event_key(robot),
                     feedback_key(robot), task_result_key(robot)),
            subscribe=(observation_key(robot), state_key(robot), results_pattern()),
            watch=(alive_pattern(),),
            answer=(definitions_pattern(), SUBMIT, CANCEL, LIST),
            subscribe_wide=(ALL_ROBOT_STATES,),
        )
    if role == "client":  # submits, cancels and lists tasks; follows its robot's
        return Grants(subscribe=(feedback_key(robot), task_result_key(robot)), query=(SUBMIT, CANCEL, LIST))
    if role == "robot":
        return Grants(publish=(observation_key(robot), state_key(robot)), subscribe=(action_key(robot),))
    if role == "worker":
        return Grants(publish=(results_pattern(),), subscribe=(jobs_pattern(),),
                      tokens=(alive_pattern(),), query=(definitions_pattern(),))
    if role == "recorder":
        return Grants(subscribe=(all_keys(robot), workers_keys()))
    worker_id = role[len("worker:"):]
    return Grants(publish=(result_key(worker_id),), subscribe=(job_key(worker_id),),
                  tokens=(alive_key(worker_id),), query=(definitions_pattern(),))


def _check_users(users: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(users, Mapping) or not users:
        raise ZenohConfigError("users must be a non-empty mapping of user name -> role")
    checked = {}
    for user, role in users.items():
        if not isinstance(user, str) or NAME_PATTERN.fullmatch(user) is None:
            raise ZenohConfigError(f"invalid user name {user!r}: expected 1..64 characters of [A-Za-z0-9_-]")
        checked[user] = _check_role(role)
    return checked


def _rule(rule_id: str, flow: str, messages: Sequence[str], key_exprs: Sequence[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": list(messages),
            "key_exprs": list(key_exprs)}


def _role_rules(robot: str, role: str) -> list[dict[str, Any]]:
    g = grants(robot, role)
    # Every role is told which subscriptions exist in the robot's namespace
    # (the recorder's portal/<robot>/** included).  Without it a client never
    # sends a put at all -- it drops puts no known subscriber matches -- and
    # MessagePublisher.wait_for_subscribers never returns True.  Given to the
    # roles that may not publish too, so that their forbidden puts do reach
    # the router and are refused there, not merely unsent (tests/test_acl.py).
    # serve's subscriber to every robot's state too: a robot whose only listener it is would
    # otherwise never send its state, and serve would wait for it in vain.
    rules = [_rule(f"{role} sees subscribers", "egress", ["declare_subscriber"],
                   [all_keys(robot), workers_keys(), ALL_ROBOT_STATES])]
    if g.publish:
        rules.append(_rule(f"{role} publishes", "ingress", ["put"], g.publish))
    if g.subscribe:
        rules.append(_rule(f"{role} subscribes", "ingress", ["declare_subscriber"], g.subscribe + g.subscribe_wide))
        rules.append(_rule(f"{role} receives", "egress", ["put"], g.subscribe))
    if g.tokens:
        rules.append(_rule(f"{role} declares tokens", "ingress", ["liveliness_token"], g.tokens))
    if g.watch:
        rules.append(_rule(f"{role} watches tokens", "ingress",
                           ["declare_liveliness_subscriber", "liveliness_query"], g.watch))
        rules.append(_rule(f"{role} sees tokens", "egress", ["liveliness_token"], g.watch))
    if g.query:
        rules.append(_rule(f"{role} queries", "ingress", ["query"], g.query))
        rules.append(_rule(f"{role} gets replies", "egress", ["reply"], g.query))
    if g.answer:
        rules.append(_rule(f"{role} declares queryables", "ingress", ["declare_queryable"], g.answer))
        rules.append(_rule(f"{role} is queried", "egress", ["query"], g.answer))
        rules.append(_rule(f"{role} replies", "ingress", ["reply"], g.answer))
    return rules


def _role_order(role: str) -> tuple[int, str]:
    return (ROLES.index(role), "") if role in ROLES else (len(ROLES), role)


def acl_config(robot: str, users: Mapping[str, str] = DEFAULT_USERS) -> dict[str, Any]:
    """The ``access_control`` section of the router's Zenoh config.

    ``users`` maps each user name (as in the router's usrpwd dictionary) to
    its role: one of :data:`ROLES` or ``"worker:<id>"``.  Deterministic: the
    same arguments give the same dict, roles in :data:`ROLES` order and user
    names sorted.  Every subject names its users explicitly (a subject with no
    user names would match *every* link).
    """
    robot = validate_robot(robot)
    users = _check_users(users)
    by_role: dict[str, list[str]] = {}
    for user, role in users.items():
        by_role.setdefault(role, []).append(user)
    rules, subjects, policies = [], [], []
    for role in sorted(by_role, key=_role_order):
        role_rules = _role_rules(robot, role)
        rules.extend(role_rules)
        subjects.append({"id": f"{role} users", "usernames": sorted(by_role[role])})
        policies.append({"id": f"{role} policy", "rules": [r["id"] for r in role_rules],
                         "subjects": [f"{role} users"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def router_config(robot: str, dictionary_file: str, users: Mapping[str, str] = DEFAULT_USERS,
                  listen: Sequence[str] = (DEFAULT_ROUTER_ENDPOINT,)) -> dict[str, Any]:
    """A complete router config (for ``zenohd -c FILE``); same ACL as :func:`router_options`."""
    return {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "connect": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": str(dictionary_file)}}},
        "access_control": acl_config(robot, users),
    }


def router_options(robot: str, dictionary_file: str | os.PathLike[str],
                   users: Mapping[str, str] = DEFAULT_USERS,
                   listen: Sequence[str] = (DEFAULT_ROUTER_ENDPOINT,)) -> ZenohOptions:
    """Options of the access-controlled router (for :func:`.session.run_router`).

    Logs a warning for each user with a role but no dictionary entry (it
    cannot connect) and each dictionary user without a role (it connects but
    may do nothing).  Raises :class:`ZenohConfigError` if the dictionary file
    cannot be read.
    """
    users = _check_users(users)
    known = dictionary_users(dictionary_file)
    for user in sorted(set(users) - known):
        log.warning("user %s has a role but no password in %s: it cannot connect", user, dictionary_file)
    for user in sorted(known - set(users)):
        log.warning("user %s of %s has no role: it may connect but do nothing", user, dictionary_file)
    return ZenohOptions(mode="router", listen=tuple(listen), auth_dictionary_file=str(dictionary_file),
                        access_control=acl_config(robot, users))


def client_options(router: str, username: str, password: str, **kwargs: Any) -> ZenohOptions:
    """Options of one part of the deployment: a client of ``router`` with its credentials."""
    return ZenohOptions(mode="client", connect=(router,), username=username, password=password, **kwargs)


def dictionary_users(path: str | os.PathLike[str]) -> set[str]:
    """The user names of a usrpwd dictionary file (``user:password`` lines)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ZenohConfigError(f"cannot read zenoh user dictionary {os.fspath(path)!r}: {exc}") from None
    return {line.split(":", 1)[0].strip() for line in text.splitlines() if ":" in line}


def write_credentials(folder: str | os.PathLike[str],
                      users: Iterable[str] = DEFAULT_USERS) -> dict[str, Path]:
    """Make a random password for each user name; write the router's dictionary and one file per user.

    Writes ``<folder>/dictionary`` (``user:password`` lines, for the router
    only) and ``<folder>/<user>.password`` (for ``--password-file``), all mode
    0600, refusing to overwrite.  Returns ``{"dictionary": path, user: path...}``.
    """
    users = sorted(set(users))
    if not users:
        raise ZenohConfigError("no user names given")
    for user in users:
        if not isinstance(user, str) or NAME_PATTERN.fullmatch(user) is None or user == "dictionary":
            raise ZenohConfigError(f"invalid user name {user!r}: expected 1..64 characters of [A-Za-z0-9_-]")
    folder = Path(folder)
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    passwords = {user: secrets.token_urlsafe(24) for user in users}
    files = {"dictionary": folder / "dictionary", **{u: folder / f"{u}.password" for u in passwords}}
    existing = [str(path) for path in files.values() if path.exists()]
    if existing:
        raise ZenohConfigError(f"refusing to overwrite {', '.join(existing)}")
    contents = {"dictionary": "".join(f"{u}:{p}\n" for u, p in passwords.items()),
                **{u: p + "\n" for u, p in passwords.items()}}
    for name, path in files.items():
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except OSError as exc:
            raise ZenohConfigError(f"cannot create {path}: {exc}") from None
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(contents[name])
    return files


# --------------------------------------------------------------------------
# command line: python -m portal_service.transport.acl {config,credentials,router}
# --------------------------------------------------------------------------


def _user_role(text: str) -> tuple[str, str]:
    user, sep, role = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=ROLE, got {text!r}")
    return user, role


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m portal_service.transport.acl",
                                     description="Zenoh access control for a POrTAL deployment")
    sub = parser.add_subparsers(dest="command", required=True)

    def users_flag(p: argparse.ArgumentParser) -> None:
        p.add_argument("--user", dest="users", action="append", type=_user_role, default=[],
                       metavar="NAME=ROLE", help=f"a user and its role ({', '.join(ROLES)}, worker:<id>); "
                       "repeatable (default: one user per role, named after it)")

    p = sub.add_parser("config", help="print the router's zenoh config (JSON5) with the ACL")
    p.add_argument("--robot", required=True)
    p.add_argument("--dictionary", required=True, metavar="PATH", help="usrpwd dictionary on the router host")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    users_flag(p)

    p = sub.add_parser("credentials", help="write random passwords: a dictionary and one file per user")
    p.add_argument("--out", required=True, metavar="DIR")
    users_flag(p)

    p = sub.add_parser("router", help="run the access-controlled router until SIGINT/SIGTERM")
    p.add_argument("--robot", required=True)
    p.add_argument("--dictionary", required=True, metavar="PATH")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    users_flag(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; exit code 0 on success, 1 if the router fails, 2 on bad input."""
    parser = _parser()
    args = parser.parse_args(argv)
    users = dict(args.users) if args.users else dict(DEFAULT_USERS)
    listen = tuple(args.listen) if getattr(args, "listen", None) else (DEFAULT_ROUTER_ENDPOINT,)
    try:
        if args.command == "config":
            config = router_config(args.robot, args.dictionary, users, listen)
            command = shlex.join(["python", "-m", "portal_service.transport.acl",
                                  *(sys.argv[1:] if argv is None else argv)])
            print(f"// Zenoh router config with the POrTAL access control for robot {args.robot!r}.")
            print(f"// Generated by: {command}")
            print("// Regenerate it rather than editing it; see deploy/README.md.")
            print(json.dumps(config, indent=2))
            return 0
        if args.command == "credentials":
            for name, path in write_credentials(args.out, users).items():
                print(f"{name}: {path}")
            return 0
        opts = router_options(args.robot, args.dictionary, users, listen)
    except (ZenohConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _serve(opts)


def _serve(opts: ZenohOptions) -> int:
    # Refusals are logged by the router at TRACE level only, and only if asked:
    # RUST_LOG=zenoh::net::routing::interceptor::access_control=trace.  (Never
    # run with RUST_LOG=debug in production: zenoh logs its config, passwords too.)
    zenoh.try_init_log_from_env()
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = open_session(opts)
    except (SessionError, ZenohConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    try:
        print(f"READY {' '.join(opts.resolved_listen())}", flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        close_session(session)
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    sys.exit(main())
