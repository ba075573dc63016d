"""The compiled work around the planar casts (numba, cached), every robot of a tick in one
call each: the lidar's noise and misses; the sonar's fans (origins, headings, pre-cull boxes)
and readings; the cameras' sight lines; the robots' cross-sections placed at their poses; the
followers' nearest obstacles and lane clearances; the collision monitor's points.

Each kernel computes, element by element, what its numpy reference (named in its docstring)
computes array by array, with the same formulas in the same order of operations (no fastmath:
no reassociation, no fused multiply-adds), so the results are bit for bit numpy's where the
libm functions are the same (glibc). Loaded with :mod:`snakeform.sensors.planar_kernel`
(``kernels.kernel_module``), which re-exports them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}
ATAN2_ERROR = 1e-5  # rad: the bound of _atan2_approx's error (tests/test_planar_kernel.py)
ATAN2_MARGIN = 1e-4  # rad added to each side of an interval from _atan2_approx
DIST2_MARGIN = 1e-9  # relative, on a squared distance: far above its rounding and hypot's


@njit(**_JIT)
def _atan2_approx(y, x):
    """atan2(y, x) (rad) to within ATAN2_ERROR: an odd polynomial for atan on [0, 1], the
    octants by symmetry."""
    ax, ay = abs(x), abs(y)
    big, small = max(ax, ay), min(ax, ay)
    if big == 0.0:
        return 0.0
    z = small / big
    z2 = z * z
    a = z * (
        0.99997726
        + z2
        * (
            -0.33262347
            + z2 * (0.19354346 + z2 * (-0.11643287 + z2 * (0.05265332 - z2 * 0.01172120)))
        )
    )
    if ay > ax:
        a = 0.5 * math.pi - a
    if x < 0:
        a = math.pi - a
    return -a if y < 0 else a


@njit(**_JIT)
def finish_scans(ids, ranges, z, range_min, range_max, switch, sigma_near, sigma_far, noise):
    """The lidar's noise and misses, in place, as ``LidarArray.scan`` applies them in numpy:
    a hit (an id, at range_min or beyond) gets sigma_near (under switch, m) or sigma_far times
    z added and is clipped to [range_min, range_max]; a miss reads range_max with id -1.
    Returns the hit flags."""
    n, nb = ranges.shape
    hit = np.empty((n, nb), np.bool_)
    for k in range(n):
        for i in range(nb):
            r = ranges[k, i]
            h = ids[k, i] >= 0 and r >= range_min
            hit[k, i] = h
            if h:
                if noise:
                    r = r + (sigma_near if r < switch else sigma_far) * z[k, i]
                    r = min(max(r, range_min), range_max)
                ranges[k, i] = r
            else:
                ranges[k, i] = range_max
                ids[k, i] = -1
    return hit


@njit(**_JIT)
def beam_points(r, c, s, lx, ly):
    """The points (px, py; (N, beams) each, m, ``base_link``) of ranges r ((N, beams), m) along
    beams of cosines c and sines s ((beams,)) from a laser at (lx, ly), as
    ``measurement.beam_grid`` computes them in numpy."""
    n, nb = r.shape
    px = np.empty((n, nb))
    py = np.empty((n, nb))
    for k in range(n):
        for i in range(nb):
            px[k, i] = lx + r[k, i] * c[i]
            py[k, i] = ly + r[k, i] * s[i]
    return px, py


@njit(**_JIT)
def nearest_points(px, py, hit, masked, mx, my, mask_r2, unmask2):
    """Per scan k, the nearest kept return of ``measurement.nearest_obstacles``, of the points
    (px, py) ((scans, beams), m, ``base_link``, hit flags hit): its beam index (-1: none) and
    its point. A return is kept unless scan k is masked and it lies within mask_r2 (m^2) of
    (mx[k], my[k]), except nearer than unmask2[k] (m^2) to the centre."""
    n, nb = px.shape
    best = np.full(n, -1, np.int64)
    bx = np.zeros(n)
    by = np.zeros(n)
    for k in range(n):
        least = np.inf
        for i in range(nb):
            if not hit[k, i]:
                continue
            x, y = px[k, i], py[k, i]
            d2 = x * x + y * y
            if masked[k]:
                dx, dy = x - mx[k], y - my[k]
                if dx * dx + dy * dy <= mask_r2 and not d2 < unmask2[k]:
                    continue
            if d2 < least:
                least = d2
                best[k], bx[k], by[k] = i, x, y
    return best, bx, by


@njit(**_JIT)
def lane_least(px, py, hit, half_width):
    """Per scan, the least squared distance (m^2; inf: none) from the centre of a return in the
    lane ahead (x > 0, |y| <= half_width m) of the points (px, py) ((scans, beams), m,
    ``base_link``, hit flags hit), as ``measurement.front_clearances``."""
    n, nb = px.shape
    out = np.full(n, np.inf)
    for k in range(n):
        least = np.inf
        for i in range(nb):
            x, y = px[k, i], py[k, i]
            if hit[k, i] and x > 0.0 and abs(y) <= half_width:
                least = min(least, x * x + y * y)
        out[k] = least
    return out


@njit(**_JIT)
def near_returns(px, py, hit, sr, shit, mx, my, ec, es, within):
    """Per robot k, what a collision monitor of reach within[k] (m) reads (``sim.guard``): the
    lidar's hit points (px, py, hit: (n, beams), m, ``base_link``) and the sonar's echo points
    (transducer t's range sr[k, t] (m) where shit[k, t], spread to mx[t] + r ec[t, j],
    my[t] + r es[t, j] for its three bearings j, as ``sonar.echo_grid``) that lie within
    within[k] of the centre (by hypot), the lidar's first in beam order, then the echoes.
    Returns (points (P, 2); bounds (n + 1,): robot k's at bounds[k]:bounds[k + 1]; lidar (n,):
    how many of robot k's come from the lidar; index (P,): each point's beam or transducer)."""
    n, nb = px.shape
    nt, nj = ec.shape
    pts = np.empty((n * (nb + nt * nj), 2))
    idx = np.empty(n * (nb + nt * nj), np.int64)
    bounds = np.empty(n + 1, np.int64)
    lidar = np.empty(n, np.int64)
    m = 0
    for k in range(n):
        w = within[k]
        w2 = w * w * (1.0 + 1e-9)  # a cheap squared test first, a hair wide
        bounds[k] = m
        for i in range(nb):
            x, y = px[k, i], py[k, i]
            if hit[k, i] and x * x + y * y <= w2 and math.hypot(x, y) <= w:
                pts[m, 0], pts[m, 1], idx[m] = x, y, i
                m += 1
        lidar[k] = m - bounds[k]
        for t in range(sr.shape[1]):
            if not shit[k, t]:
                continue
            r = sr[k, t]
            for j in range(nj):
                x, y = mx[t] + r * ec[t, j], my[t] + r * es[t, j]
                if x * x + y * y <= w2 and math.hypot(x, y) <= w:
                    pts[m, 0], pts[m, 1], idx[m] = x, y, t
                    m += 1
    bounds[n] = m
    return pts[:m], bounds, lidar, idx[:m]


@njit(**_JIT)
def cone_fans(pose, box_x, box_y, bearings, bulge):
    """The sonar's fans of robots at pose ((n, 3): x, y m, theta rad, ``world``), as
    ``SonarArray.ping`` computes them in numpy: each transducer t's cone apex (box_x[t, 0],
    box_y[t, 0] in base_link, m) turned with the robot is its fan's origin, bearings[t] (rad)
    added to the heading its heading; the box of the apex and the beams' ends (the other
    columns), widened by bulge (m), its pre-cull box. Returns origins, headings, lo, hi."""
    n, nt, nc = len(pose), box_x.shape[0], box_x.shape[1]
    origins = np.empty((n * nt, 2))
    headings = np.empty(n * nt)
    lo = np.empty((n * nt, 2))
    hi = np.empty((n * nt, 2))
    for k in range(n):
        px, py, th = pose[k, 0], pose[k, 1], pose[k, 2]
        c, s = math.cos(th), math.sin(th)
        for t in range(nt):
            f = k * nt + t
            x_lo, y_lo, x_hi, y_hi = np.inf, np.inf, -np.inf, -np.inf
            for j in range(nc):
                x = px + c * box_x[t, j] - s * box_y[t, j]
                y = py + s * box_x[t, j] + c * box_y[t, j]
                if j == 0:
                    origins[f, 0], origins[f, 1] = x, y
                x_lo, x_hi = min(x_lo, x), max(x_hi, x)
                y_lo, y_hi = min(y_lo, y), max(y_hi, y)
            headings[f] = th + bearings[t]
            lo[f, 0], lo[f, 1] = x_lo - bulge, y_lo - bulge
            hi[f, 0], hi[f, 1] = x_hi + bulge, y_hi + bulge
    return origins, headings, lo, hi


@njit(**_JIT)
def finish_pings(ranges, z, range_min, range_max, sigma, noise):
    """The sonar's readings, as ``SonarArray.ping`` makes them in numpy: each cone's nearest
    beam (ranges (n * transducers, beams), m; inf: none) is a hit within [range_min,
    range_max], gets sigma times z (n, transducers) added and is clipped to that range; a miss
    reads range_max. Returns (ranges, hit flags), (n, transducers) each."""
    n, nt = z.shape
    r = np.empty((n, nt))
    hit = np.empty((n, nt), np.bool_)
    for k in range(n):
        for t in range(nt):
            v = np.inf
            for b in range(ranges.shape[1]):
                v = min(v, ranges[k * nt + t, b])
            h = v >= range_min and v <= range_max
            hit[k, t] = h
            if h:
                if noise:
                    v = v + sigma * z[k, t]
                r[k, t] = min(max(v, range_min), range_max)
            else:
                r[k, t] = range_max
    return r, hit


@njit(**_JIT)
def sight_lines(where, points, counts, start):
    """The cameras' line-of-sight rays, as ``camera._sight_lines`` computes them in numpy: frame
    f (where[f]: its target's x, y, the cosine and sine of its yaw, its camera's x, y, z; m,
    ``world``) casts counts[f] rays, the next rows of points ((P, 3), the target's sample points
    in its base_link, m), each from start (m) along the line from the camera to the point, to
    the point. Returns (from, to), (P, 3) each."""
    ray_from = np.empty((len(points), 3))
    ray_to = np.empty((len(points), 3))
    j = 0
    for f in range(len(counts)):
        plx, ply, cl, sl, cx, cy, mz = where[f]
        for _ in range(counts[f]):
            px, py, pz = points[j, 0], points[j, 1], points[j, 2]
            tx, ty = plx + cl * px - sl * py, ply + sl * px + cl * py
            dx, dy, dz = tx - cx, ty - cy, pz - mz
            k = start / math.sqrt(dx * dx + dy * dy + dz * dz)
            ray_from[j, 0], ray_from[j, 1], ray_from[j, 2] = cx + k * dx, cy + k * dy, mz + k * dz
            ray_to[j, 0], ray_to[j, 1], ray_to[j, 2] = tx, ty, pz
            j += 1
    return ray_from, ray_to


@njit(**_JIT)
def place_sections(segments, first, robot_of_edge, local, pose):
    """The robots' cross-sections at their poses, in place, as ``PlanarScene.update`` places
    them in numpy: edge e of the robots' (local (E, 2, 2), base_link, m) of robot
    robot_of_edge[e] at pose[k] ((n, 3): x, y m, theta rad, ``world``), into
    segments[first + e]."""
    n = len(pose)
    c = np.empty(n)
    s = np.empty(n)
    for k in range(n):
        c[k], s[k] = math.cos(pose[k, 2]), math.sin(pose[k, 2])
    for e in range(len(local)):
        k = robot_of_edge[e]
        x, y, ck, sk = pose[k, 0], pose[k, 1], c[k], s[k]
        for j in range(2):
            lx, ly = local[e, j, 0], local[e, j, 1]
            segments[first + e, j, 0] = x + ck * lx - sk * ly
            segments[first + e, j, 1] = y + sk * lx + ck * ly


@njit(**_JIT)
def sector_least(px, py, hit, lo, hi):
    """The least distance (m; inf: none) from the centre to a hit return (px, py, hit: (beams,),
    m, ``base_link``) whose bearing from the centre lies in each sector [lo[j], hi[j]] (rad;
    lo > hi wraps through pi), as ``measurement.sector_minima`` finds it in numpy. The exact
    bearing and distance are taken only for a return that a cheap bearing (widened by
    ATAN2_MARGIN) puts in a sector whose least so far its squared distance (widened by
    DIST2_MARGIN) does not exceed: the culls drop only returns the exact tests reject."""
    out = np.full(len(lo), np.inf)
    edge = math.pi - ATAN2_MARGIN
    for i in range(len(px)):
        if not hit[i]:
            continue
        x, y = px[i], py[i]
        d2 = (x * x + y * y) * (1.0 - DIST2_MARGIN)
        a = _atan2_approx(y, x)
        wanted = False
        for j in range(len(lo)):
            if d2 > out[j] * out[j]:
                continue
            l, h = lo[j] - ATAN2_MARGIN, hi[j] + ATAN2_MARGIN  # noqa: E741
            near = (a >= l and a <= h) if lo[j] <= hi[j] else (a >= l or a <= h)
            if near or abs(a) >= edge or d2 == 0.0:
                wanted = True
                break
        if not wanted:
            continue
        b = math.atan2(y, x)
        d = math.hypot(x, y)
        for j in range(len(lo)):
            inside = (b >= lo[j] and b <= hi[j]) if lo[j] <= hi[j] else (b >= lo[j] or b <= hi[j])
            if inside and d < out[j]:
                out[j] = d
    return out
