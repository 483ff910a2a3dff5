"""POrTAL transport layer: Zenoh keys, wire messages, sessions, MCAP recording.

A thin layer: it knows nothing of the planners or the model.  See
``PROTOCOL.md`` in this folder for the robot interface.

Modules:

* :mod:`.keys` -- key expressions ``portal/<robot>/...`` and name validation.
* :mod:`.messages` -- the wire format, documented, and the one import for its parts:
  :mod:`.fields` (field rules), :mod:`.message_types` (the seven types), :mod:`.decoding`,
  :mod:`.json_twins` (JSON and JSON Schema), :mod:`.receiving` (drop counts, seq tracking).
* :mod:`.session` -- Zenoh options/config, sessions, router, liveliness roster.
* :mod:`.pubsub` -- typed publisher/subscriber helpers.
* :mod:`.recorder` / :mod:`.mcap_reader` -- MCAP recording and reading POrTAL's recordings back;
  :mod:`.mcap_salvage` -- reading any MCAP file past damage (a killed writer, a bad chunk).
* :mod:`.definition_query` -- a worker's query for the definition of a task it has not seen.
* :mod:`.acl` -- access control of a deployment: grants, the router's config, credentials.
"""

from .errors import MessageError, RecordingError, SessionError, TransportError, ZenohConfigError
from .messages import (
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    Action,
    DropCounter,
    Event,
    Message,
    Observation,
    PlanJob,
    PlanResult,
    RobotState,
    SeqTracker,
    SeqVerdict,
    Stats,
    decode,
    decode_any,
    json_schema,
    to_json_dict,
)

__all__ = [
    "TransportError",
    "MessageError",
    "ZenohConfigError",
    "SessionError",
    "RecordingError",
    "SCHEMA_VERSION",
    "MESSAGE_TYPES",
    "Message",
    "Action",
    "Observation",
    "RobotState",
    "PlanJob",
    "PlanResult",
    "Stats",
    "Event",
    "decode",
    "decode_any",
    "to_json_dict",
    "json_schema",
    "DropCounter",
    "SeqTracker",
    "SeqVerdict",
]
