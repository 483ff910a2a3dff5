"""POrTAL wire format: msgpack maps, one frozen dataclass per message type.

Every message is a msgpack map with two envelope fields, ``"v"`` (the schema
version, an int, currently ``SCHEMA_VERSION == 2``) and ``"type"`` (the
message type name below), plus exactly the fields of its type: no field may be
missing and no unknown field is accepted.  A change to any field is a new
schema version.  The robot-facing part of the protocol (keys, seq rules) is
documented in ``PROTOCOL.md`` next to this file. Each field is declared once, in its type's
class body (:func:`wire_message`); the types' ``SPECS``, the JSON Schema, the field table below
and PROTOCOL.md's tables (:func:`markdown_field_table`; a test checks them) come from that.

Keys (``<robot>`` and ``<worker_id>``: 1..64 chars of ``[A-Za-z0-9_-]``; ``<task>``: 16 hex
digits, a task's content hash):

=================================================  =================  ==========================
key                                                message type       direction
=================================================  =================  ==========================
``portal/<robot>/robot/action``                    ``Action``         coordinator -> robot
``portal/<robot>/robot/observation``               ``Observation``    robot -> coordinator
``portal/<robot>/robot/state``                     ``RobotState``     robot -> anyone
``portal/<robot>/coordinator/stats``               ``Stats``          coordinator -> anyone
``portal/<robot>/coordinator/event``               ``Event``          coordinator -> anyone
``portal/workers/<worker_id>/job``                 ``PlanJob``        coordinator -> one worker
``portal/workers/<worker_id>/result``              ``PlanResult``     worker -> coordinator
``portal/workers/<worker_id>/alive``               (liveliness)       worker token
``portal/tasks/<task>/definition``                 ``ProblemSource``  query reply, owner -> worker
``portal/<robot>/**``                              (all)              recorder subscription
=================================================  =================  ==========================

Fields (``id`` = str of 1..128 chars; ``atom`` = str of 1..512 chars;
``stamp`` = float seconds of the sender's wall clock, finite, >= 0; every
int is within signed 64 bits; every float is finite and an int is accepted
where a float is expected, because some msgpack encoders write 1.0 as 1;
bool is never accepted as an int nor an int as a bool):

FIELD_TABLE

Map string values are at most 4096 chars; Event list values at most 256
strings of at most 4096 chars.  Payload size limits: 1 MiB for ``PlanJob``,
``PlanResult`` and ``ProblemSource`` (each of its texts at most 256 KiB), 64 KiB for every
other type.  :meth:`Message.encode`
refuses to produce a payload over its limit, and :func:`decode` refuses to
read one.

:func:`decode` raises :class:`MessageError` (a ``ValueError``) and nothing
else for any input that is not a valid message: wrong size, not msgpack,
trailing bytes, not a map, non-str or duplicate map keys, unknown version or
type, missing/unknown fields, wrong value types, out-of-bound lengths or
numbers, non-finite floats, extension types.  No pickle, no eval.
"""

from __future__ import annotations

from .decoding import decode, decode_any, decode_or_drop
from .errors import MessageError
from .fields import (DEFAULT_MAX_PAYLOAD, INT64_MAX, INT64_MIN, LARGE_MAX_PAYLOAD, MAX_ATOM_LEN, MAX_DETAIL_LIST,
                     MAX_FACTS, MAX_HOLDING, MAX_ID_LEN, MAX_INIT_LITERALS, MAX_MAP_ENTRIES, MAX_MAP_KEY_LEN,
                     MAX_PLAN_STEPS, MAX_SOURCE_TEXT,
                     MAX_STATE_ATOMS, MAX_TEXT_LEN, PLAN_STATUSES, SCHEMA_VERSION)
from .json_twins import json_schema, to_json_dict
from .message_types import (MESSAGE_TYPES, Action, Event, Message, Observation, PlanJob, PlanResult, ProblemSource,
                            RobotState, Stats, field_table, iter_message_types, markdown_field_table, wire_message)
from .receiving import DropCounter, SeqTracker, SeqVerdict

# The one import for the message layer: its parts are fields (field rules), message_types (the
# types), decoding, json_twins (JSON and JSON Schema) and receiving (drop counters, seq tracking).
if __doc__:  # None under python -OO
    __doc__ = __doc__.replace("FIELD_TABLE", field_table())

__all__ = [
    "SCHEMA_VERSION",
    "DEFAULT_MAX_PAYLOAD",
    "LARGE_MAX_PAYLOAD",
    "INT64_MIN",
    "INT64_MAX",
    "MAX_ID_LEN",
    "MAX_ATOM_LEN",
    "MAX_TEXT_LEN",
    "MAX_MAP_ENTRIES",
    "MAX_MAP_KEY_LEN",
    "MAX_DETAIL_LIST",
    "MAX_FACTS",
    "MAX_HOLDING",
    "MAX_STATE_ATOMS",
    "MAX_PLAN_STEPS",
    "MAX_SOURCE_TEXT",
    "MAX_INIT_LITERALS",
    "MessageError",
    "Message",
    "Action",
    "Observation",
    "RobotState",
    "PlanJob",
    "PlanResult",
    "ProblemSource",
    "Stats",
    "Event",
    "PLAN_STATUSES",
    "MESSAGE_TYPES",
    "decode",
    "decode_any",
    "decode_or_drop",
    "to_json_dict",
    "json_schema",
    "field_table",
    "markdown_field_table",
    "wire_message",
    "iter_message_types",
    "DropCounter",
    "SeqTracker",
    "SeqVerdict",
]
