"""snakeform report: summary.json against values computed by hand on a constructed log, and the
plots on a real one."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import warnings

import numpy as np
import pytest
from logfixtures import LogBuilder, cut_copy, real_log, rel_polar

from snakeform import analysis as A
from snakeform.agents.params import FollowerParams, ultimate_bounds
from snakeform.log.reader import TruncatedMcapWarning
from snakeform.report import text_table, write_report
from snakeform.report.write import draw_figures

P = FollowerParams.paper()
PERIOD = 0.5
N = 12
T = [PERIOD * k for k in range(N)]  # 0.0 .. 5.5 s
BOX = {"center": [3.0, 2.0], "size": [1.0, 1.0, 0.5]}  # x in [2.5, 3.5], y in [1.5, 2.5]
FOOTPRINT = (0.5, 0.4)

# The leader drives along x; the follower's offsets behind it are chosen by hand.
LEADER = [(0.2 * k, 0.0, 0.0) for k in range(N)]
DX = [1.5, 1.6, 1.4, 3.5, 2.0, 1.2, 1.5, 1.5, 1.7, 1.3, 1.6, 1.5]
DY = [0.0, 0.1, -0.1, 0.0, 1.5, 0.2, 0.0, 0.1, -0.2, 0.0, 0.1, 0.0]
TH = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, -0.05, 0.0, 0.0, 0.02, 0.0, 0.0]
FOLLOWER = [(LEADER[k][0] - DX[k], DY[k], TH[k]) for k in range(N)]
V_TRUE = [0.3, 0.3, 0.3, 0.3, 0.75, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
W_TRUE = [0.0, 0.1, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0, -1.1]
STATES = ["acquiring"] + ["tracking"] * 2 + ["lost", "path_following", "path_following"]
STATES += ["tracking"] * 3
STATES += ["lost", "recovery", "gave_up"]
RHO_O = [None, 0.8, 0.93, None, 0.6, 0.7, 1.5, None, 0.85, 2.0, None, 1.1]
# Algorithm 1's region: TF within rho_o_sen (0.9 m), and at tick 2 past it still, within its
# hysteresis (paper note 49), where Theorem 1 makes no claim either.
REGIONS = ["none" if r is None or r > 0.95 else "tf" for r in RHO_O]
SAT_V = [0.1, 0.2, 0.7, 0.3, -0.5, 0.3, 0.2, 0.1, 0.0, 0.3, 0.2, 0.0]
RAW_V = [0.1, 0.2, 0.95, 0.3, -0.5, 0.3, 0.2, 0.1, 0.0, 0.3, 0.2, 0.0]
SAT_W = [0.0, 0.5, -2.0, 0.3, 0.0, 1.2, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0]
RAW_W = [0.0, 0.5, -2.6, 0.3, 0.0, 1.2, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0]
# Camera frames: none at tick 5.
FRAMES = {
    0: "ok",
    1: "ok",
    2: "ok",
    3: "occluded",
    4: "out_of_fov",
    6: "ok",
    7: "ok",
    8: "ok",
    9: "dropout",
    10: "blur",
    11: "dropout",
}


def _build(path, finish=True):
    world = {"name": "one_box", "floor": {"size": [40, 40], "friction": 0.8}, "boxes": [BOX]}
    b = LogBuilder([(0, 1)], period_s=PERIOD, world=world, footprint=FOOTPRINT)
    for k, t in enumerate(T):
        b.truth(t, "robot_0", *LEADER[k], v=0.2 / PERIOD)
        b.truth(t, "robot_1", *FOLLOWER[k], v=V_TRUE[k], omega=W_TRUE[k])
        b.cmd(t, "robot_0", (0.4, 0.0), (0.4, 0.0))
        b.cmd(t, "robot_1", (RAW_V[k], RAW_W[k]), (SAT_V[k], SAT_W[k]))
        rho, alpha = rel_polar(*FOLLOWER[k], LEADER[k][0], LEADER[k][1])
        b.controller(
            t,
            "robot_1",
            "robot_0",
            STATES[k],
            rho_o=RHO_O[k],
            region=REGIONS[k],
            alpha_o=0.5 if RHO_O[k] is not None else None,
            raw=(RAW_V[k], RAW_W[k]),
            sat=(SAT_V[k], SAT_W[k]),
        )
        if k in FRAMES:
            seen = FRAMES[k] == "ok"
            b.detection(t, "robot_1", "robot_0", seen, FRAMES[k], rho + 0.01, alpha)
    b.event(1.5, "leader_lost", "robot_1", from_state="tracking", to_state="lost")
    b.event(3.0, "leader_reacquired", "robot_1", {"duration_s": 1.5}, "path_following", "tracking")
    b.event(4.5, "leader_lost", "robot_1", from_state="tracking", to_state="lost")
    b.event(5.5, "gave_up", "robot_1", {"duration_s": 1.0}, "recovery", "gave_up")
    b.event(2.0, "collision", "robot_1", {"other": "boxes[0]"})
    b.event(4.0, "collision", "robot_1", {"other": "robot_0"})  # logged by the higher index
    b.event(5.0, "collision", "robot_0", {"other": "walls[0]"})  # not robot_1's
    b.event(1.5, "constraint_4_violated", "robot_1", {"rho": 3.5, "alpha": 0.0})
    return b.write(path, finish=finish)


def _theorem_ticks() -> list[int]:
    """The ticks on which Theorem 1 makes its claim: tracking, Algorithm 1 idle, and no
    obstacle within rho_o_sen."""
    return [
        k
        for k in range(N)
        if STATES[k] == "tracking"
        and REGIONS[k] == "none"
        and (RHO_O[k] is None or RHO_O[k] > P.rho_o_sen)
    ]


def _by_hand():
    """Every summary figure of robot_1, from the lists above with plain arithmetic."""
    polar = [rel_polar(*FOLLOWER[k], LEADER[k][0], LEADER[k][1]) for k in range(N)]
    inside = [P.rho_min <= r <= P.rho_max and P.alpha_min <= a <= P.alpha_max for r, a in polar]

    def box_distance(x, y):
        dx = max(2.5 - x, 0.0, x - 3.5)
        dy = max(1.5 - y, 0.0, y - 2.5)
        return math.hypot(dx, dy)

    def leader_distance(k):  # the leader's box is axis-aligned (theta = 0)
        x, y, _ = FOLLOWER[k]
        lx, ly, _ = LEADER[k]
        return math.hypot(
            max(abs(x - lx) - FOOTPRINT[0] / 2, 0.0), max(abs(y - ly) - FOOTPRINT[1] / 2, 0.0)
        )

    static = [box_distance(x, y) for x, y, _ in FOLLOWER]
    robots = [leader_distance(k) for k in range(N)]
    window = 2.0
    tail = [k for k in _theorem_ticks() if T[k] >= T[-1] - window]
    return {
        "collisions": 2,
        "min_rho_o": min(r for r in RHO_O if r is not None),
        "min_clearance": min(min(s, r) for s, r in zip(static, robots, strict=True)),
        "min_clearance_static": min(static),
        "min_clearance_robots": min(robots),
        "max_abs_v": max(abs(v) for v in SAT_V),
        "max_abs_omega": max(abs(w) for w in SAT_W),
        "max_abs_v_raw": max(abs(v) for v in RAW_V),
        "max_abs_omega_raw": max(abs(w) for w in RAW_W),
        "max_abs_v_measured": max(abs(v) for v in V_TRUE),
        "max_abs_omega_measured": max(abs(w) for w in W_TRUE),
        "loss_events": 2,
        "recovered": 1,
        "gave_up": 1,
        "reacquire_time_mean_s": 3.0 - 1.5,
        "reacquire_time_max_s": 3.0 - 1.5,
        "acquired_s": T[1],
        "tracking_fraction": STATES.count("tracking") / N,
        "constraint_fraction": sum(inside) / N,
        "duration_s": N * PERIOD,
        "tail": {
            "window_s": window,
            "t_start_s": T[-1] - window,
            "t_end_s": T[-1],
            "samples": len(tail),
            "rho_min": min(polar[k][0] for k in tail),
            "rho_max": max(polar[k][0] for k in tail),
            "alpha_min": min(polar[k][1] for k in tail),
            "alpha_max": max(polar[k][1] for k in tail),
        },
    }


def test_the_constructed_log_exercises_every_branch():
    """The hand-chosen values do what the test below relies on."""
    expected = _by_hand()
    assert 0 < expected["constraint_fraction"] < 1  # ticks 3 (rho) and 4 (alpha) leave (4)
    # tick 8 has an obstacle within rho_o_sen; 9-11 are no tracking
    assert expected["tail"]["samples"] == 1
    assert expected["min_clearance_robots"] < expected["min_clearance_static"]
    assert expected["max_abs_v_raw"] > expected["max_abs_v"]


def test_summary_json_equals_the_figures_computed_by_hand(tmp_path):
    log = _build(tmp_path / "hand.mcap")
    result = write_report(log, tmp_path / "report", window_s=2.0, plots=False)
    data = json.loads((tmp_path / "report" / "summary.json").read_text())
    got = data["followers"]["robot_1"]
    expected = _by_hand()
    for key, value in expected.items():
        if key == "tail":
            for k, v in value.items():
                assert got["tail"][k] == pytest.approx(v, abs=1e-12), f"tail.{k}"
        else:
            assert got[key] == pytest.approx(value, abs=1e-12), key
    assert got["predecessor"] == "robot_0"
    assert data["wall_s"] == pytest.approx(1.25)
    run = data["run"]
    assert (run["scenario"], run["seed"], run["mode"], run["robots"]) == (
        "constructed",
        7,
        "kinematic",
        2,
    )
    assert run["formation"]["edges"] == "0->1" and run["complete"] is True
    assert run["sim_s"] == pytest.approx(5.5) and run["control_period_s"] == PERIOD
    b = data["bounds"]["robot_1"]
    lo, hi, alo, ahi = ultimate_bounds(P)
    assert (b["rho_ultimate_lo"], b["rho_ultimate_hi"]) == pytest.approx((lo, hi))
    assert (b["alpha_ultimate_lo"], b["alpha_ultimate_hi"]) == pytest.approx((alo, ahi))
    assert (b["rho_min"], b["v_max"], b["rho_o_sen"]) == (P.rho_min, P.v_max, P.rho_o_sen)
    # Loss intervals, their causes and the run's cascade figures.
    ivs = data["loss_intervals"]["robot_1"]
    assert ivs == [
        {
            "robot": "robot_1",
            "start_s": 1.5,
            "end_s": 3.0,
            "duration_s": 1.5,
            "miss_start_s": 1.5,
            "miss_s": 1.5,
            "cause": "occluded",  # one frame each: the first of the tie
            "reasons": {"occluded": 1, "out_of_fov": 1},
            "states": ["lost", "path_following"],
            "gave_up": False,
        },
        {
            "robot": "robot_1",
            "start_s": 4.5,
            "end_s": None,
            "duration_s": None,
            "miss_start_s": 4.5,
            "miss_s": None,
            "cause": "dropout",
            "reasons": {"dropout": 2, "blur": 1},
            "states": ["lost", "recovery", "gave_up"],
            "gave_up": True,
        },
    ]
    assert data["blips"] == {"robot_1": []}
    c = data["cascades"]
    assert (c["blips"], c["loss_causes"]) == (0, {"dropout": 1, "occluded": 1})
    assert (c["max_depth"], c["depth_counts"], c["collisions"], c["gave_up"]) == (
        1,
        {"1": 2},
        3,
        1,
    )
    assert c["survived"] is False and c["all_tracking_after_s"] is None
    assert "robot_1" in result.table and "CUT" not in result.table


def test_the_clearance_to_other_robots_is_each_ticks_nearest_box(tmp_path, monkeypatch):
    """Four robots (robot_1 and robot_3 follow robot_0, robot_2 follows robot_1), the others
    axis-aligned or turned a quarter, robot_3 absent at two ticks, and two robots to a block
    of the vectorised distances: robot_1's clearance to the robots is, at each tick, the
    distance to the nearest box present, worked by hand; its lidar view leaves robot_0 out."""
    from snakeform.analysis import series

    monkeypatch.setattr(series, "_ROBOTS_PER_BLOCK", 2)
    b = LogBuilder([(0, 1), (1, 2), (0, 3)], period_s=PERIOD, footprint=FOOTPRINT)
    half = (FOOTPRINT[0] / 2, FOOTPRINT[1] / 2)  # along and across the robot
    others = {  # robot -> (x, y, theta) at each tick, None: no truth logged
        "robot_0": [(2.0, 0.0, 0.0)] * 4,
        "robot_2": [(-2.0, 0.3, math.pi / 2)] * 4,
        "robot_3": [(0.0, 1.0, 0.0), None, None, (0.0, 0.6, -math.pi / 2)],
    }
    me = [(0.0, 0.0, 0.3), (0.5, 0.0, 0.0), (1.2, 0.1, 0.0), (0.0, 0.0, 0.0)]
    for k, t in enumerate(T[:4]):
        b.truth(t, "robot_1", *me[k])
        for robot, poses in others.items():
            if poses[k] is not None:
                b.truth(t, robot, *poses[k])
    run = A.Run(b.write(tmp_path / "four.mcap"))

    def box(k, robot):
        x, y, theta = others[robot][k]
        hx, hy = half if theta == 0.0 else half[::-1]
        dx, dy = abs(me[k][0] - x), abs(me[k][1] - y)
        return math.hypot(max(dx - hx, 0.0), max(dy - hy, 0.0))

    def nearest(k, robots):
        return min(box(k, r) for r in robots if others[r][k] is not None)

    got = A.series.clearance(run, "robot_1")
    np.testing.assert_allclose(got.robots, [nearest(k, others) for k in range(4)], atol=1e-12)
    view = [nearest(k, ("robot_2", "robot_3")) for k in range(4)]
    np.testing.assert_allclose(got.lidar_view, view, atol=1e-12)
    assert got.robots[1] == box(1, "robot_0") < got.lidar_view[1]  # robot_3 absent there
    assert A.series.clearance(run, "robot_1") is got  # made once, for the summary and the figure


def test_truth_in_an_encoding_snakeform_does_not_read_is_named_not_no_tick(tmp_path):
    from mcap.writer import Writer

    from snakeform.errors import InputError
    from snakeform.log.schemas.catalogue import schema_bytes

    path = tmp_path / "cdr.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        event = w.register_schema("snakeform.Event", "jsonschema", schema_bytes("snakeform.Event"))
        w.register_channel("/events/typed", "json", event)
        truth = w.register_schema("snakeform.RobotTruth", "ros2msg", b"float64 x")
        w.add_message(w.register_channel("/robot_0/truth", "cdr", truth), 0, bytes(12), 0)
        w.finish()
    with pytest.raises(InputError) as info:
        write_report(path, tmp_path / "r", plots=False)
    assert str(info.value) == (  # it said 'no messages: the log records no tick'
        f"{path}: /robot_0/truth: cannot decode 'cdr' messages of schema "
        "'snakeform.RobotTruth': nothing to report"
    )
    assert not (tmp_path / "r").exists()


def test_the_tail_window_and_a_cut_log(tmp_path):
    log = _build(tmp_path / "hand.mcap")
    s = A.summarize(log, window_s=100.0)
    tail = s.followers["robot_1"].tail
    clear = _theorem_ticks()
    assert clear == [6, 7] and 2 not in clear  # tick 2: past rho_o_sen, in region TF still
    assert (tail.t_start_s, tail.samples) == (0.0, len(clear))
    with pytest.raises(ValueError):
        A.summarize(log, window_s=0.0)
    unfinished = _build(tmp_path / "unfinished.mcap", finish=False)
    s = A.summarize(unfinished)
    assert s.wall_s is None and s.run["sim_s"] is None
    assert "wall -" in text_table(s)


def test_the_table_says_a_signal_stopped_the_run(tmp_path):
    s = A.summarize(_build(tmp_path / "hand.mcap"))
    assert "stopped by" not in text_table(s)
    stopped = dataclasses.replace(s, run={**s.run, "interrupted": 2, "sim_s": 4.2})
    duration = s.run["duration_s"]
    assert f"s (the run was stopped by SIGINT at 4.20 of {duration:g} s); wall" in text_table(
        stopped
    )


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    return real_log(tmp_path_factory)


def test_report_of_a_real_run_writes_the_plots_and_the_summary(real, tmp_path):
    out = tmp_path / "rep"
    result = write_report(real, out)
    names = sorted(p.name for p in result.files)
    assert names == [
        "robot_1_fig3.png",
        "robot_2_fig3.png",
        "summary.json",
        "timeline.png",
        "trajectories.png",
    ]
    for p in result.files:
        if p.suffix == ".png":
            data = p.read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(json.dumps(A.summarize(real).to_dict()))
    assert set(summary["followers"]) == {"robot_1", "robot_2"}
    for f in summary["followers"].values():
        # the controller's commands, before the drive clips them to these bounds
        assert f["max_abs_v_raw"] <= P.v_max + 1e-9 and f["max_abs_omega_raw"] <= P.omega_max + 1e-9
        assert f["max_abs_v_raw"] > 0.1  # the followers drove
        assert 0.0 <= f["tracking_fraction"] <= 1.0 and f["tail"]["samples"] > 0
        assert f["min_clearance"] <= f["min_clearance_static"]
    lines = result.table.splitlines()
    assert lines[0].split()[0] == "follower" and lines[2].startswith("robot_1")


def test_report_of_a_cut_log_uses_what_is_complete(real, tmp_path):
    cut = cut_copy(real, tmp_path / "cut.mcap", 0.5)
    with pytest.warns(TruncatedMcapWarning):
        result = write_report(cut, tmp_path / "rep")
    s = result.summary
    assert s.run["complete"] is False and "CUT" in result.table
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedMcapWarning)
        full = A.summarize(real)
    assert s.followers["robot_1"].duration_s < full.followers["robot_1"].duration_s


def test_figures_drawn_in_parallel_are_the_files_drawn_in_turn(real, tmp_path):
    alone = write_report(real, tmp_path / "alone", workers=1)
    parallel = write_report(real, tmp_path / "parallel", workers=2)
    assert [p.name for p in parallel.files] == [p.name for p in alone.files]
    for a, b in zip(alone.files, parallel.files, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def _mark_pid(directory, k):
    time.sleep(0.2)  # long enough that both workers take jobs
    path = directory / f"{k}-{os.getpid()}"
    path.touch()
    return path


def test_draw_figures_runs_the_jobs_in_forked_workers_and_keeps_their_order(tmp_path):
    jobs = [(_mark_pid, (tmp_path, k)) for k in range(6)]
    files = draw_figures(jobs, workers=2)
    assert [int(p.name.split("-")[0]) for p in files] == list(range(6))
    pids = {int(p.name.split("-")[1]) for p in files}
    assert os.getpid() not in pids and len(pids) == 2
    here = draw_figures(jobs[:2], workers=1)
    assert {int(p.name.split("-")[1]) for p in here} == {os.getpid()}


def _fail():
    raise RuntimeError("this figure cannot be drawn")


def test_a_failed_figure_stops_the_figures_not_started_and_is_raised(tmp_path):
    def slow(k):
        time.sleep(0.5)
        return _mark_pid(tmp_path, k)

    jobs = [(_fail, ())] + [(slow, (k,)) for k in range(1, 8)]
    with pytest.raises(RuntimeError, match="cannot be drawn"):
        draw_figures(jobs, workers=2)
    drawn = list(tmp_path.iterdir())
    assert len(drawn) < 7  # those not started when the failure came back were dropped


def test_a_report_over_an_earlier_ones_figures_names_those_it_did_not_draw(real, tmp_path):
    """A report --forced into the folder of a longer chain's left its robot_7_fig3.png and
    the rest beside its own, unsaid: two formations in one folder."""
    out = tmp_path / "rep"
    out.mkdir()
    for name in ("robot_7_fig3.png", "robot_12_fig3.png", "notes.png", "robot_1_fig3.png"):
        (out / name).write_bytes(b"earlier")
    with pytest.warns(UserWarning) as caught:
        write_report(real, out)
    (warning,) = [w for w in caught if "earlier report" in str(w.message)]
    assert str(warning.message) == (
        f"{out} also holds 2 figure(s) of an earlier report that this one did not draw "
        "(robot_7_fig3.png, robot_12_fig3.png); remove them, or report into a fresh --out"
    )
    assert (out / "robot_12_fig3.png").read_bytes() == b"earlier"  # the user's to remove
    assert (out / "robot_1_fig3.png").read_bytes() != b"earlier"  # this report's own
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_report(real, tmp_path / "fresh")  # nothing to say of a fresh folder


def test_the_figures_draw_the_series_they_name(real, tmp_path, keep_figures):
    """Fig. 3's curves are the follower's series, each on its own panel, and the map's paths
    are the robots' true poses (the files' names and sizes cannot tell a swapped axis)."""
    from snakeform.report import plots

    drawn = keep_figures(plots, "save_png")
    run = A.Run(real)
    s = A.follower_series(run, "robot_1")
    cl = A.clearance(run, "robot_1")
    bounds = A.summarize(real).bounds["robot_1"]
    plots.plot_follower(run, "robot_1", tmp_path / "f.png", [], bounds)
    plots.plot_trajectories(run, tmp_path / "t.png")
    fig3, trajectories = drawn
    deg = 180.0 / math.pi
    (a_rho, a_alpha), (a_rho_o, _), (a_v, a_w) = np.reshape(fig3.axes, (3, 2))
    expected = [
        (a_rho, "rho (true)", s.t, s.true_rho),
        (a_alpha, "alpha (true)", s.t, s.true_alpha * deg),
        (a_rho_o, "rho_o (lidar)", s.ctrl_t, s.rho_o),
        # the robots but the predecessor too (it drew the world's alone, named as it)
        (a_rho_o, "true clearance (world, other robots)", cl.t_ns / 1e9, cl.lidar_view),
        (a_v, "v_F (command)", s.cmd_t, s.cmd_v),
        (a_w, "omega_F (command)", s.cmd_t, s.cmd_omega),
    ]
    for ax, label, x, y in expected:
        line = next(ln for ln in ax.get_lines() if ln.get_label() == label)
        np.testing.assert_array_equal(line.get_xdata(), x, err_msg=label)
        np.testing.assert_array_equal(line.get_ydata(), y, err_msg=label)
    paths = {ln.get_label(): ln for ln in trajectories.axes[0].get_lines()}
    for robot, label in (("robot_0", "robot_0 (leader)"), ("robot_2", "robot_2")):
        truth = run.table(f"/{robot}/truth")
        np.testing.assert_array_equal(paths[label].get_xdata(), truth["pose_x"], err_msg=label)
        np.testing.assert_array_equal(paths[label].get_ydata(), truth["pose_y"], err_msg=label)


def test_the_map_is_cropped_to_the_paths_only_where_the_floor_is_far_longer():
    from snakeform.report.plots import CROP_RATIO, _view

    straight = [(np.linspace(-80.0, -35.0, 50), np.zeros(50))]  # a short run in a 400 m hall
    x0, x1, y0, y1 = _view(straight, (-200.0, -4.0, 200.0, 4.0))
    assert (y0, y1) == (-4.0, 4.0)  # the hall's width, whole
    assert -200.0 < x0 < -80.0 and -35.0 < x1 < 200.0 and x1 - x0 < 400.0 / CROP_RATIO
    room = [(np.array([-8.5, -5.0, -2.0]), np.array([-4.0, 3.0, 2.0]))]
    assert _view(room, (-10.0, -6.0, 10.0, 6.0)) == (-10.0, 10.0, -6.0, 6.0)  # a room: whole
    aisle = [(np.linspace(-13.0, 11.0, 20), np.full(20, -8.4))]  # one aisle of a 40 m square
    assert _view(aisle, (-20.0, -15.0, 20.0, 15.0)) == (-20.0, 20.0, -15.0, 15.0)


def test_a_map_too_flat_to_read_is_stretched_and_says_so(real, tmp_path, keep_figures, monkeypatch):
    from snakeform.report import plots

    # the whole 400 m hall at 8 m wide: drawn to scale, 0.16 in of axes for three tick labels
    assert plots.map_stretch(8.0 / 400.0) == pytest.approx(7.5)
    assert plots.map_stretch(12.0 / 20.0) == 1.0 == plots.map_stretch(plots.MIN_MAP_ASPECT)
    drawn = keep_figures(plots, "save_png")
    plots.plot_trajectories(A.Run(real), tmp_path / "room.png")
    monkeypatch.setattr(plots, "MIN_MAP_ASPECT", 5.0)  # the same view (2.8 high to 1), too flat
    plots.plot_trajectories(A.Run(real), tmp_path / "flat.png")
    (room,), (flat,) = (fig.axes[:1] for fig in drawn)
    assert room.get_ylabel() == "y [m]" and room.get_aspect() == 1.0
    assert flat.get_ylabel().startswith("y [m], stretched ") and flat.get_aspect() > 1.0


def test_a_long_chain_is_shaded_by_index_not_listed(real, tmp_path, keep_figures, monkeypatch):
    from snakeform.report import plots

    drawn = keep_figures(plots, "save_png")
    plots.plot_trajectories(A.Run(real), tmp_path / "listed.png")
    monkeypatch.setattr(plots, "LISTED_FOLLOWERS", 1)  # the 2 followers count as a long chain
    plots.plot_trajectories(A.Run(real), tmp_path / "shaded.png")
    listed, shaded = drawn
    labels = [t.get_text() for t in listed.axes[0].get_legend().get_texts()]
    assert labels == ["light zone", "robot_0 (leader)", "robot_1", "robot_2"]
    assert len(listed.axes) == 1
    labels = [t.get_text() for t in shaded.axes[0].get_legend().get_texts()]
    assert labels == ["light zone", "robot_0 (leader)"]
    assert shaded.axes[1].get_xlabel() == "follower (robot_K)"  # the colour bar
    colours = {ln.get_label(): ln.get_color() for ln in shaded.axes[0].get_lines()}
    assert colours["robot_1"] != colours["robot_2"]


def test_the_table_writes_no_negative_zero():
    from snakeform.report.text import _f

    assert [_f(x, ".1f") for x in (-0.04, -0.0, 0.04, -0.06, None)] == [
        "0.0",
        "0.0",
        "0.0",
        "-0.1",
        "-",
    ]
    assert _f(-1e-9, ".2f") == "0.00" and _f(-2.5, "g") == "-2.5"


def test_a_long_chains_report_names_a_few_of_its_files():
    from snakeform.commands.report import _listed

    few = ["summary.json", "trajectories.png", "robot_1_fig3.png", "timeline.png"]
    assert _listed(few) == ", ".join(few)
    many = ["summary.json", "trajectories.png"] + [f"robot_{k}_fig3.png" for k in range(1, 101)]
    assert _listed([*many, "timeline.png"]) == (
        "103 files: summary.json, trajectories.png, robot_1_fig3.png, robot_2_fig3.png, ..., "
        "robot_100_fig3.png, timeline.png"
    )


def test_the_timeline_has_no_blank_bands(real, tmp_path, keep_figures):
    from snakeform.report import plots

    drawn = keep_figures(plots, "save_png")
    plots.plot_timeline(A.Run(real), tmp_path / "timeline.png")
    assert drawn[0].axes[0].get_ylim() == (0.0, 4.0)  # two lanes for each of 2 followers, no more
