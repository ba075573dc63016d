"""The camera's line-of-sight rays: the sample points on a target robot, the rays' set-up, and
one batched cast of every camera's rays (rayTestBatch, or the planar scene).

See :mod:`snakeform.sensors.camera` for how a frame uses them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from snakeform.physics import PhysicsSession
from snakeform.sensors.lidar import MAX_RAYS_PER_BATCH
from snakeform.sensors.planar import BOX_MARGIN, PlanarScene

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


# A frame's sight lines: (its target's x, y, the cosine and sine of its yaw, its camera's x, y,
# z; m, ``world``) and the target's sample points ((x, y, z) in its base_link, m).
Rays = tuple[tuple[float, ...], tuple[tuple[float, float, float], ...]]


def sight_lines(rays: Sequence[Rays], kernel=None) -> tuple:
    """The line-of-sight rays of the frames (``world``, m; (R, 3) each, frame by frame): from
    :data:`LOS_START` along the line from each camera to each sample point of its target, to
    the point. All frames in one compiled pass (kernel: the planar kernels' module), or point
    by point in Python (a few dozen rays: cheaper than numpy's calls; lists of (x, y, z)), the
    same arithmetic."""
    if kernel is not None:
        counts = np.array([len(r[1]) for r in rays], np.int64)
        where = np.array([r[0] for r in rays], float)
        points = np.array([p for r in rays for p in r[1]], float)
        return kernel.sight_lines(where, points, counts, LOS_START)
    ray_from, ray_to = [], []
    for (plx, ply, cl, sl, cx, cy, mz), points in rays:
        for px, py, pz in points:
            tx, ty = plx + cl * px - sl * py, ply + sl * px + cl * py
            dx, dy, dz = tx - cx, ty - cy, pz - mz
            k = LOS_START / math.sqrt(dx * dx + dy * dy + dz * dz)
            ray_from.append((cx + k * dx, cy + k * dy, mz + k * dz))
            ray_to.append((tx, ty, pz))
    return ray_from, ray_to


def clear_counts(ids: Sequence[int], counts: Sequence[int], targets: Sequence[int]) -> list[int]:
    """Per frame f, how many of its counts[f] rays (the next ids, body ids first met, -1: none)
    are clear: they met its target, targets[f], or nothing."""
    out, lo = [], 0
    for k, tb in zip(counts, targets, strict=True):
        out.append(sum(1 for i in ids[lo : lo + k] if i == tb or i < 0))
        lo += k
    return out


def planar_clear(
    scene: PlanarScene, rays: Sequence[Rays], own: Sequence[int], targets: Sequence[int]
) -> list[int]:
    """:func:`clear_counts` of the frames' sight lines cast in the scene's plane, each frame's
    skipping its own body, own[f]: one compiled call for the set-up, the cast and the counts
    where the scene casts with the kernels, else :func:`sight_lines` and
    :meth:`~snakeform.sensors.planar.PlanarScene.first_hits`."""
    counts = [len(r[1]) for r in rays]
    # One camera's sight lines lie close together: the pre-cull takes them as a run.
    run = counts[0] if len(set(counts)) == 1 else 1
    kernel = scene.kernel()
    if kernel is None:
        a, b = (np.asarray(r).reshape(-1, 3)[:, :2] for r in sight_lines(rays))
        ids = scene.first_hits(a, b, np.repeat(own, counts), run).tolist()
        return clear_counts(ids, counts, targets)
    seg, seg_ids, _, bounds, circles, circle_ids = scene.kernel_scene()
    frames = (
        np.array([r[0] for r in rays], float),
        np.array([p for r in rays for p in r[1]], float),
        *(np.array(v, np.int64) for v in (counts, own, targets)),
    )
    static = (seg, seg_ids, bounds, circles, circle_ids)
    return kernel.sight_clear(*static, *frames, LOS_START, run, BOX_MARGIN).tolist()
