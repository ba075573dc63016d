"""The tick contract: the loop's TickRecord, the log written from a header and records alone,
and the contact reader on a real PyBullet contact."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from logfixtures import logged_records, topic_digests

from snakeform.agents.leader import LeaderMemory, LeaderOutput
from snakeform.agents.params import FollowerParams
from snakeform.config import load_scenario
from snakeform.formation import chain
from snakeform.log.reader import iter_messages, read_summary_info
from snakeform.log.runlog import RunHeader, RunLog
from snakeform.log.validate import validate_log
from snakeform.physics import CONTACT_BODY_A, CONTACT_BODY_B, CONTACT_DISTANCE, PhysicsSession
from snakeform.sim import RunOptions, run
from snakeform.sim.contacts import touching_pairs
from snakeform.sim.loop import recorded
from snakeform.tick import Contact, MonitorEvent, TickRecord
from snakeform.types import Detection, DetectionReason, Pose2D, RobotState, Twist
from snakeform.world import load_world

REPO = Path(__file__).resolve().parent.parent


def _typed_events(path: Path) -> list[tuple[int, dict]]:
    return [(m.log_time_ns, m.data) for m in iter_messages(path, "/events/typed")]


def test_a_short_run_records_its_contacts_and_monitor_events_and_the_log_shows_them(tmp_path):
    # The leader drives into two_rooms' dividing wall (see test_sim_contacts); robot_1, with no
    # sensors, stays behind, so constraint (4) breaks as the leader pulls away.
    sc = load_scenario(
        REPO / "scenarios" / "paper_two_rooms.yaml",
        {
            "mode": "kinematic",
            "duration_s": 10.0,
            "formation.followers": 1,
            "leader.start": {"x": 0.3, "y": -4.0, "yaw_deg": 0.0},
            "leader.route": [[4.0, -4.0]],
        },
    )
    out = tmp_path / "run.mcap"
    records = logged_records(sc, out, RunOptions(sensors=False))
    assert [r.tick for r in records] == list(range(len(records)))
    assert all(isinstance(r, TickRecord) and len(r.states) == 2 for r in records)
    contacts = [(r.t_ns, c) for r in records for c in r.contacts]
    events = [(r.t_ns, e) for r in records for e in r.events]
    assert contacts and contacts[0][1] == Contact(contacts[0][1].t_s, 0, "walls[4]")
    assert any(e.kind == "constraint_4_violated" and e.robot == 1 for _, e in events)
    logged = _typed_events(out)
    assert [(t, p["details"]["other"]) for t, p in logged if p["kind"] == "collision"] == [
        (t, c.other) for t, c in contacts
    ]
    assert [(t, p["kind"], p["robot"]) for t, p in logged if p["kind"].startswith("constr")] == [
        (t, e.kind, f"robot_{e.robot}") for t, e in events
    ]
    validate_log(out, every=50)


def _header(world) -> RunHeader:
    formation = chain(1)
    return RunHeader(
        names=("robot_0", "robot_1"),
        predecessor=formation.predecessor,
        laser=(0.16, 0.0, 0.32),
        camera=(0.2, 0.0, 0.4),
        footprint=(0.508, 0.489),
        height=0.5,
        axle_height=0.11,
        fov=(math.radians(35.0), 0.5, 3.0),
        world=world,
        scenario_raw={"name": "by hand"},
        scenario_path=None,
        world_path=None,
        seed=7,
        mode="kinematic",
        control_period_s=0.03,
        pybullet_version="20220101",
        params={1: FollowerParams.paper()},
        spawn=(Pose2D(0.0, 0.0, 0.0), Pose2D(-1.5, 0.0, 0.0)),
        formation=formation,
    )


def test_the_log_is_written_from_a_header_and_hand_built_records_alone(tmp_path):
    header = _header(load_world(REPO / "worlds" / "open.yaml"))
    states = (
        RobotState(Pose2D(0.0, 0.0, 0.0), Twist(0.2, 0.0)),
        RobotState(Pose2D(-1.5, 0.0, 0.0), Twist(0.0, 0.0)),
    )
    seen = Detection(True, DetectionReason.OK, 1.49, 0.01, 0.0, 1.5, 0.0, 0.0)
    warning = MonitorEvent(1, "constraint_4_violated", "by hand", {"rho": 1.5}, "WARNING")
    record = TickRecord(
        tick=0,
        t_s=0.0,
        t_ns=0,
        states=states,
        scans=None,
        detections={1: seen},
        odometry=(Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0)),
        followers={},
        leader=LeaderOutput(Twist(0.2, 0.0), LeaderMemory(), (1.0, 0.0)),
        raw=(Twist(0.2, 0.0), Twist(0.0, 0.0)),
        saturated=(Twist(0.2, 0.0), Twist(0.0, 0.0)),
        contacts=(Contact(0.0, 1, "boxes[0]"),),
        events=(warning,),
    )
    out = tmp_path / "hand.mcap"
    log = RunLog.open(out, header)
    log.tick(record)
    log.close(wall_s=0.5, interrupted=None, sim_s=0.03)
    validate_log(out)
    topics = {m.topic for m in iter_messages(out)}
    assert {"/robot_0/truth", "/robot_1/detection", "/tf", "/world", "/robots"} <= topics
    assert "/robot_0/scan" not in topics and "/robot_1/controller" not in topics
    kinds = [(p["kind"], p["robot"]) for _, p in _typed_events(out)]
    assert kinds == [("constraint_4_violated", "robot_1"), ("collision", "robot_1")]
    meta = read_summary_info(out).metadata
    assert meta["run"]["robots"] == "2" and meta["run"]["mode"] == "kinematic"
    assert meta["spawn"]["robot_1"] == "[-1.5,0.0,0.0]"
    assert meta["result"]["sim_s"] == "0.030000"


def test_a_recorded_run_writes_the_log_the_run_writes(tmp_path):
    sc = load_scenario(
        REPO / "scenarios" / "two_rooms_door.yaml",
        {"mode": "kinematic", "duration_s": 1.5, "formation.followers": 2},
    )
    header, records = recorded(sc)
    assert header.names == ("robot_0", "robot_1", "robot_2") and len(records) == 50
    assert [r.tick for r in records] == list(range(50))
    offline, online = tmp_path / "offline.mcap", tmp_path / "online.mcap"
    log = RunLog.open(offline, header)
    for record in records:
        log.tick(record)
    log.close(wall_s=0.0, interrupted=None, sim_s=1.5)
    run(sc, RunOptions(out=online))
    assert topic_digests(offline) == topic_digests(online)


def test_the_scenes_keep_their_rates_on_the_sensors_clock(tmp_path):
    # 30 ms ticks do not divide 0.5 s: scheduled from the last write, the scenes came every
    # 17 ticks (0.51 s). On the clock they reach each instant k / rate at its first tick.
    sc = load_scenario(
        REPO / "scenarios" / "two_rooms_door.yaml",
        {"mode": "kinematic", "duration_s": 6.0, "formation.followers": 2},
    )
    out = tmp_path / "scenes.mcap"
    run(sc, RunOptions(out=out))
    ticks = sorted(m.log_time_ns for m in iter_messages(out, "/robot_0/truth"))
    assert len(ticks) == 200

    def first_ticks(rate_hz: float) -> list[int]:
        instants = [round(k * 1e9 / rate_hz) for k in range(math.ceil(6.0 * rate_hz))]
        return [min(t for t in ticks if t >= i - 1000) for i in instants]

    times = {
        topic: [m.log_time_ns for m in iter_messages(out, topic)]
        for topic in ("/sonar", "/world", "/robots")
    }
    assert times["/sonar"] == first_ticks(2.0) and len(times["/sonar"]) == 12
    assert times["/world"] == first_ticks(0.2) == [0, 5_010_000_000]
    # /robots: every instant, and the ticks where a follower's state changes besides
    changes = sorted({t for t, p in _typed_events(out) if p["kind"] == "leader_acquired"})
    assert set(first_ticks(2.0)) <= set(times["/robots"])
    assert set(times["/robots"]) - set(first_ticks(2.0)) <= set(changes) | set(ticks[:1])
    assert changes and set(changes) <= set(times["/robots"])


def test_the_contact_reader_on_a_real_pybullet_contact():
    with PhysicsSession() as s:
        b = s.bullet
        box = b.createCollisionShape(s.pb.GEOM_BOX, halfExtents=(0.5, 0.5, 0.5))
        # A static and a movable box (two static ones are never tested), 0.1 m into each other.
        first = b.createMultiBody(0.0, box, basePosition=(0.0, 0.0, 0.0))
        second = b.createMultiBody(1.0, box, basePosition=(0.9, 0.0, 0.0))
        b.performCollisionDetection()
        points = b.getContactPoints()
        assert points
        for c in points:
            assert {c[CONTACT_BODY_A], c[CONTACT_BODY_B]} == {first, second}
            assert c[CONTACT_DISTANCE] == pytest.approx(-0.1, abs=1e-3)
        assert set(touching_pairs(points)) <= {(first, second), (second, first)}
        assert len(list(touching_pairs(points))) == len(points)
        # A speculative point (positive distance: the bodies are near, not touching) is not a
        # touch: the same real point with its distance made positive.
        near = list(points[0])
        near[CONTACT_DISTANCE] = 0.01
        assert list(touching_pairs([tuple(near)])) == []
        b.resetBasePositionAndOrientation(second, (1.2, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        b.performCollisionDetection()
        assert list(touching_pairs(b.getContactPoints())) == []
