"""MCAP recording: schemas, round trips through real files, crash safety, signals, salvage."""

from __future__ import annotations

import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import jsonschema
import numpy as np
import orjson
import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from snakeform.agents.avoidance import Region
from snakeform.agents.follower import FollowerDebug, FollowerState, PathDebug
from snakeform.errors import InputError
from snakeform.log.messages import controller_msg
from snakeform.log.reader import (
    DamagedMcapWarning,
    TruncatedMcapWarning,
    iter_messages,
    read_summary_info,
)
from snakeform.log.salvage import lost_spans, salvage
from snakeform.log.scanner import ScanStatus, scan_records
from snakeform.log.schemas import catalogue as C
from snakeform.log.schemas import payloads as S
from snakeform.log.schemas.laser import decode_laser_scan
from snakeform.log.signals import Interrupted, graceful_signals
from snakeform.log.validate import (
    InvalidLogError,
    InvalidMessageError,
    validate_log,
    validate_payload,
)
from snakeform.log.writer import Recorder
from snakeform.types import (
    Detection,
    DetectionReason,
    LidarScan,
    Pose2D,
    RobotState,
    Twist,
    wrap_angle,
)

REPO = Path(__file__).resolve().parents[1]
DT_NS = 30_000_000  # the default control period, 0.03 s
FOXGLOVE = {
    "foxglove.LaserScan",
    "foxglove.FrameTransforms",
    "foxglove.FrameTransform",
    "foxglove.SceneUpdate",
    "foxglove.Log",
    "foxglove.PoseInFrame",
    "foxglove.PosesInFrame",
}
TOPICS = {
    "/tf": "foxglove.FrameTransforms",
    "/robot_1/truth": "snakeform.RobotTruth",
    "/robot_1/odom": "foxglove.PoseInFrame",
    "/robot_1/scan": "foxglove.LaserScan",
    "/robot_2/detection": "snakeform.Detection",
    "/robot_2/controller": "snakeform.ControllerDebug",
    "/robot_2/cmd": "snakeform.Command",
    "/events": "snakeform.Event",
    "/log": "foxglove.Log",
    "/scene": "foxglove.SceneUpdate",
}


def _scan(i: int, n: int = 1081) -> LidarScan:
    rng = np.random.default_rng(i)
    ranges = rng.uniform(0.1, 30.0, n)
    hit = ranges < 25.0
    ranges[~hit] = 30.0
    return LidarScan(i * 0.03, -2.356, 4.712 / (n - 1), 0.1, 30.0, ranges, hit, np.full(n, -1))


def _debug(visible: bool, obstacle: bool) -> FollowerDebug:
    return FollowerDebug(
        state=FollowerState.TRACKING if visible else FollowerState.PATH_FOLLOWING,
        region=Region.TF if obstacle else Region.NONE,
        rho_o=0.8 if obstacle else math.inf,
        alpha_o=0.3 if obstacle else 0.0,
        rho=1.6 if visible else None,
        alpha=0.02 if visible else None,
        b_rho=0.25 if visible else None,
        b_alpha=0.01 if visible else None,
        grad_b_rho=0.4 if visible else None,
        grad_b_alpha=0.1 if visible else None,
        nominal=Twist(0.5, 0.2),
        path=None if visible else PathDebug(0.1, -0.02, 0.03, 0.01, 0.5, 0.3),
        missed_frames=0 if visible else 2,
        recovery_phase=None,
    )


def _tick_payloads(i: int) -> dict[str, dict]:
    """One tick's payloads on every topic of TOPICS, in plain Python values."""
    t = i * DT_NS
    x, y, th = 0.01 * i, 0.5 - 0.002 * i, wrap_angle(0.05 * i)
    visible = i % 7 != 3
    det = Detection(
        visible,
        DetectionReason.OK if visible else DetectionReason.OCCLUDED,
        0.9 + 0.001 * i if visible else None,
        0.01 * i if visible else None,
        -0.02 if visible else None,
        0.9,
        0.0,
        -0.02,
    )
    obstacle = i % 5 == 0
    return {
        "/tf": {
            "transforms": [
                S.frame_transform_msg(t, "world", "robot_1/odom", 0.1, -0.2, 0.01),
                S.frame_transform_msg(t, "robot_1/odom", "robot_1/base_link", x, y, th),
            ]
        },
        "/robot_1/truth": S.robot_truth_msg(
            "robot_1", RobotState(Pose2D(x, y, th), Twist(0.4, -0.1))
        ),
        "/robot_1/odom": {"frame_id": "robot_1/odom", "pose": S.pose_msg(x, y, th)},
        "/robot_1/scan": S.laser_scan_msg(_scan(i), "robot_1/base_link", (0.1, 0.0, 0.35)),
        "/robot_2/detection": S.detection_msg("robot_2", "robot_1", det),
        "/robot_2/controller": controller_msg(
            "robot_2",
            "robot_1",
            _debug(visible, obstacle),
            Twist(0.8, 1.5),
            Twist(0.7, 1.0),
        ),
        "/robot_2/cmd": S.command_msg("robot_2", Twist(0.8, 1.5), Twist(0.7, 1.0)),
        "/events": S.event_msg(
            "state_change",
            robot="robot_2",
            from_state="TRACKING",
            to_state="LOST",
            reason="occluded",
            details={"rho": 0.9, "tick": i},
        ),
        "/log": S.log_msg("INFO", f"tick {i}", "sim", "sim.py", 42),
        "/scene": {
            "deletions": [],
            "entities": [
                {
                    "timestamp": S.stamp(t),
                    "frame_id": "world",
                    "id": "wall_1",
                    "lifetime": {"sec": 0, "nsec": 0},
                    "frame_locked": False,
                    "cubes": [
                        {
                            "pose": S.pose_msg(2.0, 0.0, 0.0, 0.5),
                            "size": {"x": 0.2, "y": 4.0, "z": 1.0},
                            "color": {"r": 0.5, "g": 0.5, "b": 0.5, "a": 1.0},
                        }
                    ],
                    "texts": [
                        {
                            "pose": S.pose_msg(0.0, 0.0, 0.0, 1.0),
                            "billboard": True,
                            "font_size": 12.0,
                            "scale_invariant": True,
                            "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                            "text": "robot_1",
                        }
                    ],
                }
            ],
        },
    }


def _write_log(path: Path, n_ticks: int, **kwargs) -> list[tuple[str, int, dict]]:
    """Write n_ticks ticks on every topic; return (topic, t_ns, payload) in write order."""
    written = []
    with Recorder(path, **kwargs) as rec:
        for topic, schema_name in TOPICS.items():
            rec.register(topic, schema_name)
        for i in range(n_ticks):
            t = i * DT_NS
            for topic, payload in _tick_payloads(i).items():
                rec.write(topic, t, payload)
                written.append((topic, t, payload))
            rec.maybe_flush(t)
    return written


def _expected(topic: str, t: int, payload: dict) -> dict:
    """What a reader must decode: the payload as JSON, with the recorder's timestamp (a scan's
    numbers as floats: protobuf doubles)."""
    if "timestamp" in C.schema(TOPICS[topic])["properties"] and "timestamp" not in payload:
        payload = {"timestamp": S.stamp(t), **payload}
    if TOPICS[topic] == "foxglove.LaserScan":
        payload = {**payload, "intensities": np.asarray(payload["intensities"], dtype=float)}
    return orjson.loads(orjson.dumps(payload, option=orjson.OPT_SERIALIZE_NUMPY))


# --- schemas ----------------------------------------------------------------------------------


def test_schema_names_are_foxglove_names_or_snakeform_prefixed():
    names = set(C.SCHEMA_NAMES)
    assert FOXGLOVE <= names
    assert {n for n in names if n.startswith("foxglove.")} == FOXGLOVE
    custom = names - FOXGLOVE
    assert custom == {
        "snakeform.RobotTruth",
        "snakeform.Detection",
        "snakeform.ControllerDebug",
        "snakeform.Command",
        "snakeform.Event",
        "snakeform.Sonar",
        "snakeform.Measurement",
    }
    for name in names:
        schema = C.schema(name)
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["title"] == name
    with pytest.raises(ValueError, match="unknown schema"):
        C.schema_bytes("foxglove.LaserScanX")


def test_foxglove_schema_fields_match_foxglove():
    time_shape = {"sec", "nsec"}
    scan = C.schema("foxglove.LaserScan")["properties"]
    assert set(scan) == {
        "timestamp",
        "frame_id",
        "pose",
        "start_angle",
        "end_angle",
        "ranges",
        "intensities",
    }
    assert set(scan["timestamp"]["properties"]) == time_shape
    assert set(scan["pose"]["properties"]) == {"position", "orientation"}
    assert set(scan["pose"]["properties"]["orientation"]["properties"]) == {"x", "y", "z", "w"}
    tf = C.schema("foxglove.FrameTransforms")["properties"]["transforms"]["items"]["properties"]
    assert set(tf) == {"timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"}
    assert set(C.schema("foxglove.FrameTransform")["properties"]) == set(tf)
    log = C.schema("foxglove.Log")["properties"]
    assert set(log) == {"timestamp", "level", "message", "name", "file", "line"}
    assert [c["const"] for c in log["level"]["oneOf"]] == [0, 1, 2, 3, 4, 5]
    update = C.schema("foxglove.SceneUpdate")["properties"]
    assert set(update) == {"deletions", "entities"}
    entity = update["entities"]["items"]["properties"]
    assert {"timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata"} <= set(entity)
    assert {
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    } <= set(entity)
    cylinder = entity["cylinders"]["items"]["properties"]
    assert set(cylinder) == {"pose", "size", "bottom_scale", "top_scale", "color"}
    line = entity["lines"]["items"]["properties"]
    assert [c["const"] for c in line["type"]["oneOf"]] == [0, 1, 2]
    assert {"thickness", "scale_invariant", "points", "color", "colors", "indices"} <= set(line)
    poses = C.schema("foxglove.PosesInFrame")["properties"]
    assert set(poses) == {"timestamp", "frame_id", "poses"}
    assert set(C.schema("foxglove.PoseInFrame")["properties"]) == {"timestamp", "frame_id", "pose"}


def test_every_message_schema_has_a_timestamp_or_nested_ones():
    for name in C.SCHEMA_NAMES:
        props = C.schema(name)["properties"]
        if name == "foxglove.FrameTransforms":
            assert "timestamp" in props["transforms"]["items"]["properties"]
        elif name == "foxglove.SceneUpdate":
            assert "timestamp" in props["entities"]["items"]["properties"]
        else:
            assert set(props["timestamp"]["properties"]) == {"sec", "nsec"}, name
            assert "timestamp" in C.schema(name)["required"]


def test_stamp_and_builders():
    assert S.stamp(7_812_345_678) == {"sec": 7, "nsec": 812_345_678}
    with pytest.raises(ValueError):
        S.stamp(-1)
    q = S.yaw_quaternion_msg(math.pi / 2)
    assert q["z"] == pytest.approx(math.sqrt(0.5), abs=1e-12)
    assert q["w"] == pytest.approx(math.sqrt(0.5), abs=1e-12)
    scan = _scan(3)
    msg = S.laser_scan_msg(scan, "robot_1/base_link")
    assert msg["start_angle"] == pytest.approx(-2.356)
    assert msg["end_angle"] == pytest.approx(-2.356 + 4.712, abs=1e-12)
    q = S.RANGE_QUANTUM_M
    np.testing.assert_allclose(msg["ranges"], scan.ranges, atol=q / 2)
    assert np.array_equal(msg["ranges"] / q, np.round(msg["ranges"] / q))  # on the grid
    millimetres = S.laser_scan_msg(scan, "robot_1/base_link", resolution_m=0.001)["ranges"]
    decoded = orjson.loads(orjson.dumps(millimetres, option=orjson.OPT_SERIALIZE_NUMPY))
    assert all(round(r, 3) == r for r in decoded)  # a decimal resolution stays decimal
    assert msg["intensities"].tolist() == [1 if h else 0 for h in scan.hit]
    assert S.finite_or_none(math.inf) is None and S.finite_or_none(float("nan")) is None
    assert S.finite_or_none(2) == 2.0
    with pytest.raises(ValueError):
        S.log_msg("LOUD", "x", "sim")


def test_validate_payload_catches_non_finite_numbers_and_detection_rules():
    det = S.detection_msg(
        "robot_2", "robot_1", Detection(True, DetectionReason.OK, 1.0, 0.1, 0.0, 1.0, 0.1, 0.0)
    )
    validate_payload("snakeform.Detection", {"timestamp": S.stamp(0), **det})
    for field in ("true_rho", "rho"):
        with pytest.raises(InvalidMessageError, match=field):
            validate_payload(
                "snakeform.Detection", {"timestamp": S.stamp(0), **det, field: math.inf}
            )
    hidden = {**det, "visible": False, "reason": "occluded"}
    with pytest.raises(InvalidMessageError):  # not visible, yet rho/alpha/heading given
        validate_payload("snakeform.Detection", {"timestamp": S.stamp(0), **hidden})
    hidden.update(rho=None, alpha=None, heading=None)
    with pytest.raises(InvalidMessageError, match="rho"):  # absent is left out, never null
        validate_payload("snakeform.Detection", {"timestamp": S.stamp(0), **hidden})
    hidden = {k: v for k, v in hidden.items() if v is not None}
    validate_payload("snakeform.Detection", {"timestamp": S.stamp(0), **hidden})
    ctrl = _tick_payloads(0)["/robot_2/controller"]
    validate_payload("snakeform.ControllerDebug", {"timestamp": S.stamp(0), **ctrl})
    with pytest.raises(InvalidMessageError, match="omega"):
        bad = {**ctrl, "raw": {"v": 0.1, "omega": float("nan")}}
        validate_payload("snakeform.ControllerDebug", {"timestamp": S.stamp(0), **bad})
    with pytest.raises(InvalidMessageError, match="frameid"):
        validate_payload(
            "foxglove.PoseInFrame",
            {"timestamp": S.stamp(0), "frame_id": "w", "frameid": "w", "pose": S.pose_msg(0, 0, 0)},
        )


# --- writer and reader ------------------------------------------------------------------------


def test_round_trip_payloads_order_and_times(tmp_path):
    path = tmp_path / "run.mcap"
    written = _write_log(path, 40)
    read = list(iter_messages(path))
    # Log-time order; at one time, the scans' lane after the other messages, each in write order.
    written = sorted(written, key=lambda w: (w[1], TOPICS[w[0]] == "foxglove.LaserScan"))
    assert [(m.topic, m.log_time_ns) for m in read] == [(tp, t) for tp, t, _ in written]
    for m, (topic, t, payload) in zip(read, written, strict=True):
        assert m.schema_name == TOPICS[topic]
        assert m.data == _expected(topic, t, payload)
    times = [m.log_time_ns for m in read]
    assert times == sorted(times)
    # An independent reader (mcap's, through the summary index) sees the same three times.
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        n = 0
        for schema, channel, message in reader.iter_messages():
            assert schema.name == TOPICS[channel.topic]
            if schema.name == "foxglove.LaserScan":
                assert schema.encoding == channel.message_encoding == "protobuf"
                data = decode_laser_scan(message.data, schema.data)
            else:
                assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
                data = orjson.loads(message.data)
            assert message.publish_time == message.log_time
            if "timestamp" in data:
                ts = data["timestamp"]
                assert ts["sec"] * 10**9 + ts["nsec"] == message.log_time
            n += 1
        assert n == len(written)
        assert reader.get_summary().statistics.message_count == len(written)
    only = list(iter_messages(path, topics="/robot_1/truth"))
    assert len(only) == 40 and {m.topic for m in only} == {"/robot_1/truth"}


def test_every_message_validates_against_its_channel_schema(tmp_path):
    path = tmp_path / "run.mcap"
    written = _write_log(path, 30, validate=True)
    assert validate_log(path) == len(written)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    names = [s.name for s in summary.schemas.values()]
    assert sorted(names) == sorted(set(TOPICS.values())), "each schema is registered once"
    for s in summary.schemas.values():
        assert s.data == C.schema_bytes(s.name)


def test_validate_log_reports_a_non_finite_number_turned_null(tmp_path):
    path = tmp_path / "bad.mcap"
    det = S.detection_msg(
        "robot_2", "robot_1", Detection(True, DetectionReason.OK, 1.0, 0.1, 0.0, 1.0, 0.1, 0.0)
    )
    with Recorder(path) as rec:
        rec.register("/robot_2/detection", "snakeform.Detection")
        rec.write("/robot_2/detection", 0, det)
        rec.write("/robot_2/detection", DT_NS, {**det, "true_rho": math.inf})
    with pytest.raises(InvalidLogError, match="true_rho") as info:
        validate_log(path)
    assert info.value.total == 1
    with Recorder(tmp_path / "strict.mcap", validate=True) as rec:
        rec.register("/robot_2/detection", "snakeform.Detection")
        with pytest.raises(InvalidMessageError, match="true_rho"):
            rec.write("/robot_2/detection", 0, {**det, "true_rho": math.inf})
        assert rec.messages_written == 0


def test_no_nan_or_infinity_ever_reaches_the_file(tmp_path):
    path = tmp_path / "nan.mcap"
    with Recorder(path) as rec:
        rec.register("/robot_2/controller", "snakeform.ControllerDebug")
        rec.register("/robot_1/scan", "foxglove.LaserScan")
        ctrl = _tick_payloads(0)["/robot_2/controller"]
        rec.write("/robot_2/controller", 0, {**ctrl, "rho_o": math.inf, "alpha_o": math.nan})
        scan = _scan(0)
        scan.ranges[:10] = np.nan
        scan.ranges[10:20] = np.inf
        rec.write("/robot_1/scan", 0, S.laser_scan_msg(scan, "robot_1/base_link"))
    with open(path, "rb") as f:
        messages = [r for r in StreamReader(f).records if isinstance(r, Message)]
    assert len(messages) == 2
    for token in (b"NaN", b"Infinity", b"inf", b"nan"):
        assert token not in messages[0].data
    orjson.loads(messages[0].data)  # strict JSON
    ctrl_read, scan_read = [m.data for m in iter_messages(path)]
    assert orjson.loads(messages[0].data)["rho_o"] is None
    assert "rho_o" not in ctrl_read and "alpha_o" not in ctrl_read  # null reads as absent
    # A protobuf scan keeps its doubles as they are, and the validation refuses them.
    assert np.isnan(scan_read["ranges"][:10]).all() and np.isinf(scan_read["ranges"][10:20]).all()
    with pytest.raises(InvalidLogError, match="ranges: a non-finite number"):
        validate_log(path)


def test_metadata_and_attachments_round_trip(tmp_path):
    path = tmp_path / "meta.mcap"
    scenario = b"world: corridor\nrobots: 3\n"
    with Recorder(
        path,
        metadata={"scenario": {"name": "corridor", "seed": "7"}},
        attachments=[("scenario.yaml", "application/yaml", scenario)],
    ) as rec:
        rec.register("/robot_1/cmd", "snakeform.Command")
        rec.write("/robot_1/cmd", 0, S.command_msg("robot_1", Twist(1, 0), Twist(0.7, 0)))
        rec.add_metadata("result", {"status": "ok", "collisions": "0"})
        rec.add_attachment("final.json", "application/json", b'{"ok": true}', 5 * DT_NS)
        with pytest.raises(ValueError, match="already written"):
            rec.add_metadata("result", {"status": "again"})
        with pytest.raises(TypeError):
            rec.add_metadata("bad", {"seed": 7})
    info = read_summary_info(path)
    assert info.complete and info.profile == "snakeform"
    assert info.metadata == {
        "scenario": {"name": "corridor", "seed": "7"},
        "result": {"status": "ok", "collisions": "0"},
    }
    assert info.attachments == (
        ("scenario.yaml", "application/yaml", len(scenario)),
        ("final.json", "application/json", 12),
    )
    with open(path, "rb") as f:
        reader = make_reader(f)
        attachments = {
            a.name: (a.media_type, a.data, a.log_time) for a in reader.iter_attachments()
        }
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert attachments == {
        "scenario.yaml": ("application/yaml", scenario, 0),
        "final.json": ("application/json", b'{"ok": true}', 5 * DT_NS),
    }
    assert metadata["scenario"] == {"name": "corridor", "seed": "7"}


def test_summary_info_counts(tmp_path):
    path = tmp_path / "run.mcap"
    _write_log(path, 12)
    info = read_summary_info(path)
    assert info.message_count == 12 * len(TOPICS)
    assert info.start_time_ns == 0 and info.end_time_ns == 11 * DT_NS
    assert {c.topic: (c.schema_name, c.message_count) for c in info.channels} == {
        topic: (name, 12) for topic, name in TOPICS.items()
    }


def test_writer_refuses_out_of_order_times_and_misuse(tmp_path):
    path = tmp_path / "order.mcap"
    with Recorder(path) as rec:
        rec.register("/robot_1/cmd", "snakeform.Command")
        cmd = S.command_msg("robot_1", Twist(1, 0), Twist(1, 0))
        rec.write("/robot_1/cmd", 2 * DT_NS, cmd)
        rec.write("/robot_1/cmd", 2 * DT_NS, cmd)  # equal times are fine
        with pytest.raises(ValueError, match="log-time order"):
            rec.write("/robot_1/cmd", DT_NS, cmd)
        with pytest.raises(TypeError, match="integer"):
            rec.write("/robot_1/cmd", 0.06, cmd)
        with pytest.raises(ValueError, match="not registered"):
            rec.write("/robot_9/cmd", 3 * DT_NS, cmd)
        with pytest.raises(ValueError, match="unknown schema"):
            rec.register("/x", "foxglove.Nothing")
        assert rec.register("/robot_1/cmd", "snakeform.Command") == 1
        with pytest.raises(ValueError, match="registered with"):
            rec.register("/robot_1/cmd", "snakeform.Event")
        assert rec.messages_written == 2
    assert rec.closed
    rec.close()  # idempotent
    assert rec.bytes_written == path.stat().st_size
    with pytest.raises(ValueError, match="closed"):
        rec.write("/robot_1/cmd", 3 * DT_NS, cmd)
    with pytest.raises(InputError, match="already exists"):
        Recorder(path)
    with Recorder(path, overwrite=True):
        pass
    assert read_summary_info(path).message_count == 0


def test_flushed_data_is_on_disk_within_one_simulated_second(tmp_path):
    path = tmp_path / "live.mcap"
    rec = Recorder(path)
    rec.register("/robot_1/truth", "snakeform.RobotTruth")
    state = RobotState(Pose2D(0, 0, 0), Twist(0, 0))
    try:
        for i in range(200):  # 6 s
            t = i * DT_NS
            rec.write("/robot_1/truth", t, S.robot_truth_msg("robot_1", state))
            rec.maybe_flush(t)
            if i % 37 == 36:  # look at what a kill -9 would leave, now
                with pytest.warns(TruncatedMcapWarning):
                    on_disk = [m.log_time_ns for m in iter_messages(path)]
                assert on_disk == [k * DT_NS for k in range(len(on_disk))]
                assert t - on_disk[-1] < 1_000_000_000
    finally:
        rec.close()
    assert len(list(iter_messages(path, allow_truncated=False))) == 200


# --- crash safety, signals, salvage -----------------------------------------------------------

_CHILD_ENV = {**os.environ, "PYTHONPATH": str(REPO)}

_KILLED_CHILD = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    from snakeform.log.schemas import payloads as S
    from snakeform.log.writer import Recorder
    from snakeform.types import LidarScan, Pose2D, RobotState, Twist

    rec = Recorder(sys.argv[1], metadata={"scenario": {"name": "crash"}})
    rec.register("/robot_1/truth", "snakeform.RobotTruth")
    rec.register("/robot_1/scan", "foxglove.LaserScan")
    rec.register("/tf", "foxglove.FrameTransforms")
    rng = np.random.default_rng(0)
    for i in range(334):  # 10 simulated seconds at 0.03 s
        t = i * 30_000_000
        state = RobotState(Pose2D(0.01 * i, 0.0, 0.0), Twist(0.33, 0.0))
        rec.write("/robot_1/truth", t, S.robot_truth_msg("robot_1", state))
        ranges = rng.uniform(0.1, 30.0, 1081)
        scan = LidarScan(i * 0.03, -2.35, 0.0044, 0.1, 30.0, ranges, ranges < 30, ranges)
        rec.write("/robot_1/scan", t, S.laser_scan_msg(scan, "robot_1/base_link"))
        tf = S.frame_transform_msg(t, "robot_1/odom", "robot_1/base_link", 0.01 * i, 0, 0)
        rec.write("/tf", t, {"transforms": [tf]})
        rec.maybe_flush(t)
        if i == int(sys.argv[2]):
            os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_kill_9_loses_at_most_the_last_simulated_second(tmp_path):
    path = tmp_path / "cut.mcap"
    kill_tick = 260  # t = 7.8 s
    proc = subprocess.run(
        [sys.executable, "-c", _KILLED_CHILD, str(path), str(kill_tick)],
        env=_CHILD_ENV,
        capture_output=True,
        timeout=60,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    t_kill = kill_tick * DT_NS
    with pytest.warns(TruncatedMcapWarning, match="truncated"):
        read = list(iter_messages(path))
    by_topic: dict[str, list[int]] = {}
    for m in read:
        by_topic.setdefault(m.topic, []).append(m.log_time_ns)
    assert set(by_topic) == {"/robot_1/truth", "/robot_1/scan", "/tf"}
    for times in by_topic.values():
        assert times == [k * DT_NS for k in range(len(times))], "no gap before the cut"
        assert t_kill - 1_000_000_000 <= times[-1] <= t_kill
    with pytest.raises(InputError, match="truncated"):
        next(iter_messages(path, allow_truncated=False))

    out = tmp_path / "salvaged.mcap"
    report = salvage(path, out)
    assert not report.was_complete
    assert report.messages_recovered == len(read)
    assert report.last_log_time_ns == max(m.log_time_ns for m in read)
    assert report.channels_recovered == 3 and report.metadata_recovered == 1
    assert validate_log(out) == len(read)
    with open(out, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_summary().statistics.message_count == len(read)
        assert {m.name: m.metadata for m in reader.iter_metadata()} == {
            "scenario": {"name": "crash"}
        }
    assert [m.data for m in iter_messages(out)] == [m.data for m in read]


_SIGNALLED_CHILD = textwrap.dedent(
    """
    import sys, time
    from snakeform.log.schemas import payloads as S
    from snakeform.log.signals import Interrupted, graceful_signals
    from snakeform.log.writer import Recorder
    from snakeform.types import Twist

    try:
        with graceful_signals() as stop, Recorder(sys.argv[1]) as rec:
            rec.register("/robot_1/cmd", "snakeform.Command")
            for i in range(100_000):
                stop.check()
                t = i * 30_000_000
                rec.write("/robot_1/cmd", t, S.command_msg("robot_1", Twist(1, 0), Twist(1, 0)))
                rec.maybe_flush(t)
                if i == 50:
                    print("ready", flush=True)
                time.sleep(0.001)  # keeps the file small while the parent signals
    except Interrupted as exc:
        sys.exit(exc.exit_code)
    sys.exit(3)
    """
)


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_finishes_the_file_and_sets_the_exit_code(tmp_path, signum, code):
    path = tmp_path / "signalled.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", _SIGNALLED_CHILD, str(path)],
        env=_CHILD_ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert proc.stdout.readline().strip() == b"ready"
        proc.send_signal(signum)
        assert proc.wait(timeout=30) == code, proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    with open(path, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics.message_count >= 51
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        times = [m.log_time_ns for m in iter_messages(path, allow_truncated=False)]
    assert times == [k * DT_NS for k in range(summary.statistics.message_count)]


def test_graceful_signals_in_process():
    previous = signal.getsignal(signal.SIGINT)
    with graceful_signals() as stop:
        stop.check()  # nothing yet
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.requested and stop.signum == signal.SIGINT
        with pytest.raises(Interrupted) as info:
            stop.check()
        assert info.value.exit_code == 130
        with pytest.raises(Interrupted):  # a second signal does not wait for a check
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGINT) is previous


def _chunk_messages(path: Path) -> list[tuple[int, int, set[tuple[str, int]]]]:
    """(start, length, {(topic, log time) of its messages}) of every chunk, read with mcap's
    own code."""
    out = []
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            keys = {
                (summary.channels[r.channel_id].topic, r.log_time)
                for r in breakup_chunk(chunk, validate_crc=True)
                if isinstance(r, Message)
            }
            out.append((index.chunk_start_offset, index.chunk_length, keys))
    return out


def _chunk_message_counts(path: Path) -> list[tuple[int, int, int]]:
    """(start, length, messages) of every chunk, read with mcap's own code."""
    return [(start, length, len(keys)) for start, length, keys in _chunk_messages(path)]


def test_salvage_keeps_exactly_the_complete_chunks(tmp_path):
    src = tmp_path / "full.mcap"
    written = _write_log(src, 120, metadata={"scenario": {"name": "s"}})  # 3.6 s: 4 chunks
    chunks = _chunk_messages(src)
    assert len(chunks) >= 8  # both lanes' chunks of each span
    data = src.read_bytes()
    cuts = {20, len(data) - 1, len(data) - 30, len(data) - 200}
    for start, length, _ in chunks:
        cuts |= {start + 5, start + length // 2, start + length - 1, start + length}
    all_messages = list(iter_messages(src))
    for cut in sorted(cuts):
        cut_path = tmp_path / f"cut_{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        kept = set().union(*(keys for start, length, keys in chunks if start + length <= cut))
        expected = [m for m in all_messages if (m.topic, m.log_time_ns) in kept]
        out = tmp_path / f"salvaged_{cut}.mcap"
        if not expected:  # in the header or before the first whole chunk: no file written
            with pytest.raises(InputError, match="nothing to salvage"):
                salvage(cut_path, out)
            assert not out.exists()
            continue
        report = salvage(cut_path, out)
        assert not report.was_complete
        assert report.messages_recovered == len(expected), cut
        assert validate_log(out, every=50) == len(expected)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            recovered = [m.data for m in iter_messages(out, allow_truncated=False)]
        assert recovered == [m.data for m in expected]
        assert report.last_log_time_ns == expected[-1].log_time_ns
        assert read_summary_info(out).metadata == {"scenario": {"name": "s"}}  # no gap named
    report = salvage(src, tmp_path / "again.mcap")
    assert report.was_complete and report.messages_recovered == len(written)


def test_a_corrupt_chunk_is_skipped_and_reported(tmp_path):
    src = tmp_path / "full.mcap"
    _write_log(src, 100)
    chunks = _chunk_message_counts(src)
    start, length, lost = chunks[1]
    data = bytearray(src.read_bytes())
    data[start + length // 2] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(DamagedMcapWarning, match=f"chunk at byte {start}"):
        n = sum(1 for _ in iter_messages(bad))
    assert n == 100 * len(TOPICS) - lost
    report = salvage(bad, tmp_path / "fixed.mcap")
    assert report.was_complete and len(report.damaged_chunks) == 1
    assert report.messages_recovered == n
    assert validate_log(tmp_path / "fixed.mcap") == n
    # The salvaged file is whole again: its salvage record says what is missing inside it,
    # and so does a salvage of that file.
    with open(src, "rb") as f:
        f.seek(start + 9)
        chunk = Chunk.read(ReadDataStream(f))
    (span,) = lost_spans(read_summary_info(tmp_path / "fixed.mcap").metadata)
    assert (span.start_s, span.end_s) == (
        chunk.message_start_time / 1e9,
        chunk.message_end_time / 1e9,
    )
    keys = next(keys for at, _, keys in _chunk_messages(src) if at == start)
    assert span.topics == tuple(sorted({topic for topic, _ in keys}))
    assert span.holds(["/other", span.topics[0]]) and not span.holds(["/other"])
    again = salvage(tmp_path / "fixed.mcap", tmp_path / "again.mcap")
    assert again.damaged_chunks == () and again.lost == (span,)
    assert lost_spans(read_summary_info(tmp_path / "again.mcap").metadata) == (span,)


def test_salvage_of_a_file_without_a_whole_message_writes_nothing(tmp_path):
    src = tmp_path / "full.mcap"
    _write_log(src, 100, metadata={"scenario": {"name": "s"}})
    first_chunk = _chunk_messages(src)[0][0]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(src.read_bytes()[: first_chunk + 5])  # schemas, channels, metadata: no chunk
    assert read_summary_info(cut, scan_cut=False).metadata == {"scenario": {"name": "s"}}
    with pytest.raises(InputError, match="no message survives"):
        salvage(cut, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()


def test_a_chunk_changed_where_zstd_still_decodes_is_caught_by_its_checksum(tmp_path):
    # Incompressible payloads go into zstd's raw blocks, where a flipped byte still decodes:
    # the chunk's CRC is 0 (not computed), so the frame's XXH64 is what catches it.
    src = tmp_path / "noise.mcap"
    rng = np.random.default_rng(4)
    with Recorder(src) as rec:
        rec.register("/noise", "foxglove.Log")
        for i in range(60):
            rec.write("/noise", i * DT_NS, rng.bytes(4000))
            rec.maybe_flush(i * DT_NS)
    chunks = _chunk_message_counts(src)
    start, length, lost = chunks[1]
    with open(src, "rb") as f:
        f.seek(start + 9)
        assert Chunk.read(ReadDataStream(f)).uncompressed_crc == 0
    data = bytearray(src.read_bytes())
    data[start + length // 2] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    report = salvage(bad, tmp_path / "fixed.mcap")
    assert len(report.damaged_chunks) == 1 and "checksum" in report.damaged_chunks[0].lower()
    assert report.messages_recovered == 60 - lost
    with open(bad, "rb") as f, pytest.raises(zstandard.ZstdError, match="checksum"):
        for _ in make_reader(f).iter_messages():
            pass


def test_the_scanner_reads_ahead_in_file_order_and_skips_what_the_caller_drops(tmp_path):
    # A channel registered mid-run writes its record between two chunks: it must come after
    # the messages of the chunk before it (decompressed ahead) and before those of the next.
    src = tmp_path / "late.mcap"
    with Recorder(src) as rec:
        rec.register("/a", "foxglove.Log")
        for i in range(90):
            if i == 40:
                rec.register("/b", "foxglove.Log")
            topics = ("/a", "/b") if i >= 40 else ("/a",)
            for topic in topics:
                rec.write(topic, i * DT_NS, {"level": 2, "message": f"{topic} {i}"})
            rec.maybe_flush(i * DT_NS)
    assert len(_chunk_message_counts(src)) >= 4

    def kind(r):
        return (type(r).__name__, getattr(r, "channel_id", None), getattr(r, "log_time", None))

    with open(src, "rb") as f:
        records = [kind(r) for r in StreamReader(f, emit_chunks=False).records]
    data = records[: records.index(("DataEnd", None, None))]  # the summary repeats some
    status = ScanStatus()
    got = [kind(r) for r in scan_records(src, status)]
    assert got == [k for k in data if k[0] in ("Header", "Schema", "Channel", "Message")]
    assert [k[0] for k in got].count("Channel") == 2
    assert status.complete and not status.damaged_chunks
    skip: set[int] = set()
    kept = []
    for r in scan_records(src, ScanStatus(), skip):
        if isinstance(r, Channel) and r.topic == "/b":
            skip.add(r.id)
        elif isinstance(r, Message):
            kept.append(r.channel_id)
    assert len(kept) == 90 and len(set(kept)) == 1


def test_scans_have_chunks_of_their_own_and_reads_merge_the_lanes_by_log_time(tmp_path):
    path = tmp_path / "lanes.mcap"
    written = _write_log(path, 120)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    scan_ids = {c.id for c in summary.channels.values() if c.topic == "/robot_1/scan"}
    lanes = [set(index.message_index_offsets) <= scan_ids for index in summary.chunk_indexes]
    assert lanes.count(True) == lanes.count(False) >= 4
    # Each span's chunk of the other messages, then its scans' over the same span.
    for a, b in zip(summary.chunk_indexes[::2], summary.chunk_indexes[1::2], strict=True):
        assert not set(a.message_index_offsets) & scan_ids
        assert set(b.message_index_offsets) == scan_ids
        assert (a.message_start_time, a.message_end_time) == (
            b.message_start_time,
            b.message_end_time,
        )
    read = list(iter_messages(path))
    times = [m.log_time_ns for m in read]
    assert times == sorted(times)
    for topic in TOPICS:
        assert [m.log_time_ns for m in read if m.topic == topic] == [
            t for tp, t, _ in written if tp == topic
        ]
    validate_log(path, every=40)  # log times never go back, in the scanner's order


def test_a_read_without_scans_leaves_their_chunks_compressed(tmp_path, monkeypatch):
    from snakeform.log import scanner

    path = tmp_path / "lanes.mcap"
    _write_log(path, 120)
    chunks = _chunk_messages(path)
    opened: list[int] = []
    decompress = scanner._decompress

    def counted(chunk):
        opened.append(chunk.uncompressed_size)
        return decompress(chunk)

    monkeypatch.setattr(scanner, "_decompress", counted)
    others = [t for t in TOPICS if t != "/robot_1/scan"]
    assert len(list(iter_messages(path, others))) == 120 * len(others)
    n_scan_chunks = sum(all(k[0] == "/robot_1/scan" for k in keys) for _, _, keys in chunks)
    assert len(opened) == len(chunks) - n_scan_chunks
    opened.clear()
    assert len(list(iter_messages(path))) == 120 * len(TOPICS)
    assert len(opened) == len(chunks)
    # Cut after the first message index of the last span's chunk of the other messages: the
    # channels of the indexes cut off are not known, so that chunk is opened, though the one
    # index read names only a channel not wanted.
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    last = summary.chunk_indexes[-2]
    first = min(last.message_index_offsets.values())
    data = path.read_bytes()
    assert data[first] == 0x07  # a message index record
    end = first + 9 + struct.unpack_from("<Q", data, first + 1)[0]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: end + 2])
    opened.clear()
    with pytest.warns(TruncatedMcapWarning):
        truth = list(iter_messages(cut, "/robot_1/truth"))
    assert [m.log_time_ns for m in truth] == [i * DT_NS for i in range(120)]
    assert len(opened) == len(chunks) - n_scan_chunks


def test_not_mcap_or_empty_input_raises_input_error(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    text = tmp_path / "notes.mcap"
    text.write_text("this is not an MCAP file at all\n")
    for path, reason in (
        (empty, "empty"),
        (text, "bad magic"),
        (tmp_path / "none.mcap", "file not found"),
    ):
        with pytest.raises(InputError, match=reason) as info:
            salvage(path, tmp_path / "out.mcap")
        assert info.value.source == str(path) and info.value.field == ""
        with pytest.raises(InputError, match=reason):
            next(iter_messages(path))
        with pytest.raises(InputError, match=reason):
            read_summary_info(path)
    assert not (tmp_path / "out.mcap").exists()
    src = tmp_path / "ok.mcap"
    _write_log(src, 2)
    with pytest.raises(InputError, match="differ"):
        salvage(src, src)
