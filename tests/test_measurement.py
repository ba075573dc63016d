"""The batched obstacle summaries (nearest obstacle, lane clearance) equal the per-robot ones,
bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from snakeform.measurement import (
    beam_grid,
    front_clearance,
    front_clearances,
    leader_sight,
    nearest_obstacle,
    nearest_obstacles,
    sector_minima,
)
from snakeform.sensors import kernels
from snakeform.sensors.kernels import KERNEL_ENV
from snakeform.types import NO_OBSTACLE, LidarScan

BEAMS = 1081
A_MIN, A_INC = math.radians(-135.0), math.radians(270.0) / (BEAMS - 1)
LASER = (0.13, 0.0)


def _scans(rng: np.random.Generator, n: int, beams: int = BEAMS) -> list[LidarScan]:
    out = []
    for _ in range(n):
        hit = rng.random(beams) < rng.choice([0.0, 0.05, 0.6, 1.0])
        # Millimetre ranges, as the lidar reports them, so that exact ties occur.
        ranges = np.where(hit, np.round(rng.uniform(0.1, 4.0, beams), 3), 30.0)
        out.append(LidarScan(0.0, A_MIN, A_INC, 0.1, 30.0, ranges, hit, np.where(hit, 3, -1)))
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12))
def test_nearest_obstacles_is_nearest_obstacle_of_each_scan(seed, n):
    rng = np.random.default_rng(seed)
    scans = _scans(rng, n)
    masks = [
        None if rng.random() < 0.3 else (float(rng.uniform(0.3, 2.0)), float(rng.uniform(-1, 1)))
        for _ in range(n)
    ]
    unmask = rng.choice([0.0, 0.4, 0.8], n).tolist()
    batch = nearest_obstacles(scans, LASER, masks, 0.5, unmask)
    single = [
        nearest_obstacle(s, LASER, m, 0.5, u) for s, m, u in zip(scans, masks, unmask, strict=True)
    ]
    assert batch == single


def test_scans_of_different_beams_and_empty_scans():
    rng = np.random.default_rng(7)
    scans = _scans(rng, 3)
    scans[0] = LidarScan(
        0.0,
        A_MIN,
        A_INC,
        0.1,
        30.0,
        np.full(BEAMS, 30.0),
        np.zeros(BEAMS, bool),
        np.full(BEAMS, -1),
    )
    masks = [None, (1.0, 0.0), None]
    # The scan without a hit in a batch of shared beams: the batched pass takes it.
    assert beam_grid(scans, LASER) is not None
    batch = nearest_obstacles(scans, LASER, masks, 0.5, [0.0, 0.4, 0.0])
    assert batch[0] == NO_OBSTACLE
    assert batch == [
        nearest_obstacle(s, LASER, m, 0.5, u)
        for s, m, u in zip(scans, masks, [0.0, 0.4, 0.0], strict=True)
    ]
    # Scans of different beams share no grid: each is taken on its own.
    mixed = [scans[0], *_scans(rng, 1, beams=108)]
    assert beam_grid(mixed, LASER) is None
    assert nearest_obstacles(mixed, LASER, [None, None], 0.5, [0.0, 0.0])[0] == NO_OBSTACLE
    # A scan whose every return lies inside the mask sees nothing.
    hit = np.ones(BEAMS, bool)
    ring = LidarScan(0.0, A_MIN, A_INC, 0.1, 30.0, np.full(BEAMS, 0.2), hit, np.full(BEAMS, 5))
    assert nearest_obstacles([ring], (0.0, 0.0), [(0.0, 0.0)], 0.5, [0.0]) == [NO_OBSTACLE]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12))
def test_front_clearances_is_front_clearance_of_each_scan(seed, n):
    rng = np.random.default_rng(seed)
    scans = _scans(rng, n)
    half_width = float(rng.choice([0.2, 0.353, 0.6]))
    single = [front_clearance(s, LASER, half_width) for s in scans]
    assert front_clearances(scans, LASER, half_width) == single
    mixed = scans + _scans(rng, 1, beams=108)
    assert front_clearances(mixed, LASER, half_width) == [
        front_clearance(s, LASER, half_width) for s in mixed
    ]


@pytest.mark.parametrize("seed", range(8))
def test_the_leaders_sectors_are_the_same_from_the_tick_grid_compiled_or_not(seed, monkeypatch):
    kernels.kernel_module()
    scans = _scans(np.random.default_rng(seed), 3)
    grid = beam_grid(scans, LASER)
    alone = leader_sight(scans[0], LASER)
    grids = {}
    for mode in ("numpy", "numba"):
        monkeypatch.setenv(KERNEL_ENV, mode)
        assert leader_sight(scans[0], LASER, grid) == alone
        grids[mode] = beam_grid(scans, LASER)
    ref, got = grids["numpy"], grids["numba"]
    for a, b in ((ref.px, got.px), (ref.py, got.py), (ref.hit, got.hit)):
        np.testing.assert_array_equal(b, a)  # the grid's points, compiled and numpy, bit for bit


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_sectors_culls_keep_the_numpy_minima(seed):
    """sector_least's cheap bearing and distance culls drop nothing the exact tests keep: random
    returns at 1 mm to 30 m, sectors of every width, wrapping ones and ones ending at +-pi,
    some returns exactly on a sector's edge."""
    kernel = kernels.kernel_module()
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-math.pi, math.pi, 12)
    hi = np.concatenate([lo[:6] + rng.uniform(0, 0.5, 6), rng.uniform(-math.pi, math.pi, 6)])
    lo, hi = np.append(lo, [-math.pi, 3.0]), np.append(np.minimum(hi, math.pi), [-3.0, math.pi])
    d = 10.0 ** rng.uniform(-3, math.log10(30.0), 4000)
    b = np.concatenate([rng.uniform(-math.pi, math.pi, 3000), np.resize(np.append(lo, hi), 1000)])
    px, py = d * np.cos(b), d * np.sin(b)
    hit = rng.random(len(d)) < 0.9
    sectors = list(zip(lo, hi, strict=True))
    ref = sector_minima(_scans(rng, 1)[0], (0.0, 0.0), sectors, (px[hit], py[hit]))
    assert kernel.sector_least(px, py, hit, lo, hi).tolist() == list(ref)
