"""/robot_K/trail: a follower's remembered trail in the log, checked against the controller's own
memory in short real runs (kinematic, 2 followers, 6-10 s), against Foxglove's SceneUpdate as
foxglove-sdk defines it, and through ``snakeform export``."""

from __future__ import annotations

import csv
import math

import foxglove.messages as fm
import numpy as np
import orjson
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from logfixtures import logged_records

from snakeform import analysis as A
from snakeform.agents.avoidance import Region
from snakeform.agents.corner_trail import NEAR_WALL, corner_command
from snakeform.agents.follower import FollowerMemory, FollowerState, follower_step
from snakeform.agents.follower_config import FIXES, FollowerConfig
from snakeform.agents.params import FollowerParams
from snakeform.agents.tracking import tracking_command
from snakeform.agents.trail import Trail, trail_command, trail_step
from snakeform.log.format import encode_payload
from snakeform.log.reader import iter_messages, read_summary_info
from snakeform.log.scene import follower_colour
from snakeform.log.trails import TrailPublisher, trail_deletion, trail_scene
from snakeform.log.validate import validate_log, validate_payload
from snakeform.types import NO_OBSTACLE, Detection, DetectionReason, Measurement, Pose2D

FOLLOWERS = 2
# A right-angle turn, so that the trail bends and its oldest points are dropped behind.
ROUTE = [[2.5, 0.0], [2.5, 4.0]]


def _run(make_scenario, path, duration_s=6.0, **controller):
    """A short logged run, stepped by hand: (its records, the log)."""
    sc = make_scenario(
        duration_s=duration_s,
        formation={"followers": FOLLOWERS},
        leader={"start": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}, "route": ROUTE},
        **controller,
    )
    records = logged_records(sc, path)
    return records, path


def _mm(points):
    return [[round(x, 3), round(y, 3)] for x, y in points]


def _logged(path, k):
    """[(log time ns, the message)] of /robot_k/trail."""
    return [(m.log_time_ns, m.data) for m in iter_messages(path, f"/robot_{k}/trail")]


def _changes(records, k):
    """[(t_ns, trail, target)] of the ticks whose memory's trail points differ from the last
    tick's (the first trail included)."""
    out, last = [], None
    for r in records:
        out_k = r.followers.get(k)
        trail = None if out_k is None else out_k.memory.trail
        points = None if trail is None else trail.points
        if points != last:
            out.append((r.t_ns, trail, out_k.debug.trail_target))
            last = points
    return out


def _check_against_memory(records, path):
    """Every follower's logged trail, message by message, against its memory: a message exactly
    at each tick the trail changed, the strip its points in robot_K/odom, the sphere its target."""
    for k in range(1, FOLLOWERS + 1):
        logged, changes = _logged(path, k), _changes(records, k)
        assert [t for t, _ in logged] == [t for t, _, _ in changes]
        for (_, msg), (_, trail, target) in zip(logged, changes, strict=True):
            assert msg["deletions"] == []
            (entity,) = msg["entities"]
            assert entity["frame_id"] == f"robot_{k}/odom" and entity["id"] == f"robot_{k}/trail"
            assert entity["frame_locked"] is True
            (strip,) = entity["lines"]
            assert strip["type"] == 0  # LINE_STRIP
            assert [[p["x"], p["y"]] for p in strip["points"]] == _mm(trail.points)
            rgb = follower_colour(k).lstrip("#")
            assert round(255 * strip["color"]["r"]) == int(rgb[:2], 16)
            spheres = [
                [s["pose"]["position"]["x"], s["pose"]["position"]["y"]] for s in entity["spheres"]
            ]
            assert spheres == ([] if target is None else _mm([target]))
        final = records[-1].followers[k].memory.trail
        assert [[p["x"], p["y"]] for p in logged[-1][1]["entities"][0]["lines"][0]["points"]] == (
            _mm(final.points)
        )
    return logged


@pytest.fixture
def trail_run(make_scenario, tmp_path_factory):
    """The trail chain's run, made once for the module's tests."""
    path = tmp_path_factory.getbasetemp() / "trail-chain.mcap"
    if path not in _CACHE:
        _CACHE[path] = _run(make_scenario, path, 10.0, controller={"tracking": "trail"})
    return _CACHE[path]


_CACHE: dict = {}


def test_a_trail_chain_logs_each_followers_trail_when_it_changes(trail_run):
    records, path = trail_run
    _check_against_memory(records, path)
    ticks = len(records)
    for k in range(1, FOLLOWERS + 1):
        logged = _logged(path, k)
        # Tracking along the trail: every message marks the target, and the trail changes on a
        # minority of the ticks, by points added ahead and points dropped behind.
        assert all(len(m["entities"][0]["spheres"]) == 1 for _, m in logged)
        assert 10 < len(logged) < ticks / 3, len(logged)
        strips = [m["entities"][0]["lines"][0]["points"] for _, m in logged]
        added = sum(b[-1] != a[-1] for a, b in zip(strips[:-1], strips[1:], strict=True))
        dropped = sum(b[0] != a[0] for a, b in zip(strips[:-1], strips[1:], strict=True))
        assert added > 10 and dropped > 5, (added, dropped)
        for _, m in logged:
            validate_payload("foxglove.SceneUpdate", m)
    assert validate_log(path, every=50) > 0


def test_law_9_without_corner_trail_logs_no_trail(make_scenario, tmp_path):
    fixes = [f for f in FIXES if f != "corner_trail"]
    records, path = _run(make_scenario, tmp_path / "paper.mcap", follower={"fixes": fixes})
    assert all(f.memory.trail is None for r in records for f in r.followers.values())
    channels = {c.topic: c.schema_name for c in read_summary_info(path).channels}
    for k in range(1, FOLLOWERS + 1):
        assert channels[f"/robot_{k}/trail"] == "foxglove.SceneUpdate"
        assert _logged(path, k) == []


def test_law_9_with_corner_trail_logs_its_sightings(make_scenario, tmp_path):
    # The paper's controller with the one fix: the sightings are kept, and logged, though on an
    # open floor the trail never steers (no region TF or SF), so no target is drawn.
    controller = {"preset": "paper"}
    records, path = _run(
        make_scenario,
        tmp_path / "corner.mcap",
        controller=controller,
        follower={"fixes": ["corner_trail"]},
    )
    _check_against_memory(records, path)
    for k in range(1, FOLLOWERS + 1):
        logged = _logged(path, k)
        assert len(logged) > 10
        assert all(m["entities"][0]["spheres"] == [] for _, m in logged)


def test_the_target_drawn_is_the_one_the_trail_law_steered_by():
    p = FollowerParams.paper()
    trail = Trail(((0.0, 0.0), (0.5, 0.0), (1.0, 0.2)), (1.0, 0.2))
    pose, seen = Pose2D(0.1, 0.05, 0.0), (1.5, 0.3)
    rho, alpha = math.hypot(1.4, 0.25), math.atan2(0.25, 1.4)
    terms = trail_command(trail, seen, pose, rho, alpha, p)
    assert terms.target == pytest.approx((0.1, 0.0))  # the trail's point nearest the follower
    law_9 = tracking_command(rho, alpha, p)
    assert corner_command(law_9, Region.NONE, trail, seen, pose, rho, alpha, p) == (
        law_9,
        trail,
        None,
    )
    for region in NEAR_WALL:
        got = corner_command(law_9, region, trail, seen, pose, rho, alpha, p)
        assert got == (terms.command, terms.trail, terms.target)
    # Through the follower's step in trail tracking: the debug's target is trail_command's.
    hold = FollowerMemory(FollowerState.TRACKING, None, 0, None, 0.0, None, Region.NONE, trail)
    seen_now = Detection(True, DetectionReason.OK, rho, alpha, 0.0, rho, alpha, 0.0)
    cfg = FollowerConfig(tracking="trail")
    out = follower_step(Measurement(0.0, seen_now, NO_OBSTACLE, pose), hold, p, cfg, 0.03)
    step = trail_step(trail, pose, rho, alpha, True, pose, p)
    assert out.debug.trail_target == step.target and out.memory.trail == step.trail
    paper = follower_step(
        Measurement(0.0, seen_now, NO_OBSTACLE, pose), hold, p, FollowerConfig(), 0.03
    )
    assert paper.debug.trail_target is None  # law (9) steered: no region TF or SF last tick


def test_the_publisher_writes_on_change_and_deletes_a_cleared_trail():
    pub = TrailPublisher(["robot_0", "robot_1"])
    trail = Trail(((0.0, 0.0), (1.0, 0.0)), (1.0, 0.0))
    assert pub.update(0, 1, None, None) is None  # nothing kept, nothing drawn: no message
    first = orjson.loads(pub.update(10, 1, trail, (0.5, 0.0)))
    assert first == orjson.loads(
        orjson.dumps(trail_scene(10, "robot_1", 1, trail.points, (0.5, 0.0)))
    )
    moved_target = Trail(trail.points, (1.05, 0.0), (1.05, 0.0, 1))
    assert pub.update(20, 1, moved_target, (0.6, 0.0)) is None  # same points: no message
    longer = trail.extended((1.2, 0.0))
    assert orjson.loads(pub.update(30, 1, longer, None))["entities"][0]["spheres"] == []
    gone = orjson.loads(pub.update(40, 1, None, None))
    assert gone == {
        "deletions": [{"timestamp": {"sec": 0, "nsec": 40}, "type": 0, "id": "robot_1/trail"}],
        "entities": [],
    }
    assert pub.update(50, 1, None, None) is None
    assert pub.update(60, 1, longer, None) is not None  # drawn again after the deletion
    validate_payload("foxglove.SceneUpdate", gone)
    validate_payload("foxglove.SceneUpdate", first)


def test_the_publishers_bytes_are_the_reference_scenes_through_every_kind_of_change():
    # The publisher reuses the last message's point texts; whatever the change (points dropped
    # behind, added ahead, taken back by a predecessor backing up, a new trail, a point put in
    # the middle), its bytes are those of trail_scene's dict, rounding included.
    rng = np.random.default_rng(0)
    pub = TrailPublisher(["robot_0", "robot_1"])

    def point():
        return tuple(float(v) for v in rng.uniform(-5.0, 5.0, 2))

    points = ((-0.0004, 0.0005), (1.0005, -2.0015))  # a signed zero, halves at the 4th digit
    kinds = set()
    for i in range(600):
        target = None if i % 3 else point()
        message = pub.update(i, 1, Trail(points, points[-1]), target)
        assert message == encode_payload(trail_scene(i, "robot_1", 1, points, target)), i
        r = rng.random()
        if r < 0.3 and len(points) > 1:
            kind, points = "drop", points[int(rng.integers(1, min(3, len(points) - 1) + 1)) :]
        elif r < 0.4 and len(points) > 2:
            kind, points = "back", points[: -int(rng.integers(1, len(points) - 1))] + (point(),)
        elif r < 0.43:
            kind, points = "new", tuple(point() for _ in range(int(rng.integers(1, 6))))
        elif r < 0.46 and len(points) > 2:
            kind, points = "middle", points[:2] + (point(),) + points[2:]
        else:
            kind, points = "add", (points + (point(),))[-100:]
        kinds.add(kind)
    assert kinds == {"drop", "back", "new", "middle", "add"}


# foxglove-sdk's message classes by the JSON key that holds them, and the enums by value.
_SDK = {
    "deletions": fm.SceneEntityDeletion,
    "entities": fm.SceneEntity,
    "timestamp": fm.Timestamp,
    "lifetime": fm.Duration,
    "metadata": fm.KeyValuePair,
    "lines": fm.LinePrimitive,
    "spheres": fm.SpherePrimitive,
    "pose": fm.Pose,
    "position": fm.Vector3,
    "orientation": fm.Quaternion,
    "points": fm.Point3,
    "color": fm.Color,
    "colors": fm.Color,
    "size": fm.Vector3,
}
_ENUMS = {
    "lines": {
        int(e): e for e in (fm.LinePrimitiveLineType.LineStrip, fm.LinePrimitiveLineType.LineLoop)
    },
    "deletions": {
        int(e): e for e in (fm.SceneEntityDeletionType.MatchingId, fm.SceneEntityDeletionType.All)
    },
}


def _sdk(cls, doc, enum=None):
    """doc (a decoded JSON message) built as foxglove-sdk's ``cls``: a key the SDK does not
    know raises TypeError."""
    kw = {}
    for key, value in doc.items():
        if key == "type" and enum is not None:
            kw[key] = enum[value]
        elif isinstance(value, list) and value and key in _SDK:
            kw[key] = [_sdk(_SDK[key], v, _ENUMS.get(key)) for v in value]
        elif isinstance(value, list):
            if value:
                kw[key] = value
        elif isinstance(value, dict):
            kw[key] = _sdk(_SDK[key], value)
        else:
            kw[key] = value
    return cls(**kw)


def _same(doc, msg, where=""):
    """The JSON doc and the protobuf message hold the same values, key by key."""
    for key, value in doc.items():
        got = getattr(msg, key)
        if key in ("timestamp", "lifetime"):
            assert (got.seconds, got.nanos) == (value["sec"], value["nsec"]), where + key
        elif isinstance(value, dict):
            _same(value, got, f"{where}{key}.")
        elif isinstance(value, list):
            assert len(got) == len(value), where + key
            for i, (v, g) in enumerate(zip(value, got, strict=True)):
                _same(v, g, f"{where}{key}[{i}].")
        else:
            assert got == value, where + key


def test_logged_trails_are_foxglove_scene_updates_as_foxglove_sdk_defines_them(trail_run):
    _, path = trail_run
    schema = fm.SceneUpdate.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(bytes(schema.data)).file:
        pool.Add(f)
    message = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.SceneUpdate"))
    logged = _logged(path, 1)
    pub = TrailPublisher(["robot_0", "robot_1"])
    pub.update(0, 1, Trail(((0.0, 0.0), (1.0, 0.0)), (1.0, 0.0)), None)
    deletion = orjson.loads(pub.update(1, 1, None, None))
    for doc in [m for _, m in logged[:3]] + [logged[-1][1], deletion, trail_deletion(5, "robot_2")]:
        data = _sdk(fm.SceneUpdate, doc).encode()
        decoded = message.FromString(data)
        _same(doc, decoded)


def test_export_writes_the_trail_as_a_table_of_scene_updates(trail_run, tmp_path):
    _, path = trail_run
    result = A.export(path, tmp_path, "csv", ["/robot_1/trail"])
    (written,) = result.files
    logged = _logged(path, 1)
    assert written.path.name == "robot_1.trail.csv" and written.rows == len(logged)
    with open(written.path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["time_ns"]) for r in rows] == [t for t, _ in logged]
    assert {r["robot"] for r in rows} == {"robot_1"}
    assert [orjson.loads(r["entities"]) for r in rows] == [m["entities"] for _, m in logged]
