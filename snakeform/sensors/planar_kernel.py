"""Compiled casts of the planar scene (numba, cached): the lidar's and sonar's beam fans and the
camera's sight lines, every fan or line of a tick in one call; and, from
:mod:`snakeform.sensors.tick_kernel`, the compiled work around them.

Each kernel computes, pair by pair, what :class:`~snakeform.sensors.planar.PlanarScene`'s numpy
casts compute array by array: for every range and hit, the same formulas in the same order of
operations (no fastmath, so no reassociation and no fused multiply-adds) and the same tie rules
(a fan's beam keeps the last of equal hits in segment order, then circles; a sight line the
first). The culls before the exact tests are cheaper and a little wider (a squared distance, an
approximate atan2 widened by ``ATAN2_MARGIN``, a wedge test for narrow fans): they drop only
pairs the exact tests reject, so the hits are the same. Where the libm functions numpy calls
(cos, sin, atan2, hypot, asin, sqrt) are those numba calls, as with glibc, the results are bit
for bit numpy's; elsewhere they agree to a few ulps (``tests/test_planar_kernel.py`` holds them
to 1e-9 m and the same ids). The pre-cull is per fan or line: every segment group's box is
tested against the query's box (``BOX_MARGIN`` wider), runs of queries (a robot's sonar cones,
a camera's sight lines) against their joint box first. A fan of at most ``FEW_BEAMS`` beams
(a sonar cone) skips the angular interval and tests each of its beams exactly.

Imported lazily by :mod:`snakeform.sensors.planar` (importing numba costs about 0.4 s); compiled
functions are cached beside this module (``__pycache__``), or under ``NUMBA_CACHE_DIR`` when set.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snakeform.sensors.tick_kernel import (  # noqa: F401 - the kernels' one module to load
    ATAN2_ERROR,
    ATAN2_MARGIN,
    _atan2_approx,
    beam_points,
    cone_fans,
    finish_pings,
    finish_scans,
    lane_least,
    near_returns,
    nearest_points,
    place_sections,
    sector_least,
    sight_lines,
)

TWO_PI = 2.0 * math.pi
WEDGE_MARGIN = 1e-9  # relative: far above the rounding of a cross product, far below a beam step
FEW_BEAMS = 16  # a fan of at most this many beams (a sonar cone's) tests each beam exactly
_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def group_boxes(seg: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each group's box (lower, upper corners, (G, 2) each) of segments seg (S, 4: x0 y0 x1 y1)
    in groups seg[bounds[g]:bounds[g + 1]]."""
    n = len(bounds) - 1
    lo = np.empty((n, 2))
    hi = np.empty((n, 2))
    for g in range(n):
        x_lo, y_lo, x_hi, y_hi = np.inf, np.inf, -np.inf, -np.inf
        for e in range(bounds[g], bounds[g + 1]):
            for x, y in ((seg[e, 0], seg[e, 1]), (seg[e, 2], seg[e, 3])):
                x_lo, x_hi = min(x_lo, x), max(x_hi, x)
                y_lo, y_hi = min(y_lo, y), max(y_hi, y)
        lo[g, 0], lo[g, 1], hi[g, 0], hi[g, 1] = x_lo, y_lo, x_hi, y_hi
    return lo, hi


@njit(**_JIT)
def _meeting(glo, ghi, lo, hi, box_margin, out) -> int:
    """Writes to out, ascending, the groups whose box (glo, ghi) meets the box holding all the
    query boxes lo[j], hi[j] (widened by box_margin); returns their count."""
    qlo_x, qlo_y = np.min(lo[:, 0]) - box_margin, np.min(lo[:, 1]) - box_margin
    qhi_x, qhi_y = np.max(hi[:, 0]) + box_margin, np.max(hi[:, 1]) + box_margin
    m = 0
    for g in range(len(glo)):
        if glo[g, 0] > qhi_x or ghi[g, 0] < qlo_x or glo[g, 1] > qhi_y or ghi[g, 1] < qlo_y:
            continue
        out[m] = g
        m += 1
    return m


@njit(**_JIT)
def _outside_wedge(ax, ay, bx, by, u0x, u0y, u1x, u1y) -> bool:
    """Whether the segment a -> b (m, from the fan's origin) lies wholly outside the wedge
    from direction u0 counter-clockwise to u1 (less than a half turn apart): both its ends
    clockwise of u0 or both anticlockwise of u1, by more than a rounding margin. Only drops
    segments the exact tests reject: a point of the segment is a combination of its ends."""
    tol_a = WEDGE_MARGIN * (abs(ax) + abs(ay))
    tol_b = WEDGE_MARGIN * (abs(bx) + abs(by))
    if u0x * ay - u0y * ax < -tol_a and u0x * by - u0y * bx < -tol_b:
        return True
    return u1x * ay - u1y * ax > tol_a and u1x * by - u1y * bx > tol_b


@njit(**_JIT)
def _interval(start, width, heading, a_min, inc, nb, margin, out):
    """The beam index runs [out[0], out[1]] and [out[2], out[3]] (empty when lo > hi) of a fan
    inside the angular interval [start, start + width] (rad): ``planar._fan_pairs`` per pair."""
    rel = (start - heading - a_min) % TWO_PI
    f0 = rel / inc
    f1 = (rel + width) / inc
    turn = TWO_PI / inc
    out[0] = max(math.ceil(f0 - margin), 0.0)
    out[1] = min(math.floor(f1 + margin), nb - 1.0)
    out[2], out[3] = 0.0, -1.0
    if f1 - turn + margin >= 0:
        out[2] = max(math.ceil(f0 - turn - margin), 0.0)
        out[3] = min(math.floor(f1 - turn + margin), nb - 1.0)


@njit(**_JIT)
def cast_fans(
    seg, seg_ids, seg_robot, bounds, circles, circle_ids,
    origins, headings, angles, start, range_max, robots, box_lo, box_hi, cluster, margin,
    box_margin,
):  # fmt: skip
    """First hits (ids (N, nb) int64, -1: none; ranges (N, nb) m, inf: none) of N fans of nb
    beams, as ``PlanarScene.cast_fans`` (its arguments; seg as (S, 4), box_lo/box_hi each fan's
    pre-cull box, margin its INDEX_MARGIN). Fans come in runs of ``cluster``: the groups are
    matched against each run's box first, then against each fan's."""
    n, nb = len(origins), len(angles)
    a_min = angles[0]
    inc = angles[1] - angles[0]
    ids = np.full((n, nb), -1, np.int64)
    ranges = np.full((n, nb), np.inf)
    glo, ghi = group_boxes(seg, bounds)
    ux = np.empty(nb)
    uy = np.empty(nb)
    iv = np.empty(4)
    near = np.empty(len(glo), np.int64)
    n_near = 0
    narrow = (nb - 1) * inc < math.pi
    few = nb <= FEW_BEAMS
    reach2 = range_max * range_max * (1.0 + 1e-9)  # squared, a hair wide: a cull only
    for k in range(n):
        if k % cluster == 0:
            n_near = _meeting(glo, ghi, box_lo[k : k + cluster], box_hi[k : k + cluster],
                              box_margin, near)  # fmt: skip
        fx, fy, h = origins[k, 0], origins[k, 1], headings[k]
        for i in range(nb):
            th = h + angles[i]
            ux[i] = math.cos(th)
            uy[i] = math.sin(th)
        u0x, u0y, u1x, u1y = ux[0], uy[0], ux[nb - 1], uy[nb - 1]
        qlo_x, qlo_y = box_lo[k, 0] - box_margin, box_lo[k, 1] - box_margin
        qhi_x, qhi_y = box_hi[k, 0] + box_margin, box_hi[k, 1] + box_margin
        for gi in range(n_near):
            g = near[gi]
            if glo[g, 0] > qhi_x or ghi[g, 0] < qlo_x or glo[g, 1] > qhi_y or ghi[g, 1] < qlo_y:
                continue
            for e in range(bounds[g], bounds[g + 1]):
                if seg_robot[e] == robots[k]:
                    continue
                ax, ay = seg[e, 0] - fx, seg[e, 1] - fy
                bx, by = seg[e, 2] - fx, seg[e, 3] - fy
                cr = ax * by - ay * bx
                if not cr < 0:
                    continue
                if narrow and _outside_wedge(ax, ay, bx, by, u0x, u0y, u1x, u1y):
                    continue
                ex, ey = bx - ax, by - ay
                u = -(ax * ex + ay * ey) / max(ex * ex + ey * ey, 1e-300)
                u = min(max(u, 0.0), 1.0)
                nx, ny = ax + u * ex, ay + u * ey
                if not nx * nx + ny * ny <= reach2:
                    continue
                if few:  # every beam: cheaper than finding the few the segment spans
                    iv[0], iv[1], iv[2], iv[3] = 0.0, nb - 1.0, 0.0, -1.0
                else:  # a cheap atan2 widened by its error bound: the interval only culls
                    width = _atan2_approx(-cr, ax * bx + ay * by) + 2 * ATAN2_MARGIN
                    first = _atan2_approx(by, bx) - ATAN2_MARGIN
                    _interval(first, width, h, a_min, inc, nb, margin, iv)
                num = ax * ey - ay * ex
                for run in range(2):
                    for i in range(int(iv[2 * run]), int(iv[2 * run + 1]) + 1):
                        vx, vy = ux[i], uy[i]
                        den = vx * ey - vy * ex
                        t = num / den
                        s = (ax * vy - ay * vx) / den
                        if s >= 0 and s <= 1 and t >= start[k, i] and t <= range_max:
                            if t <= ranges[k, i]:
                                ranges[k, i] = t
                                ids[k, i] = seg_ids[e]
        for c in range(len(circles)):
            px, py, r = circles[c, 0] - fx, circles[c, 1] - fy, circles[c, 2]
            d = math.hypot(px, py)
            if not (d > r and d - r <= range_max):
                continue
            half = math.asin(min(r / d, 1.0))
            _interval(math.atan2(py, px) - half, 2 * half, h, a_min, inc, nb, margin, iv)
            for run in range(2):
                for i in range(int(iv[2 * run]), int(iv[2 * run + 1]) + 1):
                    b = ux[i] * px + uy[i] * py
                    disc = b * b - (px * px + py * py - r * r)
                    if not disc >= 0:
                        continue
                    t = b - math.sqrt(disc)
                    if t >= start[k, i] and t <= range_max and t <= ranges[k, i]:
                        ranges[k, i] = t
                        ids[k, i] = circle_ids[c]
    return ids, ranges


@njit(**_JIT)
def first_hits(seg, seg_ids, bounds, circles, circle_ids, a, b, skip, cluster, box_margin):
    """Per sight line a[j] -> b[j] ((R, 2) each, m), the body id first met (-1: none), skipping
    body skip[j], as ``PlanarScene.first_hits``; lines come in runs of ``cluster``, pre-culled
    together first."""
    n = len(a)
    out = np.full(n, -1, np.int64)
    glo, ghi = group_boxes(seg, bounds)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    near = np.empty(len(glo), np.int64)
    n_near = 0
    for j in range(n):
        if j % cluster == 0:
            n_near = _meeting(glo, ghi, lo[j : j + cluster], hi[j : j + cluster], box_margin, near)
        ax, ay = a[j, 0], a[j, 1]
        rx, ry = b[j, 0] - ax, b[j, 1] - ay
        qlo_x, qhi_x = lo[j, 0] - box_margin, hi[j, 0] + box_margin
        qlo_y, qhi_y = lo[j, 1] - box_margin, hi[j, 1] + box_margin
        best = np.inf
        for gi in range(n_near):
            g = near[gi]
            if glo[g, 0] > qhi_x or ghi[g, 0] < qlo_x or glo[g, 1] > qhi_y or ghi[g, 1] < qlo_y:
                continue
            for e in range(bounds[g], bounds[g + 1]):
                px, py = seg[e, 0] - ax, seg[e, 1] - ay
                ex, ey = seg[e, 2] - seg[e, 0], seg[e, 3] - seg[e, 1]
                den = rx * ey - ry * ex
                t = (px * ey - py * ex) / den
                s = (px * ry - py * rx) / den
                if t >= 0 and t <= 1 and s >= 0 and s <= 1 and seg_ids[e] != skip[j]:
                    if t < best:
                        best = t
                        out[j] = seg_ids[e]
        ll = max(rx * rx + ry * ry, 1e-300)
        for c in range(len(circles)):
            px, py, r = circles[c, 0] - ax, circles[c, 1] - ay, circles[c, 2]
            m = (px * rx + py * ry) / ll
            disc = m * m - (px * px + py * py - r * r) / ll
            if not disc >= 0:
                continue
            root = math.sqrt(disc)
            t0, t1 = max(m - root, 0.0), m + root
            if t1 >= 0 and t0 <= 1 and t0 < best:
                best = t0
                out[j] = circle_ids[c]
    return out


@njit(**_JIT)
def sight_clear(
    seg, seg_ids, bounds, circles, circle_ids, where, points, counts, own, target, start, cluster,
    box_margin,
):  # fmt: skip
    """Per camera frame f, how many of its counts[f] sight lines (``sight_lines`` of where,
    points, counts and start) are clear: :func:`first_hits` of their floor-plane projections,
    skipping body own[f], meets target[f] or nothing. One call for the rays' set-up, the cast
    and the count."""
    ray_from, ray_to = sight_lines(where, points, counts, start)
    skip = np.empty(len(points), np.int64)
    j = 0
    for f in range(len(counts)):
        for _ in range(counts[f]):
            skip[j] = own[f]
            j += 1
    a = np.ascontiguousarray(ray_from[:, :2])
    b = np.ascontiguousarray(ray_to[:, :2])
    ids = first_hits(seg, seg_ids, bounds, circles, circle_ids, a, b, skip, cluster, box_margin)
    clear = np.zeros(len(counts), np.int64)
    j = 0
    for f in range(len(counts)):
        for _ in range(counts[f]):
            if ids[j] == target[f] or ids[j] < 0:
                clear[f] += 1
            j += 1
    return clear


def arg(x, dtype) -> np.ndarray:
    """x as a writeable C-contiguous array of dtype: the one array type each kernel is compiled
    (and cached) for. Copies only when x is not that already."""
    a = np.asarray(x, dtype)
    if a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype, order="C")


def warm_up() -> None:
    """Load (or compile, the first time) every kernel for the array types the scene passes."""
    i64, f8 = np.zeros(1, np.int64), np.zeros(1)
    seg, bounds, circles = np.zeros((1, 4)), np.array([0, 1], np.int64), np.zeros((0, 3))
    xy, box = np.zeros((1, 2)), np.ones((1, 2))
    angles, start = np.array([0.0, 0.1]), np.ones((1, 2))
    cast_fans(seg, i64, i64, bounds, circles, i64[:0], xy, f8, angles, start, 1.0, i64, xy, box,
              1, 1e-6, 0.01)  # fmt: skip
    first_hits(seg, i64, bounds, circles, i64[:0], xy, box, i64, 1, 0.01)
    finish_scans(np.zeros((1, 2), np.int64), start.copy(), start, 0.1, 30.0, 2.0, 0.01, 0.02, True)
    flags = np.ones((1, 2), np.bool_)
    nearest_points(start, start, flags, np.ones(1, np.bool_), f8, f8, 0.1, f8)
    lane_least(start, start, flags, 0.3)
    trig = np.zeros((1, 3))
    near_returns(start, start, flags, start, flags, f8, f8, trig, trig, f8)
    origins, headings, lo, hi = cone_fans(np.zeros((1, 3)), trig, trig, f8, 0.1)
    finish_pings(start, start, 0.1, 5.0, 0.01, True)
    sight_lines(np.zeros((1, 7)), np.ones((1, 3)), np.ones(1, np.int64), 0.02)
    sight_clear(seg, i64, bounds, circles, i64[:0], np.zeros((1, 7)), np.ones((1, 3)),
                np.ones(1, np.int64), i64, i64, 0.02, 1, 0.01)  # fmt: skip
    place_sections(np.zeros((1, 2, 2)), 0, i64, np.zeros((1, 2, 2)), np.zeros((1, 3)))
    sector_least(f8, f8, np.ones(1, np.bool_), f8, f8)
    beam_points(start, f8, f8, 0.1, 0.0)
