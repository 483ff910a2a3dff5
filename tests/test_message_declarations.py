"""The wire messages are declared once: what a declaration gives (the wire bytes, the field rules, the
JSON Schema) is pinned to what the types gave before, and PROTOCOL.md's field tables are the ones the
declarations generate."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path
from typing import ClassVar

import msgpack
import pytest

from portal_service.transport import fields as f
from portal_service.transport import messages as m
from portal_service.transport import task_messages as tm
from portal_service.transport.errors import MessageError

TASK = "0123456789abcdef"
ALL_TYPES = [*m.MESSAGE_TYPES.values(), *tm.TASK_MESSAGE_TYPES.values()]
PROTOCOL = Path(m.__file__).with_name("PROTOCOL.md")

# One message of every type, with a value in every field (maps and lists non-empty where they can be).
SAMPLES = [
    m.Action(seq=3, episode="ep-1", action="move c1 c2", stamp=1700000000.25),
    m.Observation(seq=3, episode="ep-1", action="move c1 c2", failed=False, facts=["at cup t1", "clear t2"],
                  reached_goal=True, stamp=1.5),
    m.RobotState(seq=0, episode="ep-1", position="c2", x=1.0, y=-2.5, holding=["cup"], stamp=2.0),
    m.PlanJob(job_id="j-7", episode="ep-1", state=["at robot c1"], config="optimal", time_limit=2.5, task=TASK,
              robot="r1", stamp=3.0),
    m.PlanResult(job_id="j-7", worker="w_1", status="plan", plan=["move c1 c2"], cost=2, search_time=0.03,
                 cached=False, task=TASK, robot="r1", stamp=4.0),
    m.Stats(seq=3, episode="ep-1", payload={"nodes": 120, "time": 0.5, "policy": "ucb", "solved": True}),
    m.Event(episode="ep-1", kind="worker_joined", detail={"worker": "w_1", "ids": ["a", "b"]}, stamp=5.0),
    m.ProblemSource(kind="builtin", name="office", locations=4, variance="low", seed=1, domain="", problem="",
                    uncertainty="", init=["robot-at h1", "not robot-at h0"]),
    tm.TaskSubmit(robot="r1", problem=m.ProblemSource(kind="builtin", name="office", locations=2, variance="low",
                                                      seed=7, domain="", problem="", uncertainty="",
                                                      init=["robot-at h1"]), algo="portal", settings="{}",
                  iterations=10, seconds=0.0, seed=3, max_steps=50, preempt=False, request="q-1", stamp=6.0),
    tm.TaskReply(accepted=True, task="t-1", reason="", stamp=7.0),
    tm.TaskFeedback(task="t-1", seq=1, action="move c1 c2", failed=False, facts=["at cup t1"], stats={"nodes": 5},
                    belief={"cup": ["0.5000 (at cup t1)"]}, stamp=8.0),
    tm.TaskResult(task="t-1", outcome="goal", reason="", steps=4, cost=4.0, seconds=1.25, stamp=9.0),
    tm.TaskCancel(robot="r1", task="t-1", stamp=10.0),
    tm.TaskList(tasks={"t-1": ["r1", "done", "4", "goal"]}, refused={"malformed": 1}, stamp=11.0),
]

# The bytes each sample encoded to when every field was still written twice (SPECS and the dataclass),
# the robot's and workers' since at their version 3 (ProblemSource's noise);
# the task interface's since at its version 4 (TaskSubmit.problem a ProblemSource).
PINNED_WIRE = {
    "Action": (
        "86a17603a474797065a6416374696f6ea373657103a7657069736f6465a465702d31a6616374696f6eaa6d6f76652063"
        "31206332a57374616d70cb41d954fc40100000"
    ),
    "Observation": (
        "89a17603a474797065ab4f62736572766174696f6ea373657103a7657069736f6465a465702d31a6616374696f6eaa6d"
        "6f7665206331206332a66661696c6564c2a5666163747392a9617420637570207431a8636c656172207432ac72656163"
        "6865645f676f616cc3a57374616d70cb3ff8000000000000"
    ),
    "RobotState": (
        "89a17603a474797065aa526f626f745374617465a373657100a7657069736f6465a465702d31a8706f736974696f6ea2"
        "6332a178cb3ff0000000000000a179cbc004000000000000a7686f6c64696e6791a3637570a57374616d70cb40000000"
        "00000000"
    ),
    "PlanJob": (
        "8aa17603a474797065a7506c616e4a6f62a66a6f625f6964a36a2d37a7657069736f6465a465702d31a5737461746591"
        "ab617420726f626f74206331a6636f6e666967a76f7074696d616caa74696d655f6c696d6974cb4004000000000000a4"
        "7461736bb030313233343536373839616263646566a5726f626f74a27231a57374616d70cb4008000000000000"
    ),
    "PlanResult": (
        "8ca17603a474797065aa506c616e526573756c74a66a6f625f6964a36a2d37a6776f726b6572a3775f31a67374617475"
        "73a4706c616ea4706c616e91aa6d6f7665206331206332a4636f737402ab7365617263685f74696d65cb3f9eb851eb85"
        "1eb8a6636163686564c2a47461736bb030313233343536373839616263646566a5726f626f74a27231a57374616d70cb"
        "4010000000000000"
    ),
    "Stats": (
        "85a17603a474797065a55374617473a373657103a7657069736f6465a465702d31a77061796c6f616484a56e6f646573"
        "78a474696d65cb3fe0000000000000a6706f6c696379a3756362a6736f6c766564c3"
    ),
    "Event": (
        "86a17603a474797065a54576656e74a7657069736f6465a465702d31a46b696e64ad776f726b65725f6a6f696e6564a6"
        "64657461696c82a6776f726b6572a3775f31a369647392a161a162a57374616d70cb4014000000000000"
    ),
    "ProblemSource": (
        "8ea17603a474797065ad50726f626c656d536f75726365a46b696e64a76275696c74696ea46e616d65a66f6666696365"
        "a96c6f636174696f6e7304a876617269616e6365a36c6f77a47365656401a6646f6d61696ea0a770726f626c656da0ab"
        "756e6365727461696e7479a0a4696e697492ab726f626f742d6174206831af6e6f7420726f626f742d6174206830a46d"
        "697373cb0000000000000000ab66616c73655f616c61726dcb0000000000000000a46661696ccb0000000000000000"
    ),
    "TaskSubmit": (  # version 4: the problem is a ProblemSource's fields
        "8da17604a474797065aa5461736b5375626d6974a5726f626f74a27231a770726f626c656d8ca46b696e64a76275696c"
        "74696ea46e616d65a66f6666696365a96c6f636174696f6e7302a876617269616e6365a36c6f77a47365656407a6646f"
        "6d61696ea0a770726f626c656da0ab756e6365727461696e7479a0a4696e697491ab726f626f742d6174206831a46d69"
        "7373cb0000000000000000ab66616c73655f616c61726dcb0000000000000000a46661696ccb0000000000000000a461"
        "6c676fa6706f7274616ca873657474696e6773a27b7daa697465726174696f6e730aa77365636f6e6473cb0000000000"
        "000000a47365656403a96d61785f737465707332a7707265656d7074c2a772657175657374a3712d31a57374616d70cb"
        "4018000000000000"
    ),
    "TaskReply": (
        "86a17604a474797065a95461736b5265706c79a86163636570746564c3a47461736ba3742d31a6726561736f6ea0a573"
        "74616d70cb401c000000000000"
    ),
    "TaskFeedback": (
        "8aa17604a474797065ac5461736b466565646261636ba47461736ba3742d31a373657101a6616374696f6eaa6d6f7665"
        "206331206332a66661696c6564c2a5666163747391a9617420637570207431a5737461747381a56e6f64657305a66265"
        "6c69656681a363757091b2302e35303030202861742063757020743129a57374616d70cb4020000000000000"
    ),
    "TaskResult": (
        "89a17604a474797065aa5461736b526573756c74a47461736ba3742d31a76f7574636f6d65a4676f616ca6726561736f"
        "6ea0a5737465707304a4636f7374cb4010000000000000a77365636f6e6473cb3ff4000000000000a57374616d70cb40"
        "22000000000000"
    ),
    "TaskCancel": (
        "85a17604a474797065aa5461736b43616e63656ca5726f626f74a27231a47461736ba3742d31a57374616d70cb402400"
        "0000000000"
    ),
    "TaskList": (
        "85a17604a474797065a85461736b4c697374a57461736b7381a3742d3194a27231a4646f6e65a134a4676f616ca77265"
        "667573656481a96d616c666f726d656401a57374616d70cb4026000000000000"
    ),
}

# sha256 (first 16 hex digits) of repr([(name, FieldSpec with doc "")...]) per type, from the same code:
# the fields' names, order and rules, whatever their docs say.
PINNED_RULES = {
    "Action": "d7485dcbc176830f",
    "Observation": "f662dc950678db74",
    "RobotState": "626cd888dfa3ec86",
    "PlanJob": "3ada91fa8bce7abb",
    "PlanResult": "3310894c7ab8da73",
    "Stats": "5fb33f489c9acf47",
    "Event": "a3724552d9241bd6",
    "ProblemSource": "6b05ec6edfd0c782",
    "TaskSubmit": "330a56a5a4a550a9",
    "TaskReply": "6745902e1cfed490",
    "TaskFeedback": "86ac5272ee813dd6",
    "TaskResult": "0bc126eb9eadfdcb",
    "TaskCancel": "dd9ef5eff1ac5175",
    "TaskList": "2a5ed7b6963377f7",
}

# sha256 (first 16 hex digits) of each JSON Schema without its "description"s (sorted-key JSON), likewise.
PINNED_SCHEMA = {
    "Action": "c088756bcc4f0f63",
    "Observation": "f2ecca2366eeb116",
    "RobotState": "c3b0640ff33c03c9",
    "PlanJob": "6ac5b8677f4a3d4f",
    "PlanResult": "fa71dc086ea32b83",
    "Stats": "3c325bb093a3e588",
    "Event": "e89ef60a2a964dd3",
    "ProblemSource": "09baaa3561f1de15",
}


def _digest(value: object) -> str:
    return hashlib.sha256(value.encode()).hexdigest()[:16]


def _without_descriptions(value: object) -> object:
    if isinstance(value, dict):
        return {k: _without_descriptions(v) for k, v in value.items() if k != "description"}
    if isinstance(value, list):
        return [_without_descriptions(v) for v in value]
    return value


def test_every_type_has_a_pinned_sample():
    assert [s.TYPE for s in SAMPLES] == [cls.TYPE for cls in ALL_TYPES] == list(PINNED_WIRE)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda s: s.TYPE)
def test_wire_bytes_are_the_pinned_ones(msg):
    payload = msg.encode()
    assert payload.hex() == PINNED_WIRE[msg.TYPE]
    back = m.decode(payload, type(msg)) if type(msg) in m.MESSAGE_TYPES.values() else tm.decode_task(payload, type(msg))
    assert back == msg


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.TYPE)
def test_field_rules_are_the_pinned_ones(cls):
    rules = [(name, dataclasses.replace(spec, doc="")) for name, spec in cls.SPECS.items()]
    assert _digest(repr(rules)) == PINNED_RULES[cls.TYPE]


@pytest.mark.parametrize("cls", list(m.MESSAGE_TYPES.values()), ids=lambda c: c.TYPE)
def test_json_schema_rules_are_the_pinned_ones(cls):
    schema = _without_descriptions(m.json_schema(cls))
    assert _digest(json.dumps(schema, sort_keys=True)) == PINNED_SCHEMA[cls.TYPE]


# ------------------------------------------------------------ declared once


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.TYPE)
def test_specs_are_the_dataclass_fields_in_order(cls):
    declared = dataclasses.fields(cls)
    assert list(cls.SPECS) == [fld.name for fld in declared]
    assert all(cls.SPECS[fld.name] is f.declared_spec(fld) for fld in declared)
    with pytest.raises(TypeError):
        cls.SPECS["extra"] = f.FieldSpec("int")  # read-only: the declarations are the only source


@pytest.mark.parametrize("cls", list(m.MESSAGE_TYPES.values()), ids=lambda c: c.TYPE)
def test_json_schema_follows_the_declarations(cls):
    schema = m.json_schema(cls)
    assert list(schema["properties"]) == ["v", "type", *cls.SPECS]
    assert schema["required"] == ["v", "type", *cls.SPECS]
    for name, spec in cls.SPECS.items():
        assert schema["properties"][name]["description"] == spec.doc


def test_a_field_is_one_line():
    """A new type (or a field more) is its declaration: the class, SPECS, validation, the wire
    order and the tables follow from it."""

    @m.wire_message
    class Ping(m.Message):
        TYPE: ClassVar[str] = "Ping"

        seq: int = f.seq_number("ping number")
        robot: str = f.key_name("who pings")
        stamp: float = f.wall_time()

    assert list(Ping.SPECS) == ["seq", "robot", "stamp"]
    ping = Ping(seq=1, robot="r1", stamp=2)
    assert ping.stamp == 2.0 and isinstance(ping.stamp, float)
    assert list(ping.wire_dict()) == ["v", "type", "seq", "robot", "stamp"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        ping.seq = 2  # type: ignore[misc]
    with pytest.raises(MessageError, match="Ping.robot"):
        Ping(seq=1, robot="r/1", stamp=0.0)
    with pytest.raises(MessageError, match=">= 0"):
        Ping(seq=-1, robot="r1", stamp=0.0)
    assert m.markdown_field_table(Ping).splitlines()[2:] == [
        "| `seq` | int >= 0 | ping number |",
        "| `robot` | name | who pings |",
        "| `stamp` | float >= 0 | sender wall-clock time, seconds |",
    ]


def test_a_field_without_its_rule_or_a_type_without_its_name_is_refused():
    with pytest.raises(TypeError, match="Bare.seq"):
        @m.wire_message
        class Bare(m.Message):
            TYPE: ClassVar[str] = "Bare"

            seq: int

    with pytest.raises(TypeError, match="TYPE"):
        @m.wire_message
        class Nameless(m.Message):
            seq: int = f.seq_number("n")


def test_markdown_cells_escape_the_pipe():
    @m.wire_message
    class Piped(m.Message):
        TYPE: ClassVar[str] = "Piped"

        detail: dict = f.scalar_map("name -> int | str")

    assert m.markdown_field_table(Piped).splitlines()[2] == "| `detail` | map <= 64 entries | name -> int \\| str |"


# -------------------------------------------------------------- PROTOCOL.md


def protocol_table(protocol: str, type_name: str) -> str:
    """The field table of a type's section (``### `Type` ...``) in PROTOCOL.md, as its text."""
    section = re.search(rf"^### `{type_name}`[^\n]*\n(.*?)(?=^#|\Z)", protocol, re.M | re.S)
    assert section, f"PROTOCOL.md has no section for {type_name}"
    lines = section.group(1).splitlines()
    assert "| field | type | meaning |" in lines, f"PROTOCOL.md's {type_name} section has no field table"
    start = lines.index("| field | type | meaning |")
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return "\n".join(lines[start:end])


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.TYPE)
def test_protocol_md_table_is_the_generated_one(cls):
    """Every type's table in PROTOCOL.md is what its declarations generate: the fields, in order,
    with their rules and docs (on a difference, paste ``messages.markdown_field_table(cls)``)."""
    want = m.markdown_field_table(cls)
    assert protocol_table(PROTOCOL.read_text(encoding="utf-8"), cls.TYPE) == want, f"generated:\n{want}"


def test_protocol_table_check_can_fail():
    """The check sees a dropped field, a swapped order and a changed doc."""
    protocol = PROTOCOL.read_text(encoding="utf-8")
    table = protocol_table(protocol, "Action")
    rows = table.splitlines()
    for edited in (rows[:-1], rows[:2] + [rows[3], rows[2]] + rows[4:],
                   [*rows[:-1], rows[-1].replace("seconds", "minutes")]):
        changed = protocol.replace(table, "\n".join(edited))
        assert protocol_table(changed, "Action") != m.markdown_field_table(m.Action)


# ------------------------------------------------------------ versions


def test_a_version_2_message_is_read_with_the_fields_version_3_added_at_their_defaults():
    """Recordings made before ProblemSource had its noise still replay: their messages say v 2."""
    source = m.ProblemSource(kind="builtin", name="office", locations=2, variance="low", seed=1, domain="",
                             problem="", uncertainty="", init=())
    old = {k: v for k, v in source.wire_dict().items() if k not in ("miss", "false_alarm", "fail")}
    assert m.decode(msgpack.packb({**old, "v": 2}), m.ProblemSource) == source
    action = m.Action(seq=1, episode="e", action="(a)", stamp=1.0)
    assert m.decode(msgpack.packb({**action.wire_dict(), "v": 2}), m.Action) == action
    with pytest.raises(m.MessageError, match="missing field"):  # version 3 has them
        m.decode(msgpack.packb({**old, "v": 3}), m.ProblemSource)
    with pytest.raises(m.MessageError, match="unsupported schema version 1"):
        m.decode(msgpack.packb({**action.wire_dict(), "v": 1}), m.Action)


def test_a_field_added_by_a_later_version_must_have_a_default():
    with pytest.raises(TypeError, match="needs a default"):
        f.declare(f.FieldSpec("float", since=3))
