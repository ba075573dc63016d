"""The camera's line-of-sight rays: the sample points on a target robot, and one batched cast.

See :mod:`snakeform.sensors.camera` for how a frame uses them.
"""

from __future__ import annotations

import functools

from snakeform.physics import PhysicsSession
from snakeform.sensors.lidar import MAX_RAYS_PER_BATCH

LOS_START = 0.02  # m from the camera where line-of-sight rays start, clear of its own housing
# Sample points on the target, in its base_link as fractions of its footprint (length, width)
# and of its height above the floor: the centre at deck height, the chassis corners, the upper
# corners. The first los_samples are used.
LOS_FRACTIONS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.75),
    (0.4, 0.25, 0.45),
    (0.4, -0.25, 0.45),
    (-0.4, 0.25, 0.45),
    (-0.4, -0.25, 0.45),
    (0.3, 0.25, 0.8),
    (0.3, -0.25, 0.8),
    (-0.3, 0.25, 0.8),
    (-0.3, -0.25, 0.8),
)
MAX_LOS_SAMPLES = len(LOS_FRACTIONS)


@functools.lru_cache(maxsize=64)
def los_points_local(
    length: float, width: float, height: float, k: int
) -> tuple[tuple[float, float, float], ...]:
    """The first k line-of-sight sample points of a robot: (x, y) in its base_link (m) and z
    above the floor (m), for a footprint length x width and a height (m)."""
    return tuple((fx * length, fy * width, fz * height) for fx, fy, fz in LOS_FRACTIONS[:k])


def cast_ids(session: PhysicsSession, ray_from: list, ray_to: list) -> list[int]:
    """Body ids first struck by each ray (-1: none), in rayTestBatch chunks. A few dozen rays:
    plain lists cost pybullet no more than numpy arrays and save the conversions."""
    out: list[int] = []
    for lo in range(0, len(ray_from), MAX_RAYS_PER_BATCH):
        hi = lo + MAX_RAYS_PER_BATCH
        res = session.bullet.rayTestBatch(
            rayFromPositions=ray_from[lo:hi], rayToPositions=ray_to[lo:hi], numThreads=1
        )
        out.extend(r[0] for r in res)
    return out
