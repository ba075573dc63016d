"""What ``--gui`` draws in PyBullet's window: each follower's camera field of view and nearest
lidar return as debug lines, and each robot's state as the colour of its body.

The geometry is computed by pure functions (tested headless); :class:`GuiOverlay` only hands the
result to the physics session, replacing its debug items in place so that nothing piles up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from snakeform.agents.follower import FollowerOutput
from snakeform.log.scene import STATE_RGB
from snakeform.types import Pose2D

Point3 = tuple[float, float, float]
Segment = tuple[Point3, Point3]

FOV_RGB = (0.2, 0.5, 1.0)
OBSTACLE_RGB = (1.0, 0.1, 0.6)


def _to_world(pose: Pose2D, x: float, y: float, z: float) -> Point3:
    """The point (x, y) of pose's frame (m), in pose's parent frame, at height z (m)."""
    p = pose.compose(Pose2D(x, y, 0.0))
    return (p.x, p.y, z)


def fov_segments(
    pose: Pose2D, mount: Point3, half_fov: float, d_min: float, d_max: float
) -> list[Segment]:
    """The camera's field-of-view wedge in ``world``: two edge rays from d_min to d_max (m) at
    +/- half_fov (rad) about the camera's axis, and the far arc as 8 chords."""
    mx, my, mz = mount
    out: list[Segment] = []
    for a in (-half_fov, half_fov):
        c, s = math.cos(a), math.sin(a)
        out.append(
            (
                _to_world(pose, mx + d_min * c, my + d_min * s, mz),
                _to_world(pose, mx + d_max * c, my + d_max * s, mz),
            )
        )
    steps = 8
    arc = [-half_fov + 2 * half_fov * i / steps for i in range(steps + 1)]
    for a0, a1 in zip(arc[:-1], arc[1:], strict=True):
        out.append(
            (
                _to_world(pose, mx + d_max * math.cos(a0), my + d_max * math.sin(a0), mz),
                _to_world(pose, mx + d_max * math.cos(a1), my + d_max * math.sin(a1), mz),
            )
        )
    return out


def nearest_segment(pose: Pose2D, rho_o: float, alpha_o: float, z: float) -> Segment | None:
    """A line from the robot's centre to its nearest obstacle return (None when there is none);
    rho_o (m) and alpha_o (rad) in ``base_link``, drawn at height z (m)."""
    if not math.isfinite(rho_o):
        return None
    return (
        _to_world(pose, 0.0, 0.0, z),
        _to_world(pose, rho_o * math.cos(alpha_o), rho_o * math.sin(alpha_o), z),
    )


class GuiOverlay:
    """Keeps the debug lines and body colours of one run up to date in the GUI: the session's
    robots, the followers' camera config (its field of view drawn) and the scan plane's height
    laser_z (m above the floor), where the lines are drawn."""

    def __init__(self, session, robots, camera_cfg, laser_z: float):
        self.b = session.bullet
        self.robots = robots
        self.cam = camera_cfg
        self.laser_z = laser_z
        self._lines: dict[tuple[int, int], int] = {}
        self._colour: dict[int, str] = {}

    def _line(self, key: tuple[int, int], seg: Segment | None, rgb) -> None:
        old = self._lines.get(key, -1)
        if seg is None:
            if old >= 0:
                self.b.removeUserDebugItem(old)
                self._lines.pop(key)
            return
        kwargs = {"replaceItemUniqueId": old} if old >= 0 else {}
        self._lines[key] = self.b.addUserDebugLine(seg[0], seg[1], rgb, 2.0, 0, **kwargs)

    def _paint(self, k: int, state: str) -> None:
        if self._colour.get(k) == state:
            return
        self._colour[k] = state
        r, g, b = STATE_RGB[state]
        self.b.changeVisualShape(self.robots[k].body_id, -1, rgbaColor=(r, g, b, 1.0))

    def update(self, poses: Sequence[Pose2D], outputs: dict[int, FollowerOutput]) -> None:
        """Redraw for this tick: every robot's true pose (``world``) and the followers' outputs
        (their states colour the bodies; their nearest obstacles are drawn)."""
        self._paint(0, "leader")
        # Keep the formation in view: look at its centroid from behind the leader.
        cx = sum(p.x for p in poses) / len(poses)
        cy = sum(p.y for p in poses) / len(poses)
        spread = max(math.hypot(p.x - cx, p.y - cy) for p in poses)
        self.b.resetDebugVisualizerCamera(
            cameraDistance=3.0 + 1.5 * spread,
            cameraYaw=math.degrees(poses[0].theta) - 90.0,
            cameraPitch=-55.0,
            cameraTargetPosition=(cx, cy, 0.0),
        )
        for k in range(1, len(self.robots)):
            mount = self.robots[k].geometry.camera
            segs = fov_segments(poses[k], mount, self.cam.half_fov, self.cam.d_min, self.cam.d_max)
            for i, seg in enumerate(segs):
                self._line((k, i), seg, FOV_RGB)
            out = outputs.get(k)
            if out is None:
                continue
            d = out.debug
            self._line(
                (k, -1), nearest_segment(poses[k], d.rho_o, d.alpha_o, self.laser_z), OBSTACLE_RGB
            )
            self._paint(k, d.state.value)
