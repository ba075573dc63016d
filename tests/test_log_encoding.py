"""The log's fast paths write what the general ones would: LaserScanEncoder's bytes against
the protobuf library's serialisation of laser_scan_msg (and the decoded ranges against the
quantum), RobotMessageEncoder's against orjson of the payload
builders' dicts, the batch writer's messages and sequences, the message indexes
against mcap's own record writer, and the default zstd settings of each lane."""

from __future__ import annotations

import io
import math
import struct
import threading

import numpy as np
import orjson
import pytest
import zstandard
from logfixtures import real_log
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader, breakup_chunk

from snakeform.log.format import LANE_RECORDS, LANE_SCANS, encode_payload, zstd_compressor
from snakeform.log.mcap_writer import McapWriter
from snakeform.log.schemas import laser as L
from snakeform.log.schemas.fixed import RobotMessageEncoder
from snakeform.log.schemas.laser import LaserScanEncoder
from snakeform.log.schemas.payloads import (
    RANGE_QUANTUM_M,
    command_msg,
    frame_transform_msg,
    laser_scan_msg,
    pose_msg,
    robot_truth_msg,
    stamp,
)
from snakeform.log.validate import InvalidMessageError
from snakeform.log.writer import Recorder
from snakeform.types import LidarScan, Pose2D, RobotState, Twist

MOUNT = (0.13, 0.0, 0.35)


def _scan(seed: int, n: int = 1081, range_max: float = 30.0, noise: float = 0.01) -> LidarScan:
    """A scan like the lidar's: ranges with noise, clipped to [0.1, range_max] m, misses at
    range_max."""
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.1, range_max, n) + rng.normal(0.0, noise, n)
    np.clip(ranges, 0.1, range_max, out=ranges)
    hit = rng.random(n) < 0.8
    ranges[~hit] = range_max
    ranges[:3] = (0.1, 1.0, 2.5)  # texts with fewer digits
    ids = np.where(hit, 3, -1)
    return LidarScan(seed * 0.03, -2.356, 4.712 / (n - 1), 0.1, range_max, ranges, hit, ids)


def _serialised(scan: LidarScan, frame: str, t: int, mount=MOUNT) -> bytes:
    """The protobuf library's bytes of the scan's message (its dict form, quantised)."""
    msg = {"timestamp": stamp(t), **laser_scan_msg(scan, frame, mount)}
    pb = L._message_class(L.file_descriptor_set())()
    pb.timestamp.seconds, pb.timestamp.nanos = msg["timestamp"]["sec"], msg["timestamp"]["nsec"]
    pb.frame_id = msg["frame_id"]
    for part in ("position", "orientation"):
        for axis, value in msg["pose"][part].items():
            setattr(getattr(pb.pose, part), axis, value)
    pb.start_angle, pb.end_angle = msg["start_angle"], msg["end_angle"]
    pb.ranges.extend(msg["ranges"].tolist())
    pb.intensities.extend(msg["intensities"].astype(float).tolist())
    return pb.SerializeToString(deterministic=True)


@pytest.mark.parametrize(("t", "mount"), [(12_345_678_901, MOUNT), (0, (0.0, 0.0, 0.0))])
def test_scan_encoder_writes_what_protobuf_serialises(t, mount):
    enc = LaserScanEncoder(mount)
    scans = [_scan(i) for i in range(6)]
    frames = [f"robot_{k}/base_link" for k in range(6)]
    fast = enc.encode_many(scans, frames, t)
    assert fast == [_serialised(s, f, t, mount) for s, f in zip(scans, frames, strict=True)]
    assert enc.encode(scans[2], frames[2], t) == fast[2]
    pairs = zip(scans, frames, strict=True)
    dicts = [{"timestamp": stamp(t), **laser_scan_msg(s, f, mount)} for s, f in pairs]
    assert [L.encode_laser_scan(d) for d in dicts] == fast
    doc = L.decode_laser_scan(fast[0])
    assert doc["timestamp"] == stamp(t) and doc["frame_id"] == frames[0]
    assert doc["pose"]["position"] == dict(zip("xyz", mount, strict=True))
    assert len(doc["ranges"]) == len(doc["intensities"]) == 1081
    assert set(doc["intensities"]) == {0.0, 1.0}


def test_decoded_ranges_lie_on_the_grid_within_half_a_quantum_and_a_quantum_of_the_json_ones():
    q = RANGE_QUANTUM_M
    assert math.frexp(q)[0] == 0.5  # a power of two
    for seed in range(5):
        scan = _scan(seed)
        doc = L.decode_laser_scan(LaserScanEncoder(MOUNT).encode(scan, "robot_1/base_link", 0))
        ranges = np.asarray(doc["ranges"])
        assert np.all(np.abs(ranges - scan.ranges) <= q / 2)
        assert np.array_equal(ranges / q, np.round(ranges / q))
        # The old logs' JSON ranges, rounded to 1 mm: the contract is one quantum.
        old = laser_scan_msg(scan, "robot_1/base_link", resolution_m=0.001)["ranges"]
        assert np.all(np.abs(ranges - old) <= q) and np.abs(ranges - old).max() > 0
        assert np.array_equal(np.asarray(doc["intensities"]) == 1.0, scan.hit)
        # Below 32 m a range needs 5 - log2(q) significant bits; the rest of each double's
        # 53 are zero, whole low bytes of them.
        zero_bits = 53 - (5 - round(math.log2(q)))
        words = np.frombuffer(ranges.astype("<f8").tobytes(), dtype="<u8")
        low = words & np.uint64((1 << (zero_bits // 8 * 8)) - 1)
        assert zero_bits // 8 >= 5 and not low[ranges < 32.0].any()


@pytest.mark.parametrize("case", ["nan", "inf", "zero", "negative zero", "uint8 hits", "lengths"])
def test_odd_scans_round_trip(case):
    enc = LaserScanEncoder(MOUNT)
    a, b = _scan(3), _scan(4)
    r = a.ranges.copy()
    special = {"nan": math.nan, "inf": math.inf, "zero": 0.0, "negative zero": -0.0}
    if case in special:
        r[5] = special[case]
        a = _with(a, ranges=r)
    elif case == "uint8 hits":
        a = _with(a, hit=a.hit.astype(np.uint8))
    elif case == "lengths":
        b = _scan(4, n=541)
    frames = ["robot_1/base_link", "robot_2/base_link"]
    got = enc.encode_many([a, b], frames, 90_000_000)
    for scan, data in zip([a, b], got, strict=True):
        doc = L.decode_laser_scan(data)
        want = L.quantise(scan.ranges)
        assert np.array_equal(np.asarray(doc["ranges"]), want, equal_nan=True)
        assert np.array_equal(np.signbit(doc["ranges"]), np.signbit(want))
        assert doc["intensities"] == np.asarray(scan.hit, dtype=float).tolist()
    assert enc.encode_many([], [], 0) == []


def _with(scan: LidarScan, **changes) -> LidarScan:
    fields = {f: getattr(scan, f) for f in LidarScan.__slots__}
    return LidarScan(**{**fields, **changes})


def _record_log(path, batches) -> None:
    with Recorder(path, overwrite=True) as rec:
        rec.register("/events", "foxglove.Log")
        rec.register("/robot_1/scan", "foxglove.LaserScan")
        for t, messages in batches:
            rec.write_many(t, messages)


def test_write_many_writes_bytes_as_they_are_in_order_with_sequences(tmp_path):
    scan = LaserScanEncoder(MOUNT).encode(_scan(5), "robot_1/base_link", 30_000_000)
    line = {"level": 2, "message": "hi", "name": "x", "file": "", "line": 0}
    path = tmp_path / "batch.mcap"
    _record_log(path, [(0, [("/events", line)]), (30_000_000, [("/events", line)] * 2)])
    path2 = tmp_path / "scan.mcap"
    _record_log(path2, [(30_000_000, [("/robot_1/scan", scan), ("/events", line)])])
    with open(path, "rb") as f:
        got = [(m.log_time, m.sequence, m.data) for _, _, m in make_reader(f).iter_messages()]
    stamped = [encode_payload({"timestamp": stamp(t), **line}) for t in (0, 30_000_000)]
    assert got == [(0, 0, stamped[0]), (30_000_000, 1, stamped[1]), (30_000_000, 2, stamped[1])]
    with open(path2, "rb") as f:
        msgs = [(c.topic, m.data) for _, c, m in make_reader(f).iter_messages()]
    assert len(msgs) == 2 and dict(msgs)["/robot_1/scan"] == scan  # the scans' own chunk


def test_write_many_checks_every_message_before_writing_any(tmp_path):
    line = {"level": 2, "message": "hi", "name": "x", "file": "", "line": 0}
    with Recorder(tmp_path / "a.mcap", validate=True) as rec:
        rec.register("/events", "foxglove.Log")
        with pytest.raises(TypeError, match="cannot encode"):
            rec.write_many(0, [("/events", line), ("/events", {**line, "name": object()})])
        with pytest.raises(InvalidMessageError):
            rec.write_many(0, [("/events", line), ("/events", b'{"level": "loud"}')])
        with pytest.raises(ValueError, match="not registered"):
            rec.write_many(0, [("/events", line), ("/nowhere", line)])
        assert rec.messages_written == 0
        rec.write_many(0, [("/events", line)])
    with open(tmp_path / "a.mcap", "rb") as f:
        assert [m.sequence for _, _, m in make_reader(f).iter_messages()] == [0]


def test_encoded_messages_by_channel_id_are_what_write_many_writes(tmp_path):
    line = {"level": 2, "message": "hi", "name": "x", "file": "", "line": 0}
    typed = {"kind": "leader_lost", "robot": "robot_1", "reason": "r", "details": {}}
    topics = (("/events", "foxglove.Log"), ("/events/typed", "snakeform.Event"))
    ticks = [(t, [("/events", line), ("/events/typed", typed), ("/events", line)]) for t in (0, 30)]
    by_topic, by_id = tmp_path / "topic.mcap", tmp_path / "id.mcap"
    with Recorder(by_topic) as rec:
        for topic, schema in topics:
            rec.register(topic, schema)
        for t, batch in ticks:
            rec.write_many(t, batch)
    with Recorder(by_id) as rec:
        ids = {topic: rec.register(topic, schema) for topic, schema in topics}
        for t, batch in ticks:
            rec.write_encoded(t, [(ids[topic], rec.encode(topic, t, p)) for topic, p in batch])
        with pytest.raises(ValueError, match="channel id 99 is not registered"):
            rec.write_encoded(60, [(ids["/events"], b"{}"), (99, b"{}")])
        with pytest.raises(ValueError, match="channel id 0 is not registered"):
            rec.write_encoded(60, [(0, b"{}")])
        assert rec.messages_written == 6

    def messages(path):
        with open(path, "rb") as f:
            reader = make_reader(f)
            return [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in reader.iter_messages()]

    got = messages(by_id)
    assert got == messages(by_topic)
    assert [s for topic, _, s, _ in got if topic == "/events"] == [0, 1, 2, 3]
    assert [s for topic, _, s, _ in got if topic == "/events/typed"] == [0, 1]


def test_encoded_messages_are_checked_when_validating(tmp_path):
    with Recorder(tmp_path / "a.mcap", validate=True) as rec:
        cid = rec.register("/events", "foxglove.Log")
        with pytest.raises(InvalidMessageError, match="/events"):
            rec.write_encoded(0, [(cid, b'{"level": "loud"}')])
        assert rec.messages_written == 0


def test_a_chunk_that_outgrows_its_size_is_compressed_off_the_callers_thread(monkeypatch):
    threads: list[str] = []
    write_chunk = McapWriter._write_chunk

    def noted(self, *args):
        threads.append(threading.current_thread().name)
        write_chunk(self, *args)

    monkeypatch.setattr(McapWriter, "_write_chunk", noted)
    out = io.BytesIO()
    w = McapWriter(out, compression="zstd", level=None, chunk_size=4000)
    w.start(profile="test", library="test")
    channel = w.register_channel("/c", "json", w.register_schema("s", "jsonschema", b"{}"), {})
    for t in range(100):
        w.add_messages(t, [(channel, b'{"n":%d,"pad":"%s"}' % (t, b"x" * 200))])
    w.finish()
    assert len(threads) >= 5
    # Every chunk the size finished went to the worker; the last one, finish()'s own, is here.
    assert all(name.startswith("mcap-chunk") for name in threads[:-1])
    assert threads[-1] == threading.current_thread().name
    out.seek(0)
    assert [m.log_time for _, _, m in make_reader(out).iter_messages()] == list(range(100))


def test_message_indexes_are_mcaps_records_and_point_at_their_messages():
    out = io.BytesIO()
    w = McapWriter(out, compression="zstd", level=None, chunk_size=1 << 20)
    w.start(profile="test", library="test")
    schema = w.register_schema("s", "jsonschema", b"{}")
    channels = [w.register_channel(f"/c{i}", "json", schema, {}) for i in range(3)]
    for t in range(50):
        w.add_messages(t * 1000, [(c, b'{"n":%d}' % (t * c)) for c in channels[: 1 + t % 3]])
    w.finish()
    out.seek(0)
    records = list(StreamReader(out, emit_chunks=True).records)
    chunk = next(r for r in records if isinstance(r, Chunk))
    indexes = [r for r in records if isinstance(r, MessageIndex)]
    assert [i.channel_id for i in indexes] == channels
    data = zstandard.ZstdDecompressor().decompress(
        chunk.data, max_output_size=chunk.uncompressed_size
    )
    assert len(list(breakup_chunk(chunk, validate_crc=True))) == sum(1 + t % 3 for t in range(50))
    for index in indexes:
        for log_time, at in index.records:
            # A message record: opcode, length, channel (u16), sequence (u32), log time (u64).
            opcode, _, channel, _, t = struct.unpack_from("<BQHIQ", data, at)
            assert (opcode, channel, t) == (Opcode.MESSAGE, index.channel_id, log_time)
        builder = RecordBuilder()
        index.write(builder)
        assert builder.end() in out.getvalue()  # the bytes mcap's own writer makes


def test_default_zstd_settings_round_trip_and_levels_still_apply():
    enc = LaserScanEncoder(MOUNT)
    data = b"".join(enc.encode(_scan(i), "robot_1/base_link", i) for i in range(20))
    default, level9 = zstd_compressor(None).compress(data), zstd_compressor(9).compress(data)
    for frame in (default, level9):
        assert zstandard.ZstdDecompressor().decompress(frame, max_output_size=len(data)) == data
    assert default != level9
    # The doubles' five zero low bytes go: scans of random ranges compress to under a quarter.
    assert len(default) < 0.25 * len(data)


def _dict_path(name: str, t: int, state, odom, raw, sat, base_z) -> tuple[bytes, ...]:
    """The per-robot messages as the recorder encodes the payload builders' dicts, base_link
    base_z (m) above the odom frame."""
    ts = stamp(t)
    d = state.pose.compose(odom.inverse())
    o_pose = pose_msg(odom.x, odom.y, odom.theta, base_z)
    return (
        encode_payload({"timestamp": ts, **robot_truth_msg(name, state)}),
        encode_payload({"timestamp": ts, "frame_id": f"{name}/odom", "pose": o_pose}),
        encode_payload({"timestamp": ts, **command_msg(name, raw, sat)}),
        encode_payload(frame_transform_msg(t, "world", f"{name}/odom", d.x, d.y, d.theta)),
        encode_payload(
            frame_transform_msg(
                t, f"{name}/odom", f"{name}/base_link", odom.x, odom.y, odom.theta, base_z
            )
        ),
    )


def test_robot_message_encoder_writes_the_dict_paths_bytes():
    rng = np.random.default_rng(7)
    names = [f"robot_{k}" for k in range(12)]
    # Texts of every kind: exponents, integers as floats, negative zero, long mantissas.
    specials = [0.0, -0.0, 1e-7, -3.5e-12, 123456.789, 1e16, 2.0, -1.0, math.pi]
    values = specials * 8 + list(rng.normal(0.0, 30.0, 200))  # the specials are taken first
    it = iter(values)
    states, odoms, raws, sats = [], [], [], []
    for _ in names:
        states.append(RobotState(Pose2D(next(it), next(it), next(it)), Twist(next(it), next(it))))
        odoms.append(Pose2D(next(it), next(it), next(it)))
        raws.append(Twist(next(it), next(it)))
        sats.append(Twist(next(it), next(it)))
    for base_z in (0.0, 0.11):
        enc = RobotMessageEncoder(names, base_z)
        for t in (0, 30_000_000, 12_345_678_901):
            fast = enc.encode(t, states, odoms, raws, sats)
            slow = [
                _dict_path(n, t, *x, base_z)
                for n, *x in zip(names, states, odoms, raws, sats, strict=True)
            ]
            assert fast == slow
    doc = orjson.loads(fast[3][0])
    assert doc["robot"] == "robot_3" and doc["timestamp"] == {"sec": 12, "nsec": 345_678_901}
    assert doc["pose"]["x"] == states[3].pose.x


def test_each_lane_has_its_compressor_and_the_scans_setting_pays_on_real_scans(
    tmp_path_factory,
):
    path = real_log(tmp_path_factory)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    scans = {c.id for c in summary.channels.values() if c.topic.endswith("/scan")}
    lanes: dict[int, list[tuple[bytes, bytes]]] = {LANE_RECORDS: [], LANE_SCANS: []}
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                assert record.compression == "zstd"
                raw = zstandard.ZstdDecompressor().decompress(record.data)
                channel = struct.unpack_from("<H", raw, 9)[0]
                lanes[LANE_SCANS if channel in scans else LANE_RECORDS].append((raw, record.data))
    assert all(len(chunks) >= 30 for chunks in lanes.values())
    # zstd is deterministic: each chunk is its lane's compressor's frame of its records.
    for lane, chunks in lanes.items():
        z = zstd_compressor(None, lane)
        assert all(z.compress(raw) == data for raw, data in chunks)
    level1 = zstd_compressor(1)
    scan_bytes = sum(len(data) for _, data in lanes[LANE_SCANS])
    assert scan_bytes < 0.96 * sum(len(level1.compress(raw)) for raw, _ in lanes[LANE_SCANS])
    # The JSON lane stays at level 1, and an explicit level applies to both lanes.
    assert zstd_compressor(None, LANE_RECORDS).compress(b"x" * 999) == level1.compress(b"x" * 999)
    scan_chunk = lanes[LANE_SCANS][0][0]
    assert zstd_compressor(1, LANE_SCANS).compress(scan_chunk) == level1.compress(scan_chunk)
