"""snakeform replay: the logged measurements, fed back into the controller, reproduce the logged
commands exactly; a change shows where a hand-built case says it must (tests/replaycases.py)."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import jsonschema
import numpy as np
import orjson
import pytest
from replaycases import DT, LOSS_TICK, RHO_STEP_TICK, TICKS, write_constructed_log

from snakeform.agents.barrier import barrier_grad
from snakeform.agents.params import FollowerParams
from snakeform.analysis.replay import Transition, replay, replay_setup
from snakeform.analysis.run import Run
from snakeform.cli import main
from snakeform.config import load_scenario
from snakeform.log.reader import iter_messages
from snakeform.log.schemas.catalogue import schema
from snakeform.log.schemas.measurement import measurement_from_msg, measurement_msg
from snakeform.sim import RunOptions, run
from snakeform.types import NO_OBSTACLE, Detection, DetectionReason, Measurement, Pose2D
from tools.gen_replay_refs import write_references

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def references(tmp_path_factory) -> Path:
    """The reference logs of make replay-refs, written afresh by this code."""
    out = tmp_path_factory.mktemp("replay-refs")
    write_references(out)
    return out


@pytest.fixture(scope="module")
def case(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "case.mcap"
    write_constructed_log(path)
    return path


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_reference_logs_replay_bit_for_bit(mode, references, tmp_path, capsys):
    # What make replay-check does, on the reference logs.
    log = references / f"{mode}.mcap"
    assert main(["replay", str(log), "--out", str(tmp_path / "out"), "--tol", "0"]) == 0
    out = capsys.readouterr().out
    assert "open-loop" in out and "every follower agrees (2)" in out
    results = replay(Run(log), replay_setup(Run(log)), tol=0.0)
    assert [r.robot for r in results] == ["robot_1", "robot_2"]
    for r in results:
        assert len(r.t_s) == 133 and r.first_differing is None and r.transitions == ()
        assert np.array_equal(r.logged_v, r.replayed_v) and np.array_equal(r.logged_w, r.replayed_w)
        assert r.logged_state == r.replayed_state and r.logged_region == r.replayed_region
        assert r.agree_share == 1.0


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_a_fresh_run_replays_bit_for_bit(mode, tmp_path):
    sc = load_scenario(
        REPO / "scenarios" / "paper_two_rooms.yaml",
        {"mode": mode, "duration_s": 1.5, "formation.followers": 1, "sensors.lidar.beams": 91},
    )
    log = tmp_path / "fresh.mcap"
    run(sc, RunOptions(out=log))
    (r,) = replay(Run(log), replay_setup(Run(log)), tol=0.0)
    assert len(r.t_s) == 50 and r.first_differing is None and r.transitions == ()
    # Every measurement message conforms to its schema and reads back to equal values.
    validator = jsonschema.Draft202012Validator(schema("snakeform.Measurement"))
    for m in iter_messages(log, "/robot_1/measurement"):
        validator.validate(m.data)
        meas, dt = measurement_from_msg(m.data)
        again = measurement_msg("robot_1", meas, dt)
        assert again == {k: v for k, v in m.data.items() if k != "timestamp"}
    # It tabulates (export, report): a tick without a camera frame reads NaN, not a boolean.
    table = Run(log).table("/robot_1/measurement")
    visible = table.columns["detection_visible"]
    frames = [
        m.data.get("detection") is not None for m in iter_messages(log, "/robot_1/measurement")
    ]
    assert len(visible) == 50 and 0 < sum(frames) < 50
    assert np.array_equal(np.isnan(visible), ~np.array(frames))


def test_measurement_round_trips_inf_none_and_every_field():
    det = Detection(False, DetectionReason.OCCLUDED, None, None, None, 2.5, 0.1, -0.2)
    meas = Measurement(1.23, det, NO_OBSTACLE, Pose2D(0.1, -0.2, 3.0), float("inf"))
    msg = measurement_msg("robot_3", meas, 0.03)
    # Absent (None, or +inf: nothing in range) is left out, never null.
    assert msg["obstacle"] == {"alpha_o": 0.0} and "front" not in msg
    assert set(msg["detection"]) == set(Detection.__dataclass_fields__) - {
        "rho",
        "alpha",
        "heading",
    }
    assert measurement_from_msg(msg) == (meas, 0.03)
    no_frame = {k: v for k, v in msg.items() if k != "detection"}
    assert measurement_from_msg(no_frame)[0].detection is None
    # Logs written before wrote null for absent: they decode the same.
    old = {**msg, "obstacle": {"rho_o": None, "alpha_o": 0.0}, "front": None}
    old["detection"] = {**msg["detection"], "rho": None, "alpha": None, "heading": None}
    assert measurement_from_msg(old) == (meas, 0.03)
    assert measurement_from_msg({**msg, "detection": None})[0].detection is None
    props = schema("snakeform.Measurement")["properties"]
    assert set(props) == {
        "timestamp",
        "robot",
        "dt",
        "t_s",
        "detection",
        "obstacle",
        "odom",
        "front",
    }
    assert set(props["detection"]["properties"]) == {f for f in Detection.__dataclass_fields__}
    with pytest.raises(ValueError, match="cannot log"):
        measurement_msg(
            "robot_1", Measurement(0.0, None, NO_OBSTACLE, Pose2D(0, 0, 0), -1e999), 0.03
        )


def test_k_rho_changes_exactly_the_ticks_where_rho_leaves_rho_d(case):
    # Ticks 0-9 see rho = rho_d: gB_rho = 0, v = 0 whatever k_rho is. Ticks 10-19 see rho = 2 m:
    # v changes by dk_rho gB_rho(2) (alpha = 0: cos = 1, omega = 0 on both sides). From tick 20
    # the leader is lost and path following does not read k_rho. The loss is the same tick:
    # open-loop, the measurements do not change.
    r0 = Run(case)
    (r,) = replay(r0, replay_setup(r0, ["controller.k_rho=0.006"]))
    p = FollowerParams.paper()
    assert r.first_differing == RHO_STEP_TICK
    assert np.flatnonzero(r.differs).tolist() == list(range(RHO_STEP_TICK, LOSS_TICK))
    g = barrier_grad(2.0, p.rho_d, p.rho_min, p.rho_max, p.beta_rho)
    assert float(np.abs(r.dv).max()) == pytest.approx(abs(0.006 - p.k_rho) * g, rel=1e-12)
    assert float(np.abs(r.dw).max()) == 0.0
    assert r.transitions == () and r.agree_share == 1 - 10 / TICKS


def test_the_stop_policy_holds_still_from_the_loss_and_skips_path_following(case, tmp_path, capsys):
    # Tick 20 declares the loss: align_and_sweep drives (12) from l = 0 at v_follow, stop holds
    # still. Tick 21: path_following_start becomes recovery_start, and stop never gives up.
    p = FollowerParams.paper()
    code = main(["replay", str(case), "--policy", "stop", "--out", str(tmp_path / "o")])
    assert code == 1
    out = capsys.readouterr().out
    assert "robot_1: first differing tick 20 (t = 0.600 s)" in out
    assert "path_following_start #1: logged 0.630 s, replayed absent" in out
    r0 = Run(case)
    (r,) = replay(r0, replay_setup(r0, policy="stop"))
    assert r.first_differing == LOSS_TICK
    assert r.logged_v[LOSS_TICK] == p.v_follow and r.replayed_v[LOSS_TICK] == 0.0
    t = (LOSS_TICK + 1) * DT
    assert r.transitions == (
        Transition("path_following_start", 1, t, None),
        Transition("recovery_start", 1, None, t),
    )
    assert set(r.replayed_state[LOSS_TICK + 1 :]) == {"recovery"}
    rows = list(csv.DictReader((tmp_path / "o" / "replay.csv").open()))
    assert len(rows) == TICKS and rows[LOSS_TICK]["agrees"] == "0" and rows[0]["agrees"] == "1"
    assert float(rows[LOSS_TICK]["dv"]) == -p.v_follow
    assert (tmp_path / "o" / "replay.png").stat().st_size > 10_000
    transitions = list(csv.DictReader((tmp_path / "o" / "transitions.csv").open()))
    assert [row["kind"] for row in transitions] == ["path_following_start", "recovery_start"]


def test_no_override_on_the_constructed_case_agrees(case, tmp_path):
    assert main(["replay", str(case), "--out", str(tmp_path / "o")]) == 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "controller.k_rhoo=1"], "--set: controller.k_rhoo: unknown key"),
        (["--set", "nowhere.k=1"], "--set: nowhere.k: unknown key"),
        (["--set", "controller.k_rho=-1"], "--set: controller.k_rho"),
        (["--policy", "pray"], "replay: error: --policy: unknown policy 'pray' (known: "),
        (["--set", "recovery=pray"], "replay: error: --set: recovery: unknown policy 'pray'"),
        (["--set", "follower.recovery=stop"], "--set: follower.recovery: is set as recovery"),
        # it named 'tracking', not the key given
        (["--set", "controller.tracking=bogus"], "--set: controller.tracking: must be paper"),
        # a barrier divides by rho_d - rho_min: refused, where it raised ZeroDivisionError
        (
            ["--set", "controller.rho_min=1.6", "--set", "controller.rho_d=1.6"],
            "--set: controller: not usable parameters: rho_d_gt_rho_min: rho_d must exceed rho_min",
        ),
    ],
)
def test_bad_overrides_are_one_line_exit_2(case, tmp_path, capsys, argv, message):
    assert main(["replay", str(case), "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err


def test_overrides_that_break_the_design_conditions_are_replayed_and_said(case, tmp_path):
    """v_follow = 5 (run refuses it without --allow-unsafe-params) was replayed in silence."""
    import warnings

    run = Run(case)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = replay_setup(run, ["controller.v_follow=5"])
    (w,) = caught
    assert str(w.message).startswith(
        "the overrides break the design conditions of robot_1: v_follow: (13): v_follow <= "
    )
    assert str(w.message).endswith(
        "replayed all the same, as run --allow-unsafe-params would run them"
    )
    assert setup.params["robot_1"].v_follow == 5.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        replay_setup(run, ["controller.k_rho=0.006"])  # within the conditions: nothing to say


def test_a_log_without_measurements_or_not_a_log_is_exit_2(tmp_path, capsys):
    old = tmp_path / "old.mcap"
    write_constructed_log(old, measurements=False)
    assert main(["replay", str(old), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"snakeform replay: error: {old}: /robot_1/measurement: no measurements: the log was "
        "written before replay (re-run it)"
    )
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    assert main(["replay", str(junk)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(junk) in err


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["--policy", "paper", "--set", "recovery=stop"], "recovery: is given by --policy too"),
        (
            ["--tracking", "trail", "--set", "controller.tracking=paper"],
            "controller.tracking: is given by --tracking too",
        ),
        (
            ["--set", "controller.k_rho=0.3", "--set", "controller.k_rho=0.4"],
            "controller.k_rho: is given twice",
        ),
    ],
)
def test_replay_refuses_a_key_given_twice(case, tmp_path, capsys, args, line):
    """One of the two values was used, and nothing said which (the header listed both)."""
    out = tmp_path / "o"
    assert main(["replay", str(case), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"snakeform replay: error: --set: {line}: give "), err
    assert err.count("\n") == 1 and not out.exists()


def test_replay_of_a_log_without_commands_says_so(tmp_path, capsys):
    """Measurements but no controller message: each follower 'agreed on all 0 ticks', then
    'differed' (exit 1)."""
    log = tmp_path / "no-commands.mcap"
    write_constructed_log(log, commands=False)
    assert main(["replay", str(log), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"snakeform replay: error: {log}: /robot_1/controller: no controller messages: no "
        "logged command to compare the replay with\n"
    )
    assert not (tmp_path / "o").exists()


def test_commands_no_figure_can_show_are_one_error_without_numpys_warnings(tmp_path):
    """Logged commands of 1e308 (a log edited by hand): the figure's own lines overflowed the
    transforms outside the check that save_png makes, printing numpy's warnings, then raised
    LinAlgError (a traceback)."""
    import types
    import warnings

    from snakeform.commands.replay import write_plot
    from snakeform.errors import InputError

    huge = np.array([0.0, 1e308, -1e308, 1e308, 0.0])
    r = types.SimpleNamespace(
        robot="robot_1",
        t_s=np.arange(5) * DT,
        logged_v=huge,
        replayed_v=np.zeros(5),
        logged_w=np.zeros(5),
        replayed_w=np.full(5, 1e308),
        first_differing=1,
    )
    png, log = tmp_path / "replay.png", tmp_path / "l.mcap"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(InputError) as info:
            write_plot(png, [r], [], log)
    assert str(info.value).startswith(f"{log}: replay.png: cannot be drawn: ")
    assert caught == [] and not png.exists()
    # An earlier replay's figure (replay --force into its folder) was removed, its tables
    # left beside no figure: the folder is now as it was.
    png.write_bytes(b"an earlier replay's figure")
    with pytest.raises(InputError):
        write_plot(png, [r], [], log)
    assert png.read_bytes() == b"an earlier replay's figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["replay.png"]


def test_replay_refuses_a_used_out_folder_without_force(case, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["replay", str(case), "--out", str(out)]) == 0
    assert main(["replay", str(case), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["replay", str(case), "--out", str(out), "--force"]) == 0


def _damaged_copy(log: Path, out: Path):
    """A copy of log with two bytes flipped in the middle of its first chunk of JSON messages
    (not the scans' lane), and that chunk's index."""
    from mcap.reader import make_reader

    data = bytearray(log.read_bytes())
    with log.open("rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    chunk = next(
        c
        for c in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        if any(not topics[k].endswith("/scan") for k in c.message_index_offsets)
    )
    at = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[at : at + 2] = bytes(255 - b for b in data[at : at + 2])
    out.write_bytes(bytes(data))
    return out, chunk


def test_a_damaged_chunk_is_refused_and_a_cut_log_replays(references, tmp_path, capsys):
    """A damaged chunk's ticks are lost, and replaying past them reported a false 'differ';
    a cut log is a whole prefix of its run, and replays."""
    log = references / "kinematic.mcap"
    data = log.read_bytes()
    damaged, chunk = _damaged_copy(log, tmp_path / "damaged.mcap")
    assert main(["replay", str(damaged), "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"snakeform replay: error: {damaged}: chunk at byte "), err
    assert err.endswith(": replay needs every tick, and its ticks are lost\n"), err
    assert not (tmp_path / "d").exists()
    # Salvaged, the file is whole again, but its ticks are still lost: its salvage record
    # says where, and the report says it too.
    salvaged = tmp_path / "salvaged.mcap"
    assert main(["salvage", str(damaged), str(salvaged)]) == 0
    capsys.readouterr()
    assert main(["replay", str(salvaged), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    start, end = chunk.message_start_time / 1e9, chunk.message_end_time / 1e9
    assert f"salvaged from a damaged log, which lost {start:.3f}-{end:.3f} s" in err, err
    assert not (tmp_path / "s").exists()
    assert main(["report", str(salvaged), "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert f"log salvaged WITH GAPS (damaged chunks lost {start:.3f}-{end:.3f} s)" in out, out
    summary = orjson.loads((tmp_path / "r" / "summary.json").read_bytes())
    assert summary["run"]["lost"] == [f"{start:.3f}-{end:.3f} s"]
    from snakeform.analysis import run_metrics

    assert run_metrics(log)["log_complete"] and not run_metrics(salvaged)["log_complete"]
    # Cut inside a measurement channel's record, after the follower record: a cut log, which
    # was read as one written before replay.
    among = tmp_path / "among.mcap"
    among.write_bytes(data[: data.index(b"/robot_1/measurement")])
    assert main(["replay", str(among), "--out", str(tmp_path / "a")]) == 2
    assert capsys.readouterr().err == (
        f"snakeform replay: error: {among}: cut before its /robot_1/measurement channel: "
        "nothing to replay\n"
    )
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: int(0.7 * len(data))])
    assert main(["replay", str(cut), "--out", str(tmp_path / "c"), "--tol", "0"]) == 0
    assert "every follower agrees (2)" in capsys.readouterr().out


def test_a_damaged_log_read_as_it_stands_reports_the_chunks_it_skipped(
    references, tmp_path, capsys
):
    """Read without a salvage, a damaged file's report warned of the chunk it skipped, then
    called the log complete, and a sweep's metrics called it complete too."""
    from snakeform.analysis import run_metrics

    damaged, chunk = _damaged_copy(references / "kinematic.mcap", tmp_path / "damaged.mcap")
    span = f"{chunk.message_start_time / 1e9:.3f}-{chunk.message_end_time / 1e9:.3f} s"
    assert main(["report", str(damaged), "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    out, err = capsys.readouterr()
    assert f"log DAMAGED (chunks skipped: {span}), complete up to " in out, out
    assert f"{damaged}: chunk at byte {chunk.chunk_start_offset} " in err, err
    summary = orjson.loads((tmp_path / "r" / "summary.json").read_bytes())
    assert summary["run"]["damaged"] == [span] and summary["run"]["lost"] == []
    with pytest.warns(UserWarning, match="chunk at byte"):
        assert not run_metrics(damaged)["log_complete"]


def test_a_controller_override_on_a_tree_keeps_each_siblings_own_setpoint(tmp_path, capsys):
    """--set controller.<field> was set on each follower's logged parameters: the siblings of a
    tree lost their own rho_d / cos(alpha_d) and lowered k_alpha, so replaying the run's own
    rho_d differed from tick 0, and a k_alpha past a sibling's design bound went through."""
    over = {"formation.edges": [[0, 1], [1, 2], [1, 3]], "formation.followers": 3}
    sc = load_scenario("scenarios/paper_two_rooms.yaml", {**over, "mode": "kinematic"})
    log = tmp_path / "tree.mcap"
    run(dataclasses.replace(sc, duration_s=3.0), RunOptions(out=log))
    logged = Run(log)
    same = replay_setup(logged, [f"controller.rho_d={sc.controller.rho_d}"])
    assert same.params == {r: logged.params_of(r) for r in logged.followers}
    assert same.params["robot_2"].rho_d > same.params["robot_1"].rho_d  # rho_d / cos(22.5)
    high = replay_setup(logged, ["controller.k_alpha=0.39"]).params
    assert high["robot_1"].k_alpha == 0.39
    assert high["robot_2"].k_alpha == high["robot_3"].k_alpha < 0.39  # lowered, as run does
    argv = ["replay", str(log), "--set", "controller.rho_d=1.5", "--out", str(tmp_path / "r")]
    assert main(argv) == 0
    assert "every follower agrees (3)" in capsys.readouterr().out
    # an alpha_d the formation would replace is refused, as run refuses it
    assert main(["replay", str(log), "--set", "controller.alpha_d_deg=5"]) == 2
    assert "--set: controller.alpha_d_deg: must be 0, got 5" in capsys.readouterr().err
