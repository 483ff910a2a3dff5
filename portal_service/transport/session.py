"""Zenoh configuration, sessions, liveliness tokens and the worker roster: the one import for
the transport's session parts, each a module of its own: :mod:`.zenoh_options` (options and
config), :mod:`.flags` (command-line flags, password files), :mod:`.lifecycle` (opening and
closing sessions), :mod:`.router` and :mod:`.liveliness` (tokens, roster).

How processes find each other (checked with real processes by tests/test_transport_zenoh.py)
------------------------------------------------------------------------------------------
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

Liveliness: a worker's token disappears at the coordinator as soon as the
worker is SIGKILLed (the kernel closes its TCP links); a worker that hangs
without closing its sockets (SIGSTOP, frozen host) is dropped when its *own*
announced lease expires: ``transport/link/tx/lease`` in milliseconds (default
10000), which :data:`WORKER_LEASE_MS` shortens to 1000 ms
(tests/test_reliability.py).  Two sessions declaring the same token key
give one PUT and one DELETE after the *last* of them goes: worker ids must be
unique.

Shutdown: a subscriber with a Python callback runs it on a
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

import zenoh  # noqa: F401 (the session layer's Zenoh, for callers that need its types)

from .flags import add_argparse_flags, options_from_args, read_password_file
from .lifecycle import close_session, open_session
from .liveliness import LivelinessRoster, RosterChange, declare_token, declare_worker_token, worker_roster
from .router import run_router
from .zenoh_options import (DEFAULT_HUB_ENDPOINT, DEFAULT_HUB_PORT, DEFAULT_ROUTER_ENDPOINT, LOOPBACK_EPHEMERAL, MODES,
                            WORKER_LEASE_MS, ZenohOptions, hub_options, make_config)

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
