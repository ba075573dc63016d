"""Worlds: validation errors, 2D geometry, PyBullet bodies and rays, shipped worlds and routes."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml

from snakeform.errors import InputError
from snakeform.inputs import read_yaml
from snakeform.physics import PhysicsSession
from snakeform.world import (
    FLOOR_FRICTION,
    WORLDS_DIR,
    Box,
    BuiltWorld,
    build_world,
    load_world,
    resolve_world,
    shipped_worlds,
    world_from_mapping,
)
from snakeform.world.load import MAX_OBSTACLES

DOCS = Path(__file__).resolve().parent.parent / "docs" / "worlds.md"
ROBOT_RADIUS = math.hypot(0.508, 0.497) / 2  # disc around the Pioneer 3-AT footprint, m
SPACING = 1.5  # m between consecutive robots
RAY_Z = 0.3  # m, a lidar-like height that cuts every obstacle
L_POINTS = [[0, 0], [2, 0], [2, 0.5], [0.5, 0.5], [0.5, 2], [0, 2]]  # the brief's L-shaped desk


@pytest.fixture
def session():
    s = PhysicsSession()
    yield s
    s.close()


def probe_world() -> dict:
    """A small world whose surfaces are known analytically."""
    return {
        "name": "probe",
        "floor": {"size": [12, 12], "friction": 0.6},
        "walls": [{"from": [-5, -5], "to": [5, -5], "thickness": 0.2, "height": 1.0}],
        "boxes": [
            {"center": [3, 0], "size": [0.6, 0.4, 0.8]},
            {"center": [-3, 3], "size": [1.0, 0.5, 0.8], "yaw_deg": 30},
        ],
        "cylinders": [{"center": [0, 3], "radius": 0.3, "height": 0.8}],
        "polygons": [{"points": L_POINTS, "height": 0.75}],
        "light_zones": [
            {"polygon": [[-4, -4], [0, -4], [0, -1], [-4, -1]], "detection_factor": 0.5},
            {"polygon": [[-2, -3], [2, -3], [2, -2], [-2, -2]], "detection_factor": 0.4},
        ],
    }


def cast(session: PhysicsSession, frm, to) -> list[tuple[int, float, np.ndarray]]:
    """(body id, hit fraction, hit point) of each ray, via rayTestBatch with numpy arrays."""
    res = session.bullet.rayTestBatch(np.asarray(frm, dtype=float), np.asarray(to, dtype=float))
    return [(r[0], r[2], np.asarray(r[3])) for r in res]


# ------------------------------------------------------------------------------------------
# Shipped worlds
# ------------------------------------------------------------------------------------------


def test_the_four_worlds_are_shipped():
    assert set(shipped_worlds()) >= {"two_rooms", "corridor", "forest", "open"}
    assert resolve_world("two_rooms") == WORLDS_DIR / "two_rooms.yaml"


@pytest.mark.parametrize("name", ["two_rooms", "corridor", "forest", "open"])
def test_shipped_world_loads_and_builds(name, session):
    spec = load_world(name)
    assert spec.name == name
    built = build_world(session, spec)
    assert isinstance(built, BuiltWorld)
    assert len(built.obstacle_ids) == len(spec.obstacles)
    assert session.bullet.getNumBodies() == 1 + len(spec.obstacles)
    assert [built.labels[b] for b in built.obstacle_ids] == [o.label for o in spec.obstacles]
    assert built.label_of(built.floor_id) == "floor"
    assert built.label_of(-1) is None
    friction = session.bullet.getDynamicsInfo(built.floor_id, -1)[1]
    assert friction == pytest.approx(spec.floor_friction, abs=1e-9)
    for body in built.obstacle_ids:  # static: zero mass
        assert session.bullet.getDynamicsInfo(body, -1)[0] == 0.0


def test_floor_friction_defaults_to_the_named_constant():
    spec = world_from_mapping({"floor": {"size": [4, 4]}}, "t")
    assert spec.floor_friction == FLOOR_FRICTION == 0.8
    assert spec.name == "t"


# ------------------------------------------------------------------------------------------
# Recommended routes, read from docs/worlds.md so that the documented routes are the tested ones
# ------------------------------------------------------------------------------------------


def documented_routes() -> dict[str, dict]:
    routes = {}
    for block in re.findall(r"```yaml\n(# route: .*?)```", DOCS.read_text(), flags=re.S):
        name = block.splitlines()[0].split(":", 1)[1].strip()
        routes[name] = yaml.safe_load(block)
    return routes


ROUTES = documented_routes()


def test_every_shipped_world_has_a_documented_route():
    assert set(ROUTES) == set(shipped_worlds())


@pytest.mark.parametrize("name", sorted(ROUTES))
def test_documented_route_is_clear(name):
    route = ROUTES[name]
    spec = load_world(name)
    geo = spec.geometry
    start = route["start"]
    points = [(start["x"], start["y"]), *map(tuple, route["waypoints"])]
    assert geo.is_free_many(np.array(points), ROBOT_RADIUS).all()
    assert geo.path_clearance(points, include_walls=False) >= 0.75
    assert geo.path_clearance(points) >= 0.65
    # the followers' spawn slots behind the start pose
    yaw = math.radians(start["yaw_deg"])
    n = route["followers_fit"]
    slots = [
        (start["x"] - k * SPACING * math.cos(yaw), start["y"] - k * SPACING * math.sin(yaw))
        for k in range(1, n + 1)
    ]
    assert geo.is_free_many(np.array(slots), ROBOT_RADIUS).all()
    assert geo.path_clearance([slots[-1], points[0]]) > 0.8


def test_two_rooms_matches_the_paper_layout():
    spec = load_world("two_rooms")
    geo = spec.geometry
    route = ROUTES["two_rooms"]
    start = route["start"]
    points = [(start["x"], start["y"]), *map(tuple, route["waypoints"])]
    line = shapely.LineString(points)
    clutter = {k: v for k, v in geo.footprints().items() if not k.startswith("walls")}

    # several obstacles close enough for a follower's avoidance (0.9 m) to engage now and then
    near = [k for k, fp in clutter.items() if 0.9 <= line.distance(fp) <= 1.5]
    assert len(near) >= 6
    assert sum(k.startswith("polygons") for k in near) >= 2

    # non-convex desks: area well below that of the convex hull
    for poly in spec.polygons:
        shape = shapely.Polygon(poly.points)
        assert shape.area < 0.85 * shape.convex_hull.area

    # the second room (x > 2.05, inside the dividing wall's face) is empty
    second_room = shapely.box(2.05, -5.95, 9.95, 5.95)
    assert not any(fp.intersects(second_room) for fp in clutter.values())

    # the door: 1.4 m of free space at x = 2, nothing else through the dividing wall
    ys = np.linspace(-5.9, 5.9, 2361)
    free = geo.clearance_many(np.c_[np.full_like(ys, 2.0), ys]) > 0
    assert ys[free].min() == pytest.approx(-0.7, abs=0.006)
    assert ys[free].max() == pytest.approx(0.7, abs=0.006)
    assert np.all(free[(ys > -0.69) & (ys < 0.69)])

    # the leader keeps driving in the empty room for 40+ s at 0.3 m/s
    after_door = line.intersection(shapely.box(2.0, -6, 10, 6)).length
    assert after_door / 0.3 > 40

    # one dim light zone in the cluttered room, over the route
    assert [z.detection_factor for z in spec.light_zones] == [0.7]
    zone = shapely.Polygon(spec.light_zones[0].polygon)
    assert zone.bounds[2] <= 2.0 and zone.intersects(line)


def test_corridor_width_and_corners():
    spec = load_world("corridor")
    geo = spec.geometry
    # on the centreline of each leg the walls are 1.1 m away: 2.2 m clear width
    for x, y in [(-9, -6), (-4, -3), (0, 0), (4, 3), (9, 6)]:
        assert geo.clearance(x, y) == pytest.approx(1.1, abs=1e-9)
    route = ROUTES["corridor"]
    start = (route["start"]["x"], route["start"]["y"])
    pts = np.array([start, *route["waypoints"]], dtype=float)
    headings = np.degrees(np.arctan2(*np.diff(pts, axis=0).T[::-1]))
    turns = np.diff(headings)
    assert np.allclose(np.abs(turns), 90)
    assert len(turns) == 4
    assert list(np.sign(turns)) == [1, -1, 1, -1]


def test_open_world_is_empty():
    spec = load_world("open")
    assert spec.floor_size == (40.0, 40.0)
    assert spec.obstacles == ()
    assert spec.geometry.clearance(0, 0) == math.inf
    assert spec.geometry.is_free(19.6, 0, ROBOT_RADIUS)
    assert not spec.geometry.is_free(19.7, 0, ROBOT_RADIUS)  # the disc leaves the floor


# ------------------------------------------------------------------------------------------
# Random obstacles
# ------------------------------------------------------------------------------------------


def forest_with(**changes) -> dict:
    data = copy.deepcopy(read_yaml(WORLDS_DIR / "forest.yaml"))
    data["random_obstacles"].update(changes)
    return data


def test_forest_is_deterministic_under_its_seed():
    a = load_world("forest")
    b = world_from_mapping(forest_with(), "again")
    assert (a.boxes, a.cylinders) == (b.boxes, b.cylinders)
    assert a.random_obstacles.placed == len(a.boxes) + len(a.cylinders) > 40
    c = world_from_mapping(forest_with(seed=8), "other seed")
    assert (c.boxes, c.cylinders) != (a.boxes, a.cylinders)
    centres = {o.center for o in (*c.boxes, *c.cylinders)}
    assert not centres & {o.center for o in (*a.boxes, *a.cylinders)}


def test_forest_respects_region_gap_and_keep_clear():
    spec = load_world("forest")
    r = spec.random_obstacles
    fps = list(spec.geometry.footprints().values())
    region = shapely.box(*r.region[0], *r.region[1]).buffer(1e-9)
    assert all(region.covers(fp) for fp in fps)
    gaps = [fps[i].distance(fps[j]) for i in range(len(fps)) for j in range(i)]
    assert min(gaps) >= r.min_gap - 1e-3  # cylinders are 128-gons in the footprints
    for k in r.keep_clear:
        assert spec.geometry.clearance(*k.center) >= k.radius - 1e-9
    sizes = [s for b in spec.boxes for s in b.size[:2]] + [2 * c.radius for c in spec.cylinders]
    assert min(sizes) >= r.size_range[0] and max(sizes) <= r.size_range[1]
    assert {c.height for c in spec.cylinders} | {b.height for b in spec.boxes} == {r.height}


def test_density_scales_the_count_and_keeps_the_sparser_layout():
    counts = {}
    layouts = {}
    for density in (0.02, 0.04, 0.08):
        spec = world_from_mapping(forest_with(density=density), f"d={density}")
        counts[density] = spec.random_obstacles.placed
        layouts[density] = {o.center for o in (*spec.boxes, *spec.cylinders)}
        assert counts[density] == spec.random_obstacles.target == round(density * 20 * 27)
    assert counts[0.04] == pytest.approx(2 * counts[0.02], rel=0.1)
    assert counts[0.08] == pytest.approx(2 * counts[0.04], rel=0.1)
    assert layouts[0.02] < layouts[0.04] < layouts[0.08]


def test_saturated_region_places_fewer_without_error():
    data = forest_with(density=1.0, region=[[-6, -6], [0, 0]])
    spec = world_from_mapping(data, "crowded")
    assert spec.random_obstacles.target == 36
    assert 0 < spec.random_obstacles.placed < 36


def test_random_obstacles_avoid_explicit_obstacles_and_walls():
    data = {
        "floor": {"size": [10, 10]},
        "walls": [{"from": [0, -4], "to": [0, 4]}],
        "boxes": [{"center": [2, 2], "size": [1, 1, 1]}],
        "random_obstacles": {
            "seed": 3,
            "density": 0.3,
            "region": [[-4, -4], [4, 4]],
            "size_range": [0.2, 0.4],
            "min_gap": 0.5,
        },
    }
    spec = world_from_mapping(data, "mixed")
    fps = spec.geometry.footprints()
    wall, box = fps["walls[0]"], fps["boxes[0]"]
    generated = [v for k, v in fps.items() if k.startswith("random_obstacles")]
    assert len(generated) > 5
    assert min(g.distance(wall) for g in generated) >= 0.5 - 1e-3
    assert min(g.distance(box) for g in generated) >= 0.5 - 1e-3


# ------------------------------------------------------------------------------------------
# 2D geometry
# ------------------------------------------------------------------------------------------


def test_clearance_matches_analytic_distances():
    geo = world_from_mapping(probe_world(), "probe").geometry
    # box [2.7, 3.3] x [-0.2, 0.2]
    assert geo.clearance(3.0, 1.0) == pytest.approx(0.8, abs=1e-12)
    assert geo.clearance(4.0, 1.2) == pytest.approx(math.hypot(0.7, 1.0), abs=1e-12)
    assert geo.clearance(3.1, 0.1) == 0.0  # inside
    # cylinder at (0, 3), r = 0.3: exact, not the polygon approximation
    assert geo.clearance(0.0, 4.0) == pytest.approx(0.7, abs=1e-12)
    assert geo.clearance(1.0, 4.0) == pytest.approx(math.sqrt(2) - 0.3, abs=1e-12)
    # wall: y in [-5.1, -4.9]
    assert geo.clearance(1.0, -4.0) == pytest.approx(0.9, abs=1e-12)
    # the L's notch: inside the convex hull, 0.6 m from both inner faces
    assert geo.clearance(1.1, 1.1) == pytest.approx(0.6, abs=1e-12)
    assert geo.nearest_obstacle(3.0, 1.0) == ("boxes[0]", pytest.approx(0.8))
    assert geo.nearest_obstacle(0.0, 4.0) == ("cylinders[0]", pytest.approx(0.7))


def test_segments_blocked_by_boxes_cylinders_and_walls():
    geo = world_from_mapping(probe_world(), "probe").geometry
    segments = [
        ((3.0, 1.0), (3.0, -1.0), True),  # through the box [2.7, 3.3] x [-0.2, 0.2]
        ((2.0, 1.0), (4.0, 1.0), False),  # 0.8 m above it
        ((-1.0, 3.0), (1.0, 3.0), True),  # through the cylinder at (0, 3), r = 0.3
        ((-1.0, 3.29), (1.0, 3.29), True),  # grazing inside its edge
        ((-1.0, 3.31), (1.0, 3.31), False),  # just outside: exact circle, not a polygon
        ((0.0, 3.5), (0.0, 4.0), False),  # ends short of it
        ((1.0, -4.0), (1.0, -6.0), True),  # across the wall y in [-5.1, -4.9]
    ]
    starts = np.array([a for a, _, _ in segments])
    ends = np.array([b for _, b, _ in segments])
    assert geo.segments_blocked(starts, ends).tolist() == [x for _, _, x in segments]
    assert geo.segments_blocked(np.empty((0, 2)), np.empty((0, 2))).shape == (0,)


def test_clearance_many_agrees_with_scalar_and_shapely():
    spec = world_from_mapping(probe_world(), "probe")
    geo = spec.geometry
    xy = np.random.default_rng(1).uniform(-5.5, 5.5, size=(500, 2))
    many = geo.clearance_many(xy)
    assert many.shape == (500,)
    assert np.allclose(many, [geo.clearance(x, y) for x, y in xy], atol=1e-12)
    reference = shapely.distance(shapely.points(xy), geo.obstacle_union())
    assert np.allclose(many, reference, atol=1e-3)  # the union's circles are 128-gons


def test_is_free_for_a_robot_sized_disc():
    geo = world_from_mapping(probe_world(), "probe").geometry
    r = ROBOT_RADIUS
    assert geo.is_free(1.1, 1.1, r)  # in the L's notch, inside its convex hull
    assert not geo.is_free(1.1, 1.1, 0.61)
    assert not geo.is_free(1.0, 0.25, r)  # on the L's arm
    assert geo.is_free(3.0, 0.2 + r + 0.001, r)
    assert not geo.is_free(3.0, 0.2 + r - 0.001, r)
    exact = world_from_mapping(
        {"floor": {"size": [8, 8]}, "boxes": [{"center": [0, 0], "size": [1, 1, 1]}]}, "t"
    ).geometry
    assert exact.clearance(0.0, 1.0) == 0.5
    assert not exact.is_free(0.0, 1.0, 0.5)  # touching counts as a collision
    assert exact.is_free(0.0, 1.0, 0.4999)
    assert geo.is_free(6.0 - r, 5.0, r) and not geo.is_free(6.0 - r + 0.001, 5.0, r)
    assert geo.inside_floor(6.0, -6.0) and not geo.inside_floor(6.001, 0.0)
    grid = np.array([[1.1, 1.1], [1.0, 0.25], [3.0, 1.0]])
    assert list(geo.is_free_many(grid, r)) == [True, False, True]


def test_detection_factor_multiplies_overlapping_zones():
    geo = world_from_mapping(probe_world(), "probe").geometry
    assert geo.detection_factor(3.0, 3.0) == 1.0
    assert geo.detection_factor(-3.0, -3.5) == 0.5
    assert geo.detection_factor(1.0, -2.5) == 0.4
    assert geo.detection_factor(-1.0, -2.5) == pytest.approx(0.2)
    assert geo.detection_factor(-4.0, -2.5) == 0.5  # boundary included
    pts = np.array([[3.0, 3.0], [-3.0, -3.5], [-1.0, -2.5]])
    assert np.allclose(geo.detection_factor_many(pts), [1.0, 0.5, 0.2])


def test_spec_is_frozen_and_pickles_without_its_geometry():
    spec = world_from_mapping(probe_world(), "probe")
    _ = spec.geometry.clearance(0, 0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.name = "other"  # type: ignore[misc]
    back = pickle.loads(pickle.dumps(spec))
    assert back == spec
    assert back.geometry.clearance(3.0, 1.0) == pytest.approx(0.8)
    box = spec.boxes[1]
    assert isinstance(box, Box) and box.yaw == pytest.approx(math.radians(30))
    # a clockwise polygon is stored counter-clockwise, as the same shape
    data = probe_world()
    data["polygons"][0]["points"] = L_POINTS[::-1]
    stored = world_from_mapping(data, "cw").polygons[0].points
    assert shapely.Polygon(stored).equals(shapely.Polygon(L_POINTS))
    assert shapely.is_ccw(shapely.LinearRing(stored))


# ------------------------------------------------------------------------------------------
# PyBullet: rays and contacts meet the bodies where the geometry says they are
# ------------------------------------------------------------------------------------------


def test_rays_hit_box_faces_where_geometry_says(session):
    spec = world_from_mapping(probe_world(), "probe")
    built = build_world(session, spec)
    box = built.body_of("boxes[0]")  # x in [2.7, 3.3], y in [-0.2, 0.2]
    ys = np.array([-0.19, -0.1, 0.0, 0.15, 0.199])
    frm = np.c_[np.full_like(ys, 2.2), ys, np.full_like(ys, RAY_Z)]
    to = frm + [5.0, 0.0, 0.0]
    for body, frac, point in cast(session, frm, to):
        assert body == box
        assert abs(frac * 5.0 - 0.5) < 1e-3
        assert abs(point[0] - 2.7) < 1e-3
    # just past the face's edge the ray misses
    ((body, _, _),) = cast(session, [[2.2, 0.201, RAY_Z]], [[7.2, 0.201, RAY_Z]])
    assert body == -1
    # the rotated box, from below along +y: compare with the footprint's first crossing
    fp = spec.geometry.footprints()["boxes[1]"]
    for x in (-3.3, -3.0, -2.7):
        expected = shapely.LineString([(x, 0), (x, 6)]).intersection(fp).bounds[1]
        ((body, frac, point),) = cast(session, [[x, 0, RAY_Z]], [[x, 6, RAY_Z]])
        assert body == built.body_of("boxes[1]")
        assert abs(point[1] - expected) < 1e-3


def test_ray_fan_agrees_with_the_2d_geometry(session):
    spec = world_from_mapping(probe_world(), "probe")
    built = build_world(session, spec)
    origin = np.array([-1.0, 1.0])
    angles = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    reach = 8.0
    ends = origin + reach * np.c_[np.cos(angles), np.sin(angles)]
    frm = np.c_[np.tile(origin, (len(angles), 1)), np.full(len(angles), RAY_Z)]
    to = np.c_[ends, np.full(len(angles), RAY_Z)]
    union = spec.geometry.obstacle_union()
    hits = cast(session, frm, to)
    n_hits = 0
    for (body, frac, point), end in zip(hits, ends, strict=True):
        crossing = shapely.LineString([origin, end]).intersection(union)
        if crossing.is_empty:
            assert body == -1
            continue
        assert body in built.obstacle_ids
        # the hit lies on the obstacle's surface (Bullet's cylinder and box ray tests are
        # accurate to < 1 mm across the surface) ...
        footprint = spec.geometry.footprints()[built.labels[body]]
        assert footprint.exterior.distance(shapely.Point(point[:2])) < 1e-3
        # ... and it is the first surface along the ray (grazing rays amplify the surface error)
        assert abs(frac * reach - shapely.Point(origin).distance(crossing)) < 3e-3
        n_hits += 1
    assert n_hits > 300


def test_rays_meet_the_non_convex_polygon_and_pass_through_its_notch(session):
    built = build_world(session, world_from_mapping(probe_world(), "probe"))
    desk = built.body_of("polygons[0]")
    rays = {
        "down through notch": ([1.1, 3.0], [1.1, -1.0], desk, (1.1, 0.5)),  # meets the arm top
        "left through notch": ([1.8, 1.1], [-1.0, 1.1], desk, (0.5, 1.1)),  # meets the arm side
        "outer face": ([-1.0, 1.0], [1.0, 1.0], desk, (0.0, 1.0)),
        "into the notch only": ([2.9, 2.9], [1.0, 1.0], -1, None),  # ends inside the hull
        "across the notch": ([1.8, 0.55], [0.6, 1.8], -1, None),  # crosses the hull, not the L
    }
    names = list(rays)
    frm = [[*rays[k][0], RAY_Z] for k in names]
    to = [[*rays[k][1], RAY_Z] for k in names]
    for name, (body, _, point) in zip(names, cast(session, frm, to), strict=True):
        _, _, want_body, want_point = rays[name]
        assert body == want_body, name
        if want_point is not None:
            assert np.allclose(point[:2], want_point, atol=1e-3), name
    # the notch's point is inside the convex hull: a hull-based body would have been hit
    hull = shapely.Polygon(L_POINTS).convex_hull
    assert hull.contains(shapely.LineString([(1.8, 0.55), (0.6, 1.8)]))


def test_rays_hit_cylinders_and_walls_at_their_surfaces(session):
    built = build_world(session, world_from_mapping(probe_world(), "probe"))
    frm = [[0.0, 2.2, RAY_Z], [0.2, 2.2, RAY_Z], [1.0, -3.0, RAY_Z]]
    to = [[0.0, 5.0, RAY_Z], [0.2, 5.0, RAY_Z], [1.0, -6.0, RAY_Z]]
    (b0, _, p0), (b1, _, p1), (b2, _, p2) = cast(session, frm, to)
    assert b0 == b1 == built.body_of("cylinders[0]")
    assert p0[1] == pytest.approx(2.7, abs=1e-3)
    assert p1[1] == pytest.approx(3.0 - math.sqrt(0.3**2 - 0.2**2), abs=1e-3)
    assert b2 == built.body_of("walls[0]") and p2[1] == pytest.approx(-4.9, abs=1e-3)


def test_robot_sized_bodies_collide_where_is_free_says_they_do(session):
    spec = world_from_mapping(probe_world(), "probe")
    built = build_world(session, spec)
    bullet, pb = session.bullet, session.pb
    shape = bullet.createCollisionShape(pb.GEOM_CYLINDER, radius=ROBOT_RADIUS, height=0.3)
    probe = bullet.createMultiBody(1.0, shape, -1, (0, 0, 5))
    positions = [(1.1, 1.1), (1.0, 0.2), (0.3, 1.5), (1.5, 0.8), (3.0, 0.5), (3.0, 0.6),
                 (0.0, 2.5), (-0.4, 2.5), (-2.0, 3.4)]  # fmt: skip
    checked = 0
    for x, y in positions:
        bullet.resetBasePositionAndOrientation(probe, (x, y, 0.3), (0, 0, 0, 1))
        touching = any(
            bullet.getClosestPoints(probe, body, distance=0.0) for body in built.obstacle_ids
        )
        margin = spec.geometry.clearance(x, y) - ROBOT_RADIUS
        if abs(margin) > 0.02:  # clear of the contact-margin band
            assert touching == (margin < 0), (x, y)
            checked += 1
    assert checked >= 7


# ------------------------------------------------------------------------------------------
# Bad input: InputError naming the file and the dotted field
# ------------------------------------------------------------------------------------------


def edited(path: str, value) -> dict:
    """probe_world() with the value at a dotted path replaced (or added)."""
    data = probe_world()
    node = data
    parts = re.findall(r"[^.\[\]]+", path)
    for part in parts[:-1]:
        node = node[int(part)] if part.isdigit() else node[part]
    last = parts[-1]
    node[int(last) if last.isdigit() else last] = value
    return data


BAD = [
    ("unknown top-level key", edited("boxs", []), "boxs", "unknown key"),
    ("unknown nested key", edited("boxes.0.colour", "red"), "boxes[0].colour", "unknown key"),
    ("wrong type", edited("cylinders.0.radius", "big"), "cylinders[0].radius", "number"),
    ("bool is not a number", edited("floor.friction", True), "floor.friction", "number"),
    ("negative size", edited("boxes.1.size.1", -0.4), "boxes[1].size[1]",
     "[0.001, 10000], got -0.4"),
    ("zero height", edited("polygons.0.height", 0), "polygons[0].height",
     "in [0.001, 10000], got 0"),
    # thinner than a millimetre, an outline degenerates (shapely raised GEOSException)
    ("thin cylinder", edited("cylinders.0.radius", 1e-200), "cylinders[0].radius",
     "in [0.001, 10000], got 1e-200"),
    ("short point", edited("boxes.0.center", [1]), "boxes[0].center", "point [x, y]"),
    ("short size", edited("boxes.0.size", [1, 1]), "boxes[0].size", "3 numbers"),
    ("missing key", edited("cylinders.0", {"center": [0, 3], "radius": 0.3}),
     "cylinders[0].height", "required"),
    ("self-intersecting", edited("polygons.0.points", [[0, 0], [1, 1], [1, 0], [0, 1]]),
     "polygons[0].points", "simple"),
    ("fewer than 3 points", edited("polygons.0.points", [[0, 0], [1, 1]]),
     "polygons[0].points", "at least 3 points"),
    ("zero-area polygon", edited("polygons.0.points", [[0, 0], [1, 1], [2, 2]]),
     "polygons[0].points", "simple"),
    ("bad light zone", edited("light_zones.1.polygon", [[0, 0], [1, 1], [1, 0], [0, 1]]),
     "light_zones[1].polygon", "simple"),
    ("detection factor > 1", edited("light_zones.0.detection_factor", 1.5),
     "light_zones[0].detection_factor", "must be a number in (0, 1], got 1.5"),
    ("detection factor 0", edited("light_zones.0.detection_factor", 0),
     "light_zones[0].detection_factor", "must be a number in (0, 1], got 0"),
    ("box off the floor", edited("boxes.0.center", [5.8, 0]), "boxes[0]", "outside the floor"),
    ("cylinder off the floor", edited("cylinders.0.center", [0, 5.8]), "cylinders[0]",
     "outside the floor"),
    ("wall end off the floor", edited("walls.0.to", [7, -5]), "walls[0].to", "outside the floor"),
    ("zero-length wall", edited("walls.0.to", [-5, -5]), "walls[0].to", "must be at least 0.001 m"),
    ("a 1e-10 m wall", edited("walls.0.to", [-5, -5 + 1e-10]), "walls[0].to",
     "must be at least 0.001 m from 'from' (the wall's length)"),
    ("a 1e-7 m polygon", edited("polygons.0.points", [[0, 0], [1e-7, 0], [0, 1e-7]]),
     "polygons[0].points[1]", "edges are at least 0.001 m"),
    ("a sliver polygon", edited("polygons.0.points", [[0, 0], [2, 0], [1, 1e-7]]),
     "polygons[0].points", "an area of at least 1e-06 m^2"),
    ("infinite", edited("floor.size", [12, float("inf")]), "floor.size[1]",
     "must be a finite number in [0.001, 10000], got inf"),
    ("list expected", edited("boxes", {"center": [0, 0]}), "boxes", "must be a list"),
    ("bad kind", edited("random_obstacles", {"seed": 1, "density": 0.1, "region": [[0, 0], [1, 1]],
     "size_range": [0.2, 0.3], "kinds": ["tree"]}), "random_obstacles.kinds[0]", "one of"),
    ("inverted region", edited("random_obstacles", {"seed": 1, "density": 0.1,
     "region": [[1, 1], [0, 0]], "size_range": [0.2, 0.3]}), "random_obstacles.region", "xmin"),
    ("float seed", edited("random_obstacles", {"seed": 1.5, "density": 0.1,
     "region": [[0, 0], [1, 1]], "size_range": [0.2, 0.3]}), "random_obstacles.seed", "integer"),
    ("inverted size range", edited("random_obstacles", {"seed": 1, "density": 0.1,
     "region": [[0, 0], [1, 1]], "size_range": [0.5, 0.3]}), "random_obstacles.size_range", "<="),
]  # fmt: skip


@pytest.mark.parametrize(("case", "data", "field", "reason"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_file_and_field(case, data, field, reason, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as info:
        load_world(path)
    err = info.value
    assert err.source == str(path)
    assert err.field == field
    assert reason in err.reason
    assert str(err).startswith(f"{path}: {field}: ")


def test_a_world_listing_more_obstacles_than_supported_is_refused_at_once(tmp_path):
    data = probe_world()
    data["cylinders"] = [{"center": [0, 0], "radius": 0.1, "height": 0.5}] * (MAX_OBSTACLES + 1)
    path = tmp_path / "many.yaml"
    path.write_text(yaml.safe_dump(data))
    listed = MAX_OBSTACLES + 1 + sum(len(data[k]) for k in ("walls", "boxes", "polygons"))
    with pytest.raises(InputError) as info:
        load_world(path)
    assert str(info.value) == (
        f"{path}: lists {listed} obstacles (walls, boxes, cylinders and polygons); at most "
        f"{MAX_OBSTACLES} are supported"
    )


def test_the_brief_example_message(tmp_path):
    data = probe_world()
    data["boxes"] = [data["boxes"][0]] * 2 + [{"center": [1, 2], "size": [0.6, -0.4, 0.8]}]
    path = tmp_path / "x.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as info:
        load_world(path)
    assert (
        str(info.value) == f"{path}: boxes[2].size[1]: must be a number in [0.001, 10000], got -0.4"
    )


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        (
            "floor: {size: [10, 10]}\nboxes: [{center: [1, 2}]\n",
            "line 2, column 23: expected ',' or ']', but got '}'",
        ),
        (
            "floor:\n  size: [10, 10]\n   friction: 1\n",
            "line 3, column 4: expected <block end>, but found '<block mapping start>'",
        ),
        ("", "a world must be a mapping of keys, got an empty document"),
        ("- 1\n- 2\n", "a world must be a mapping of keys, got a list"),
    ],
    ids=["unclosed", "indentation", "empty", "not a mapping"],
)
def test_unparsable_files_name_the_file(text, reason, tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_world(path)
    assert info.value.field == ""
    assert str(info.value).startswith(f"{path}: {reason}")


def test_a_duplicate_key_names_its_field_and_both_lines(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text("floor: {size: [10, 10]}\nboxes: []\nboxes: []\n")
    with pytest.raises(InputError) as info:
        load_world(path)
    assert str(info.value) == f"{path}: boxes: duplicate key, at line 2 and again at line 3"
    path.write_text("floor:\n  size: [10, 10]\n  friction: 0.5\n  size: [4, 4]\n")
    with pytest.raises(InputError) as info:
        load_world(path)
    assert info.value.field == "floor.size"
    assert info.value.reason == "duplicate key, at line 2 and again at line 4"


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(InputError, match=re.escape(f"{tmp_path / 'nope.yaml'}: file not found")):
        load_world(tmp_path / "nope.yaml")
    with pytest.raises(
        InputError, match="two_room: no shipped world of that name; shipped worlds: "
    ):
        load_world("two_room")
    # an empty name named nothing (": no shipped world of that name")
    with pytest.raises(InputError) as e:
        load_world("  ")
    assert str(e.value) == "world: is empty: give a world file or a shipped world's name"


def test_relative_paths_resolve_against_base_dir(tmp_path):
    (tmp_path / "w").mkdir()
    (tmp_path / "w" / "tiny.yaml").write_text("floor: {size: [3, 3]}\n")
    spec = load_world("w/tiny.yaml", base_dir=tmp_path)
    assert spec.name == "tiny" and spec.source == str(tmp_path / "w" / "tiny.yaml")


def test_world_from_mapping_rejects_non_mappings():
    with pytest.raises(InputError, match=r"^made in code: a world must be a mapping"):
        world_from_mapping([("floor", {})], "made in code")


_FLOOR = "name: x\nfloor: {size: [20, 12]}\n"
_BOX = "- {{center: [{0}, {0}], size: [1, 1, 1]}}\n"
_FOUR = "".join(_BOX.format(i) for i in range(4))
# docs/worlds.md's "Errors", line by line: the world file written as worlds/x.yaml (or None for
# none), or the name of a shipped world.
_DOC_ERRORS = [
    _FLOOR
    + "boxes:\n"
    + _BOX.format(0)
    + _BOX.format(1)
    + "- {center: [2, 2], size: [1, -0.4, 1]}\n",
    _FLOOR + "boxes:\n- {center: [0, 0], size: [1, 1, 1], colour: red}\n",
    _FLOOR + "cylinders:\n- {center: [0, 0], radius: big, height: 1}\n",
    _FLOOR + "polygons:\n- {points: [[0, 0], [1, 0], [1, 1], [0, 1]], height: 1}\n"
    "- {points: [[0, 0], [1, 1], [1, 0], [0, 1]], height: 1}\n",
    _FLOOR + "polygons:\n- {points: [[0, 0], [1, 0]], height: 1}\n",
    _FLOOR + "light_zones:\n- {polygon: [[0, 0], [1, 0], [1, 1]], detection_factor: 1.5}\n",
    _FLOOR + "boxes:\n" + _FOUR + "- {center: [10, 0], size: [0.6, 0.4, 1]}\n",
    "name: x\n",
    _FLOOR + "boxes: [{center: [0, 0}]\n",
    _FLOOR + "cylinders: []\nboxes:\n" + _BOX.format(0) + _BOX.format(1) + "boxes: []\n",
    None,
    "two_room",
]


def test_the_error_examples_of_the_worlds_doc_are_the_loaders_own(tmp_path, monkeypatch):
    doc = (Path(__file__).resolve().parents[1] / "docs" / "worlds.md").read_text()
    expected = doc.split("## Errors", 1)[1].split("```", 2)[1].strip().splitlines()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "worlds").mkdir()
    got = []
    for case in _DOC_ERRORS:
        path = tmp_path / "worlds" / "x.yaml"
        path.unlink(missing_ok=True)
        shipped = case is not None and not case.startswith("name:")
        if not shipped and case is not None:
            path.write_text(case)
        with pytest.raises(InputError) as info:
            load_world(case if shipped else "worlds/x.yaml")
        got.append(str(info.value))
    assert got == expected
