"""The leader's route following (snakeform.agents.leader), driven with the exact unicycle model:
routes with sharp corners are completed, and the look-ahead target never sits on the robot."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from snakeform.agents.leader import (
    LeaderMemory,
    LeaderParams,
    _lookahead_point,
    leader_step,
)
from snakeform.robots.pioneer3at import unicycle_step
from snakeform.types import Pose2D, Twist

DT = 0.03
P = LeaderParams()


def drive(route, start: Pose2D, max_s: float = 120.0, creep: float = 0.0):
    """Drive the leader along route from start; (time it finished or None, last pose, max |v|,
    max |omega|). creep (m/s): a drift along x added to every turn in place, as a skid-steer
    body's slip gives in the dynamic mode."""
    pose, memory = start, LeaderMemory()
    v_max = w_max = 0.0
    for k in range(round(max_s / DT)):
        out = leader_step(pose, route, memory, P)
        memory = out.memory
        if memory.done:
            return k * DT, pose, v_max, w_max
        v_max = max(v_max, abs(out.command.v))
        w_max = max(w_max, abs(out.command.omega))
        cmd = out.command
        if cmd.v == 0.0 and cmd.omega != 0.0:
            cmd = Twist(creep, cmd.omega)
        pose = unicycle_step(pose, cmd, DT)
    return None, pose, v_max, w_max


@pytest.mark.parametrize("creep", [0.0, 0.02, -0.02])
@pytest.mark.parametrize("turn_deg", [30.0, 90.0, 116.0, 150.0, 170.0, 180.0])
def test_corners_are_completed(turn_deg, creep):
    """A corner of any sharpness is driven through: a leader cutting a sharp corner neither
    reaches the corner nor projects past it, and once stalled there turning in place forever
    (the look-ahead target sat on the robot, and the segment never advanced). At a hairpin,
    with the drift of a turn in place, the target flipped between the legs and the leader
    turned back and forth for ever (-0.02 m/s at 170 degrees; 180 degrees in the dynamic mode)."""
    heading = math.radians(turn_deg)
    corner = (0.0, 0.0)
    end = (6.0 * math.cos(heading), 6.0 * math.sin(heading))
    route = ((-6.0, 0.0), corner, end)
    done, pose, v_max, w_max = drive(route, Pose2D(-6.0, 0.0, 0.0), creep=creep)
    assert done is not None
    # 12 m at 0.3 m/s take 40 s; the corner costs a little more.
    assert done < 40.0 + 10.0
    assert math.hypot(pose.x - end[0], pose.y - end[1]) < P.waypoint_tolerance
    assert v_max <= P.v_max + 1e-12 and w_max <= P.omega_max + 1e-12


def _first_far_point(route, seg, x, y, dist, step=1e-3):
    """A brute-force look-ahead target: the route sampled every ``step`` m of arc length from
    the robot's projection on segment seg; the first sample at least dist along the route and
    at least dist from (x, y), else the route's end (a route without hairpins)."""
    pts = np.array(route, dtype=float)
    a, b = pts[seg], pts[seg + 1]
    u = b - a
    t = min(max(float(np.dot((x, y) - a, u) / np.dot(u, u)), 0.0), 1.0)
    legs = [np.vstack([a + t * u, pts[seg + 1 :]])]
    samples = []
    for p0, p1 in zip(legs[0][:-1], legs[0][1:], strict=True):
        n = max(int(math.hypot(*(p1 - p0)) / step), 1)
        samples.append(p0 + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (p1 - p0))
    samples.append(pts[-1:])
    path = np.vstack(samples)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    far = (arc >= dist) & (np.hypot(path[:, 0] - x, path[:, 1] - y) >= dist)
    return tuple(path[np.argmax(far)]) if far.any() else tuple(pts[-1])


def test_lookahead_target_is_the_first_point_far_enough_along_and_from_the_robot():
    rng = np.random.default_rng(4)
    route = ((-6.0, 0.0), (0.0, 0.0), (-3.0, 6.0), (3.0, 8.0))  # turns of 117 and 98 degrees
    at_end = 0
    for _ in range(400):
        seg = int(rng.integers(0, len(route) - 1))
        a, b = np.array(route[seg]), np.array(route[seg + 1])
        on = a + rng.uniform(0.0, 1.0) * (b - a)
        x, y = on + rng.normal(0.0, 0.4, 2)
        pose = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        tx, ty = _lookahead_point(route, seg, pose, P.lookahead)
        assert (tx, ty) == route[-1] or math.hypot(tx - x, ty - y) >= P.lookahead - 1e-9
        want = _first_far_point(route, seg, float(x), float(y), P.lookahead)
        assert math.hypot(tx - want[0], ty - want[1]) < 3e-3, (seg, x, y)
        at_end += (tx, ty) == route[-1]
    assert 0 < at_end < 100  # near the end, and mostly not


def test_lookahead_on_a_straight_route_is_the_arc_length_point():
    route = ((0.0, 0.0), (10.0, 0.0))
    assert _lookahead_point(route, 0, Pose2D(2.0, 0.0, 0.0), 0.8) == pytest.approx((2.8, 0.0))
    assert _lookahead_point(route, 0, Pose2D(9.5, 0.0, 0.0), 0.8) == pytest.approx((10.0, 0.0))


def test_a_looping_route_within_the_tolerance_of_the_robot_ends_instead_of_recursing():
    # Every point within waypoint_tolerance: each restart reached the end again at once, and
    # leader_step called itself until RecursionError (a run 9 s in, or at t = 0).
    loop = dataclasses.replace(P, loop=True)
    for route in (((0.0, 0.0), (0.0, 0.1)), ((0.0, 0.0), (0.0, 0.0), (0.1, 0.0))):
        out = leader_step(Pose2D(0.0, 0.05, 0.0), route, LeaderMemory(), loop)
        assert out.memory.done and out.command == Twist(0.0, 0.0)
    # a closed loop that has somewhere to go starts again from its first segment
    route = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 0.0))
    out = leader_step(Pose2D(0.0, 0.05, 0.0), route, LeaderMemory(2), loop)
    assert not out.memory.done and out.memory.segment == 0 and out.command.v > 0.0


def test_a_looping_scenario_closes_its_route_and_drives_it_again():
    from pathlib import Path

    from snakeform.config import load_scenario
    from snakeform.sim.loop import recorded

    repo = Path(__file__).resolve().parent.parent
    # an open route (its end is not its start): at the end it recursed until RecursionError
    sc = load_scenario(
        repo / "scenarios" / "paper_two_rooms.yaml",
        {
            "mode": "kinematic",
            "duration_s": 40.0,
            "formation.followers": 0,
            "leader.route": [[-8.5, -4.0], [-5.0, -4.0]],
            "leader.loop": True,
        },
    )
    assert sc.leader.route == ((-8.5, -1.0), (-8.5, -4.0), (-5.0, -4.0), (-8.5, -1.0))
    _, records = recorded(sc)
    segments = [r.leader.memory.segment for r in records]
    laps = [s for i, s in enumerate(segments) if i == 0 or s != segments[i - 1]]
    assert laps == [0, 1, 2, 0] and not records[-1].leader.memory.done
    # back at the start after the lap, and on its way down the first leg again
    assert records[-1].states[0].pose.y < -1.5
