"""The GUI overlay's geometry (computed headless) and its calls in a DIRECT session."""

from __future__ import annotations

import math

import pytest

from snakeform.agents.avoidance import Region
from snakeform.agents.follower import FollowerDebug, FollowerMemory, FollowerOutput, FollowerState
from snakeform.log.scene import STATE_RGB
from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors.camera import CameraConfig
from snakeform.sim.gui import GuiOverlay, fov_segments, nearest_segment
from snakeform.types import Pose2D, Twist


def test_fov_wedge_edges_sit_at_the_half_fov_from_the_camera():
    pose = Pose2D(1.0, 2.0, math.pi / 2)
    segs = fov_segments(pose, (0.1, 0.0, 0.4), math.radians(35), 0.5, 3.0)
    assert len(segs) == 2 + 8
    (a0, a1), (b0, b1) = segs[0], segs[1]
    cam = (1.0, 2.1)  # the camera is 0.1 m ahead of the centre, i.e. +y here
    for p, r in ((a0, 0.5), (a1, 3.0), (b0, 0.5), (b1, 3.0)):
        assert math.hypot(p[0] - cam[0], p[1] - cam[1]) == pytest.approx(r)
        assert p[2] == 0.4
    # The right edge (-35 deg) points to the right of +y, i.e. towards +x.
    assert math.atan2(a1[1] - cam[1], a1[0] - cam[0]) == pytest.approx(math.radians(90 - 35))
    # The far arc is closed: consecutive chords share their ends.
    for (_, e), (s, _) in zip(segs[2:-1], segs[3:], strict=True):
        assert e == pytest.approx(s)


def test_nearest_segment_points_at_the_return():
    seg = nearest_segment(Pose2D(0, 0, math.pi), 0.8, math.pi / 2, 0.33)
    assert seg[0] == (0.0, 0.0, 0.33)
    assert seg[1][:2] == pytest.approx((0.0, -0.8))
    assert nearest_segment(Pose2D(0, 0, 0), math.inf, 0.0, 0.33) is None


def test_overlay_paints_robots_by_state_in_a_direct_session():
    with PhysicsSession() as s:
        robots = [
            Pioneer3AT(s, Pose2D(0, 0, 0), DriveMode.KINEMATIC),
            Pioneer3AT(s, Pose2D(-1.5, 0, 0), DriveMode.KINEMATIC),
        ]
        overlay = GuiOverlay(s, robots, CameraConfig(), 0.33)
        debug = FollowerDebug(
            state=FollowerState.PATH_FOLLOWING,
            region=Region.TF,
            rho_o=0.8,
            alpha_o=0.2,
            rho=None,
            alpha=None,
            b_rho=None,
            b_alpha=None,
            grad_b_rho=None,
            grad_b_alpha=None,
            nominal=Twist(0.3, 0.0),
            path=None,
            missed_frames=1,
            recovery_phase=None,
        )
        out = FollowerOutput(Twist(0.3, 0.0), FollowerMemory.initial(), debug, ())
        overlay.update([Pose2D(0, 0, 0), Pose2D(-1.5, 0, 0)], {1: out})
        colour = s.bullet.getVisualShapeData(robots[1].body_id)[0][7]
        assert colour[:3] == pytest.approx(STATE_RGB["path_following"])
        assert s.bullet.getVisualShapeData(robots[0].body_id)[0][7][:3] == pytest.approx(
            STATE_RGB["leader"]
        )
