"""The compiled planar casts (snakeform/sensors/planar_kernel.py) against the numpy reference:
lidar fans, sonar cones and camera sight lines in every shipped world, with robots around."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from snakeform.errors import InputError
from snakeform.measurement import nearest_obstacles
from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors import kernels
from snakeform.sensors.kernels import KERNEL_ENV
from snakeform.sensors.lidar import LidarArray, LidarConfig
from snakeform.sensors.planar import PlanarScene, body_section
from snakeform.sensors.sightlines import los_points_local, planar_clear
from snakeform.sensors.sonar import SonarArray, SonarConfig, body_outline
from snakeform.types import Pose2D
from snakeform.world import load_world, shipped_worlds

ROBOTS = 8  # robots standing in each scene, each casting its scan, its sonar and sight lines
PLACEMENTS = 25  # ROBOTS x PLACEMENTS = 200 random free poses per world
LIDAR = LidarConfig(noise=False)
NOISY = LidarConfig()
REPO = Path(__file__).resolve().parent.parent
SONAR = SonarConfig(noise=False)
NOISY_SONAR = SonarConfig()
LASER_XY = (0.1, 0.0)  # m, base_link: where the nearest obstacles are measured from


@pytest.fixture(scope="module")
def pioneer():
    """The Pioneer's lidar mount and its cross-sections at the lidar's and the sonar's heights."""
    with PhysicsSession() as s:
        robot = Pioneer3AT(s, Pose2D(0.0, 0.0, 0.0), DriveMode.KINEMATIC)
        z = robot.geometry.laser[2]
        mount = LidarArray(s, LIDAR, [robot]).mounts[0]
        return (
            mount,
            body_section(s, robot.body_id, z),
            body_outline(body_section(s, robot.body_id, SONAR.height)),
        )


def free_poses(spec, rng, n: int) -> list[Pose2D]:
    """n random poses on free floor, at least 0.8 m apart, some of them close to each other."""
    geo, (x0, y0, x1, y1) = spec.geometry, spec.floor_bounds
    poses: list[Pose2D] = []
    while len(poses) < n:
        if poses and rng.random() < 0.5:  # near another robot, to see it at short range
            p = poses[rng.integers(len(poses))]
            x, y = p.x + rng.uniform(-3, 3), p.y + rng.uniform(-3, 3)
        else:
            x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if geo.is_free(x, y, 0.4) and all(math.hypot(x - p.x, y - p.y) > 0.8 for p in poses):
            poses.append(Pose2D(x, y, rng.uniform(-math.pi, math.pi)))
    return poses


def both(monkeypatch, cast, *args):
    """cast(*args) with the numpy casts, then with the compiled kernels (loaded)."""
    kernels.kernel_module()
    monkeypatch.setenv(KERNEL_ENV, "numpy")
    ref = cast(*args)
    monkeypatch.setenv(KERNEL_ENV, "numba")
    return ref, cast(*args)


def place(scene, poses):
    """The scene's segments with its robots placed at poses."""
    scene.update(poses)
    return scene.segments.copy()


def scan(lidar, poses, seed):
    """Noisy scans, each robot's noise drawn from a generator seeded alike for both casts."""
    return lidar.scan(poses, 0.0, [np.random.default_rng([seed, k]) for k in range(len(poses))])


def ping(scene, ids, poses, cfg=SONAR, seed=0):
    """One ping of fresh sonar rings (their clock is due at once), each robot's noise drawn
    from a generator seeded alike for both casts."""
    rngs = [np.random.default_rng([seed, k]) for k in range(len(poses))]
    return SonarArray(cfg, scene, ids).ping(poses, 0.0, rngs)


@pytest.mark.parametrize("world", shipped_worlds())
def test_the_kernel_casts_as_numpy_in_every_shipped_world(world, pioneer, monkeypatch):
    mount, section, outline = pioneer
    spec = load_world(world)
    rng = np.random.default_rng(21)
    lidar_scene = PlanarScene.of_world(spec.geometry, [section] * ROBOTS)
    sonar_scene = PlanarScene.of_world(spec.geometry, [outline] * ROBOTS)
    ids = list(lidar_scene.robot_ids)
    mounts = [dataclasses.replace(mount, body_id=int(b)) for b in ids]
    lidar = LidarArray(None, LIDAR, mounts, lidar_scene)
    noisy = LidarArray(None, NOISY, mounts, lidar_scene)
    robot_hits = world_hits = 0
    for placement in range(PLACEMENTS):
        poses = free_poses(spec, rng, ROBOTS)
        for scene in (lidar_scene, sonar_scene):
            placed = both(monkeypatch, place, scene, poses)
            np.testing.assert_array_equal(placed[1], placed[0])
        (id_a, r_a), (id_b, r_b) = both(monkeypatch, lidar.cast_planar, poses)
        np.testing.assert_array_equal(id_b, id_a)
        np.testing.assert_allclose(r_b, r_a, rtol=0, atol=1e-9)
        robot_hits += int(np.isin(id_a, ids).sum())
        world_hits += int(((id_a >= 0) & ~np.isin(id_a, ids)).sum())
        scans = both(monkeypatch, scan, noisy, poses, placement)
        for a, b in zip(*scans, strict=True):
            np.testing.assert_array_equal(b.body_ids, a.body_ids)
            np.testing.assert_array_equal(b.hit, a.hit)
            np.testing.assert_allclose(b.ranges, a.ranges, rtol=0, atol=1e-9)
        # The nearest obstacles of the followers' scans, the predecessor masked where seen.
        masks = [None if k % 3 == 0 else (rng.uniform(0.5, 3), rng.uniform(-1, 1)) for k in ids]
        unmask = rng.uniform(0.0, 0.6, ROBOTS).tolist()
        got = both(monkeypatch, nearest_obstacles, scans[0], LASER_XY, masks, 0.6, unmask)
        assert got[1] == got[0]
        for cfg in (SONAR, NOISY_SONAR):
            pings = both(monkeypatch, ping, sonar_scene, ids, poses, cfg, placement)
            for a, b in zip(*pings, strict=True):
                np.testing.assert_array_equal(b.hit, a.hit)
                np.testing.assert_allclose(b.ranges, a.ranges, rtol=0, atol=1e-9)
        # Sight lines from each robot to every other robot and to random points around it.
        xy = np.array([[p.x, p.y] for p in poses])
        i, j = np.nonzero(~np.eye(ROBOTS, dtype=bool))
        a = np.concatenate([xy[i], xy])
        b = np.concatenate([xy[j], xy + rng.uniform(-8, 8, xy.shape)])
        skip = np.asarray(ids)[np.concatenate([i, np.arange(ROBOTS)])]
        ref, got = both(monkeypatch, lidar_scene.first_hits, a, b, skip, ROBOTS - 1)
        np.testing.assert_array_equal(got, ref)
        # The cameras' sight lines, each robot's to the next, set up, cast and counted clear.
        rays = []
        for k, p in enumerate(poses):
            q = poses[(k + 1) % ROBOTS]
            samples = 5 if placement % 2 else 1 + k % 9  # alike: the pre-cull takes runs
            where = (q.x, q.y, math.cos(q.theta), math.sin(q.theta), p.x, p.y, 0.4)
            rays.append((where, los_points_local(0.5, 0.5, 0.3, samples)))
        clear = both(monkeypatch, planar_clear, lidar_scene, rays, ids, ids[1:] + ids[:1])
        assert clear[1] == clear[0]
    assert robot_hits > 0 and (world_hits > 0 or not spec.obstacles)


def test_auto_casts_compiled_from_6_robots_or_2000_robot_ticks_and_numpy_without_numba(monkeypatch):
    assert (kernels.KERNEL_FROM_ROBOT_TICKS, kernels.KERNEL_FROM_ROBOTS) == (2000, 6)
    monkeypatch.setenv(KERNEL_ENV, "auto")
    assert [kernels.wants_kernel(n, 1000) for n in (1, 2, 101)] == [False, True, True]
    assert [kernels.wants_kernel(n, 100) for n in (2, 5, 6, 19, 20)] == [False] * 2 + [True] * 3
    # A scene that does not know its run's length (the spawn's) goes by its robots.
    assert [kernels.wants_kernel(n) for n in (1, 5, 6, 101)] == [False, False, True, True]
    monkeypatch.setenv(KERNEL_ENV, "numpy")
    assert not kernels.wants_kernel(101, 10**6)
    monkeypatch.setenv(KERNEL_ENV, "numba")
    assert kernels.wants_kernel(1, 1)
    monkeypatch.setenv(KERNEL_ENV, "fast")
    with pytest.raises(InputError, match="environment: SNAKEFORM_PLANAR_KERNEL: expected auto"):
        kernels.wants_kernel(6)
    # Where numba cannot be imported, a scene that wants the kernels casts with numpy.
    monkeypatch.setenv(KERNEL_ENV, "numba")
    scene = PlanarScene(np.array([[[2.0, 1.0], [2.0, -1.0]]]), [3], [], [], [], [])
    fan = (np.zeros((1, 2)), np.zeros(1), np.linspace(-0.3, 0.3, 7), np.full((1, 7), 0.1))
    compiled = scene.cast_fans(*fan, 30.0, np.array([-2]))
    monkeypatch.setattr(kernels, "_MODULE", [])
    monkeypatch.setitem(sys.modules, "snakeform.sensors.planar_kernel", None)
    assert kernels.kernel_module() is None
    ids, ranges = scene.cast_fans(*fan, 30.0, np.array([-2]))
    np.testing.assert_array_equal(ids, compiled[0])
    np.testing.assert_array_equal(ranges, compiled[1])
    assert (ids == 3).all() and ranges[0] == pytest.approx(2.0 / np.cos(np.linspace(-0.3, 0.3, 7)))


def test_a_runs_scenes_cast_compiled_from_2000_robot_ticks(monkeypatch, make_scenario):
    """A leader and one follower: 30 s (1000 ticks of 0.03 s) casts compiled, 10 s with numpy,
    the lidar's scene and the sonar's alike."""
    from snakeform.sim import Simulation

    monkeypatch.setenv(KERNEL_ENV, "auto")
    for duration, compiled in ((10.0, False), (30.0, True)):
        sim = Simulation(make_scenario(duration_s=duration))
        try:
            assert sim.ticks == round(duration / 0.03)
            scenes = (sim.scene, sim._sonar_scene)
            assert [s.kernel() is not None for s in scenes] == [compiled, compiled]
        finally:
            sim.close()


def test_the_kernels_cheap_atan2_stays_within_its_stated_error():
    from snakeform.sensors.planar_kernel import ATAN2_ERROR, ATAN2_MARGIN, _atan2_approx

    rng = np.random.default_rng(5)
    y, x = rng.normal(size=(2, 20_000)) * 10.0 ** rng.uniform(-6, 3, (2, 20_000))
    axes = [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 1.0), (-2.0, -2.0)]
    y, x = np.append(y, [a for a, _ in axes]), np.append(x, [b for _, b in axes])
    got = np.array([_atan2_approx(a, b) for a, b in zip(y, x, strict=True)])
    err = np.abs(got - np.arctan2(y, x))
    assert err.max() <= ATAN2_ERROR < ATAN2_MARGIN
    assert err.max() > 1e-7  # an approximation: the margin is needed


def test_the_sight_lines_kernel_sets_up_the_rays_as_numpy():
    """The cameras' line-of-sight rays (sightlines.sight_lines), compiled and point by point in
    Python, bit for bit, for random cameras and targets and each camera's own number of sample
    points."""
    from types import SimpleNamespace

    from snakeform.sensors.sightlines import sight_lines

    rng = np.random.default_rng(3)
    frames = []
    for k in range(12):
        yaw = rng.uniform(-math.pi, math.pi)
        where = (*rng.uniform(-20, 20, 2), math.cos(yaw), math.sin(yaw), *rng.uniform(-20, 20, 2))
        points = tuple(tuple(p) for p in rng.uniform(-0.3, 0.5, (1 + k % 9, 3)))
        frames.append(SimpleNamespace(rays=((*where, 0.4), points)))
    ref = [np.array(r) for r in sight_lines([f.rays for f in frames])]
    got = sight_lines([f.rays for f in frames], kernels.kernel_module())
    for a, b in zip(ref, got, strict=True):
        assert a.shape == (sum(1 + k % 9 for k in range(12)), 3)
        np.testing.assert_array_equal(b, a)


def test_a_sonar_plane_that_misses_the_bodies_runs_and_sees_no_robot():
    # Heights in the documented (0, 2] above the Pioneer's top (or at the floor) cut no body:
    # the outline is empty, where building it raised "need at least one array to concatenate".
    from snakeform.config import load_scenario
    from snakeform.sim.loop import recorded

    with PhysicsSession() as s:
        robot = Pioneer3AT(s, Pose2D(0.0, 0.0, 0.0), DriveMode.KINEMATIC)
        assert body_outline(body_section(s, robot.body_id, 0.5)).shape == (0, 2, 2)
        assert len(body_outline(body_section(s, robot.body_id, SONAR.height))) > 4
    sc = load_scenario(
        REPO / "scenarios" / "paper_two_rooms.yaml",
        {"mode": "kinematic", "duration_s": 1.0, "sensors.sonar.height": 0.5},
    )
    _, records = recorded(sc)
    assert len(records) == 33 and all(r.sonar is not None for r in records[-3:])
