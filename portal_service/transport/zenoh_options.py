"""Zenoh options as a typed record (:class:`ZenohOptions`) and the Zenoh config made from them;
how processes find each other is in :mod:`.session`'s overview.
"""

from __future__ import annotations

import logging
import json
import re
from dataclasses import dataclass, field
from typing import Any, Mapping

import zenoh

from .errors import ZenohConfigError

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
