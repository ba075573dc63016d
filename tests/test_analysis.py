"""snakeform.analysis: tables from real logs, streaming, runs, loss intervals and cascades."""

from __future__ import annotations

import math
import warnings

import numpy as np
import orjson
import pytest
from logfixtures import REPO, LogBuilder, cut_copy, real_log
from mcap.writer import Writer

from snakeform import analysis as A
from snakeform.agents.params import FollowerParams
from snakeform.errors import InputError
from snakeform.log.reader import TruncatedMcapWarning, iter_messages, read_summary_info
from snakeform.log.writer import Recorder
from snakeform.types import DetectionReason
from snakeform.world import load_world


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return real_log(tmp_path_factory)


def _raw(payload, path):
    x = payload
    for k in path:
        if not isinstance(x, dict):
            return None
        x = x.get(k)
    return x


def _assert_row_equals(spec: A.ColumnSpec, value, raw) -> None:
    if spec.kind == "float":
        if raw is None:
            assert math.isnan(value), spec.name
        else:
            assert value == raw, spec.name
    elif spec.kind == "yaw":
        q = raw
        yaw = math.atan2(
            2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2)
        )
        assert value == pytest.approx(yaw, abs=1e-15), spec.name
    elif spec.kind == "json":
        assert (None if value is None else orjson.loads(value)) == raw, spec.name
    elif spec.kind == "array":
        np.testing.assert_array_equal(value, np.asarray(raw, dtype=float), err_msg=spec.name)
    else:
        assert value == raw, spec.name


TOPICS = [
    "/robot_1/truth",
    "/robot_2/controller",
    "/robot_2/detection",
    "/robot_2/cmd",
    "/robot_1/odom",
    "/events/typed",
    "/events",
]


def test_every_table_cell_equals_the_logged_payload(log):
    tables = A.read_tables(log, TOPICS)
    raw = {t: [] for t in TOPICS}
    for m in iter_messages(log, TOPICS):
        raw[m.topic].append(m)
    for topic in TOPICS:
        tab = tables[topic]
        msgs = raw[topic]
        assert len(tab) == len(msgs) > 0, topic
        np.testing.assert_array_equal(tab["time_ns"], [m.log_time_ns for m in msgs])
        np.testing.assert_array_equal(tab["time_s"], [m.log_time_ns / 1e9 for m in msgs])
        robot = topic.split("/")[1] if topic.startswith("/robot_") else None
        for k, m in enumerate(msgs):
            assert tab["robot"][k] == (m.data.get("robot") if robot is None else robot)
            for spec in tab.specs:
                _assert_row_equals(spec, tab[spec.name][k], _raw(m.data, spec.path))


def test_flattened_names_and_null_encoding(log):
    ctrl = A.read_tables(log, ["/robot_1/controller"])["/robot_1/controller"]
    names = ctrl.names
    assert names[:3] == ("time_s", "time_ns", "robot")
    for col in ("rho_o", "path_l_dot", "saturated_omega", "nominal_v", "missed_frames"):
        assert col in names
    assert ctrl["missed_frames"].dtype == np.int64
    # Tracking ticks have no path-following errors: null in the log, NaN in the table.
    tracking = ctrl["state"] == "tracking"
    assert tracking.any() and np.isnan(ctrl["path_l"][tracking]).all()
    assert ctrl["recovery_phase"].dtype == object
    truth = A.read_tables(log, ["/robot_0/truth"])["/robot_0/truth"]
    assert truth.names == (
        "time_s",
        "time_ns",
        "robot",
        "frame_id",
        "pose_x",
        "pose_y",
        "pose_theta",
        "twist_v",
        "twist_omega",
    )


def test_tf_has_one_row_per_transform_and_its_yaw(log):
    tf = A.read_tables(log, ["/tf"])["/tf"]
    n = sum(len(m.data["transforms"]) for m in iter_messages(log, "/tf"))
    assert len(tf) == n
    odom = A.read_tables(log, ["/robot_1/odom"])["/robot_1/odom"]
    rows = tf.where(tf["child_frame_id"] == "robot_1/base_link")
    assert len(rows) == len(odom)
    assert set(rows["robot"]) == {"robot_1"}
    np.testing.assert_array_equal(rows["time_ns"], odom["time_ns"])
    np.testing.assert_allclose(rows["yaw"], odom["pose_yaw"], atol=1e-15)
    np.testing.assert_array_equal(rows["translation_x"], odom["pose_position_x"])


def test_the_frames_put_the_sensors_and_the_boxes_at_their_heights(log):
    """REP-105 in one tree: base_link's origin is at the axle height above robot_K/odom (on the
    floor), the laser and the camera are the URDF's sensor frames in base_link, each scan is
    stamped at that same laser pose, and the /robots box stands on the floor. The scans once
    gave the laser's height above the floor as its height in base_link, 0.11 m too high, and
    base_link sat on the floor, which sank the boxes 0.11 m into it."""
    from snakeform.robots.pioneer3at import sensor_frames

    mounts = sensor_frames()
    transforms = [tr for m in iter_messages(log, "/tf") for tr in m.data["transforms"]]
    static = {tr["child_frame_id"]: tr["translation"] for tr in transforms}
    for frame in ("laser", "camera"):
        got = static[f"robot_1/{frame}"]
        assert (got["x"], got["y"], got["z"]) == pytest.approx(mounts[frame], abs=1e-12)
    bases = {
        tr["translation"]["z"] for tr in transforms if tr["child_frame_id"].endswith("/base_link")
    }
    assert len(bases) == 1 and 0.05 < (base_z := bases.pop()) < 0.2
    odom = A.read_tables(log, ["/robot_1/odom"])["/robot_1/odom"]
    assert set(odom["pose_position_z"]) == {base_z}
    for m in iter_messages(log, "/robot_2/scan"):
        p = m.data["pose"]["position"]
        assert (p["x"], p["y"], p["z"]) == pytest.approx(mounts["laser"], abs=1e-12)
    scene = next(iter_messages(log, "/robots")).data
    box = next(e for e in scene["entities"] if e["id"] == "robot_1")["cubes"][0]
    bottom = base_z + box["pose"]["position"]["z"] - box["size"]["z"] / 2
    assert bottom == pytest.approx(0.0, abs=1e-9)


def test_a_read_of_some_topics_gives_exactly_an_unfiltered_reads_messages_of_them(log, tmp_path):
    """The reader leaves the other channels' messages in their chunks (never copied out);
    what it yields must still be the same messages, in the same order, whole file or cut."""
    topics = ["/robot_1/truth", "/robot_2/scan", "/events/typed"]
    cut = cut_copy(log, tmp_path / "cut.mcap", 0.6)
    for path in (log, cut):
        with warnings.catch_warnings(record=True) as filtered_warnings:
            warnings.simplefilter("always")
            filtered = [(m.topic, m.log_time_ns, m.data) for m in iter_messages(path, topics)]
        with warnings.catch_warnings(record=True) as all_warnings:
            warnings.simplefilter("always")
            every = [
                (m.topic, m.log_time_ns, m.data) for m in iter_messages(path) if m.topic in topics
            ]
        assert filtered == every
        assert {t for t, _, _ in filtered} == set(topics)
        assert len(filtered_warnings) == len(all_warnings) == (path == cut)


def test_scan_arrays_are_kept_as_fixed_width_columns_or_dropped(log):
    scan = A.read_tables(log, ["/robot_1/scan"], arrays="keep")["/robot_1/scan"]
    msgs = list(iter_messages(log, "/robot_1/scan"))
    assert scan["ranges"].shape == (len(msgs), 1081)
    assert scan["intensities"].shape == (len(msgs), 1081)
    np.testing.assert_array_equal(scan["ranges"][7], msgs[7].data["ranges"])
    dropped = A.read_tables(log, ["/robot_1/scan"], arrays="drop")["/robot_1/scan"]
    assert "ranges" not in dropped and "start_angle" in dropped


def test_the_sonars_hits_are_an_array_column_like_its_ranges(log):
    sonar = A.read_tables(log, ["/robot_1/sonar"], arrays="keep")["/robot_1/sonar"]
    msgs = list(iter_messages(log, "/robot_1/sonar"))
    rings = len(msgs[0].data["hit"])
    assert rings > 0 and sonar["hit"].shape == sonar["ranges"].shape == (len(msgs), rings)
    np.testing.assert_array_equal(sonar["hit"][3], np.asarray(msgs[3].data["hit"], dtype=float))
    dropped = A.read_tables(log, ["/robot_1/sonar"], arrays="drop")["/robot_1/sonar"]
    assert "hit" not in dropped and "ranges" not in dropped  # --no-arrays drops both


def test_streamed_chunks_rebuild_the_tables_within_their_bounds(log):
    topics = ["/robot_1/scan", "/robot_2/scan", "/robot_1/truth", "/tf", "/events/typed"]
    whole = A.read_tables(log, topics, arrays="keep")
    row_bytes = 2 * 1081 * 8
    budget = 40 * row_bytes
    parts: dict[str, list[A.Table]] = {t: [] for t in topics}
    for chunk in A.iter_table_chunks(log, topics, chunk_rows=150, budget_bytes=budget):
        assert 0 < len(chunk) <= 150
        if chunk.topic.endswith("/scan"):
            # The two scan buffers share the budget: neither holds more than it.
            assert len(chunk) * row_bytes <= budget + row_bytes
        parts[chunk.topic].append(chunk)
    assert len(parts["/robot_1/scan"]) > len(whole["/robot_1/scan"]) // 41
    for t in topics:
        rebuilt = A.Table.concat(parts[t])
        assert rebuilt.names == whole[t].names
        for name in rebuilt.names:
            a, b = rebuilt[name], whole[t][name]
            if a.dtype == object:
                assert list(a) == list(b)
            else:
                np.testing.assert_array_equal(a, b)


def test_run_metadata_formation_world_and_parameters(log):
    run = A.Run(log)
    assert run.complete
    assert run.scenario["name"] == "paper_two_rooms"
    assert run.scenario["formation"]["followers"] == 2
    assert run.robots == ("robot_0", "robot_1", "robot_2")
    assert run.predecessor("robot_2") == "robot_1" and run.predecessor("robot_0") is None
    assert run.successors("robot_1") == ("robot_2",)
    assert run.result["sim_s"] == pytest.approx(12.0)
    assert run.result["wall_s"] > 0 and run.result["interrupted"] is None
    assert run.control_period_s == 0.03
    world = run.world  # from the attachment, not the file
    ref = load_world(REPO / "worlds" / "two_rooms.yaml")
    assert world.floor_size == ref.floor_size
    assert sorted(world.geometry.footprints()) == sorted(ref.geometry.footprints())
    stored = orjson.loads(run.metadata["controllers"]["robot_2"])
    p = run.params_of("robot_2")
    assert isinstance(p, FollowerParams)
    assert p.rho_min == stored["rho_min"] == 1.0 and p.alpha_d == stored["alpha_d"]
    length, width = run.footprint
    assert 0.4 < length < 0.6 and 0.4 < width < 0.6


def test_a_logged_world_is_read_by_the_strict_yaml_loader(tmp_path):
    # The world.yaml a log carries is an input file like any other: a duplicate key is refused
    # with its field and lines, and a syntax error names its cause.
    dup = "floor:\n  size: [10, 10]\nfloor:\n  size: [20, 20]\n"
    bad = "floor:\n  size: [10, 10\n"
    for text, reason in (
        (dup, r"world\.yaml: floor: duplicate key, at line 1 and again at line 3"),
        (bad, r"world\.yaml: line \d+, column \d+: "),
    ):
        b = LogBuilder([(0, 1)], world=text)
        b.truth(0.0, "robot_0", 0.0, 0.0, 0.0)
        path = b.write(tmp_path / f"w{len(text)}.mcap")
        with pytest.raises(InputError, match=reason):
            _ = A.Run(path).world


def test_true_rho_alpha_from_truth_poses_equal_the_cameras_noise_free_values(log):
    run = A.Run(log)
    for robot in run.followers:
        s = A.follower_series(run, robot)
        det = run.table(f"/{robot}/detection")
        _, i, j = np.intersect1d(s.t_ns, det["time_ns"], return_indices=True)
        assert len(j) == len(det) > 300
        np.testing.assert_allclose(s.true_rho[i], det["true_rho"][j], atol=1e-9)
        np.testing.assert_allclose(s.true_alpha[i], det["true_alpha"][j], atol=1e-9)


def test_loss_intervals_are_exactly_the_non_tracking_controller_ticks(log):
    run = A.Run(log)
    intervals = A.loss_intervals(run)
    assert sum(len(v) for v in intervals.values()) > 5
    durations = [e.details["duration_s"] for e in A.events(run) if e.kind == "leader_reacquired"]
    got = [iv.duration_s for ivs in intervals.values() for iv in ivs if iv.recovered]
    assert sorted(got) == pytest.approx(sorted(durations), abs=1e-9)
    for robot, ivs in intervals.items():
        ctrl = run.table(f"/{robot}/controller")
        inside = np.zeros(len(ctrl), dtype=bool)
        for iv in ivs:
            end = math.inf if iv.end_s is None else iv.end_s
            inside |= (ctrl["time_s"] >= iv.start_s - 1e-9) & (ctrl["time_s"] < end - 1e-9)
            assert iv.states[0] == "lost"
            assert iv.cause in {r.value for r in DetectionReason} - {"ok"}
            assert iv.miss_start_s <= iv.start_s
        np.testing.assert_array_equal(inside, ctrl["state"] != "tracking")


# --- cascades on constructed logs ---------------------------------------------------------------


def _cascade_log(tmp_path, edges, losses, t_end=40.0, name="c.mcap", collisions=()):
    """A constructed log of loss spans per robot: (start, end) or (start, end, cause); a span
    with a cause also writes camera frames at 2 Hz, missed with that reason over the span."""
    b = LogBuilder(edges, period_s=0.5)
    for robot, spans in losses.items():
        b.losses(robot, [sp[:2] for sp in spans], t_end)
        misses = [(sp[0], sp[1], sp[2]) for sp in spans if len(sp) > 2]
        if misses:
            b.frames(robot, t_end, misses, rate_hz=2.0)
    for k in range(1, len(edges) + 1):
        if f"robot_{k}" not in losses:
            b.losses(f"robot_{k}", [], t_end)
    for t, robot, other in collisions:
        b.event(t, "collision", robot, {"other": other})
    return b.write(tmp_path / name)


CHAIN3 = [(0, 1), (1, 2), (2, 3)]


def test_a_depth_3_cascade_down_a_chain(tmp_path):
    path = _cascade_log(
        tmp_path,
        CHAIN3,
        {
            "robot_1": [(10.0, 14.0)],
            "robot_2": [(12.0, 20.0)],  # while robot_1 is lost
            "robot_3": [(24.0, 26.0)],  # 4 s after robot_2 is back: within W = 5
        },
    )
    # No camera frames, so no cause: only the coincident rule links them.
    m = A.cascade_metrics(path, 5.0)
    assert m.max_depth == 1 and m.coincident_max_depth == 3
    (c,) = A.find_cascades(m.intervals, A.Run(path).predecessor, 5.0, "coincident")
    assert (c.root.robot, c.start_s, c.robots, c.depth, c.levels) == (
        "robot_1",
        10.0,
        ("robot_1", "robot_2", "robot_3"),
        3,
        3,
    )
    assert dict(m.depth_counts) == {1: 3}
    assert m.all_tracking_after_s == pytest.approx(26.0 - 24.0)
    assert m.loss_events == 3 and m.recovered == 3
    assert m.mean_reacquire_s == pytest.approx((4.0 + 8.0 + 2.0) / 3)
    assert m.survived and m.collisions == 0 and m.gave_up == 0
    row = A.run_metrics(path)
    assert {k: row[k] for k in A.METRIC_COLUMNS} == {
        "collisions": 0,
        "loss_events": 3,
        "max_cascade_depth": 1,
        "mean_reacquire_s": pytest.approx(14.0 / 3),
        "survived": True,
        "gave_up": 0,
    }
    assert row["cascade_depth_counts"] == '{"1":3}' and row["cascades"] == 3
    assert (row["coincident_max_depth"], row["coincident_cascades"]) == (3, 1)
    assert row["followers"] == 3 and row["log_complete"] is True
    # With W = 3 s the loss of robot_3 (4 s after) starts a cascade of its own.
    m3 = A.cascade_metrics(path, 3.0)
    assert m3.coincident_max_depth == 2 and m3.coincident_cascades == 2


def test_losses_farther_apart_than_w_are_not_a_cascade(tmp_path):
    path = _cascade_log(
        tmp_path,
        CHAIN3,
        {
            "robot_1": [(10.0, 12.0)],
            "robot_2": [(17.5, 18.0), (9.0, 9.5)],  # 5.5 s after; and one before robot_1's
            "robot_3": [(13.0, 13.5)],  # 3.5 s after robot_2's first loss ended: joins it
        },
    )
    run = A.Run(path)
    ivs = A.loss_intervals(run)
    got = sorted(
        (c.root.robot, c.start_s, c.depth)
        for c in A.find_cascades(ivs, run.predecessor, 5.0, "coincident")
    )
    assert got == [("robot_1", 10.0, 1), ("robot_2", 9.0, 2), ("robot_2", 17.5, 1)]
    assert A.cascade_metrics(path, 5.0).coincident_max_depth == 2
    # The boundary counts: 17.5 s is W = 5.5 s after robot_1's loss ended at 12 s.
    wider = A.find_cascades(ivs, run.predecessor, 5.5, "coincident")
    got = sorted((c.root.robot, c.start_s, c.robots) for c in wider)
    assert got == [
        ("robot_1", 10.0, ("robot_1", "robot_2")),
        ("robot_2", 9.0, ("robot_2", "robot_3")),
    ]


def test_a_cascade_in_a_tree_reaches_both_branches(tmp_path):
    tree = [(0, 1), (1, 2), (1, 3), (3, 4)]
    path = _cascade_log(
        tmp_path,
        tree,
        {
            "robot_1": [(10.0, 15.0, "dropout")],
            "robot_2": [(11.0, 13.0, "out_of_fov")],
            "robot_3": [(14.0, 16.0, "occluded"), (40.0, None, "out_of_range")],
            "robot_4": [(30.0, 31.0, "out_of_fov")],  # robot_3 was back 14 s before: alone
        },
        t_end=45.0,
    )
    m = A.cascade_metrics(path, 5.0)
    depths = [(c.root.robot, c.robots, c.depth, c.levels) for c in m.cascades]
    assert depths == [
        ("robot_1", ("robot_1", "robot_2", "robot_3"), 3, 2),
        ("robot_4", ("robot_4",), 1, 1),
        ("robot_3", ("robot_3",), 1, 1),
    ]
    assert m.max_depth == 3 and m.coincident_max_depth == 3
    # Both branches of robot_1 join its loss: the tree's cascade recovered at 16 s.
    tree_c = m.cascades[0]
    assert tree_c.recovery_s == pytest.approx(16.0 - 10.0) and tree_c.survived
    assert (m.chain_cascades, m.chain_survived, m.chain_recovery_max_s) == (1, 1, 6.0)
    # robot_3 is still lost when the log ends: never all tracking again, not survived.
    assert m.all_tracking_after_s is None
    assert not m.survived and m.end_states["robot_3"] == "path_following"
    assert m.loss_events == 5 and m.recovered == 4


def test_a_collision_means_not_survived(tmp_path):
    path = _cascade_log(
        tmp_path,
        [(0, 1)],
        {"robot_1": [(3.0, 4.0)]},
        t_end=10.0,
        collisions=[(5.0, "robot_1", "boxes[2]"), (6.0, "robot_0", "walls[0]")],
    )
    row = A.run_metrics(path)
    assert row["collisions"] == 2 and row["survived"] is False
    assert row["loss_events"] == 1 and row["max_cascade_depth"] == 1
    assert row["all_tracking_after_s"] == pytest.approx(1.0)
    empty = _cascade_log(tmp_path, [(0, 1)], {}, t_end=10.0, name="none.mcap")
    row = A.run_metrics(empty)
    assert row["loss_events"] == 0 and row["max_cascade_depth"] == 0
    assert row["mean_reacquire_s"] is None and row["survived"] is True
    assert row["all_tracking_after_s"] is None  # no loss to recover from: not a 0 s recovery


def test_find_cascades_refuses_a_negative_window_and_an_unknown_rule():
    with pytest.raises(ValueError):
        A.find_cascades({}, lambda r: None, -1.0)
    with pytest.raises(ValueError, match="rule"):
        A.find_cascades({}, lambda r: None, 5.0, "causalish")


# --- blips, losses and causes; cascades by cause (issue 14) -------------------------------------


def test_a_blip_a_loss_and_their_causes(tmp_path):
    """30 Hz frames over 10 s: a 3-frame light miss at 2 s (a blip, declared as a loss by the
    paper's debounce of 1), a 4-frame blur miss at 3 s that is never declared (a blip too), and
    an out-of-view run from 5 s, declared at its third frame, that is seen again at 6.5 s,
    after one dropout frame inside it: a loss of 1.5 s caused by out_of_fov."""
    b = LogBuilder([(0, 1)], period_s=0.5)
    b.frames(
        "robot_1",
        10.0,
        [
            (2.0, 2.1, "light"),
            (3.0, 3.0 + 4 / 30, "blur"),
            (5.0, 5.5, "out_of_fov"),
            (5.5, 5.5 + 1 / 30, "dropout"),
            (5.5 + 1 / 30, 6.5, "out_of_fov"),
        ],
    )
    b.losses("robot_1", [(2.0, 2.1), (5.0 + 2 / 30, 6.5)], 10.0)
    path = b.write(tmp_path / "blip.mcap")
    run = A.Run(path)
    (blip_iv, loss_iv) = A.loss_intervals(run)["robot_1"]
    assert blip_iv.is_blip() and not loss_iv.is_blip()
    assert (blip_iv.cause, blip_iv.miss_s) == ("light", pytest.approx(0.1))
    assert loss_iv.cause == "out_of_fov" and loss_iv.geometric
    assert loss_iv.miss_start_s == pytest.approx(5.0)
    assert loss_iv.miss_s == pytest.approx(1.5) and loss_iv.duration_s == pytest.approx(
        1.5 - 2 / 30
    )
    blips = A.blips(run)["robot_1"]
    assert [(x.start_s, x.frames, x.cause) for x in blips] == [
        (pytest.approx(2.0), 3, "light"),
        (pytest.approx(3.0), 4, "blur"),
    ]
    m = A.cascade_metrics(run)
    assert (m.loss_events, m.blip_count, dict(m.loss_causes)) == (1, 2, {"out_of_fov": 1})
    assert m.mean_reacquire_s == pytest.approx(1.5 - 2 / 30)
    f = A.summarize(path).followers["robot_1"]
    assert (f.loss_events, f.blips, f.recovered, dict(f.loss_causes)) == (
        1,
        2,
        1,
        {"out_of_fov": 1},
    )
    row = A.run_metrics(path)
    assert (row["loss_events"], row["blips"], row["loss_causes"]) == (1, 2, '{"out_of_fov":1}')
    # blip_s is the knob: at 0.05 s the 3-frame miss is a loss, at 2 s the long one a blip.
    assert A.cascade_metrics(run, blip_s=0.05).loss_events == 2
    wide = A.cascade_metrics(run, blip_s=2.0)
    assert (wide.loss_events, wide.blip_count) == (0, 3)


def test_a_causal_cascade_of_depth_3(tmp_path):
    """robot_1 loses the leader to a dropout; robot_2 loses robot_1 out of view while robot_1
    is lost; robot_3 loses robot_2 occluded 3 s after robot_2's loss ended (W = 5 s)."""
    path = _cascade_log(
        tmp_path,
        CHAIN3,
        {
            "robot_1": [(10.0, 14.0, "dropout")],
            "robot_2": [(12.0, 20.0, "out_of_fov")],
            "robot_3": [(23.0, 26.0, "occluded")],
        },
    )
    m = A.cascade_metrics(path, 5.0)
    (c,) = m.cascades
    assert (c.root.robot, c.robots, c.depth, c.levels) == (
        "robot_1",
        ("robot_1", "robot_2", "robot_3"),
        3,
        3,
    )
    assert [iv.cause for iv in c.intervals] == ["dropout", "out_of_fov", "occluded"]
    assert c.recovery_s == pytest.approx(26.0 - 10.0) and c.survived and c.gave_up == 0
    assert (m.max_depth, m.coincident_max_depth, m.chain_cascades) == (3, 3, 1)
    assert (m.chain_recovery_mean_s, m.chain_survived) == (pytest.approx(16.0), 1)
    row = A.run_metrics(path)
    assert (row["max_cascade_depth"], row["chain_recovery_max_s"]) == (3, pytest.approx(16.0))
    # W = 2 s: robot_3's loss began 3 s after robot_2's ended, so it is on its own.
    assert [x.depth for x in A.cascade_metrics(path, 2.0).cascades] == [2, 1]


def test_two_coincident_independent_dropouts_are_not_a_cascade(tmp_path):
    """robot_1 and robot_2 both drop out at the same time: the coincidence rule links them,
    the causal rule does not, since robot_2's loss is no geometric consequence of robot_1's."""
    path = _cascade_log(
        tmp_path,
        CHAIN3[:2],
        {"robot_1": [(10.0, 13.0, "dropout")], "robot_2": [(10.5, 12.0, "dropout")]},
    )
    m = A.cascade_metrics(path, 5.0)
    assert [c.depth for c in m.cascades] == [1, 1]
    assert (m.max_depth, m.chain_cascades, m.coincident_max_depth) == (1, 0, 2)
    assert m.chain_recovery_mean_s is None
    row = A.run_metrics(path)
    assert (row["max_cascade_depth"], row["coincident_max_depth"]) == (1, 2)


# --- bad input and cut files --------------------------------------------------------------------


def test_bad_files_are_input_errors_naming_the_file(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not an mcap\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for path, reason in (
        (text, "not an MCAP file"),
        (empty, "empty file"),
        (tmp_path, "is a directory"),
        (tmp_path / "missing.mcap", "file not found"),
    ):
        with pytest.raises(InputError, match=reason) as err:
            A.Run(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_an_mcap_without_snakeform_topics_is_refused(tmp_path):
    only_log = tmp_path / "log-only.mcap"
    with Recorder(only_log) as rec:
        rec.register("/events", "foxglove.Log")
        rec.write("/events", 0, {"level": 2, "message": "hi", "name": "x", "file": "", "line": 0})
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("acme.Thing", "jsonschema", b"{}")
        cid = w.register_channel("/thing", "json", sid)
        w.add_message(cid, 0, b"{}", 0)
        ros = w.register_schema("std_msgs/String", "ros2msg", b"string data")
        w.add_message(w.register_channel("/chatter", "cdr", ros), 0, b"\0\1\0\0", 0)
        w.finish()
    for path in (only_log, other):
        with pytest.raises(InputError, match="not a snakeform log"):
            A.Run(path)
        with pytest.raises(InputError, match="not a snakeform log"):
            A.export(path, tmp_path / "out", "csv")
    # every channel is named, those snakeform cannot decode too (they read 'no channels')
    with pytest.raises(InputError) as info:
        A.Run(other)
    assert str(info.value).endswith(
        "(found: /chatter (cdr std_msgs/String), /thing (json acme.Thing))"
    ), str(info.value)


def test_unknown_topics_and_formats_are_refused(log, tmp_path):
    head = read_summary_info(log)
    with pytest.raises(InputError, match="unknown topic '/robot_9/truth'"):
        A.select_topics(head, ["/robot_9/truth"])
    assert list(A.select_topics(head, ["robot_1/truth"])) == ["/robot_1/truth"]
    with pytest.raises(InputError, match="unknown format 'xlsx'"):
        A.export(log, tmp_path, "xlsx")
    with pytest.raises(InputError, match="unknown topic"):
        A.Run(log).table("/nope")


def test_a_cut_log_reads_its_complete_chunks_with_a_warning(log, tmp_path):
    cut = cut_copy(log, tmp_path / "cut.mcap", 0.6)
    run = A.Run(cut)
    assert not run.complete and run.result is None
    assert run.scenario["name"] == "paper_two_rooms" and run.world is not None
    with pytest.warns(TruncatedMcapWarning, match="truncated"):
        part = run.table("/robot_1/truth")
    full = A.Run(log).table("/robot_1/truth")
    assert 0 < len(part) < len(full)
    np.testing.assert_array_equal(part["pose_x"], full["pose_x"][: len(part)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedMcapWarning)
        m = A.run_metrics(cut)
    assert m["log_complete"] is False and 0 < m["sim_s"] < 12.0


# --- small pieces ----------------------------------------------------------------------------


def test_geometry_and_time_helpers():
    d = A.rectangle_distance(
        np.array([0.0, 1.0, 0.0, 3.0]),
        np.array([0.0, 0.0, 2.0, 4.0]),
        np.zeros(4),
        np.zeros(4),
        np.array([0.0, 0.0, math.pi / 2, 0.0]),
        2.0,
        1.0,
    )
    # inside; on the short edge; beyond the long edge of a box turned 90 deg; off a corner
    np.testing.assert_allclose(d, [0.0, 0.0, 1.0, math.hypot(2.0, 3.5)])
    np.testing.assert_allclose(A.hold_weights(np.array([0.0, 0.5, 1.5]), 0.25), [0.5, 1.0, 0.25])
    segs = A.segments(np.array([0.0, 1.0, 2.0, 3.0]), np.array(["a", "a", "b", "a"]), 1.0)
    assert segs == [(0.0, 2.0, "a"), (2.0, 3.0, "b"), (3.0, 4.0, "a")]
    rho, alpha = A.true_rho_alpha(
        np.array([0.0]), np.array([0.0]), np.array([math.pi / 2]), np.array([1.0]), np.array([1.0])
    )
    assert rho[0] == pytest.approx(math.sqrt(2)) and alpha[0] == pytest.approx(-math.pi / 4)
    assert A.topic_filename("/robot_1/truth", "csv") == "robot_1.truth.csv"
    assert A.topic_filename("/events/typed", "npz") == "events.typed.npz"


def test_export_writes_the_losses_and_the_blips(tmp_path):
    b = LogBuilder([(0, 1)], period_s=0.5)
    b.frames("robot_1", 4.0, [(1.0, 1.1, "light"), (2.0, 3.0, "occluded")])
    b.losses("robot_1", [(2.0 + 2 / 30, 3.0)], 4.0)
    path = b.write(tmp_path / "l.mcap")
    for fmt in ("csv", "parquet", "npz"):
        got = A.export(path, tmp_path / fmt, fmt, ["/events/typed"], losses=True)
        rows = {f.topic: f.rows for f in got.files}
        assert rows == {"/events/typed": 2, "losses": 1, "blips": 1}
    import pyarrow.parquet as pq

    loss = pq.read_table(tmp_path / "parquet" / "losses.parquet").to_pylist()
    assert loss == [
        {
            "robot": "robot_1",
            "start_s": pytest.approx(2.0 + 2 / 30),
            "end_s": 3.0,
            "miss_start_s": 2.0,
            "miss_s": 1.0,
            "duration_s": pytest.approx(1.0 - 2 / 30),
            "cause": "occluded",
            "recovered": True,
            "gave_up": False,
            "states": "path_following",  # the 0.5 s controller ticks miss the lost one
        }
    ]
    blips = np.load(tmp_path / "npz" / "blips.npz")
    assert list(blips["cause"]) == ["light"] and list(blips["frames"]) == [3]
    assert blips["duration_s"][0] == pytest.approx(0.1)
    assert (tmp_path / "csv" / "losses.csv").read_text().splitlines()[0].startswith('"robot"')
    # the spans in whole nanoseconds, as the log's times are: 0.1, not 0.10000000000000009
    line = (tmp_path / "csv" / "blips.csv").read_text().splitlines()[1].split(",")
    assert line[3] == "0.1", line


@pytest.mark.parametrize("blocked", [True, False])
def test_a_leader_that_stands_still_short_of_its_route_is_reported_stalled(
    blocked, make_scenario, make_world, tmp_path
):
    """A chain that blocks its leader stands still for good, and no collision, loss or give-up
    said so: the report called it survived. A wall across the route does it here; without the
    wall the leader drives its 10 m route to the end, and stands still there, done."""
    from snakeform.report.text import text_table
    from snakeform.sim import RunOptions, run

    walls = [{"from": [3.0, -20.0], "to": [3.0, 20.0]}] if blocked else []
    world = make_world({"floor": {"size": [40.0, 40.0]}, "walls": walls})
    log = tmp_path / "l.mcap"
    run(make_scenario(world=str(world), duration_s=45.0), RunOptions(out=log))
    s = A.summarize(log)
    lead = s.leader
    assert lead.route_m == pytest.approx(10.0)
    if blocked:  # stopped at its stop distance before the wall
        assert lead.stalled and not lead.route_done and 1.5 < lead.driven_m < 3.0
        assert 5.0 < lead.still_from_s < 15.0
        assert "leader STALLED: still from" in text_table(s)
    else:
        assert lead.route_done and not lead.stalled
        assert lead.driven_m == pytest.approx(10.0, abs=0.3)
        assert lead.still_from_s < 45.0 - 5.0  # it stands at the end of its route
        assert "STALLED" not in text_table(s)
    assert orjson.loads(orjson.dumps(s.to_dict()))["leader"]["stalled"] is blocked
    row = A.run_metrics(log)  # a sweep's row says it too
    assert row["leader_stalled"] is blocked and row["survived"]
    assert row["leader_driven_m"] == pytest.approx(lead.driven_m)
