"""The followers' byte templates write what the dict paths would: FollowerMessageEncoder's
detection, measurement and controller bytes and SonarEncoder's pings against orjson of
detection_msg, measurement_msg, controller_msg and sonar_msg with the recorder's timestamp,
over values of every kind (None, +-inf, NaN, exponents, float32); a measurement that cannot be
logged still raises measurement_msg's error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snakeform.agents.avoidance import Region
from snakeform.agents.follower import FollowerDebug, FollowerState, PathDebug
from snakeform.log.format import encode_payload
from snakeform.log.messages import controller_msg, sonar_msg
from snakeform.log.scene import (
    SonarSceneEncoder,
    round_as_python,
    sonar_scene,
    world_scene,
    world_scene_encoder,
)
from snakeform.log.schemas.followers import FollowerMessageEncoder, SonarEncoder
from snakeform.log.schemas.measurement import measurement_msg
from snakeform.log.schemas.payloads import detection_msg, stamp
from snakeform.log.schemas.templates import template, texts
from snakeform.types import (
    Detection,
    DetectionReason,
    Measurement,
    Obstacle,
    Pose2D,
    SonarReading,
    Twist,
)

NAMES = ["robot_0", "robot_1", "robot_2", "robot_3"]
LEADERS = [None, "robot_0", "robot_1", "robot_2"]
DT = 0.03
SPECIALS = [0.0, -0.0, 1e-7, -3.5e-12, 123456.789, 1e16, 2.0, -1.0, math.pi]


def _values(rng, n):
    """The specials first (a test takes fewer than n values), then n normals."""
    return iter(SPECIALS * 2 + list(rng.normal(0.0, 5.0, n)))


def _detection(it, visible):
    if not visible:
        return Detection(False, DetectionReason.OCCLUDED, None, None, None, 3.0, -0.25, next(it))
    return Detection(True, DetectionReason.OK, next(it), next(it), next(it), 1.0, 0.5, next(it))


def _debug(it, k):
    path = PathDebug(*(next(it) for _ in range(6))) if k % 2 else None
    rho_o = math.inf if k == 2 else next(it)
    return FollowerDebug(
        state=FollowerState.PATH_FOLLOWING if path else FollowerState.TRACKING,
        region=Region.TF,
        rho_o=rho_o,
        alpha_o=next(it),
        rho=None if k == 3 else next(it),
        alpha=np.float32(0.1) if k == 1 else next(it),
        b_rho=math.nan if k == 3 else next(it),
        b_alpha=next(it),
        grad_b_rho=next(it),
        grad_b_alpha=-math.inf,
        nominal=Twist(next(it), next(it)),
        path=path,
        missed_frames=k,
        recovery_phase="look_back" if k == 3 else None,
    )


def test_follower_messages_are_the_dict_paths_bytes():
    rng = np.random.default_rng(3)
    enc = FollowerMessageEncoder(NAMES, LEADERS, DT)
    for t in (0, 30_000_000, 12_345_678_901):
        it = _values(rng, 120)
        dets = {1: _detection(it, True), 2: _detection(it, False)}
        meas = {
            k: Measurement(
                next(it),
                dets.get(k),
                Obstacle(math.inf if k == 3 else next(it), next(it)),
                Pose2D(next(it), next(it), next(it)),
                math.inf if k == 1 else next(it),
            )
            for k in (1, 2, 3)
        }
        debug = {k: (_debug(it, k), Twist(next(it), next(it)), Twist(0.5, -1.0)) for k in (1, 2, 3)}
        got = enc.encode(t, dets, meas, debug)
        ts = stamp(t)
        for k in (1, 2, 3):
            det = dets.get(k)
            want = (
                None
                if det is None
                else encode_payload({"timestamp": ts, **detection_msg(NAMES[k], LEADERS[k], det)}),
                encode_payload({"timestamp": ts, **measurement_msg(NAMES[k], meas[k], DT)}),
                encode_payload(
                    {"timestamp": ts, **controller_msg(NAMES[k], LEADERS[k], *debug[k])}
                ),
            )
            assert got[k] == want
    # Absent fields are left out, never null (the open-source viewers cannot type a null).
    assert not any(b"null" in m for row in got.values() for m in row if m is not None)
    assert b'"front"' not in got[1][1] and b'"path"' not in got[2][2]
    assert b'"grad_b_alpha"' not in got[1][2] and b'"rho_o"' not in got[2][2]
    assert b'"rho"' not in got[2][0] and b'"recovery_phase":"look_back"' in got[3][2]


def test_a_null_that_cannot_be_left_out_writes_the_dict_paths_bytes():
    # A non-finite command or truth is no absent field: both paths write it null (validation
    # then refuses it), and the optional fields of the same message are still left out.
    rng = np.random.default_rng(5)
    enc = FollowerMessageEncoder(NAMES, LEADERS, DT)
    it = _values(rng, 60)
    det = Detection(False, DetectionReason.OCCLUDED, None, None, None, math.nan, 0.1, 0.2)
    d, raw = _debug(it, 2), Twist(math.nan, 0.0)
    got = enc.encode(0, {1: det}, {}, {1: (d, raw, raw)})[1]
    ts = stamp(0)
    assert got[0] == encode_payload({"timestamp": ts, **detection_msg(NAMES[1], "robot_0", det)})
    assert got[2] == encode_payload(
        {"timestamp": ts, **controller_msg(NAMES[1], "robot_0", d, raw, raw)}
    )
    assert b'"true_rho":null' in got[0] and b'"rho"' not in got[0]
    assert b'"v":null' in got[2] and b'"rho_o"' not in got[2]


def test_a_measurement_that_cannot_be_logged_raises_what_measurement_msg_raises():
    enc = FollowerMessageEncoder(NAMES, LEADERS, DT)
    bad = Measurement(1.0, None, Obstacle(-math.inf, 0.0), Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"Obstacle\.rho_o: cannot log -inf"):
        enc.encode(0, {}, {1: bad}, {})
    # +inf means nothing in range for rho_o and front only: odometry, times and bearings are
    # always finite, and their schema requires them
    for bad, field in (
        (
            Measurement(1.0, None, Obstacle(1.0, math.inf), Pose2D(0.0, 0.0, 0.0)),
            "Obstacle.alpha_o",
        ),
        (Measurement(1.0, None, Obstacle(1.0, 0.0), Pose2D(0.0, 0.0, math.inf)), "Pose2D.theta"),
        (Measurement(math.inf, None, Obstacle(1.0, 0.0), Pose2D(0.0, 0.0, 0.0)), "Measurement.t_s"),
    ):
        with pytest.raises(ValueError, match=rf"{field}: cannot log inf"):
            enc.encode(0, {}, {1: bad}, {})
        with pytest.raises(ValueError, match=rf"{field}: cannot log inf"):
            measurement_msg("robot_1", bad, DT)


def test_sonar_pings_are_the_dict_paths_bytes():
    rng = np.random.default_rng(5)
    mounts = [(0.1 * i, -0.05 * i, 0.3 * i - 1.0) for i in range(8)]
    limits = (0.26, 0.1, 5.0)
    enc = SonarEncoder(NAMES, mounts, limits)
    for dtype in (np.float64, np.float32):
        for sizes in ((8, 8, 8), (8, 3), (0, 0)):  # one pass, the per-ping path, empty rings
            pings = []
            for k, size in enumerate(sizes, start=1):
                ranges = rng.uniform(0.1, 5.0, size).astype(dtype)
                ranges[:1] = 5.0
                pings.append((k, SonarReading(7.123456789 * k, ranges, ranges < 5.0)))
            want = [
                encode_payload(sonar_msg(NAMES[k], f"{NAMES[k]}/base_link", r, mounts, limits))
                for k, r in pings
            ]
            assert enc.encode_many(pings) == want
    assert enc.encode(*pings[0]) == want[0]


def test_sonar_scene_bytes_are_the_dict_paths_and_round_as_python_is_round():
    rng = np.random.default_rng(7)
    x = np.concatenate(
        [
            rng.uniform(-10.0, 10.0, 2000),
            rng.integers(-20000, 20000, 2000) / 1000 + 0.0005,  # ties in decimal, nearly
            [0.0, -0.0, -0.0004, 0.0005, 0.0015, 2.675, 1e300, -1e300, 1e-320],
        ]
    )
    want = [round(v, 3) for v in x.tolist()]
    got = round_as_python(x, 3).tolist()
    assert [repr(v) for v in got] == [repr(v) for v in want]
    mounts = [(0.1 * i, -0.05 * i, 0.4 * i - 1.0) for i in range(6)]
    enc = SonarSceneEncoder(NAMES, mounts, 0.26, 0)
    readings = []
    for k in range(len(NAMES)):
        ranges = rng.uniform(0.1, 5.0, 6)
        hit = ranges < (5.0, 4.0, 0.0, 5.0)[k]  # some echoes, some, none, all
        readings.append(SonarReading(0.1 * k, ranges, hit))
    for rs in (readings, [None, *readings[1:]], [None] * len(NAMES)):
        assert enc.encode(1_500_000_001, rs) == encode_payload(
            sonar_scene(1_500_000_001, NAMES, rs, mounts, 0.26, 0)
        )
    int_mounts = [(0, 0, 0.5)] * 6  # ints write as ints: the dict path's bytes still
    rs = [SonarReading(0.0, np.ones(6), np.ones(6, dtype=bool))] * len(NAMES)
    got = SonarSceneEncoder(NAMES, int_mounts, 0.26, 0).encode(0, rs)
    assert got == encode_payload(sonar_scene(0, NAMES, rs, int_mounts, 0.26, 0))


def test_the_world_scene_template_writes_the_dict_paths_bytes():
    from snakeform.world import load_world, resolve_world
    from snakeform.world.load import shipped_worlds

    for name in shipped_worlds():  # two_rooms has polygons and a light zone
        w = load_world(resolve_world(name))
        encode = world_scene_encoder(w)
        for t in (0, 5_000_000_000, 123_456_789_012):
            assert encode(t) == encode_payload(world_scene(w, t)), name


def test_templates_count_their_slots_and_texts_survive_commas():
    assert texts([1.5, None, "a,b", True]) == [b"1.5", b"null", b'"a,b"', b"true"]
    with pytest.raises(ValueError, match="2 placeholders expected"):
        template({"a": 1}, 2)


def test_a_real_runs_follower_messages_are_the_dict_paths_bytes(tmp_path, monkeypatch):
    from snakeform.config import load_scenario
    from snakeform.log import runlog
    from snakeform.sim import RunOptions, run

    records, headers = [], []
    tick, init = runlog.RunLog.tick, runlog.RunLog.__init__

    def keep_header(self, rec, header, *rest):
        headers.append(header)
        init(self, rec, header, *rest)

    def keep_record(self, record):
        records.append(record)
        tick(self, record)

    monkeypatch.setattr(runlog.RunLog, "__init__", keep_header)
    monkeypatch.setattr(runlog.RunLog, "tick", keep_record)
    sc = load_scenario(
        "scenarios/paper_two_rooms.yaml",
        {
            "duration_s": 3.0,
            "mode": "kinematic",
            "formation.followers": 2,
            "sensors.camera.dropout_rate": 0.3,
        },
    )
    run(sc, RunOptions(out=tmp_path / "run.mcap"))
    h = headers[0]
    leaders = [None if p is None else f"robot_{p}" for p in h.predecessor]
    enc = FollowerMessageEncoder(h.names, leaders, h.control_period_s)
    sonar = SonarEncoder(h.names, h.sonar_mounts, h.sonar)
    cones = SonarSceneEncoder(h.names, h.sonar_mounts, h.sonar[0], 0)
    shapes, echoes = set(), set()
    for r in records:
        debug = {k: (f.debug, r.raw[k], r.saturated[k]) for k, f in r.followers.items() if k}
        got = enc.encode(r.t_ns, r.detections, r.measurements, debug)
        ts = stamp(r.t_ns)
        for k in debug:
            det, meas = r.detections.get(k), r.measurements.get(k)
            want = (
                None
                if det is None
                else encode_payload(
                    {"timestamp": ts, **detection_msg(h.names[k], leaders[k], det)}
                ),
                None
                if meas is None
                else encode_payload(
                    {"timestamp": ts, **measurement_msg(h.names[k], meas, h.control_period_s)}
                ),
                encode_payload(
                    {"timestamp": ts, **controller_msg(h.names[k], leaders[k], *debug[k])}
                ),
            )
            assert got[k] == want
            shapes.add(
                (det is not None and det.visible, meas is not None and meas.detection is None)
            )
        for k, reading in enumerate(r.sonar):
            frame = f"{h.names[k]}/base_link"
            want = encode_payload(sonar_msg(h.names[k], frame, reading, h.sonar_mounts, h.sonar))
            assert sonar.encode(k, reading) == want
        want = encode_payload(sonar_scene(r.t_ns, h.names, r.sonar, h.sonar_mounts, h.sonar[0], 0))
        assert cones.encode(r.t_ns, r.sonar) == want
        echoes.update(reading.hit.sum() for reading in r.sonar)
    # Frames seen and lost, and control ticks with and without a new frame, all came up.
    assert {(True, False), (False, False), (False, True)} <= shapes
    # Rings with some echoes and some silent transducers came up.
    assert any(0 < e < len(h.sonar_mounts) for e in echoes)
