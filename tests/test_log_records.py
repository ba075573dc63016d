"""snakeform.log.topics and snakeform.log.metadata against a real run's log: the topic catalogue
gives the run's channels in their order, and every metadata record's encoder gives back the
strings the run wrote (and its decoder reads them)."""

from __future__ import annotations

import orjson
import pybullet
import pytest
from logfixtures import REPO, real_log, topic_digests

import snakeform.log.metadata as md
from snakeform.agents.params import FollowerParams
from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.formation import Formation, chain
from snakeform.log.reader import read_summary_info
from snakeform.log.topics import (
    ROBOT_TOPICS,
    RUN_TOPICS,
    robot_index,
    robot_of_topic,
    run_topics,
    schema_of,
)
from snakeform.log.writer import Recorder
from snakeform.types import Pose2D

log = pytest.fixture(scope="module")(real_log)

# The overrides logfixtures.real_log runs with.
OVERRIDES = {
    "duration_s": 12.0,
    "mode": "kinematic",
    "formation.followers": 2,
    "sensors.camera.dropout_rate": 0.1,
    "sensors.camera.burst_length": 3.0,
}


def test_run_topics_give_a_real_logs_channels_in_order(log):
    info = read_summary_info(log)
    channels = [(c.topic, c.schema_name) for c in info.channels]
    assert channels == run_topics(3)
    for topic, schema_name in channels:
        assert schema_of(topic) == schema_name
    assert schema_of("/robot_12/scan") == "foxglove.LaserScan"
    assert schema_of("/robot_1/nothing") is None and schema_of("/elsewhere") is None
    assert len(run_topics(1)) == 5 + len(RUN_TOPICS)
    assert len(run_topics(4)) == 4 * 5 + 3 * 4 + len(RUN_TOPICS)
    assert schema_of("/robot_3/sonar") == "snakeform.Sonar" and schema_of("/sonar")
    assert [t.suffix for t in ROBOT_TOPICS if t.followers_only] == [
        "detection",
        "controller",
        "measurement",
        "trail",
    ]
    assert schema_of("/robot_2/trail") == "foxglove.SceneUpdate"
    assert robot_of_topic("/robot_3/cmd") == "robot_3" and robot_of_topic("/tf") is None
    assert robot_index("robot_11") == 11
    with pytest.raises(ValueError, match="not a robot name"):
        robot_index("robot_x")


def test_encoders_give_back_the_records_a_run_wrote(log):
    meta = read_summary_info(log).metadata
    sc = load_scenario(REPO / "scenarios" / "paper_two_rooms.yaml", OVERRIDES)
    assert md.scenario_metadata(sc.raw) == meta[md.SCENARIO]
    # The record holds the whole resolved scenario: decoded, every key of sc.raw and its value
    # (as JSON carries it), not only what the encoder chose to write.
    back = md.scenario_from_metadata(meta[md.SCENARIO], log)
    assert back == orjson.loads(orjson.dumps(sc.raw))
    assert {"name", "world", "seed", "mode", "safety", "follower", "controller"} <= set(back)
    assert md.run_metadata(
        seed=sc.seed,
        pybullet_version=str(pybullet.getAPIVersion()),
        mode=sc.mode.value,
        robots=3,
        control_period_s=sc.timing.control_period_s,
    ) == dict(meta[md.RUN])
    rec = md.run_from_metadata(meta[md.RUN])
    assert rec.seed == sc.seed and rec.mode == "kinematic"
    assert rec.control_period_s == sc.timing.control_period_s
    assert set(rec.versions) == {"snakeform_version", "pybullet_version", "python_version"}

    formation = chain(sc.formation.followers)
    assert formation.to_metadata() == meta[md.FORMATION]
    decoded = Formation.from_metadata(meta[md.FORMATION], str(log))
    assert decoded.predecessor == formation.predecessor
    assert decoded.to_metadata() == meta[md.FORMATION]

    params = {
        int(r.removeprefix("robot_")): FollowerParams.from_metadata(text)
        for r, text in meta[md.CONTROLLERS].items()
    }
    assert all(isinstance(p, FollowerParams) for p in params.values())
    assert md.controllers_metadata(params) == meta[md.CONTROLLERS]
    assert md.controller_from_metadata(meta[md.CONTROLLERS], "robot_1", log) == params[1]
    assert md.controller_from_metadata(meta[md.CONTROLLERS], "robot_0", log) is None

    spawn = md.spawn_from_metadata(meta[md.SPAWN], log)
    assert list(spawn) == ["robot_0", "robot_1", "robot_2"]
    assert md.spawn_metadata(list(spawn.values())) == meta[md.SPAWN]

    result = md.result_from_metadata(meta[md.RESULT])
    assert result.interrupted is None and result.sim_s == pytest.approx(12.0)
    assert md.result_metadata(result.wall_s, result.interrupted, result.sim_s) == meta[md.RESULT]


def test_records_round_trip_through_a_file(tmp_path):
    params = FollowerParams.paper()
    poses = [Pose2D(0.0, 1.5, 0.25), Pose2D(-1.0 / 3.0, 2.0, -3.0)]
    formation = Formation.from_metadata({"edges": "0->1;0->2;1->3"}, "<test>")
    records = {
        md.SCENARIO: md.scenario_metadata({"name": "s", "controller": {"rho_d": 1.5}}),
        md.RUN: md.run_metadata(
            seed=7, pybullet_version="201908010", mode="dynamic", robots=4, control_period_s=0.03
        ),
        md.FORMATION: formation.to_metadata(),
        md.CONTROLLERS: md.controllers_metadata({1: params, 2: params}),
        md.SPAWN: md.spawn_metadata(poses),
    }
    path = tmp_path / "records.mcap"
    with Recorder(path, metadata=records) as rec:
        rec.add_metadata(md.RESULT, md.result_metadata(1.25, 2, 30.0))
    meta = read_summary_info(path).metadata
    assert md.scenario_from_metadata(meta[md.SCENARIO], path) == {
        "name": "s",
        "controller": {"rho_d": 1.5},
    }
    run = md.run_from_metadata(meta[md.RUN])
    assert (run.seed, run.mode, run.control_period_s) == (7, "dynamic", 0.03)
    assert meta[md.RUN]["robots"] == "4" and meta[md.RUN]["control_period_s"] == "0.03"
    back = Formation.from_metadata(meta[md.FORMATION], str(path))
    assert back.predecessor == (None, 0, 0, 1) and meta[md.FORMATION]["kind"] == "tree"
    assert md.controller_from_metadata(meta[md.CONTROLLERS], "robot_2", path) == params
    assert list(md.spawn_from_metadata(meta[md.SPAWN], path).values()) == poses
    assert md.result_from_metadata(meta[md.RESULT]) == md.ResultRecord(1.25, 30.0, 2)
    assert meta[md.RESULT] == {
        "wall_s": "1.250000",
        "interrupted": "2",
        "signal": "SIGINT",
        "sim_s": "30.000000",
    }


def test_bad_records_are_input_errors():
    with pytest.raises(InputError, match="metadata.scenario.name: is not JSON"):
        md.scenario_from_metadata({"name": "not json"}, "x.mcap")
    with pytest.raises(InputError, match="metadata.controllers.robot_1"):
        md.controller_from_metadata({"robot_1": '{"rho_d": 1.5}'}, "robot_1", "x.mcap")
    with pytest.raises(InputError, match="bad edge"):
        Formation.from_metadata({"edges": "0->1;1-2"}, "x.mcap")
    with pytest.raises(InputError, match="metadata.spawn.robot_0"):
        md.spawn_from_metadata({"robot_0": "[1, 2]"}, "x.mcap")
    assert FollowerParams.from_metadata("{") is None
    assert FollowerParams.from_fields({"rho_d": True}) is None
    assert md.run_from_metadata({}) == md.RunRecord(None, None, None, {}, {})
    assert md.result_from_metadata({}) == md.ResultRecord(None, None, None)
    # digits str.isdigit admits and int refuses (superscripts) read as absent, not a traceback
    assert md.run_from_metadata({"seed": "\u00b2", "mode": "kinematic"}).seed is None
    assert md.run_from_metadata({"seed": "12"}).seed == 12
    assert md.result_from_metadata({"interrupted": "\u00b2"}).interrupted is None
    # past 64 bits (a log edited by hand) too: the report's summary.json could not be written
    huge = "9" * 23
    assert md.run_from_metadata({"seed": huge}).seed is None
    assert md.run_from_metadata({"seed": str(2**63 - 1)}).seed == 2**63 - 1
    assert md.result_from_metadata({"interrupted": huge}).interrupted is None
    assert md.result_from_metadata({"interrupted": "15"}).interrupted == 15
    with pytest.raises(InputError, match=r"missing ids \[2, 3, 4, 5, 6, \.\.\.\]"):
        Formation.from_metadata({"edges": "0->1;1->1000000000000"}, "x.mcap")


def test_a_log_without_scans_has_every_other_topic_message_for_message(log, tmp_path):
    """RunOptions.scan_rate_hz 0 (a sweep's log that is not kept) drops /robot_K/scan, its
    channel included, and changes nothing else: the same run's other topics are identical."""
    from snakeform.sim import RunOptions, run

    sc = load_scenario(REPO / "scenarios" / "paper_two_rooms.yaml", OVERRIDES)
    bare = tmp_path / "bare.mcap"
    run(sc, RunOptions(out=bare, scan_rate_hz=0.0))
    assert md.run_from_metadata(read_summary_info(bare).metadata[md.RUN]).scan_rate_hz == 0.0
    full_d, bare_d = topic_digests(log), topic_digests(bare)
    scans = {f"/robot_{k}/scan" for k in range(3)}
    assert scans <= set(full_d) and not scans & set(bare_d)
    assert bare_d == {t: d for t, d in full_d.items() if t not in scans}
    channels = [(c.topic, c.schema_name) for c in read_summary_info(bare).channels]
    assert channels == run_topics(3, scans=False)
    assert channels == [c for c in run_topics(3) if c[0] not in scans]


def _scan_times(path):
    from mcap.reader import make_reader

    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            if channel.topic.endswith("/scan"):
                out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def test_scans_logged_at_a_lower_rate_are_the_full_logs_at_the_clocks_instants(log, tmp_path):
    """RunOptions.scan_rate_hz 10 at a 0.03 s control period: each robot's scans are the full
    log's scans, byte for byte, at the first tick at or after each instant k / 10 s (the
    sensors' clock); every other topic is the same message for message."""
    from snakeform.sensors.clock import clock_index
    from snakeform.sim import RunOptions, run

    sc = load_scenario(REPO / "scenarios" / "paper_two_rooms.yaml", OVERRIDES)
    slow = tmp_path / "slow.mcap"
    run(sc, RunOptions(out=slow, scan_rate_hz=10.0))
    full_d, slow_d = topic_digests(log), topic_digests(slow)
    scans = {f"/robot_{k}/scan" for k in range(3)}
    assert {t: d for t, d in slow_d.items() if t not in scans} == {
        t: d for t, d in full_d.items() if t not in scans
    }
    full, part = _scan_times(log), _scan_times(slow)
    assert set(full) == set(part) == scans
    for topic in scans:
        ticks = [t for t, _ in full[topic]]
        keep = [
            i
            for i, t in enumerate(ticks)
            if i == 0 or clock_index(t / 1e9, 10.0) > clock_index(ticks[i - 1] / 1e9, 10.0)
        ]
        assert part[topic] == [full[topic][i] for i in keep]
        # 12 s at 10 Hz: the instants 0, 0.1, ..., 11.9 s, and 12.0 s if a tick lands on it
        assert 120 <= len(part[topic]) <= 121 and len(full[topic]) >= 3 * len(part[topic])
        gaps = {b - a for (a, _), (b, _) in zip(part[topic], part[topic][1:], strict=False)}
        assert gaps <= {90_000_000, 120_000_000}  # 3 or 4 ticks of 30 ms
    rec = md.run_from_metadata(read_summary_info(slow).metadata[md.RUN])
    assert rec.scan_rate_hz == 10.0
    assert md.run_from_metadata(read_summary_info(log).metadata[md.RUN]).scan_rate_hz is None


@pytest.mark.parametrize(
    ("text", "rate"),
    [("every", None), ("10.0", 10.0), ("0.0", 0.0), ("nan", None), ("-1", None), ("x", None)],
)
def test_the_run_records_scan_rate_decodes_to_a_rate_or_every_scan(text, rate):
    assert md.run_from_metadata({"scan_rate_hz": text}).scan_rate_hz == rate


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_runlog_refuses_a_scan_rate_that_is_not_a_finite_number_of_hz(bad, tmp_path):
    from snakeform.log.runlog import RunLog

    with pytest.raises(ValueError, match="scan_rate_hz must be a finite number >= 0"):
        md.check_scan_rate(bad)
    out = tmp_path / "never-written.mcap"
    with pytest.raises(ValueError, match="scan_rate_hz must be a finite number >= 0"):
        RunLog.open(out, None, scan_rate_hz=bad)  # refused before the header is read
    assert not out.exists()


@pytest.fixture(scope="module")
def full_and_metrics_logs(tmp_path_factory):
    """One run's ticks written twice, as a full log and as a metrics log: 15 s of the paper's
    two rooms, kinematic, 3 followers with camera dropouts (losses, blips and recoveries), and
    a collision and a monitor's event put into one tick, so that every kind of event is in."""
    import dataclasses

    from snakeform.log.runlog import RunLog
    from snakeform.sim.loop import recorded
    from snakeform.tick import Contact, MonitorEvent

    overrides = {
        **OVERRIDES,
        "duration_s": 15.0,
        "formation.followers": 3,
        "sensors.camera.light_burst_length": 30,
    }
    header, records = recorded(
        load_scenario(REPO / "scenarios" / "paper_two_rooms.yaml", overrides)
    )
    k = len(records) // 2
    extra = MonitorEvent(2, "monitor_start", "obstacle ahead", {"range_m": 0.3}, "WARNING")
    records[k] = dataclasses.replace(
        records[k],
        contacts=(Contact(records[k].t_s, 1, "wall_3"),),
        events=(*records[k].events, extra),
    )
    out = tmp_path_factory.mktemp("metrics-log")
    paths = {}
    for content in md.LOG_CONTENTS:
        paths[content] = out / f"{content}.mcap"
        log = RunLog.open(paths[content], header, content=content)
        for r in records:
            log.tick(r)
        log.close(wall_s=1.0, interrupted=None, sim_s=records[-1].t_s)
    return paths["full"], paths["metrics"]


def test_a_metrics_log_holds_the_full_logs_metrics_topics_message_for_message(
    full_and_metrics_logs,
):
    """RunLog content ``metrics`` (a sweep's log that is not kept) registers only the typed
    events, the followers' detection and controller topics and the leader's truth, writes each
    of their messages as the full log does, and says so in its run record; its other metadata
    is the same."""
    full, lean = full_and_metrics_logs
    full_d, lean_d = topic_digests(full), topic_digests(lean)
    wanted = {"/events/typed", "/robot_0/truth"} | {
        f"/robot_{k}/{s}" for k in (1, 2, 3) for s in ("detection", "controller")
    }
    assert set(lean_d) == wanted
    assert lean_d == {t: full_d[t] for t in wanted}
    info = read_summary_info(lean)
    assert [(c.topic, c.schema_name) for c in info.channels] == run_topics(4, content="metrics")
    assert [c for c in run_topics(4) if c[0] in wanted] == run_topics(4, content="metrics")
    rec = md.run_from_metadata(info.metadata[md.RUN])
    assert rec.content == "metrics" and rec.scan_rate_hz == 0.0
    assert md.run_from_metadata(read_summary_info(full).metadata[md.RUN]).content == "full"
    full_meta = dict(read_summary_info(full).metadata)
    assert "content" not in full_meta[md.RUN]
    lean_meta = dict(info.metadata)
    assert {**lean_meta.pop(md.RUN), "scan_rate_hz": "every"} == {
        **full_meta.pop(md.RUN),
        "content": "metrics",
    }
    assert lean_meta == full_meta


def test_run_metrics_of_a_metrics_log_are_the_full_logs(full_and_metrics_logs):
    """The sweep's row from its lean log equals the row from the full log of the same ticks,
    on a run with losses, recoveries, blips, a collision and a monitor's event."""
    from snakeform.analysis import run_metrics
    from snakeform.analysis.run import Run

    full, lean = full_and_metrics_logs
    row = run_metrics(full)
    assert row == run_metrics(lean)
    assert row["loss_events"] >= 3 and row["recovered"] >= 1 and row["blips"] >= 10
    assert row["collisions"] == 1 and row["log_complete"]
    kinds = set(Run(lean).events["kind"])
    assert {
        "leader_lost",
        "leader_reacquired",
        "recovery_start",
        "collision",
        "monitor_start",
    } <= kinds


@pytest.mark.parametrize("command", ["report", "export", "replay"])
def test_commands_that_want_a_full_log_refuse_a_metrics_log(
    command, full_and_metrics_logs, tmp_path, capsys
):
    from snakeform.cli import main

    _, lean = full_and_metrics_logs
    out = tmp_path / "out"
    argv = [command, str(lean), "--out", str(out)] + (
        ["--format", "csv"] if command == "export" else []
    )
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert f"{lean}: metadata.run.content: is 'metrics'" in err and f"'snakeform {command}'" in err
    assert not out.exists()


def test_runlog_refuses_a_content_it_does_not_know(tmp_path):
    from snakeform.log.runlog import RunLog

    with pytest.raises(ValueError, match="log content must be one of"):
        md.check_content("scans")
    out = tmp_path / "never-written.mcap"
    with pytest.raises(ValueError, match="log content must be one of"):
        RunLog.open(out, None, content="scans")  # refused before the header is read
    assert not out.exists()
    assert md.run_from_metadata({"content": "metrics"}).content == "metrics"
    assert md.run_from_metadata({"content": "nonsense"}).content == "full"
