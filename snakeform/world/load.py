"""Loading worlds: a YAML file (or a shipped world's name) -> a validated :class:`WorldSpec`.

Bad input raises :class:`~snakeform.errors.InputError` naming the file and the dotted field;
after the schema (:mod:`snakeform.world.schema`) come the checks it cannot express (simple
polygons, everything on the floor) and the seeded random clutter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from pydantic import ValidationError
from shapely.geometry.polygon import orient

from snakeform.errors import InputError, cut
from snakeform.input_errors import validation_error
from snakeform.inputs import check_kind, read_yaml, require_mapping
from snakeform.world.geometry import footprint
from snakeform.world.obstacles import (
    Box,
    Cylinder,
    KeepClear,
    LightZone,
    Obstacle,
    Point2,
    PolygonObstacle,
    RandomObstacles,
    Wall,
)
from snakeform.world.schema import MIN_LENGTH, RandomModel, WorldModel
from snakeform.world.spec import WorldSpec

WORLDS_DIR = Path(__file__).resolve().parent.parent.parent / "worlds"
if not WORLDS_DIR.is_dir():  # pragma: no cover - installed layout
    WORLDS_DIR = Path(__file__).resolve().parent.parent / "worlds"

RANDOM_ATTEMPTS_PER_OBSTACLE = 50
# Obstacles a world may list, and as many again its random_obstacles may ask for: 15,000
# listed cylinders (a file under the 1 MB limit) took 45 s to set up and ran at 0.2x real time.
MAX_OBSTACLES = 5000
_EPS = 1e-9  # m, tolerance of the floor and region containment tests


def _polygon_points(source: str, field: str, raw: Sequence[Point2]) -> tuple[Point2, ...]:
    pts = [(float(x), float(y)) for x, y in raw]
    if len(pts) > 3 and pts[0] == pts[-1]:
        pts = pts[:-1]  # an explicitly closed ring
    if len(pts) < 3:
        raise InputError(source, field, f"a polygon needs at least 3 points, got {len(pts)}")
    for k, (a, b) in enumerate(zip(pts, pts[1:] + pts[:1], strict=True)):
        if 0.0 < math.dist(a, b) < MIN_LENGTH:  # a repeated point is the check's below
            raise InputError(
                source,
                f"{field}[{(k + 1) % len(pts)}]",
                f"is {math.dist(a, b):.3g} m from the point before it; edges are at least "
                f"{MIN_LENGTH:g} m (a thinner outline degenerates)",
            )
    ring = shapely.LinearRing(pts)
    poly = shapely.Polygon(pts)
    if not ring.is_simple or not poly.is_valid or poly.area < MIN_LENGTH**2:
        why = shapely.is_valid_reason(poly)
        raise InputError(
            source,
            field,
            f"polygon must be simple (no self-intersection, an area of at least "
            f"{MIN_LENGTH**2:g} m^2): {why}",
        )
    ccw = orient(poly, sign=1.0)
    return tuple((float(x), float(y)) for x, y in list(ccw.exterior.coords)[:-1])


def _check_on_floor(source: str, field: str, geom: shapely.Geometry, floor: shapely.Polygon):
    if not floor.covers(geom):
        xmin, ymin, xmax, ymax = geom.bounds
        hx, hy = floor.bounds[2] - _EPS, floor.bounds[3] - _EPS
        where = f"the floor spans x [{-hx:g}, {hx:g}], y [{-hy:g}, {hy:g}] m"
        if geom.geom_type == "Point":
            what = f"point ({xmin:g}, {ymin:g}) lies outside the floor"
        else:
            what = (
                f"lies outside the floor: it spans x [{xmin:.3f}, {xmax:.3f}], "
                f"y [{ymin:.3f}, {ymax:.3f}] m"
            )
        raise InputError(source, field, f"{what}; {where}")


def _floor_polygon(floor_size: Point2, pad: float = _EPS) -> shapely.Polygon:
    hx, hy = floor_size[0] / 2 + pad, floor_size[1] / 2 + pad
    return shapely.box(-hx, -hy, hx, hy)


def _convert(source: str, m: WorldModel) -> WorldSpec:
    listed = len(m.walls) + len(m.boxes) + len(m.cylinders) + len(m.polygons)
    if listed > MAX_OBSTACLES:
        raise InputError(
            source,
            "",
            f"lists {listed} obstacles (walls, boxes, cylinders and polygons); at most "
            f"{MAX_OBSTACLES} are supported",
        )
    floor_size = (float(m.floor.size[0]), float(m.floor.size[1]))
    floor = _floor_polygon(floor_size)

    walls = []
    for i, w in enumerate(m.walls):
        field = f"walls[{i}]"
        if math.dist(w.from_, w.to) < MIN_LENGTH:
            raise InputError(
                source,
                f"{field}.to",
                f"must be at least {MIN_LENGTH:g} m from 'from' (the wall's length), got "
                f"{list(w.to)}",
            )
        for key, p in (("from", w.from_), ("to", w.to)):
            _check_on_floor(source, f"{field}.{key}", shapely.Point(p), floor)
        walls.append(
            Wall(tuple(map(float, w.from_)), tuple(map(float, w.to)), w.thickness, w.height, field)
        )

    boxes = []
    for i, b in enumerate(m.boxes):
        box = Box(
            tuple(map(float, b.center)), tuple(b.size), math.radians(b.yaw_deg), f"boxes[{i}]"
        )
        _check_on_floor(source, box.label, footprint(box), floor)
        boxes.append(box)

    cylinders = []
    for i, c in enumerate(m.cylinders):
        cyl = Cylinder(tuple(map(float, c.center)), c.radius, c.height, f"cylinders[{i}]")
        cx, cy = cyl.center
        _check_on_floor(
            source,
            cyl.label,
            shapely.box(cx - cyl.radius, cy - cyl.radius, cx + cyl.radius, cy + cyl.radius),
            floor,
        )
        cylinders.append(cyl)

    polygons = []
    for i, p in enumerate(m.polygons):
        label = f"polygons[{i}]"
        pts = _polygon_points(source, f"{label}.points", p.points)
        poly = PolygonObstacle(pts, p.height, label)
        _check_on_floor(source, label, footprint(poly), floor)
        polygons.append(poly)

    zones = tuple(
        LightZone(
            _polygon_points(source, f"light_zones[{i}].polygon", z.polygon),
            z.detection_factor,
            f"light_zones[{i}]",
        )
        for i, z in enumerate(m.light_zones)
    )

    random_spec = None
    if m.random_obstacles is not None:
        random_spec, extra_boxes, extra_cyls = _generate_random(
            source, m.random_obstacles, floor, [*walls, *boxes, *cylinders, *polygons]
        )
        boxes.extend(extra_boxes)
        cylinders.extend(extra_cyls)

    return WorldSpec(
        name=m.name if m.name is not None else Path(source).stem,
        source=source,
        floor_size=floor_size,
        floor_friction=m.floor.friction,
        walls=tuple(walls),
        boxes=tuple(boxes),
        cylinders=tuple(cylinders),
        polygons=tuple(polygons),
        light_zones=zones,
        random_obstacles=random_spec,
    )


def _generate_random(
    source: str, r: RandomModel, floor: shapely.Polygon, existing: list[Obstacle]
) -> tuple[RandomObstacles, list[Box], list[Cylinder]]:
    """Place seeded random boxes and cylinders by rejection sampling (docs/worlds.md)."""
    field = "random_obstacles"
    (x0, y0), (x1, y1) = r.region
    if not (x0 < x1 and y0 < y1):
        raise InputError(
            source,
            f"{field}.region",
            f"must be [[xmin, ymin], [xmax, ymax]] with xmin < xmax and "
            f"ymin < ymax, got {[list(r.region[0]), list(r.region[1])]}",
        )
    region = shapely.box(x0, y0, x1, y1)
    _check_on_floor(source, f"{field}.region", region, floor)
    smin, smax = r.size_range
    if smin > smax:
        raise InputError(source, f"{field}.size_range", f"min must be <= max, got {[smin, smax]}")
    target = round(r.density * region.area)
    if target > MAX_OBSTACLES:
        raise InputError(
            source,
            f"{field}.density",
            f"asks for {target} obstacles (density x region area); at most "
            f"{MAX_OBSTACLES} are supported",
        )

    geoms = [footprint(o) for o in existing]
    bounds = [g.bounds for g in geoms]
    keep = [(shapely.Point(k.center), k.radius) for k in r.keep_clear]
    region_in = shapely.box(x0 - _EPS, y0 - _EPS, x1 + _EPS, y1 + _EPS)
    shapely.prepare(region_in)
    kinds = tuple(r.kinds)
    gap = r.min_gap

    rng = np.random.default_rng(r.seed)
    n_attempts = RANDOM_ATTEMPTS_PER_OBSTACLE * target
    # One row of draws per attempt, whatever its outcome, so the stream never depends on it:
    # kind, x, y, first size, second size, yaw.
    u = rng.random((n_attempts, 6))
    boxes: list[Box] = []
    cylinders: list[Cylinder] = []
    count = 0
    for row in u.tolist():
        if count >= target:
            break
        kind = kinds[min(int(row[0] * len(kinds)), len(kinds) - 1)]
        cx, cy = x0 + row[1] * (x1 - x0), y0 + row[2] * (y1 - y0)
        a, b = smin + row[3] * (smax - smin), smin + row[4] * (smax - smin)
        label = f"{field}[{count}]"
        if kind == "box":
            cand: Obstacle = Box((cx, cy), (a, b, r.height), row[5] * math.pi, label)
        else:
            cand = Cylinder((cx, cy), a / 2, r.height, label)
        g = footprint(cand)
        if not region_in.covers(g):
            continue
        if any(shapely.distance(g, p) < rad for p, rad in keep):
            continue
        if bounds:
            bb = np.asarray(bounds)
            gx0, gy0, gx1, gy1 = g.bounds
            near = np.nonzero(
                (bb[:, 0] <= gx1 + gap)
                & (bb[:, 2] >= gx0 - gap)
                & (bb[:, 1] <= gy1 + gap)
                & (bb[:, 3] >= gy0 - gap)
            )[0]
            if len(near):
                d = shapely.distance(g, np.array([geoms[k] for k in near], dtype=object))
                if np.min(d) < gap or np.min(d) <= 0:
                    continue
        geoms.append(g)
        bounds.append(g.bounds)
        (boxes if kind == "box" else cylinders).append(cand)
        count += 1

    spec = RandomObstacles(
        seed=r.seed,
        density=r.density,
        region=((x0, y0), (x1, y1)),
        kinds=kinds,
        size_range=(smin, smax),
        height=r.height,
        keep_clear=tuple(KeepClear(tuple(map(float, k.center)), k.radius) for k in r.keep_clear),
        min_gap=gap,
        placed=count,
    )
    return spec, boxes, cylinders


def world_from_mapping(data: Any, source: str = "<world>") -> WorldSpec:
    """Validate a world given as plain data (as parsed from YAML) and return its WorldSpec.

    ``source`` names the origin in error messages. Raises InputError(source, field, reason).
    """
    data = require_mapping(data, source, "a world")
    check_kind(data, source, "world")
    try:
        model = WorldModel.model_validate(data)
    except ValidationError as exc:
        raise validation_error(source, exc, WorldModel) from None
    return _convert(source, model)


def shipped_worlds() -> tuple[str, ...]:
    """Names of the worlds shipped in worlds/."""
    return tuple(sorted(p.stem for p in WORLDS_DIR.glob("*.yaml")))


def resolve_world(
    name_or_path: str | Path,
    base_dir: str | Path | None = None,
    source: str | Path | None = None,
) -> Path:
    """A world file from a shipped world's name (``"two_rooms"``) or a path.

    Anything with a ``.yaml``/``.yml`` suffix or a path separator is a path, taken relative to
    ``base_dir`` when given (e.g. the scenario file's folder) and not absolute. Raises InputError
    for an unknown name (on ``source``'s ``world`` field, the file that named it, when given);
    a missing path is reported when the file is read.
    """
    text = str(name_or_path)
    p = Path(text)
    if isinstance(name_or_path, Path) or p.suffix in (".yaml", ".yml") or "/" in text:
        if base_dir is not None and not p.is_absolute():
            p = Path(base_dir) / p
        return p
    if not text.strip():
        raise InputError("world", "", "is empty: give a world file or a shipped world's name")
    candidate = WORLDS_DIR / f"{text}.yaml"
    if not candidate.is_file():
        names = ", ".join(shipped_worlds()) or "none"
        if source is not None:
            why = f"no shipped world named {cut(text)}; shipped worlds: {names}"
            raise InputError(source, "world", why)
        raise InputError(text, "", f"no shipped world of that name; shipped worlds: {names}")
    return candidate


def load_world(path: str | Path, base_dir: str | Path | None = None) -> WorldSpec:
    """Load and validate a world file (or a shipped world by name, see resolve_world).

    Raises InputError(file, dotted_field, reason) for any bad input, e.g.
    ``worlds/x.yaml: boxes[2].size[1]: must be a number in [0.001, 10000], got -0.4``.
    """
    file = resolve_world(path, base_dir)
    return world_from_mapping(read_yaml(file), source=str(file))
