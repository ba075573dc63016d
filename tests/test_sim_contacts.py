"""The loop's contact reporting and the first scan of a kinematic run.

Contacts are found with one query for the whole session; in kinematic mode the robot-floor
pairs are left out of collision detection. These tests pin what that must keep: a touch is
reported once, by the robot that is in it (the lower index for two robots), labelled with what
it touched, never the floor; and the scans of the very first tick see the other robots.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from snakeform.config import load_scenario
from snakeform.sim import RunOptions, Simulation, run
from snakeform.types import Pose2D

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
STILL = RunOptions(sensors=False, controllers=False)  # followers hold still, no avoidance


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_leader_reversing_into_a_still_follower_is_one_contact(mode):
    # The leader starts 1.5 m ahead of robot_1, turns back at x = 3 m and drives through the
    # spot where robot_1 stands: it meets robot_1's front after about 6 m of driving. (Sooner,
    # and the spawn would keep robot_1 off the route ahead.)
    sc = load_scenario(
        SCENARIOS / "open_square.yaml",
        {
            "mode": mode,
            "duration_s": 30.0,
            "formation.followers": 2,
            "leader.start": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0},
            "leader.route": [[3.0, 0.0], [-3.0, 0.0]],
        },
    )
    sim = Simulation(sc, STILL)
    assert sim.spawn[1] == Pose2D(-1.5, 0.0, 0.0)
    sim.close()
    result = run(sc, STILL)
    assert result.collisions, "the leader never touched robot_1"
    first = result.collisions[0]
    assert (first.robot, first.other) == (0, "robot_1")
    assert 15.0 < first.t_s < 30.0
    # A robot-robot touch is reported once, by the lower index, not by both robots.
    assert not [c for c in result.collisions if c.robot == 1 and c.other == "robot_0"]
    assert all(c.other != "floor" for c in result.collisions)


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_driving_into_the_dividing_wall_is_labelled(mode):
    # two_rooms' dividing wall (walls[4]) runs along x = 2 from y = -6 to -0.7; the leader
    # heads straight at it from x = 0.3, between box 4 and a cylinder, its avoidance off
    # (no sensors).
    sc = load_scenario(
        SCENARIOS / "paper_two_rooms.yaml",
        {
            "mode": mode,
            "duration_s": 8.0,
            "formation.followers": 1,
            "leader.start": {"x": 0.3, "y": -4.0, "yaw_deg": 0.0},
            "leader.route": [[4.0, -4.0]],
        },
    )
    result = run(sc, RunOptions(sensors=False))
    walls = [c for c in result.collisions if c.robot == 0]
    assert walls, "the leader never touched the wall"
    assert walls[0].other == "walls[4]"
    # The front (0.254 m ahead of the centre) reaches the wall's face (x = 1.95) after
    # 1.4 m, at no more than 0.3 m/s.
    assert 1.4 / 0.3 - 0.5 < walls[0].t_s < 8.0
    final = result.final_states[0].pose
    if mode == "dynamic":
        assert final.x < 2.0  # the wall stops it
    else:
        assert final.x > 2.0  # teleported through: kinematic contacts are reported, not solved


@pytest.mark.parametrize("backend", ["planar", "pybullet"])
def test_first_kinematic_scan_sees_the_robots_as_a_later_one_does(backend):
    # PyBullet's ray casts read the bodies' bounding boxes, which a teleport leaves stale until
    # a collision pass: the reference backend is the one this guards.
    sc = load_scenario(
        SCENARIOS / "paper_two_rooms.yaml",
        {
            "mode": "kinematic",
            "formation.followers": 2,
            "sensors.lidar.noise": False,
            "sensors.lidar.backend": backend,
        },
    )
    sim = Simulation(sc, RunOptions())
    try:
        states = sim.read_states()
        first, _, _ = sim.sense(states)
        # The same instant again, after a collision pass has refreshed every bounding box.
        sim.session.bullet.performCollisionDetection()
        again = sim.lidar.scan([s.pose for s in states], 0.0, [g["lidar"] for g in sim.rngs])
        for k in range(len(sim.robots)):
            np.testing.assert_array_equal(first[k].body_ids, again[k].body_ids)
            np.testing.assert_allclose(first[k].ranges, again[k].ranges, atol=1e-9)
        # robot_1 stands 1.5 m behind the leader facing it: its scan meets the leader.
        assert sim.robots[0].body_id in set(first[1].body_ids.tolist())
    finally:
        sim.close()
