"""Zenoh access control for a POrTAL deployment: who may publish and subscribe what.

The deployment (``deploy/README.md``)
-------------------------------------
One Zenoh **router** holds the user/password dictionary and the ACL built by
:func:`acl_config`; every part (coordinator, robot, workers, recorder) is a
Zenoh **client** of that router, authenticated by ``transport/auth/usrpwd``.
Clients only ever link to the router, so every message crosses it and the
router's ACL decides, per link, from the *authenticated user name* of the
client at the other end (never its zenoh id, which anyone can choose).

Why a router and not ACL in every peer
--------------------------------------
``usrpwd`` authenticates one way: the side that *accepts* a link checks the
user and password of the side that *opens* it; the opener learns nothing
verified about the acceptor.  Zenoh's ACL matches subjects against those
authenticated ids, so a peer's ACL recognises only the peers that connected
*to* it.  In the gossip mesh of :mod:`portal_service.transport.session`
links open in whatever direction discovery happens to take, and on a link a
peer opened itself its ACL sees an anonymous remote and applies
``default_permission`` (``deny``: nothing passes; ``allow``: anything does).
With a router that accepts every link, every remote is authenticated
(``tests/test_acl.py::test_peer_acl_only_knows_the_peers_that_connected_to_it``).

How a refusal looks: the router drops the message (and logs it at TRACE
level, see :func:`.router.run_acl_router`).  The sender's ``put`` still returns normally (Zenoh
has no negative acknowledgement); a refused subscription or liveliness token
is declared locally but never reaches anyone.  A session's own subscribers
still get its own puts: that delivery is local and never crosses the router.
A client with a wrong or missing password cannot open its session at all
(``SessionError``); a *peer* without one opens, but never gets a link.

The parts, one job each: what each role may do (:mod:`.grants`), the router's
config made from it (:mod:`.config`), the password files (:mod:`.credentials`) and running the
router (:mod:`.router`). The command line is ``portal acl config|credentials|router``
(``cli/acl.py``).
"""

from .config import acl_config, client_options, router_config, router_options
from .credentials import dictionary_users, write_credentials
from .grants import DEFAULT_USERS, ROLES, Grants, grants
from .router import run_acl_router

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
    "run_acl_router",
]
