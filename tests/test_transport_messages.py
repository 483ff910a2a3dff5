"""Wire format, key and receiver-helper tests (no network)."""

from __future__ import annotations

import json
import logging
import math
import re
import struct
from pathlib import Path

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.errors import MessageError

TYPES = list(m.MESSAGE_TYPES.values())
PROTOCOL = Path(m.__file__).with_name("PROTOCOL.md")
TASK = "0123456789abcdef"

SAMPLES: dict[type[m.Message], m.Message] = {
    m.Action: m.Action(seq=3, episode="ep-1", action="move c1 c2", stamp=1700000000.25),
    m.Observation: m.Observation(seq=3, episode="ep-1", action="move c1 c2", failed=False,
                                 facts=["at cup t1", "clear t2"], reached_goal=False, stamp=1.5),
    m.RobotState: m.RobotState(seq=0, episode="ep-1", position="c2", x=1.0, y=-2.5,
                               holding=["cup"], stamp=2.0),
    m.PlanJob: m.PlanJob(job_id="j-7", episode="ep-1", state=["at robot c1", "at cup t1"],
                         config="optimal", time_limit=2.5, task="0123456789abcdef", robot="r1", stamp=3.0),
    m.PlanResult: m.PlanResult(job_id="j-7", worker="w_1", status="plan",
                               plan=["move c1 c2", "pick cup t1"], cost=2, search_time=0.03,
                               cached=False, task="0123456789abcdef", robot="r1", stamp=4.0),
    m.Stats: m.Stats(seq=3, episode="ep-1",
                     payload={"nodes": 120, "time": 0.5, "policy": "ucb", "solved": True}),
    m.Event: m.Event(episode="ep-1", kind="worker_joined",
                     detail={"worker": "w_1", "n": 2, "load": 0.5, "ok": True, "ids": ["a", "b"]},
                     stamp=5.0),
    m.ProblemSource: m.ProblemSource(kind="builtin", name="office", locations=4, variance="low", seed=1,
                                     domain="", problem="", uncertainty="", init=["robot-at h1", "not robot-at h0"]),
}


def wire(cls: type[m.Message]) -> dict:
    return SAMPLES[cls].wire_dict()


# ---------------------------------------------------------------- keys


def test_keys_layout():
    assert keys.action_key("r1") == "portal/r1/robot/action"
    assert keys.observation_key("r1") == "portal/r1/robot/observation"
    assert keys.state_key("r1") == "portal/r1/robot/state"
    assert keys.job_key("w-2") == "portal/workers/w-2/job"
    assert keys.result_key("w-2") == "portal/workers/w-2/result"
    assert keys.alive_key("w-2") == "portal/workers/w-2/alive"
    assert keys.definition_key("0123456789abcdef") == "portal/tasks/0123456789abcdef/definition"
    assert keys.stats_key("r1") == "portal/r1/coordinator/stats"
    assert keys.event_key("r1") == "portal/r1/coordinator/event"
    assert keys.all_keys("r1") == "portal/r1/**"
    assert keys.alive_pattern() == "portal/workers/*/alive"
    assert keys.results_pattern() == "portal/workers/*/result"
    assert keys.workers_keys() == "portal/workers/**"


@pytest.mark.parametrize("bad", ["", "a/b", "*", "**", "a b", "x" * 65, "é", "a$b", None, 3, "a\n"])
def test_names_rejected(bad):
    with pytest.raises(ValueError):
        keys.validate_robot(bad)
    with pytest.raises(ValueError):
        keys.job_key(bad)


def test_names_accepted():
    assert keys.validate_worker("A-z_09") == "A-z_09"
    assert keys.validate_robot("x" * 64) == "x" * 64


def test_parse_key():
    info = keys.parse_key("portal/workers/w-2/result")
    assert info == keys.KeyInfo(None, "result", "w-2", "PlanResult")
    assert keys.message_type_for_key("portal/r1/robot/state") == "RobotState"
    assert keys.message_type_for_key("portal/r1/coordinator/event") == "Event"
    assert keys.parse_key("portal/workers/w-2/alive").message_type is None
    task = keys.parse_key("portal/tasks/0123456789abcdef/definition")
    assert (task.kind, task.task, task.message_type) == ("definition", "0123456789abcdef", "ProblemSource")
    for key in ["portal/r1/robot", "other/r1/robot/action", "portal/r1/robot/nope",
                "portal/r 1/robot/action", "portal/workers/w*/job", "portal/workers/w/job/x",
                "portal/r1/worker/w-2/job", "portal/tasks/0123/definition", "portal/tasks/0123456789ABCDEF/definition",
                "portal/tasks/0123456789abcdef/other"]:
        assert keys.parse_key(key) is None, key


@pytest.mark.parametrize("name", ["workers", "tasks"])
def test_reserved_robot_names(name):
    with pytest.raises(ValueError):
        keys.validate_robot(name)


# ---------------------------------------------------------- round trips


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
def test_round_trip(cls):
    msg = SAMPLES[cls]
    payload = msg.encode()
    assert isinstance(payload, bytes)
    back = m.decode(payload, cls)
    assert back == msg and type(back) is cls
    assert m.decode(payload, cls.TYPE) == msg
    assert m.decode_any(payload) == msg
    raw = msgpack.unpackb(payload, raw=False)
    assert raw["v"] == m.SCHEMA_VERSION == 3 and raw["type"] == cls.TYPE


def test_lists_become_tuples_and_maps_are_copied():
    facts = ["a b"]
    obs = m.Observation(0, "e", "x", False, facts, False, 0.0)
    facts.append("changed")
    assert obs.facts == ("a b",)
    detail = {"k": ["x"]}
    ev = m.Event("e", "k", detail, 0.0)
    detail["k"].append("y")
    assert ev.detail == {"k": ("x",)}


def test_int_accepted_for_float_but_bool_never():
    assert m.Action(0, "e", "a", 3).stamp == 3.0
    assert isinstance(m.decode(msgpack.packb({**wire(m.Action), "stamp": 7}), m.Action).stamp, float)
    with pytest.raises(MessageError, match="expected float"):
        m.Action(0, "e", "a", True)
    with pytest.raises(MessageError, match="expected int"):
        m.Action(True, "e", "a", 0.0)
    with pytest.raises(MessageError, match="expected bool"):
        m.Observation(0, "e", "a", 0, [], False, 0.0)
    with pytest.raises(MessageError, match="expected int"):
        m.Action(1.0, "e", "a", 0.0)


def test_semantic_constraints():
    with pytest.raises(MessageError, match=">= 0"):
        m.Action(-1, "e", "a", 0.0)
    with pytest.raises(MessageError, match="> 0"):
        m.PlanJob("j", "e", [], "optimal", 0.0, TASK, "r1", 0.0)
    with pytest.raises(MessageError, match="16 lower-case hex"):
        m.PlanJob("j", "e", [], "optimal", 1.0, "sha256-ab12cdef0", "r1", 0.0)
    with pytest.raises(MessageError, match="A-Za-z0-9"):
        m.PlanJob("j", "e", [], "optimal", 1.0, TASK, "r/1", 0.0)
    with pytest.raises(MessageError, match="one of"):
        m.PlanResult("j", "w", "maybe", [], 0, 0.0, False, TASK, "r1", 0.0)
    with pytest.raises(MessageError, match="must be empty"):
        m.PlanResult("j", "w", "timeout", ["a"], 0, 0.0, False, TASK, "r1", 0.0)
    with pytest.raises(MessageError, match="A-Za-z0-9"):
        m.PlanResult("j", "bad/worker", "plan", [], 0, 0.0, False, TASK, "r1", 0.0)
    source = dict(kind="builtin", name="office", locations=4, variance="low", seed=0, domain="", problem="",
                  uncertainty="", init=())
    with pytest.raises(MessageError, match="no file texts"):
        m.ProblemSource(**{**source, "domain": "(define)"})
    with pytest.raises(MessageError, match="needs its name"):
        m.ProblemSource(**{**source, "name": ""})
    with pytest.raises(MessageError, match="needs domain, problem and uncertainty"):
        m.ProblemSource(**{**source, "kind": "inline", "domain": "(define)"})
    with pytest.raises(MessageError, match="not a literal"):
        m.ProblemSource(**{**source, "init": ["not"]})
    with pytest.raises(MessageError, match="one of"):
        m.ProblemSource(**{**source, "kind": "folder"})
    with pytest.raises(MessageError, match="finite"):
        m.RobotState(0, "e", "c", math.nan, 0.0, [], 0.0)
    with pytest.raises(MessageError, match="empty"):
        m.Action(0, "", "a", 0.0)
    with pytest.raises(MessageError, match="surrogate"):
        m.Action(0, "e", "\udc80", 0.0)
    with pytest.raises(MessageError, match="more than 64"):
        m.Stats(0, "e", {f"k{i}": i for i in range(65)})
    with pytest.raises(MessageError, match="expected int, float, str or bool"):
        m.Stats(0, "e", {"k": [1]})
    with pytest.raises(MessageError, match="signed 64-bit"):
        m.Stats(0, "e", {"k": 2**63})


def test_encode_refuses_oversize():
    big = m.Observation(0, "e", "a", False, ["x" * 500] * 200, False, 0.0)
    with pytest.raises(MessageError, match="exceeds"):
        big.encode()
    # the same bulk fits a PlanJob (1 MiB limit)
    job = m.PlanJob("j", "e", ["x" * 500] * 200, "optimal", 1.0, TASK, "r1", 0.0)
    assert m.decode(job.encode(), m.PlanJob) == job
    # a ProblemSource's texts are limited each, and the whole by the 1 MiB payload
    text = "x" * m.MAX_SOURCE_TEXT
    inline = m.ProblemSource("inline", "big", 0, "low", 0, text, text, text, ())
    assert m.decode(inline.encode(), m.ProblemSource) == inline
    with pytest.raises(MessageError, match="longer than"):
        m.ProblemSource("inline", "big", 0, "low", 0, text + "x", text, text, ())
    with pytest.raises(MessageError, match="exceeds"):
        m.ProblemSource("inline", "big", 0, "low", 0, text, text, text, ["x" * 500] * 1000).encode()


def test_specific_rejections():
    good = wire(m.Action)
    cases = {
        "not a map": msgpack.packb([1, 2]),
        "version": msgpack.packb({**good, "v": 1}),  # the schema before shared workers
        "bool version": msgpack.packb({**good, "v": True}),
        "no version": msgpack.packb({k: v for k, v in good.items() if k != "v"}),
        "type": msgpack.packb({**good, "type": "Observation"}),
        "unknown type": msgpack.packb({**good, "type": "Nope"}),
        "missing": msgpack.packb({k: v for k, v in good.items() if k != "seq"}),
        "unknown field": msgpack.packb({**good, "extra": 1}),
        "bytes value": msgpack.packb({**good, "action": b"move"}, use_bin_type=True),
        "bytes key": msgpack.packb({**good, b"seq": 1}, use_bin_type=True),
        "ext": msgpack.packb({**good, "action": msgpack.ExtType(3, b"x")}),
        "timestamp ext": msgpack.packb({**good, "stamp": msgpack.Timestamp(1, 0)}),
        "nan": msgpack.packb({**good, "stamp": float("nan")}),
        "inf": msgpack.packb({**good, "stamp": float("inf")}),
        "trailing": msgpack.packb(good) + b"\x00",
        "truncated": msgpack.packb(good)[:-1],
        "empty": b"",
        "oversize": msgpack.packb({**good, "action": "x" * (70 * 1024)}),
        "uint64": msgpack.packb({**good, "seq": 2**64 - 1}),
        # {"v": 1, "v": 1, ...}: a duplicate key must not silently win
        "duplicate key": b"\x87" + b"".join(msgpack.packb(k) + msgpack.packb(v)
                                            for k, v in [("v", 1), *good.items()]),
    }
    for name, payload in cases.items():
        with pytest.raises(MessageError):
            m.decode(payload, m.Action)
            pytest.fail(name)
    with pytest.raises(MessageError):
        m.decode("not bytes", m.Action)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        m.decode(good, int)  # type: ignore[arg-type]


def test_message_error_is_value_error():
    assert issubclass(MessageError, ValueError)
    err = MessageError("why")
    assert err.reason == "why"


# ----------------------------------------------------------- hypothesis


def _valid_value(spec) -> st.SearchStrategy:
    text = st.text(min_size=spec.min_len, max_size=min(spec.max_len, 40))
    if spec.kind == "int":
        lo = m.INT64_MIN if spec.minimum is None else int(spec.minimum)
        return st.integers(lo, m.INT64_MAX)
    if spec.kind == "float":
        return st.floats(min_value=spec.minimum, allow_nan=False, allow_infinity=False,
                         exclude_min=spec.exclusive_minimum)
    if spec.kind == "bool":
        return st.booleans()
    if spec.kind == "str":
        if spec.name_pattern:
            return st.from_regex(r"[A-Za-z0-9_-]{1,64}", fullmatch=True)
        return text
    if spec.kind == "task":
        return st.from_regex(r"[0-9a-f]{16}", fullmatch=True)
    if spec.kind == "enum":
        return st.sampled_from(spec.choices)
    if spec.kind == "strlist":
        return st.lists(st.text(min_size=1, max_size=30), max_size=8)
    scalar = (st.booleans() | st.integers(m.INT64_MIN, m.INT64_MAX)
              | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=20))
    if spec.kind == "detailmap":
        scalar = scalar | st.lists(st.text(max_size=10), max_size=5)
    return st.dictionaries(st.text(min_size=1, max_size=20), scalar, max_size=8)


def valid_messages(cls) -> st.SearchStrategy:
    strategy = st.fixed_dictionaries({name: _valid_value(spec) for name, spec in cls.SPECS.items()})
    if cls is m.PlanResult:
        strategy = strategy.filter(lambda d: d["status"] == "plan" or not d["plan"])
    if cls is m.ProblemSource:  # a built-in carries its name and no texts; inline, all three texts
        literal = st.from_regex(r"(not )?[a-z][a-z0-9-]{0,10}( [a-z0-9]{1,5}){0,2}", fullmatch=True)
        text = st.text(min_size=1, max_size=40)
        strategy = st.one_of(
            st.fixed_dictionaries({"kind": st.just("builtin"), "name": st.text(min_size=1, max_size=20),
                                   "domain": st.just(""), "problem": st.just(""), "uncertainty": st.just("")}),
            st.fixed_dictionaries({"kind": st.just("inline"), "name": st.text(max_size=20),
                                   "domain": text, "problem": text, "uncertainty": text}),
        ).flatmap(lambda d: st.fixed_dictionaries({
            **{k: st.just(v) for k, v in d.items()},
            "locations": st.integers(0, 10), "variance": st.sampled_from(m.ProblemSource.SPECS["variance"].choices),
            "seed": st.integers(0, m.INT64_MAX), "init": st.lists(literal, max_size=4)}))
    return strategy.map(lambda d: cls(**d))


_WRONG = {
    "int": [True, False, 1.5, "1", None, [], {}],
    "float": [True, "1.0", None, [1.0], {}, float("nan"), float("-inf")],
    "bool": [0, 1, "true", None, [], 1.0],
    "str": [1, True, None, [], {}, b"x", ""],
    "enum": ["nope", 1, None, ""],
    "task": ["0123456789ABCDEF", "0123", "0123456789abcdeg", 1, None, "", b"0123456789abcdef"],
    "strlist": ["abc", 1, None, {}, [1], [None], [""], [b"x"], [["nested"]]],
    "scalarmap": [[], "x", 1, None, {"": 1}, {"k": None}, {"k": [1]}, {"k": {}}],
    "detailmap": [[], "x", 1, None, {"": 1}, {"k": None}, {"k": [1]}, {"k": {"a": 1}}],
}

_PLAIN = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12,
)


def _too_long(spec):
    if spec.kind in ("str", "enum", "task"):
        return "x" * (spec.max_len + 1)
    if spec.kind == "strlist":
        return ["x"] * (spec.max_items + 1)
    if spec.kind in ("scalarmap", "detailmap"):
        return {f"k{i}": i for i in range(m.MAX_MAP_ENTRIES + 1)}
    return None


def _invalid_payload(cls, data) -> bytes:
    base = data.draw(valid_messages(cls)).wire_dict()
    names = list(cls.SPECS)
    how = data.draw(st.sampled_from([
        "random_bytes", "bitflip", "truncate", "missing", "unknown_field", "wrong_type",
        "too_long", "version", "type_name", "not_a_map", "oversize", "trailing", "ext",
        "plain_value",
    ]))
    if how == "random_bytes":
        return data.draw(st.binary(max_size=512))
    if how == "bitflip":
        raw = bytearray(msgpack.packb(base, use_bin_type=True))
        for _ in range(data.draw(st.integers(1, 4))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
        return bytes(raw)  # may even stay valid: only "MessageError or a message" is asserted
    if how == "truncate":
        raw = msgpack.packb(base, use_bin_type=True)
        return raw[: data.draw(st.integers(0, len(raw) - 1))]
    if how == "missing":
        del base[data.draw(st.sampled_from(names + ["v", "type"]))]
    elif how == "unknown_field":
        key = data.draw(st.text(min_size=1, max_size=10).filter(lambda k: k not in base))
        base[key] = data.draw(_PLAIN)
    elif how == "wrong_type":
        name = data.draw(st.sampled_from(names))
        base[name] = data.draw(st.sampled_from(_WRONG[cls.SPECS[name].kind]))
    elif how == "too_long":
        name = data.draw(st.sampled_from([n for n in names if _too_long(cls.SPECS[n]) is not None]))
        base[name] = _too_long(cls.SPECS[name])
    elif how == "version":
        base["v"] = data.draw(st.integers(-(2**63), 2**64 - 1).filter(lambda v: v != m.SCHEMA_VERSION) | _PLAIN.filter(
            lambda v: type(v) is not int))
    elif how == "type_name":
        base["type"] = data.draw(st.text(max_size=20).filter(lambda t: t != cls.TYPE) | _PLAIN)
    elif how == "not_a_map":
        return _pack(data.draw(_PLAIN.filter(lambda v: not isinstance(v, dict))))
    elif how == "oversize":
        base[names[0]] = "x" * (cls.MAX_PAYLOAD + 1)
    elif how == "trailing":
        return msgpack.packb(base, use_bin_type=True) + data.draw(st.binary(min_size=1, max_size=8))
    elif how == "ext":
        name = data.draw(st.sampled_from(names))
        base[name] = msgpack.ExtType(data.draw(st.integers(0, 127)), data.draw(st.binary(max_size=8)))
    elif how == "plain_value":
        name = data.draw(st.sampled_from(names))
        base[name] = data.draw(_PLAIN)  # may even be valid: checked loosely
    return _pack(base)


def _pack(obj) -> bytes:
    try:
        return msgpack.packb(obj, use_bin_type=True)
    except OverflowError:  # ints beyond 64 bits cannot be sent at all
        return b"\xc1"


def _fuzz_once(cls, data) -> None:
    payload = _invalid_payload(cls, data)
    try:
        out = m.decode(payload, cls)
    except MessageError as exc:
        assert exc.reason
        return
    # only mutations that can stay valid get here; the result must then be a real message
    assert type(out) is cls
    assert m.decode(out.encode(), cls) == out


FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                database=None)
SLOW = settings(max_examples=10_000, deadline=None, suppress_health_check=list(HealthCheck),
                database=None)


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
@FAST
@given(data=st.data())
def test_fuzz_decode_raises_only_message_error(cls, data):
    _fuzz_once(cls, data)


@pytest.mark.slow
@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
@SLOW
@given(data=st.data())
def test_fuzz_decode_raises_only_message_error_slow(cls, data):
    _fuzz_once(cls, data)


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
@settings(max_examples=100, deadline=None, database=None)
@given(data=st.data())
def test_valid_messages_round_trip(cls, data):
    msg = data.draw(valid_messages(cls))
    try:
        payload = msg.encode()
    except MessageError:
        return  # random content can exceed the size limit; refusing is correct
    assert m.decode(payload, cls) == msg
    json.dumps(m.to_json_dict(msg), allow_nan=False)


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
@settings(max_examples=200, deadline=None, database=None)
@given(raw=st.binary(max_size=1024))
def test_random_bytes(cls, raw):
    try:
        m.decode(raw, cls)
    except MessageError:
        pass


# ------------------------------------------------------------ JSON twins


def validate_json(value, schema, path="$"):
    """A small JSON Schema (2020-12) checker for the keywords json_schema() uses."""
    if "const" in schema:
        assert value == schema["const"] and type(value) is type(schema["const"]), path
    if "enum" in schema:
        assert value in schema["enum"], path
    if "anyOf" in schema:
        errors = []
        for sub in schema["anyOf"]:
            try:
                validate_json(value, sub, path)
                break
            except AssertionError as exc:
                errors.append(exc)
        else:
            raise AssertionError(f"{path}: no anyOf branch matched: {errors}")
    types = schema.get("type")
    if types is not None:
        types = [types] if isinstance(types, str) else types
        checks = {
            "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
            "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
            "string": lambda v: isinstance(v, str),
            "boolean": lambda v: isinstance(v, bool),
            "array": lambda v: isinstance(v, list),
            "object": lambda v: isinstance(v, dict),
        }
        assert any(checks[t](value) for t in types), f"{path}: {value!r} is not {types}"
    if "minimum" in schema:
        assert value >= schema["minimum"], path
    if "maximum" in schema:
        assert value <= schema["maximum"], path
    if "exclusiveMinimum" in schema:
        assert value > schema["exclusiveMinimum"], path
    if isinstance(value, str):
        assert schema.get("minLength", 0) <= len(value) <= schema.get("maxLength", 10**9), path
        if "pattern" in schema:
            assert re.search(schema["pattern"], value), path
    if isinstance(value, list):
        assert len(value) <= schema.get("maxItems", 10**9), path
        for i, item in enumerate(value):
            if "items" in schema:
                validate_json(item, schema["items"], f"{path}[{i}]")
    if isinstance(value, dict):
        assert len(value) <= schema.get("maxProperties", 10**9), path
        for req in schema.get("required", []):
            assert req in value, f"{path}: missing {req}"
        props = schema.get("properties", {})
        for key, item in value.items():
            if "propertyNames" in schema:
                validate_json(key, {"type": "string", **schema["propertyNames"]}, f"{path} key")
            if key in props:
                validate_json(item, props[key], f"{path}.{key}")
            else:
                extra = schema.get("additionalProperties", True)
                assert extra is not False, f"{path}: unexpected {key}"
                if isinstance(extra, dict):
                    validate_json(item, extra, f"{path}.{key}")


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
def test_json_schema_matches_json_twin(cls):
    schema = m.json_schema(cls)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert set(schema["required"]) == {"v", "type", *cls.SPECS}
    assert schema["additionalProperties"] is False
    assert m.json_schema(cls.TYPE) == schema
    doc = json.loads(json.dumps(m.to_json_dict(SAMPLES[cls])))
    validate_json(doc, schema)
    with pytest.raises(AssertionError):
        validate_json({**doc, "extra": 1}, schema)


def test_robot_state_json_has_plottable_xy():
    doc = m.to_json_dict(SAMPLES[m.RobotState])
    assert doc["x"] == 1.0 and doc["y"] == -2.5
    props = m.json_schema(m.RobotState)["properties"]
    assert props["x"]["type"] == "number" and props["y"]["type"] == "number"


# ---------------------------------------------------------- documentation


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.TYPE)
def test_every_field_is_documented(cls):
    table = m.__doc__
    protocol = PROTOCOL.read_text(encoding="utf-8")
    for name in cls.SPECS:
        assert re.search(rf"^{cls.TYPE}\s+{name}\s", table, re.M), f"{cls.TYPE}.{name} not in docstring"
        assert re.search(rf"\|\s*`?{name}`?\s*\|", protocol), f"{cls.TYPE}.{name} not in PROTOCOL.md"
    assert f"`{cls.TYPE}`" in protocol


def test_every_key_is_documented():
    protocol = PROTOCOL.read_text(encoding="utf-8")
    for key in ["robot/action", "robot/observation", "robot/state", "portal/workers/<worker_id>/job",
                "portal/workers/<worker_id>/result", "portal/workers/<worker_id>/alive", "coordinator/stats",
                "coordinator/event", "portal/<robot>/**", "portal/tasks/<task>/definition"]:
        assert key in protocol and key in m.__doc__, key


# ------------------------------------------------------ receiver helpers


def test_drop_counter_counts_and_rate_limits(caplog):
    drops = m.DropCounter("test", log_interval=60.0)
    with caplog.at_level(logging.WARNING, logger="portal_service.transport.messages"):
        for _ in range(5):
            drops.record("k1", "malformed", "bad")
        drops.record("k2", "malformed")
        drops.record("k1", "oversize")
    assert drops.counts() == {("k1", "malformed"): 5, ("k2", "malformed"): 1, ("k1", "oversize"): 1}
    assert drops.by_key() == {"k1": 6, "k2": 1}
    assert drops.by_reason() == {"malformed": 6, "oversize": 1}
    assert drops.total() == 7
    assert len(caplog.records) == 3  # one per (key, reason), the rest rate limited


def test_drop_counter_reports_suppressed(caplog):
    drops = m.DropCounter("test", log_interval=0.0)
    with caplog.at_level(logging.WARNING, logger="portal_service.transport.messages"):
        drops.record("k", "r")
        drops.record("k", "r")
    assert len(caplog.records) == 2


def test_drop_counter_threads():
    import threading

    drops = m.DropCounter("test", log_interval=3600)
    threads = [threading.Thread(target=lambda: [drops.record("k", "r") for _ in range(1000)])
               for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert drops.total() == 8000


def test_decode_or_drop():
    drops = m.DropCounter("test")
    assert m.decode_or_drop(b"junk", m.Action, "k", drops) is None
    assert drops.counts() == {("k", "malformed"): 1}
    good = SAMPLES[m.Action]
    assert m.decode_or_drop(good.encode(), m.Action, "k", drops) == good


def test_seq_tracker():
    t = m.SeqTracker()
    V = m.SeqVerdict
    assert t.check("e1", 0) is V.NEW
    assert t.check("e1", 1) is V.NEXT
    assert t.check("e1", 1) is V.DUPLICATE
    assert t.check("e1", 0) is V.OUT_OF_ORDER
    assert t.check("e1", 5) is V.GAP
    assert t.last_seq == 5
    assert t.check("e2", 0) is V.NEW and t.episode == "e2"
    assert t.check("e1", 6) is V.STALE_EPISODE
    assert [v.accepted for v in (V.NEW, V.NEXT, V.GAP, V.DUPLICATE, V.OUT_OF_ORDER)] == [
        True, True, True, False, False]


def test_stamp_ns():
    assert SAMPLES[m.Action].stamp_ns == 1700000000250000000
    assert SAMPLES[m.Stats].stamp_ns is None


def test_wire_example_in_protocol_decodes():
    """PROTOCOL.md shows the bytes of an Action; they must be what we send."""
    protocol = PROTOCOL.read_text(encoding="utf-8")
    block = re.search(r"```hex\n(.*?)```", protocol, re.S)
    assert block, "PROTOCOL.md has a ```hex example"
    raw = bytes.fromhex("".join(block.group(1).split()))
    msg = m.decode(raw, m.Action)
    assert msg == m.Action(seq=0, episode="ep1", action="move c1 c2", stamp=0.0)
    assert msg.encode() == raw
    assert struct.unpack(">d", raw[-8:]) == (0.0,)


def test_protocol_md_lists_exactly_the_fields_of_each_type_in_specs_order():
    """The field table is written once, in SPECS; PROTOCOL.md's per-type tables must follow it."""
    protocol = PROTOCOL.read_text(encoding="utf-8")
    for cls in TYPES:
        section = re.search(rf"^### `{cls.TYPE}`.*?\n(.*?)(?=^#|\Z)", protocol, re.M | re.S)
        assert section, f"PROTOCOL.md has no section for {cls.TYPE}"
        rows = re.findall(r"^\|\s*`([a-z_]+)`\s*\|", section.group(1), re.M)
        assert rows == list(cls.SPECS), (cls.TYPE, rows)
    assert "FIELD_TABLE" not in m.__doc__ and m.field_table() in m.__doc__
