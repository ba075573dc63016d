"""A real run's scans are Foxglove's protobuf foxglove.LaserScan, and logs written before, with
JSON scans, read as before: the same tables within one range quantum, the same summary, the
same export, and both validate."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from google.protobuf import descriptor_pb2
from logfixtures import json_scans_copy, real_log
from mcap.reader import make_reader

from snakeform.analysis import export, read_tables, summarize
from snakeform.log.reader import read_summary_info
from snakeform.log.schemas.catalogue import SCHEMA_NAMES, encodings
from snakeform.log.schemas.payloads import RANGE_QUANTUM_M
from snakeform.log.validate import validate_log

log = pytest.fixture(scope="module")(real_log)

# Foxglove's published foxglove.LaserScan.proto: field -> (number, type, label, type name).
_D = descriptor_pb2.FieldDescriptorProto
FOXGLOVE_LASER_SCAN = {
    "timestamp": (1, _D.TYPE_MESSAGE, _D.LABEL_OPTIONAL, ".google.protobuf.Timestamp"),
    "frame_id": (2, _D.TYPE_STRING, _D.LABEL_OPTIONAL, ""),
    "pose": (3, _D.TYPE_MESSAGE, _D.LABEL_OPTIONAL, ".foxglove.Pose"),
    "start_angle": (4, _D.TYPE_DOUBLE, _D.LABEL_OPTIONAL, ""),
    "end_angle": (5, _D.TYPE_DOUBLE, _D.LABEL_OPTIONAL, ""),
    "ranges": (6, _D.TYPE_DOUBLE, _D.LABEL_REPEATED, ""),
    "intensities": (7, _D.TYPE_DOUBLE, _D.LABEL_REPEATED, ""),
}


@pytest.fixture(scope="module")
def old_log(log, tmp_path_factory):
    return json_scans_copy(log, tmp_path_factory.mktemp("old") / "json-scans.mcap")


def test_a_runs_scans_are_foxglove_protobuf_laserscans(log):
    assert [n for n in SCHEMA_NAMES if encodings(n) != ("json", "jsonschema")] == [
        "foxglove.LaserScan"
    ]
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    scans = [c for c in summary.channels.values() if c.topic.endswith("/scan")]
    assert len(scans) == 3
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        if channel in scans:
            assert (channel.message_encoding, schema.encoding) == ("protobuf", "protobuf")
            assert schema.name == "foxglove.LaserScan"  # the message's full name, as Foxglove asks
        else:
            assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema")
    schema = summary.schemas[scans[0].schema_id]
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data).file
    laser = next(f for f in files if f.package == "foxglove" and f.name.endswith("LaserScan.proto"))
    (message,) = [m for m in laser.message_type if m.name == "LaserScan"]
    fields = {f.name: (f.number, f.type, f.label, f.type_name) for f in message.field}
    assert fields == FOXGLOVE_LASER_SCAN
    assert {f.name for f in files} >= {"foxglove/Pose.proto", "google/protobuf/timestamp.proto"}
    assert validate_log(log, every=25) > 0


def _scan_table(path):
    return read_tables(path, ["/robot_1/scan"], arrays="keep")["/robot_1/scan"]


def test_old_json_scan_logs_read_as_before(log, old_log):
    assert read_summary_info(old_log).decodable_topics() == read_summary_info(log).json_topics() | {
        f"/robot_{k}/scan": "foxglove.LaserScan" for k in range(3)
    }
    assert validate_log(old_log, every=25) == validate_log(log, every=25)
    new, old = _scan_table(log), _scan_table(old_log)
    assert new["ranges"].shape == old["ranges"].shape == (len(new["time_ns"]), 1081)
    gap = np.abs(new["ranges"] - old["ranges"])
    assert gap.max() <= RANGE_QUANTUM_M and gap.max() > 0
    assert np.array_equal(new["intensities"], old["intensities"])
    for name in set(new.columns) - {"ranges", "intensities"}:
        assert np.array_equal(new[name], old[name]), name
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a, b = summarize(log), summarize(old_log)
    assert dataclasses.replace(a, run={}) == dataclasses.replace(b, run={})


def test_old_and_new_logs_export_the_same_files(log, old_log, tmp_path):
    new = export(log, tmp_path / "new", "npz", arrays="keep")
    old = export(old_log, tmp_path / "old", "npz", arrays="keep")
    assert [f.path.name for f in new.files] == [f.path.name for f in old.files]
    with np.load(new.files[0].path.parent / "robot_2.scan.npz") as n:
        with np.load(old.files[0].path.parent / "robot_2.scan.npz") as o:
            assert sorted(n.files) == sorted(o.files)
            assert np.abs(n["ranges"] - o["ranges"]).max() <= RANGE_QUANTUM_M
