"""The sonar rings and the collision monitor in real runs (docs/safety.md).

- the sonar hears a wall behind the robot at the range and on the transducers its geometry
  gives;
- a follower whose law (9) reverses it into a robot standing in the lidar's blind rear sector
  collides with ``safety: off`` and is stopped short by the rear sonar with the monitor on;
- a leader whose own avoidance is turned off drives into a wall with the monitor off, and stops
  short of it with the monitor on; the events carry the cause;
- with ``safety: off`` the paper's scenario writes exactly the payloads it writes without a
  sonar, and with the monitor on it never intervenes there (same payloads on every topic).
"""

from __future__ import annotations

import json
import math

import pytest
from logfixtures import topic_digests
from mcap.reader import make_reader

from snakeform.config import load_scenario
from snakeform.sensors.sonar import REAR, SONAR_MOUNTS
from snakeform.sim import RunOptions, Simulation, run
from snakeform.sim.guard import SAFETY_START
from snakeform.types import Pose2D, Twist

WALL_X = -1.0  # the wall's face behind the robot, m (world)
HALF_LENGTH = 0.254  # the Pioneer 3-AT's footprint, m from the centre to the front or back


def _place(sim: Simulation, k: int, pose: Pose2D) -> None:
    """Put robot k at pose (kinematic mode: the model's state and the body)."""
    robot = sim.robots[k]
    robot._pose = pose
    robot._teleport(pose)


def test_the_sonar_hears_a_wall_behind_at_its_range_and_bearing(make_world, make_scenario):
    world = make_world(
        {
            "name": "wall_behind",
            "floor": {"size": [30, 30]},
            "walls": [{"from": [WALL_X - 0.05, -5], "to": [WALL_X - 0.05, 5], "thickness": 0.1}],
        }
    )
    sc = make_scenario(
        world=str(world),
        formation={"followers": 0},
        sensors={"sonar": {"noise": False}},
    )
    sim = Simulation(sc, RunOptions())
    try:
        rec = sim.step()
    finally:
        sim.close()
    r = rec.sonar[0]
    cone, rays = sc.sensors.sonar.cone, sc.sensors.sonar.rays
    offsets = [-0.5 * cone + cone * i / (rays - 1) for i in range(rays)]
    for i, (mx, _, b) in enumerate(SONAR_MOUNTS):
        # The nearest of the cone's beams that meet the plane x = WALL_X.
        dists = [(WALL_X - mx) / math.cos(b + o) for o in offsets if math.cos(b + o) < 0]
        expected = min(dists) if dists else math.inf
        if expected <= sc.sensors.sonar.range_max:
            assert r.hit[i], i
            assert r.ranges[i] == pytest.approx(expected, abs=1e-6), i
        else:
            assert not r.hit[i] and r.ranges[i] == sc.sensors.sonar.range_max, i
    assert [i for i in range(16) if r.hit[i]] == [9, 10, 11, 12, 13, 14]
    # The two transducers facing straight back (bearing +-170 deg) hear it at 0.759 m.
    assert r.ranges[11] == pytest.approx((-WALL_X - 0.241) / math.cos(math.radians(2.5)))


def _reverse_run(make_scenario, safety: str, ticks: int = 200):
    """A chain robot_0 <- robot_1 <- robot_2. robot_1 starts 1.1 m behind the leader (law (9)
    backs it off towards rho_d = 1.5 m, 0.4 m away); robot_2 stands (commanded still) with its
    body 0.3 m behind robot_1's, in the lidar's blind rear sector. Returns (contacts, the
    least true gap between the two bodies, m, safety events of robot_1)."""
    sc = make_scenario(
        formation={"followers": 2},
        leader={"start": {"x": 0.0, "y": 0.0}, "route": [[0.1, 0.0]]},
        safety=safety,
    )
    sim = Simulation(sc, RunOptions())
    contacts, events, gaps = [], [], []
    try:
        _place(sim, 1, Pose2D(-1.1, 0.0, 0.0))
        _place(sim, 2, Pose2D(-1.1 - 2 * HALF_LENGTH - 0.3, 0.0, 0.0))
        for _ in range(ticks):
            states = sim.read_states()
            gaps.append(states[1].pose.x - states[2].pose.x - 2 * HALF_LENGTH)
            scans, detections, odoms = sim.sense(states)
            raw, _, _ = sim.decide(states, scans, detections, odoms)
            raw[2] = Twist(0.0, 0.0)  # robot_2 stands: it has broken down
            safe, ev = sim.team.guard(sim.session.time_s, raw, scans, sim.sonar_readings)
            events += [e for e in ev if e.robot == 1]
            sim.actuate(safe)
            contacts += sim.contacts()
            sim.advance()
    finally:
        sim.close()
    return contacts, min(gaps), events, raw


def test_the_monitor_stops_a_follower_reversing_into_a_robot_in_its_blind_sector(make_scenario):
    contacts, gap, events, _ = _reverse_run(make_scenario, "off")
    assert contacts, "with safety off, law (9) should back robot_1 into robot_2"
    assert gap < 0.01
    contacts, gap, events, raw = _reverse_run(make_scenario, "on")
    assert contacts == []
    assert raw[1].v < 0  # law (9) still asks to back off: the monitor holds it
    # Held at the stop distance (0.12 m), give or take the sonar's noise (sigma 0.01 m).
    assert 0.12 - 0.03 <= gap <= 0.16
    start = events[0]
    assert start.kind == SAFETY_START
    d = start.details
    assert d["sensor"] == "sonar" and d["transducer"] in REAR
    assert abs(d["bearing_rad"]) > math.radians(150)  # straight behind
    assert d["command_before"]["v"] < 0 and d["command_after"]["v"] > d["command_before"]["v"]
    assert 0.25 <= d["clearance_m"] <= 0.35  # robot_2's body, heard through the sonar's noise


def _wall_run(make_world, make_scenario, tmp_path, safety: str):
    world = make_world(
        {
            "name": "wall_ahead",
            "floor": {"size": [30, 30]},
            "walls": [{"from": [3.05, -5], "to": [3.05, 5], "thickness": 0.1}],
        }
    )
    # The leader's own avoidance is turned off: it drives at 0.5 m/s for a waypoint beyond the
    # wall and would stop only by hitting it.
    sc = make_scenario(
        world=str(world),
        formation={"followers": 0},
        leader={
            "start": {"x": 0.0, "y": 0.0},
            "route": [[6.0, 0.0]],
            "v_max": 0.5,
            "slow_distance": 0.0,
            "stop_distance": 0.0,
            "steer_gain": 0.0,
        },
        duration_s=12.0,
        safety=safety,
    )
    log = tmp_path / f"wall-{safety}.mcap"
    result = run(sc, RunOptions(out=log))
    events = []
    with open(log, "rb") as f:
        for _, _, msg in make_reader(f).iter_messages(topics=["/events/typed"]):
            events.append(json.loads(msg.data))
    return result, events


def test_the_monitor_stops_a_forward_drive_short_of_a_wall(make_world, make_scenario, tmp_path):
    result, events = _wall_run(make_world, make_scenario, tmp_path, "off")
    assert result.collisions, "with safety off the leader should drive into the wall"
    assert not [e for e in events if e["kind"].startswith("safety")]
    result, events = _wall_run(make_world, make_scenario, tmp_path, "on")
    assert result.collisions == ()
    gap = 3.0 - (result.final_states[0].pose.x + HALF_LENGTH)
    # At the stop distance (0.12 m), or a little short of it: an echo may come from anywhere
    # across a sonar's cone, so the oblique transducers place the wall nearer than it is.
    assert 0.12 - 0.02 <= gap <= 0.16
    safety = [e for e in events if e["kind"] == SAFETY_START]
    assert len(safety) == 1  # one intervention, logged once at its start, not every tick
    d = safety[0]["details"]
    assert safety[0]["robot"] == "robot_0"
    assert d["sensor"] in ("lidar", "sonar") and abs(d["bearing_rad"]) < math.radians(20)
    assert d["command_before"]["v"] == pytest.approx(0.5, abs=0.01)
    assert 0 <= d["command_after"]["v"] < d["command_before"]["v"]
    assert d["time_to_collision_s"] < 0.6


def test_safety_off_leaves_the_paper_scenario_as_it_was(tmp_path):
    runs = {}
    for tag, over in (
        ("bare", {"safety": False, "sensors.sonar.enabled": False}),
        ("off", {"safety": "off"}),
        ("on", {"safety": "on"}),
    ):
        sc = load_scenario(
            "scenarios/paper_two_rooms.yaml", {"mode": "kinematic", "duration_s": 25.0, **over}
        )
        run(sc, RunOptions(out=tmp_path / f"{tag}.mcap"))
        runs[tag] = topic_digests(tmp_path / f"{tag}.mcap")
    sonar = {t for t in runs["off"] if t.endswith("sonar")}
    assert sonar == {"/robot_0/sonar", "/robot_1/sonar", "/sonar"}
    assert not sonar & set(runs["bare"])
    assert {t: h for t, h in runs["off"].items() if t not in sonar} == runs["bare"]
    # The paper's run never comes within the monitor's reach: on, it writes the same payloads.
    assert runs["on"] == runs["off"]
