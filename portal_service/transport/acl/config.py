"""The router's Zenoh config, made from the grants: the ``access_control`` section
(:func:`acl_config`), a whole router config for ``zenohd -c`` (:func:`router_config`), the
options of the router run from Python (:func:`router_options`) and of each part, its client
(:func:`client_options`)."""

from __future__ import annotations

import logging
import os
from typing import Any, Mapping, Sequence

from ..errors import ZenohConfigError
from ..keys import NAME_PATTERN, all_keys, validate_robot, workers_keys
from ..session import DEFAULT_ROUTER_ENDPOINT, ZenohOptions
from ..task_keys import ALL_ROBOT_STATES
from .credentials import dictionary_users
from .grants import DEFAULT_USERS, ROLES, check_role, grants

log = logging.getLogger(__name__)


def check_users(users: Mapping[str, str]) -> dict[str, str]:
    """``users`` (user name -> role), each name and role checked; else ZenohConfigError."""
    if not isinstance(users, Mapping) or not users:
        raise ZenohConfigError("users must be a non-empty mapping of user name -> role")
    checked = {}
    for user, role in users.items():
        if not isinstance(user, str) or NAME_PATTERN.fullmatch(user) is None:
            raise ZenohConfigError(f"invalid user name {user!r}: expected 1..64 characters of [A-Za-z0-9_-]")
        checked[user] = check_role(role)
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
    users = check_users(users)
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
    """Options of the access-controlled router (for :func:`.router.run_acl_router`).

    Logs a warning for each user with a role but no dictionary entry (it
    cannot connect) and each dictionary user without a role (it connects but
    may do nothing).  Raises :class:`ZenohConfigError` if the dictionary file
    cannot be read.
    """
    users = check_users(users)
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
