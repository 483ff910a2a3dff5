"""MCAP recorder and reader -- real MCAP files, real Zenoh sessions and processes."""

from __future__ import annotations

import datetime as dt
import json
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from child_process import Child, wait_until
from mcap.reader import make_reader
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk
from mcap.records import Chunk
from mcap.data_stream import ReadDataStream

from portal_service.service.processes import free_port
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport import session as s
from portal_service.transport.errors import RecordingError
from portal_service.transport.mcap_reader import Recording, iter_messages, read_messages
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.recorder import Recorder, default_recording_path

try:
    from test_transport_messages import validate_json
except ImportError:  # pragma: no cover - tests imported as a package
    from tests.test_transport_messages import validate_json

ROBOT = "r1"


@pytest.fixture
def children():
    started: list[Child] = []

    def start(code: str, *args: str) -> Child:
        started.append(Child.python(code, *args))
        return started[-1]

    yield start
    for child in started:
        child.kill()


@pytest.fixture
def sessions():
    opened = []

    def open_(opts):
        opened.append(s.open_session(opts))
        return opened[-1]

    yield open_
    for session in opened:
        s.close_session(session)


def sample_traffic(n: int) -> list[tuple[str, bytes]]:
    """Deterministic messages of every type on their keys (stamps fixed, so bytes are too)."""
    out: list[tuple[str, bytes]] = []
    for i in range(n):
        stamp = 1_700_000_000.0 + i
        out.append((keys.action_key(ROBOT), m.Action(i, "ep1", "move c1 c2", stamp).encode()))
        out.append((keys.observation_key(ROBOT), m.Observation(
            i, "ep1", "move c1 c2", i % 3 == 0, ["at robot c2"], False, stamp + 0.5).encode()))
        out.append((keys.state_key(ROBOT), m.RobotState(
            i, "ep1", f"c{i}", float(i), -float(i), [], stamp + 0.6).encode()))
        out.append((keys.job_key("w-1"), m.PlanJob(
            f"j{i}", "ep1", ["at robot c1"], "optimal", 1.0, "0123456789abcdef", ROBOT, stamp + 0.1).encode()))
        out.append((keys.result_key("w-1"), m.PlanResult(
            f"j{i}", "w-1", "plan", ["move c1 c2"], 1, 0.01, False, "0123456789abcdef", ROBOT,
            stamp + 0.2).encode()))
        out.append((keys.stats_key(ROBOT), m.Stats(i, "ep1", {"nodes": i, "t": 0.5}).encode()))
        out.append((keys.event_key(ROBOT), m.Event("ep1", "job_resent", {"job": f"j{i}"},
                                                   stamp + 0.3).encode()))
    return out


GARBAGE = b"\x81\xa1v\x7f"  # a map with v=127: unknown version


# ----------------------------------------------------------- in process


def test_record_and_read_back(tmp_path):
    traffic = sample_traffic(5) + [(keys.action_key(ROBOT), GARBAGE)]
    rec = Recorder(ROBOT, path=tmp_path / "a.mcap", flush_interval=0.1).start()
    for key, payload in traffic:
        assert rec.record(key, payload)
    stats = rec.stop()
    assert stats.written == len(traffic) == stats.received
    assert stats.undecodable == 1 and stats.json_twins == len(traffic) - 1
    expected_counts: dict[str, int] = {}
    for key, _ in traffic:
        expected_counts[key] = expected_counts.get(key, 0) + 1
    assert rec.counts() == expected_counts == stats.per_key

    got, recording = read_messages(rec.path)
    assert recording.complete and recording.tail_bytes == 0 and recording.tail_error is None
    assert [(g.topic, g.data) for g in got] == traffic  # exact bytes, in order
    for g in got:
        if g.data == GARBAGE:
            assert g.message is None and g.publish_time == g.log_time
        elif isinstance(g.message, m.Stats):
            assert g.publish_time == g.log_time  # no stamp: receive time
        else:
            assert g.publish_time == g.message.stamp_ns
            assert g.message == m.decode(g.data, type(g.message))
    meta = recording.metadata["portal.recorder"]
    assert meta["robot"] == ROBOT and meta["written"] == str(len(traffic))
    assert json.loads(meta["per_key"]) == expected_counts


def test_json_twins_match_their_schema(tmp_path):
    traffic = sample_traffic(3) + [(keys.state_key(ROBOT), GARBAGE)]
    rec = Recorder(ROBOT, path=tmp_path / "b.mcap").start()
    for key, payload in traffic:
        rec.record(key, payload)
    rec.stop()
    twins = list(Recording(rec.path).json_twins())
    assert len(twins) == len(traffic) - 1  # the garbage has no twin
    for twin in twins:
        assert twin.topic.endswith("/json")
        assert twin.schema is not None and twin.schema_name == f"portal.{twin.value['type']}"
        assert twin.schema == m.json_schema(twin.value["type"])
        validate_json(twin.value, twin.schema)
    states = [t.value for t in twins if t.value["type"] == "RobotState"]
    assert [(v["x"], v["y"]) for v in states] == [(0.0, -0.0), (1.0, -1.0), (2.0, -2.0)]


def test_file_is_standard_mcap(tmp_path):
    """The official mcap reader (indexed, seeking) sees the same channels, schemas and messages."""
    traffic = sample_traffic(4)
    rec = Recorder(ROBOT, path=tmp_path / "c.mcap", chunk_size=4096).start()
    for key, payload in traffic:
        rec.record(key, payload)
    rec.stop()
    with open(rec.path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 2 * len(traffic)
        assert len(summary.chunk_indexes) > 1
        raw = [(c.topic, msg.data) for _, c, msg in reader.iter_messages(log_time_order=False)
               if c.message_encoding == "msgpack"]
        assert raw == traffic
        for channel in summary.channels.values():
            if channel.message_encoding == "json":
                schema = summary.schemas[channel.schema_id]
                assert schema.encoding == "jsonschema"
                assert channel.topic == channel.metadata["twin_of"] + "/json"
            else:
                assert channel.message_encoding == "msgpack" and channel.schema_id == 0
        for chunk_index in summary.chunk_indexes:
            assert chunk_index.compression == "zstd"


def test_unknown_key_and_limits(tmp_path):
    rec = Recorder(ROBOT, path=tmp_path / "d.mcap", max_payload=1000).start()
    event = m.Event("none", "warning", {}, 1.0).encode()
    assert rec.record("portal/r1/custom/thing", event)
    assert not rec.record(keys.state_key(ROBOT), b"x" * 2000)
    stats = rec.stop()
    assert stats.dropped_oversize == 1 and stats.written == 1
    (only,) = list(iter_messages(rec.path))
    assert only.topic == "portal/r1/custom/thing" and only.message == m.decode(event, m.Event)


def test_default_path_and_no_clobber(tmp_path):
    path = default_recording_path(ROBOT, tmp_path, dt.datetime(2025, 1, 2, 3, 4, 5, 6, dt.timezone.utc))
    assert path == tmp_path / "r1-20250102T030405.000006Z.mcap"
    with pytest.raises(ValueError):
        default_recording_path("bad/robot", tmp_path)
    rec = Recorder(ROBOT, out_dir=tmp_path / "logs").start()
    assert rec.path.parent == tmp_path / "logs" and rec.path.name.startswith("r1-2")
    rec.stop()
    with pytest.raises(RecordingError):
        Recorder(ROBOT, path=rec.path).start()


def test_open_file_is_readable_after_each_flush(tmp_path):
    rec = Recorder(ROBOT, path=tmp_path / "e.mcap", flush_interval=0.1).start()
    try:
        traffic = sample_traffic(2)
        for key, payload in traffic:
            rec.record(key, payload)
        assert wait_until(lambda: rec.flushed_messages == len(traffic), 5)
        got, recording = read_messages(rec.path)  # while the recorder still runs
        assert not recording.complete and recording.tail_error == "file ends without a footer"
        assert [(g.topic, g.data) for g in got] == traffic
    finally:
        rec.stop()
    assert rec.stats().flushes >= 1


# ------------------------------------------------------------ truncation


def _chunk_spans(path: Path) -> list[tuple[int, int, int]]:
    """(start, end, raw message count) of every chunk, from the file's own index."""
    spans = []
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        raw_ids = {cid for cid, c in summary.channels.items() if c.message_encoding == "msgpack"}
        for index in summary.chunk_indexes:
            fh.seek(index.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(fh))
            n = sum(1 for r in breakup_chunk(chunk) if isinstance(r, McapMessage) and r.channel_id in raw_ids)
            spans.append((index.chunk_start_offset, index.chunk_start_offset + index.chunk_length, n))
    return spans


def test_truncated_files_recover_every_complete_chunk(tmp_path):
    traffic = sample_traffic(12)
    full = tmp_path / "full.mcap"
    rec = Recorder(ROBOT, path=full, chunk_size=2048).start()
    for key, payload in traffic:
        rec.record(key, payload)
    rec.stop()
    spans = _chunk_spans(full)
    assert len(spans) >= 5
    size = full.stat().st_size
    data = full.read_bytes()
    offsets = {0, 3, 8, 9, 20, size - 1, size - 8, size - 20}
    for start, end, _ in spans:
        offsets |= {start, start + 1, start + 9, (start + end) // 2, end - 1, end, end + 1}
    cut = tmp_path / "cut.mcap"
    for offset in sorted(o for o in offsets if 0 <= o < size):
        cut.write_bytes(data[:offset])
        expected = sum(n for start, end, n in spans if end <= offset)
        got, recording = read_messages(cut)
        assert len(got) == expected, f"offset {offset}: {len(got)} != {expected}"
        assert [(g.topic, g.data) for g in got] == traffic[:expected]
        assert not recording.complete
        assert recording.valid_bytes + recording.tail_bytes == offset


def test_corrupt_tail_is_ignored(tmp_path):
    traffic = sample_traffic(6)
    full = tmp_path / "full.mcap"
    rec = Recorder(ROBOT, path=full, chunk_size=2048).start()
    for key, payload in traffic:
        rec.record(key, payload)
    rec.stop()
    spans = _chunk_spans(full)
    start, end, _ = spans[-1]
    data = bytearray(full.read_bytes()[:end])
    data[(start + end) // 2] ^= 0xFF  # garble the compressed body of the last chunk
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(bytes(data))
    got, recording = read_messages(torn)
    assert [(g.topic, g.data) for g in got] == traffic[:sum(n for _, _, n in spans[:-1])]
    assert [c.offset for c in recording.unreadable] == [start]
    assert "crc" in recording.unreadable[0].reason.lower()
    # its message indexes were cut off with the rest of the file: how many it held is unknown
    assert recording.lost_messages is None
    assert recording.tail_error == "file ends without a footer"


# ------------------------------------------------------- damaged chunks


def _damaged_recording(tmp_path, n: int = 12):
    """A real recording of several chunks: (path, traffic, [(start, end, first message, count,
    defines a channel)]), chunks in file order."""
    traffic = sample_traffic(n)
    path = tmp_path / "whole.mcap"
    rec = Recorder(ROBOT, path=path, chunk_size=2048).start()
    for key, payload in traffic:
        rec.record(key, payload)
    rec.stop()
    chunks, first = [], 0
    with open(path, "rb") as fh:
        for start, end, count in _chunk_spans(path):
            fh.seek(start + 9)
            records = breakup_chunk(Chunk.read(ReadDataStream(fh)))
            defines = any(not isinstance(r, McapMessage) for r in records)
            chunks.append((start, end, first, count, defines))
            first += count
    assert first == len(traffic) and len(chunks) >= 5
    return path, traffic, chunks


def _flip(data: bytes, start: int, end: int, count: int, seed: int) -> bytes:
    """``count`` distinct bytes XOR 0xFF in the compressed data of the chunk at [start, end)."""
    body = start + 9 + 8 * 3 + 4 + 4 + len("zstd") + 8  # record header, fixed fields, name, data length
    out = bytearray(data)
    for i in np.random.default_rng(seed).choice(np.arange(body, end), size=count, replace=False):
        out[i] ^= 0xFF
    return bytes(out)


@pytest.mark.parametrize("summary", [True, False], ids=["with-summary", "no-footer"])
def test_a_damaged_chunk_is_skipped_and_every_other_chunk_read(tmp_path, summary):
    path, traffic, chunks = _damaged_recording(tmp_path)
    data = path.read_bytes()
    if not summary:  # as a killed recorder leaves it: no summary, no footer
        data = data[:chunks[-1][1]]
    # With a summary every chunk can go, the first (where the channels are defined) too; without
    # one, a chunk that defines channels takes their later messages with it, so damage another.
    targets = range(len(chunks)) if summary else [k for k, c in enumerate(chunks) if not c[4]][:3]
    assert targets
    for k in targets:
        start, end, first, count, _ = chunks[k]
        damaged = tmp_path / f"damaged{k}.mcap"
        damaged.write_bytes(_flip(data, start, end, min(50, end - start - 60), seed=k))
        got, recording = read_messages(damaged)
        assert [(g.topic, g.data) for g in got] == traffic[:first] + traffic[first + count:], f"chunk {k}"
        assert [c.offset for c in recording.unreadable] == [start]
        assert recording.lost_messages == count
        assert recording.complete is summary


def test_a_damaged_summary_still_names_the_channels_of_a_lost_first_chunk(tmp_path):
    """The issue's case: 50 bytes flipped, the first chunk (where the channels are defined) and
    the summary both hit. The summary's CRC fails, so its chunk indexes are not used (chunks
    are found by scanning), but its channel records that still parse keep the later chunks'
    messages named. A damaged leading magic does not make the file "not MCAP" either."""
    path, traffic, chunks = _damaged_recording(tmp_path)
    start, end, first, count, defines = chunks[0]
    assert defines
    data = bytearray(_flip(path.read_bytes(), start, end, 50, seed=1))
    footer = len(data) - 8 - 29
    summary_start = int.from_bytes(data[footer + 9:footer + 17], "little")
    data[footer - 1] ^= 0xFF  # the last byte of the summary (an offset record): CRC fails
    data[0] ^= 0xFF
    damaged = tmp_path / "summary.mcap"
    damaged.write_bytes(bytes(data))
    assert summary_start < footer
    got, recording = read_messages(damaged)
    assert [(g.topic, g.data) for g in got] == traffic[count:]
    assert [c.offset for c in recording.unreadable] == [start] and recording.lost_messages == count


def test_a_chunk_with_a_damaged_length_is_skipped_by_scanning(tmp_path):
    path, traffic, chunks = _damaged_recording(tmp_path)
    k = next(k for k, c in enumerate(chunks) if not c[4] and 0 < k < len(chunks) - 1)
    start, end, first, count, _ = chunks[k]
    data = path.read_bytes()
    for summary in (True, False):
        base = data if summary else data[:chunks[-1][1]]
        for length in (2**40, end - start - 9 - 100, 3):  # past the file; inside the chunk
            damaged = bytearray(base)
            damaged[start + 1:start + 9] = length.to_bytes(8, "little")
            path2 = tmp_path / "len.mcap"
            path2.write_bytes(bytes(damaged))
            got, recording = read_messages(path2)
            assert [(g.topic, g.data) for g in got] == traffic[:first] + traffic[first + count:], (summary, length)
            assert recording.unreadable and recording.unreadable[0].offset == start
            if summary:  # the summary says where the chunk ends and where its message index is
                assert recording.lost_messages == count and recording.complete


def test_not_an_mcap_file(tmp_path):
    bogus = tmp_path / "x.mcap"
    bogus.write_bytes(b"hello world, not mcap")
    with pytest.raises(RecordingError):
        list(iter_messages(bogus))
    with pytest.raises(RecordingError):
        list(iter_messages(tmp_path / "missing.mcap"))


# ------------------------------------------------------- across processes


PUBLISHER = """
import sys
from portal_service.testing.waits import wait_until
from portal_service.transport import session as s
sys.path.insert(0, "tests")
from test_transport_recorder import sample_traffic
sess = s.open_session(s.ZenohOptions(connect=(sys.argv[1],)))
pubs = {}
traffic = sample_traffic(int(sys.argv[2])) + [("portal/r1/robot/action", b"\\x81\\xa1v\\x7f")]
for key, _ in traffic:
    if key not in pubs:
        pubs[key] = sess.declare_publisher(key, congestion_control=s.zenoh.CongestionControl.BLOCK)
wait_until(lambda: all(p.matching_status.matching for p in pubs.values()), 10)
print("READY", flush=True)
for key, payload in traffic:
    pubs[key].put(payload)
print("DONE", len(traffic), flush=True)
sys.stdin.readline()  # up until the test ends it
s.close_session(sess)
"""


def test_recorder_records_another_process(tmp_path, children, sessions):
    port = free_port()
    hub = sessions(s.hub_options(port))
    rec = Recorder(ROBOT, hub, path=tmp_path / "f.mcap", flush_interval=0.2).start()
    try:
        n = 20
        child = children(PUBLISHER, f"tcp/127.0.0.1:{port}", str(n))
        child.expect("READY")
        total = int(child.expect("DONE").split()[1])
        traffic = sample_traffic(n) + [(keys.action_key(ROBOT), GARBAGE)]
        assert total == len(traffic)
        assert wait_until(lambda: sum(rec.counts().values()) == total, 10)
    finally:
        stats = rec.stop()
    expected_counts: dict[str, int] = {}
    for key, _ in traffic:
        expected_counts[key] = expected_counts.get(key, 0) + 1
    assert stats.per_key == expected_counts and stats.undecodable == 1
    got = list(iter_messages(rec.path))
    # order per key is preserved; across keys Zenoh may interleave
    for key in expected_counts:
        assert [g.data for g in got if g.topic == key] == [p for k, p in traffic if k == key]
    assert all(g.log_time > 0 for g in got)


RECORDER = """
import sys, time
from portal_service.transport import session as s
from portal_service.transport.recorder import Recorder
sess = s.open_session(s.hub_options(int(sys.argv[1])))
rec = Recorder("r1", sess, path=sys.argv[2], flush_interval=0.2).start()
print("READY", flush=True)
last = -1
while True:
    n = rec.flushed_messages
    if n != last:
        print(f"FLUSHED {n}", flush=True)
        last = n
    time.sleep(0.01)
"""


def test_sigkilled_recorder_file_recovers_to_last_chunk(tmp_path, children, sessions):
    port = free_port()
    path = tmp_path / "killed.mcap"
    recorder = children(RECORDER, str(port), str(path))
    recorder.expect("READY")
    me = sessions(s.ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",)))
    pub = MessagePublisher(me, keys.state_key(ROBOT), m.RobotState)
    assert pub.wait_for_subscribers(10)
    sent = [pub.publish(m.RobotState(i, "ep1", "c1", float(i), 0.0, [], 1.0 + i)) for i in range(40)]
    deadline = time.monotonic() + 10
    while True:  # wait until all 40 are durably on disk
        line = recorder.expect("FLUSHED", timeout=max(0.1, deadline - time.monotonic()))
        if int(line.split()[1]) >= 40:
            break
    sent += [pub.publish(m.RobotState(i, "ep1", "c1", float(i), 0.0, [], 1.0 + i)) for i in range(40, 50)]
    recorder.proc.send_signal(signal.SIGKILL)
    recorder.proc.wait(timeout=10)
    got, recording = read_messages(path)
    assert not recording.complete
    assert 40 <= len(got) <= 50
    assert [g.data for g in got] == sent[: len(got)]
    assert [g.message.seq for g in got] == list(range(len(got)))
    # the file is also usable by copying: the recovered prefix is a valid stream
    shutil.copy(path, tmp_path / "copy.mcap")
    assert len(list(iter_messages(tmp_path / "copy.mcap"))) == len(got)
