"""What each role of a deployment may do, as key expressions.

``portal/<robot>/...``, the shared ``portal/workers/...`` and ``portal/tasks/...``:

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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from ..errors import ZenohConfigError
from ..keys import (action_key, alive_key, alive_pattern, all_keys, definitions_pattern, event_key, job_key,
                    jobs_pattern, observation_key, result_key, results_pattern, state_key, stats_key,
                    validate_robot, validate_worker, workers_keys)
from ..task_keys import ALL_ROBOT_STATES, CANCEL, LIST, SUBMIT, feedback_key
from ..task_keys import result_key as task_result_key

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


def check_role(role: object) -> str:
    """``role`` if it is one of :data:`ROLES` or ``worker:<worker id>``; else ZenohConfigError."""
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
    role = check_role(role)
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
