"""Worlds: YAML -> validated :class:`WorldSpec` -> 2D geometry queries and PyBullet bodies.

A world is static geometry on a flat floor: walls, boxes, cylinders, extruded (possibly
non-convex) polygons, light zones read by the camera model, and optionally seeded random clutter.
The format is documented key by key in docs/worlds.md.

Frame: ``world`` (x and y in the floor plane, z up), the floor's top at z = 0 and its rectangle
centred on the origin. Every obstacle stands on the floor, from z = 0 to its height. Units are SI;
YAML angles carry a ``_deg`` suffix and are radians here.

Three layers, each usable without the next:

- :func:`load_world` / :func:`world_from_mapping` validate and return a frozen :class:`WorldSpec`
  (bad input raises :class:`~snakeform.errors.InputError` naming the file and the dotted field);
- :class:`WorldGeometry` (``spec.geometry``, built once and cached) answers 2D queries with
  shapely: clearance, free discs, light-zone factors;
- :func:`build_world` creates the bodies in a :class:`~snakeform.physics.PhysicsSession`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import MappingProxyType, UnionType
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
import shapely
import yaml
from pydantic import (
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
)
from pydantic_core import PydanticCustomError
from shapely.geometry.polygon import orient

from snakeform.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from snakeform.physics import PhysicsSession

WORLDS_DIR = Path(__file__).resolve().parent.parent / "worlds"
if not WORLDS_DIR.is_dir():  # pragma: no cover - installed layout
    WORLDS_DIR = Path(__file__).resolve().parent / "worlds"

FLOOR_FRICTION = 0.8
"""Default lateral friction coefficient of the floor (PyBullet multiplies it with the tyres')."""
DEFAULT_WALL_THICKNESS = 0.1  # m
DEFAULT_WALL_HEIGHT = 1.0  # m
DEFAULT_RANDOM_HEIGHT = 0.8  # m
DEFAULT_MIN_GAP = 1.2  # m: > 2 x rho_o_safe (0.5 m), so a follower fits between any two
RANDOM_ATTEMPTS_PER_OBSTACLE = 50
MAX_RANDOM_OBSTACLES = 5000
FLOOR_VISUAL_THICKNESS = 0.02  # m, visual slab under z = 0; the collision floor is a plane
CIRCLE_QUAD_SEGS = 32  # a cylinder's footprint polygon is a 128-gon (radial error < 0.03 %)
_EPS = 1e-9  # m, tolerance of the floor and region containment tests

COLOURS: Mapping[str, tuple[float, float, float, float]] = MappingProxyType(
    {
        "floor": (0.86, 0.86, 0.84, 1.0),
        "walls": (0.55, 0.55, 0.58, 1.0),
        "boxes": (0.72, 0.52, 0.32, 1.0),
        "cylinders": (0.25, 0.55, 0.30, 1.0),
        "polygons": (0.60, 0.42, 0.25, 1.0),
        "random_obstacles": (0.30, 0.50, 0.30, 1.0),
        "light_zones": (0.15, 0.15, 0.35, 0.35),
    }
)

Point2 = tuple[float, float]


# --------------------------------------------------------------------------------------------
# The validated world: frozen dataclasses, SI units, radians.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Wall:
    """A straight wall from ``start`` to ``end`` (m, ``world``): a box of length |end - start|
    (flat ends, no caps), ``thickness`` (m) centred on the segment, ``height`` (m)."""

    start: Point2
    end: Point2
    thickness: float
    height: float
    label: str

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end)

    @property
    def yaw(self) -> float:
        """Direction of start -> end, rad."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    @property
    def center(self) -> Point2:
        return ((self.start[0] + self.end[0]) / 2, (self.start[1] + self.end[1]) / 2)


@dataclass(frozen=True, slots=True)
class Box:
    """A box centred at ``center`` (m) with side lengths ``size`` = (sx, sy, sz) (m) along its own
    axes, rotated by ``yaw`` (rad, counter-clockwise) about z; it stands on the floor."""

    center: Point2
    size: tuple[float, float, float]
    yaw: float
    label: str

    @property
    def height(self) -> float:
        return self.size[2]


@dataclass(frozen=True, slots=True)
class Cylinder:
    """An upright cylinder: ``center`` (m), ``radius`` (m), ``height`` (m)."""

    center: Point2
    radius: float
    height: float
    label: str


@dataclass(frozen=True, slots=True)
class PolygonObstacle:
    """A simple polygon (convex or not) extruded from the floor to ``height`` (m). ``points``
    (m) are counter-clockwise, without the closing repeat of the first point."""

    points: tuple[Point2, ...]
    height: float
    label: str


@dataclass(frozen=True, slots=True)
class LightZone:
    """A region of dim (or bright) lighting read by the camera model.

    Inside ``polygon`` (boundary included) the probability of a successful detection is
    multiplied by ``detection_factor`` f in (0, 1]: a camera whose miss probability is p_miss
    misses with probability 1 - f * (1 - p_miss). Overlapping zones multiply their factors.
    """

    polygon: tuple[Point2, ...]
    detection_factor: float
    label: str


@dataclass(frozen=True, slots=True)
class KeepClear:
    """A disc (``center`` and ``radius`` in m) that random obstacles must not intrude into."""

    center: Point2
    radius: float


@dataclass(frozen=True, slots=True)
class RandomObstacles:
    """The seeded clutter generator's parameters (see docs/worlds.md, "random_obstacles").

    density: target obstacles per square metre of ``region`` ((xmin, ymin), (xmax, ymax), m).
    size_range (m): box side lengths and cylinder diameters are drawn uniformly from it.
    height (m) of every generated obstacle. min_gap (m): least surface-to-surface distance to
    any other obstacle or wall. ``placed`` is how many the generator managed to place.
    """

    seed: int
    density: float
    region: tuple[Point2, Point2]
    kinds: tuple[str, ...]
    size_range: tuple[float, float]
    height: float
    keep_clear: tuple[KeepClear, ...]
    min_gap: float
    placed: int

    @property
    def area(self) -> float:
        (x0, y0), (x1, y1) = self.region
        return (x1 - x0) * (y1 - y0)

    @property
    def target(self) -> int:
        """The number of obstacles asked for: round(density * area)."""
        return round(self.density * self.area)


Obstacle = Wall | Box | Cylinder | PolygonObstacle


@dataclass(frozen=True)
class WorldSpec:
    """A validated world. ``floor_size`` (m) is the floor rectangle, centred on the origin.

    ``boxes`` and ``cylinders`` include the ones drawn by ``random_obstacles`` after the explicit
    ones; their labels (``"random_obstacles[k]"``) tell them apart. Every obstacle's label is its
    place in the file, e.g. ``"boxes[3]"``. ``source`` is the file (or caller-given name) it came
    from. ``geometry`` is built on first use and cached; it is not pickled.
    """

    name: str
    source: str
    floor_size: Point2
    floor_friction: float
    walls: tuple[Wall, ...] = ()
    boxes: tuple[Box, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    polygons: tuple[PolygonObstacle, ...] = ()
    light_zones: tuple[LightZone, ...] = ()
    random_obstacles: RandomObstacles | None = None

    @property
    def floor_bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the floor, m."""
        hx, hy = self.floor_size[0] / 2, self.floor_size[1] / 2
        return (-hx, -hy, hx, hy)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """Every obstacle: walls, boxes, cylinders, polygons, in that order."""
        return (*self.walls, *self.boxes, *self.cylinders, *self.polygons)

    @cached_property
    def geometry(self) -> WorldGeometry:
        """The 2D query object of this world, built once."""
        return WorldGeometry(self)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("geometry", None)  # shapely trees are rebuilt on demand, not shipped
        return state


# --------------------------------------------------------------------------------------------
# Footprints (2D shapely geometry of each obstacle).
# --------------------------------------------------------------------------------------------


def rectangle(center: Point2, sx: float, sy: float, yaw: float) -> shapely.Polygon:
    """The sx by sy rectangle (m) centred at center (``world``), turned by yaw (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = sx / 2, sy / 2
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    return shapely.Polygon(
        [(center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in corners]
    )


def footprint(obstacle: Obstacle) -> shapely.Polygon:
    """The obstacle's 2D footprint in ``world`` (m). A cylinder's is a 128-gon inscribed in its
    circle; :class:`WorldGeometry` measures distances to cylinders exactly instead."""
    if isinstance(obstacle, Wall):
        return rectangle(obstacle.center, obstacle.length, obstacle.thickness, obstacle.yaw)
    if isinstance(obstacle, Box):
        return rectangle(obstacle.center, obstacle.size[0], obstacle.size[1], obstacle.yaw)
    if isinstance(obstacle, Cylinder):
        return shapely.Point(obstacle.center).buffer(obstacle.radius, quad_segs=CIRCLE_QUAD_SEGS)
    if isinstance(obstacle, PolygonObstacle):
        return shapely.Polygon(obstacle.points)
    raise TypeError(f"not an obstacle: {obstacle!r}")


def _category(label: str) -> str:
    return label.split("[", 1)[0]


# --------------------------------------------------------------------------------------------
# 2D geometry queries.
# --------------------------------------------------------------------------------------------


class WorldGeometry:
    """2D queries on a world's obstacles (walls included) and light zones, in ``world`` (m).

    Polygonal footprints (walls, boxes, polygons) sit in a shapely STRtree; cylinders are kept as
    exact circles. All queries are vectorised underneath; the scalar forms cost a few tens of
    microseconds. Distances are to obstacle *surfaces* in the plane: 0 inside an obstacle.
    """

    def __init__(self, spec: WorldSpec):
        self.spec = spec
        polys = [o for o in spec.obstacles if not isinstance(o, Cylinder)]
        self._poly_labels = tuple(o.label for o in polys)
        self._poly_geoms = np.array([footprint(o) for o in polys], dtype=object)
        self._tree = shapely.STRtree(self._poly_geoms) if polys else None
        self._cyl_labels = tuple(c.label for c in spec.cylinders)
        self._cyl_xy = np.array([c.center for c in spec.cylinders], dtype=float).reshape(-1, 2)
        self._cyl_r = np.array([c.radius for c in spec.cylinders], dtype=float)
        self._zones = [shapely.Polygon(z.polygon) for z in spec.light_zones]
        for z in self._zones:
            shapely.prepare(z)
        self._zone_factors = np.array([z.detection_factor for z in spec.light_zones], dtype=float)
        self._union: shapely.Geometry | None = None

    def __reduce__(self):
        return (WorldGeometry, (self.spec,))

    # -- shapes ---------------------------------------------------------------------------

    def footprints(self) -> dict[str, shapely.Polygon]:
        """Label -> footprint of every obstacle (cylinders as inscribed 128-gons)."""
        out = dict(zip(self._poly_labels, self._poly_geoms, strict=True))
        out.update({c.label: footprint(c) for c in self.spec.cylinders})
        return out

    def obstacle_union(self) -> shapely.Geometry:
        """The union of all obstacle footprints (an empty polygon when there are none)."""
        if self._union is None:
            geoms = list(self.footprints().values())
            self._union = shapely.union_all(geoms) if geoms else shapely.Polygon()
            shapely.prepare(self._union)
        return self._union

    # -- point queries --------------------------------------------------------------------

    def inside_floor(self, x: float, y: float) -> bool:
        """True when (x, y) (m) lies on the floor rectangle (its edge included)."""
        hx, hy = self.spec.floor_size[0] / 2, self.spec.floor_size[1] / 2
        return abs(x) <= hx and abs(y) <= hy

    def clearance_many(self, xy: np.ndarray) -> np.ndarray:
        """Distance (m) from each point of ``xy`` (shape (N, 2), m) to the nearest obstacle or
        wall surface; 0 inside an obstacle, ``inf`` in a world without obstacles."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        best = np.full(len(pts), np.inf)
        if self._tree is not None and len(pts):
            (idx_in, _), dist = self._tree.query_nearest(
                shapely.points(pts), return_distance=True, all_matches=False
            )
            best[idx_in] = dist
        if len(self._cyl_r) and len(pts):
            d = np.hypot(
                pts[:, None, 0] - self._cyl_xy[None, :, 0],
                pts[:, None, 1] - self._cyl_xy[None, :, 1],
            )
            best = np.minimum(best, np.maximum(d - self._cyl_r[None, :], 0.0).min(axis=1))
        return best

    def clearance(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the nearest obstacle or wall surface (see clearance_many)."""
        return float(self.clearance_many(np.array([[x, y]]))[0])

    def nearest_obstacle(self, x: float, y: float) -> tuple[str, float]:
        """(label, distance in m) of the obstacle nearest to (x, y); ("", inf) when none."""
        label, best = "", math.inf
        if self._tree is not None:
            (_, idx), dist = self._tree.query_nearest(
                shapely.points(np.array([[x, y]], dtype=float)),
                return_distance=True,
                all_matches=False,
            )
            label, best = self._poly_labels[int(idx[0])], float(dist[0])
        if len(self._cyl_r):
            d = np.maximum(
                np.hypot(self._cyl_xy[:, 0] - x, self._cyl_xy[:, 1] - y) - self._cyl_r, 0
            )
            k = int(np.argmin(d))
            if d[k] < best:
                label, best = self._cyl_labels[k], float(d[k])
        return label, best

    def is_free_many(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """For each point of ``xy`` ((N, 2), m): does the disc of ``radius`` (m) around it lie on
        the floor and stay clear of every obstacle (touching counts as a collision)?"""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        hx, hy = self.spec.floor_size[0] / 2, self.spec.floor_size[1] / 2
        on_floor = (np.abs(pts[:, 0]) + radius <= hx) & (np.abs(pts[:, 1]) + radius <= hy)
        return on_floor & (self.clearance_many(pts) > radius)

    def is_free(self, x: float, y: float, radius: float) -> bool:
        """Does the disc of ``radius`` (m) at (x, y) (m) lie on the floor, clear of obstacles?"""
        return bool(self.is_free_many(np.array([[x, y]]), radius)[0])

    def detection_factor_many(self, xy: np.ndarray) -> np.ndarray:
        """The light-zone factor at each point ((N, 2), m): the product of the detection_factor of
        every zone containing the point (boundary included), 1.0 outside all zones."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.ones(len(pts))
        for zone, f in zip(self._zones, self._zone_factors, strict=True):
            out[shapely.intersects_xy(zone, pts[:, 0], pts[:, 1])] *= f
        return out

    def detection_factor(self, x: float, y: float) -> float:
        """The light-zone factor at (x, y) (m); see :meth:`detection_factor_many`."""
        return float(self.detection_factor_many(np.array([[x, y]]))[0])

    # -- sight lines ----------------------------------------------------------------------

    def segments_blocked(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """For each plane segment starts[i] -> ends[i] ((N, 2) each, m, ``world``): does it
        touch an obstacle footprint? Heights are ignored: every obstacle counts as tall enough
        to block the segment."""
        a = np.asarray(starts, dtype=float).reshape(-1, 2)
        b = np.asarray(ends, dtype=float).reshape(-1, 2)
        out = np.zeros(len(a), dtype=bool)
        if not len(a):
            return out
        if self._tree is not None:
            lines = shapely.linestrings(np.stack([a, b], axis=1))
            hit, _ = self._tree.query(lines, predicate="intersects")
            out[hit] = True
        if len(self._cyl_r):
            d = b - a
            ll = np.maximum((d * d).sum(axis=1), 1e-18)
            rel = self._cyl_xy[None, :, :] - a[:, None, :]
            u = np.clip((rel * d[:, None, :]).sum(axis=2) / ll[:, None], 0.0, 1.0)
            near = a[:, None, :] + u[..., None] * d[:, None, :] - self._cyl_xy[None, :, :]
            out |= (np.hypot(near[..., 0], near[..., 1]) <= self._cyl_r[None, :]).any(axis=1)
        return out

    # -- paths ----------------------------------------------------------------------------

    def path_clearance(self, points: Sequence[Point2], include_walls: bool = True) -> float:
        """Least distance (m) from the polyline through ``points`` to any obstacle surface (only
        non-wall obstacles when ``include_walls`` is False); inf when there are none."""
        line = shapely.LineString(points) if len(points) > 1 else shapely.Point(points[0])
        fps = self.footprints()
        if not include_walls:
            fps = {k: v for k, v in fps.items() if _category(k) != "walls"}
        if not fps:
            return math.inf
        d = shapely.distance(line, np.array(list(fps.values()), dtype=object))
        return float(np.min(d))


# --------------------------------------------------------------------------------------------
# The YAML schema (pydantic), kept private: callers see only the frozen dataclasses.
# --------------------------------------------------------------------------------------------

Number = Annotated[float, Strict(), AllowInfNan(False)]
PositiveNumber = Annotated[Number, Field(gt=0)]
NonNegativeNumber = Annotated[Number, Field(ge=0)]


def _fixed_list(n: int, what: str):
    def check(value: Any) -> Any:
        if not isinstance(value, list | tuple) or len(value) != n:
            raise PydanticCustomError(
                "fixed_list", "must be {what}, got {got}", {"what": what, "got": repr(value)}
            )
        return value

    return BeforeValidator(check)


Point = Annotated[tuple[Number, Number], _fixed_list(2, "a point [x, y] of 2 numbers")]
Size2 = Annotated[
    tuple[PositiveNumber, PositiveNumber], _fixed_list(2, "a list [sx, sy] of 2 numbers")
]
Size3 = Annotated[
    tuple[PositiveNumber, PositiveNumber, PositiveNumber],
    _fixed_list(3, "a list [sx, sy, sz] of 3 numbers"),
]
Range2 = Annotated[
    tuple[PositiveNumber, PositiveNumber], _fixed_list(2, "a list [min, max] of 2 numbers")
]
Region = Annotated[tuple[Point, Point], _fixed_list(2, "[[xmin, ymin], [xmax, ymax]]")]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _FloorModel(_Model):
    size: Size2
    friction: NonNegativeNumber = FLOOR_FRICTION


class _WallModel(_Model):
    from_: Point = Field(alias="from")
    to: Point
    thickness: PositiveNumber = DEFAULT_WALL_THICKNESS
    height: PositiveNumber = DEFAULT_WALL_HEIGHT


class _BoxModel(_Model):
    center: Point
    size: Size3
    yaw_deg: Number = 0.0


class _CylinderModel(_Model):
    center: Point
    radius: PositiveNumber
    height: PositiveNumber


class _PolygonModel(_Model):
    points: list[Point]
    height: PositiveNumber


class _LightZoneModel(_Model):
    polygon: list[Point]
    detection_factor: Annotated[Number, Field(gt=0, le=1)]


class _KeepClearModel(_Model):
    center: Point
    radius: PositiveNumber


class _RandomModel(_Model):
    seed: Annotated[int, Strict(), Field(ge=0)]
    density: NonNegativeNumber
    region: Region
    kinds: Annotated[list[Literal["box", "cylinder"]], Field(min_length=1)] = Field(
        default_factory=lambda: ["box", "cylinder"]
    )
    size_range: Range2
    height: PositiveNumber = DEFAULT_RANDOM_HEIGHT
    keep_clear: list[_KeepClearModel] = Field(default_factory=list)
    min_gap: NonNegativeNumber = DEFAULT_MIN_GAP


class _WorldModel(_Model):
    name: Annotated[str, Strict(), Field(min_length=1)] | None = None
    floor: _FloorModel
    walls: list[_WallModel] = Field(default_factory=list)
    boxes: list[_BoxModel] = Field(default_factory=list)
    cylinders: list[_CylinderModel] = Field(default_factory=list)
    polygons: list[_PolygonModel] = Field(default_factory=list)
    light_zones: list[_LightZoneModel] = Field(default_factory=list)
    random_obstacles: _RandomModel | None = None


def _dotted(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated and Optional from a type annotation."""
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            annotation = get_args(annotation)[0]
        elif origin in (Union, UnionType):
            args = [a for a in get_args(annotation) if a is not type(None)]
            annotation = args[0]
        else:
            return annotation


def _model_at(loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The schema model that holds the keys at ``loc`` (for 'allowed keys' hints)."""
    current: Any = _WorldModel
    for part in loc:
        current = _unwrap(current)
        if isinstance(part, int):
            if get_origin(current) is not list:
                return None
            current = get_args(current)[0]
        else:
            if not (isinstance(current, type) and issubclass(current, BaseModel)):
                return None
            fields = {f.alias or k: f for k, f in current.model_fields.items()}
            if part not in fields:
                return None
            current = fields[part].annotation
    current = _unwrap(current)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _reason(err: Mapping[str, Any]) -> str:
    kind, ctx, got = err["type"], err.get("ctx") or {}, err.get("input")
    if kind == "extra_forbidden":
        model = _model_at(err["loc"][:-1])
        allowed = sorted(f.alias or k for k, f in model.model_fields.items()) if model else []
        return "unknown key" + (f"; allowed keys: {', '.join(allowed)}" if allowed else "")
    if kind == "missing":
        return "required key is missing"
    if kind in ("float_type", "float_parsing"):
        return f"must be a number, got {got!r}"
    if kind == "finite_number":
        return f"must be a finite number, got {got!r}"
    if kind in ("int_type", "int_from_float", "int_parsing"):
        return f"must be an integer, got {got!r}"
    if kind in ("string_type",):
        return f"must be a string, got {got!r}"
    if kind in ("list_type", "tuple_type"):
        return f"must be a list, got {got!r}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"must be a mapping of keys, got {got!r}"
    if kind == "greater_than":
        return f"must be > {ctx['gt']:g}, got {got!r}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']:g}, got {got!r}"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']:g}, got {got!r}"
    if kind == "too_short":
        return f"must have at least {ctx['min_length']} items, got {ctx['actual_length']}"
    if kind == "string_too_short":
        return "must not be empty"
    if kind == "literal_error":
        return f"must be one of {ctx['expected']}, got {got!r}"
    return str(err["msg"])


def _validation_error(source: str, exc: ValidationError) -> InputError:
    errors = exc.errors(include_url=False)
    first = errors[0]
    reason = _reason(first)
    if len(errors) > 1:
        reason += f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
    return InputError(source, _dotted(first["loc"]), reason)


# --------------------------------------------------------------------------------------------
# Semantic checks and conversion.
# --------------------------------------------------------------------------------------------


def _polygon_points(source: str, field: str, raw: Sequence[Point2]) -> tuple[Point2, ...]:
    pts = [(float(x), float(y)) for x, y in raw]
    if len(pts) > 3 and pts[0] == pts[-1]:
        pts = pts[:-1]  # an explicitly closed ring
    if len(pts) < 3:
        raise InputError(source, field, f"a polygon needs at least 3 points, got {len(pts)}")
    ring = shapely.LinearRing(pts)
    poly = shapely.Polygon(pts)
    if not ring.is_simple or not poly.is_valid or poly.area <= 0:
        why = shapely.is_valid_reason(poly)
        raise InputError(
            source, field, f"polygon must be simple (no self-intersection, non-zero area): {why}"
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


def _convert(source: str, m: _WorldModel) -> WorldSpec:
    floor_size = (float(m.floor.size[0]), float(m.floor.size[1]))
    floor = _floor_polygon(floor_size)

    walls = []
    for i, w in enumerate(m.walls):
        field = f"walls[{i}]"
        if w.from_ == w.to:
            raise InputError(source, f"{field}.to", f"must differ from 'from', got {list(w.to)}")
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
    source: str, r: _RandomModel, floor: shapely.Polygon, existing: list[Obstacle]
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
    if target > MAX_RANDOM_OBSTACLES:
        raise InputError(
            source,
            f"{field}.density",
            f"asks for {target} obstacles (density x region area); at most "
            f"{MAX_RANDOM_OBSTACLES} are supported",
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


# --------------------------------------------------------------------------------------------
# Loading.
# --------------------------------------------------------------------------------------------


class _StrictLoader(yaml.SafeLoader):
    """A safe YAML loader that refuses duplicate keys instead of keeping the last one."""


class _DuplicateKeyError(yaml.constructor.ConstructorError):
    pass


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False):
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise _DuplicateKeyError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file with duplicate keys refused; errors become InputError(path, '', ...)."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(source, "", "file not found") from None
    except IsADirectoryError:
        raise InputError(source, "", "is a directory, not a YAML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(source, "", f"cannot read: {exc}") from None
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = exc.problem or exc.context or "invalid YAML"
        if isinstance(exc, _DuplicateKeyError):
            raise InputError(source, "", f"{what}{where}") from None
        raise InputError(source, "", f"YAML syntax error{where}: {what}") from None
    except yaml.YAMLError as exc:
        raise InputError(source, "", f"YAML syntax error: {exc}") from None


def world_from_mapping(data: Any, source: str = "<world>") -> WorldSpec:
    """Validate a world given as plain data (as parsed from YAML) and return its WorldSpec.

    ``source`` names the origin in error messages. Raises InputError(source, field, reason).
    """
    if not isinstance(data, Mapping):
        got = "an empty document" if data is None else f"a {type(data).__name__}"
        raise InputError(source, "", f"a world must be a mapping of keys, got {got}")
    try:
        model = _WorldModel.model_validate(dict(data))
    except ValidationError as exc:
        raise _validation_error(source, exc) from None
    return _convert(source, model)


def shipped_worlds() -> tuple[str, ...]:
    """Names of the worlds shipped in worlds/."""
    return tuple(sorted(p.stem for p in WORLDS_DIR.glob("*.yaml")))


def resolve_world(name_or_path: str | Path, base_dir: str | Path | None = None) -> Path:
    """A world file from a shipped world's name (``"two_rooms"``) or a path.

    Anything with a ``.yaml``/``.yml`` suffix or a path separator is a path, taken relative to
    ``base_dir`` when given (e.g. the scenario file's folder) and not absolute. Raises InputError
    for an unknown name; a missing path is reported when the file is read.
    """
    text = str(name_or_path)
    p = Path(text)
    if isinstance(name_or_path, Path) or p.suffix in (".yaml", ".yml") or "/" in text:
        if base_dir is not None and not p.is_absolute():
            p = Path(base_dir) / p
        return p
    candidate = WORLDS_DIR / f"{text}.yaml"
    if not candidate.is_file():
        names = ", ".join(shipped_worlds()) or "none"
        raise InputError(text, "", f"no shipped world of that name; shipped worlds: {names}")
    return candidate


def load_world(path: str | Path, base_dir: str | Path | None = None) -> WorldSpec:
    """Load and validate a world file (or a shipped world by name, see resolve_world).

    Raises InputError(file, dotted_field, reason) for any bad input, e.g.
    ``worlds/x.yaml: boxes[2].size[1]: must be > 0, got -0.4``.
    """
    file = resolve_world(path, base_dir)
    return world_from_mapping(read_yaml(file), source=str(file))


# --------------------------------------------------------------------------------------------
# PyBullet bodies.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BuiltWorld:
    """The bodies a world was built into.

    floor_id: the floor body. obstacle_ids: one static body per obstacle, in the order of
    ``WorldSpec.obstacles``. labels: body id -> label ("floor", "walls[0]", "boxes[3]", ...).
    visual_ids: visual-only bodies (light-zone overlays, GUI sessions only); no collision shape,
    so rays and contacts never meet them.
    """

    spec: WorldSpec
    floor_id: int
    obstacle_ids: tuple[int, ...]
    labels: Mapping[int, str]
    visual_ids: tuple[int, ...] = ()

    @property
    def body_ids(self) -> tuple[int, ...]:
        """The floor and every obstacle body."""
        return (self.floor_id, *self.obstacle_ids)

    def label_of(self, body_id: int) -> str | None:
        """The label of a world body, or None for any other body (robots, -1 for a miss)."""
        return self.labels.get(body_id)

    def body_of(self, label: str) -> int:
        """The body id of an obstacle by label (KeyError if there is none)."""
        for body, lab in self.labels.items():
            if lab == label:
                return body
        raise KeyError(label)


def _triangulate(points: Sequence[Point2]) -> list[tuple[int, int, int]]:
    """Counter-clockwise triangles (vertex indices) covering a simple polygon."""
    index = {p: i for i, p in enumerate(points)}
    tris = shapely.constrained_delaunay_triangles(shapely.Polygon(points))
    out = []
    for t in shapely.get_parts(tris):
        ring = orient(t, sign=1.0).exterior.coords
        out.append(tuple(index[(float(x), float(y))] for x, y in list(ring)[:3]))
    return out


def _prism_mesh(
    points: Sequence[Point2], height: float
) -> tuple[list[tuple[float, float, float]], list[int]]:
    """Vertices and triangle indices of a closed prism over a CCW polygon, outward normals."""
    n = len(points)
    verts = [(x, y, 0.0) for x, y in points] + [(x, y, height) for x, y in points]
    idx: list[int] = []
    for a, b, c in _triangulate(points):
        idx += [a + n, b + n, c + n]  # top, facing +z
        idx += [a, c, b]  # bottom, facing -z
    for i in range(n):
        j = (i + 1) % n
        idx += [i, j, j + n, i, j + n, i + n]  # side, facing outwards for a CCW ring
    return verts, idx


def _quat_yaw(session: PhysicsSession, yaw: float) -> Sequence[float]:
    return session.bullet.getQuaternionFromEuler((0.0, 0.0, yaw))


# A cylinder's collision mesh: a 64-gon inscribed in its circle (0.36 mm short at r = 0.3 m).
CYLINDER_MESH_SEGMENTS = 64


def build_world(session: PhysicsSession, spec: WorldSpec) -> BuiltWorld:
    """Create the world's static bodies in ``session`` and return their ids.

    The floor is a static collision plane at z = 0 with lateral friction ``spec.floor_friction``,
    drawn as a slab of the floor's size. Every obstacle collides as a closed concave triangle
    mesh (static only; exact for walls, boxes and polygons, a 64-gon for a cylinder) and is drawn
    as its primitive.
    """
    bullet, pb = session.bullet, session.pb
    labels: dict[int, str] = {}

    sx, sy = spec.floor_size
    floor_col = bullet.createCollisionShape(pb.GEOM_PLANE)
    floor_vis = bullet.createVisualShape(
        pb.GEOM_BOX,
        halfExtents=(sx / 2, sy / 2, FLOOR_VISUAL_THICKNESS / 2),
        visualFramePosition=(0, 0, -FLOOR_VISUAL_THICKNESS / 2),
        rgbaColor=COLOURS["floor"],
    )
    floor_id = bullet.createMultiBody(0, floor_col, floor_vis, (0, 0, 0))
    bullet.changeDynamics(floor_id, -1, lateralFriction=spec.floor_friction, restitution=0.0)
    labels[floor_id] = "floor"

    ids: list[int] = []
    for obs in spec.obstacles:
        colour = COLOURS[_category(obs.label)]
        # Every static collision shape is a concave triangle mesh: PyBullet ray-tests
        # primitives with an iterative convex cast and meshes with an exact ray-triangle test,
        # which halves the lidar's cost. Visuals keep the primitives.
        if isinstance(obs, Wall | Box):
            if isinstance(obs, Wall):
                half = (obs.length / 2, obs.thickness / 2, obs.height / 2)
            else:
                half = (obs.size[0] / 2, obs.size[1] / 2, obs.size[2] / 2)
            (cx, cy), yaw = obs.center, obs.yaw
            ring = list(shapely.geometry.polygon.orient(footprint(obs)).exterior.coords)[:-1]
            vis = bullet.createVisualShape(
                pb.GEOM_BOX,
                halfExtents=half,
                rgbaColor=colour,
                visualFramePosition=(cx, cy, half[2]),
                visualFrameOrientation=_quat_yaw(session, yaw),
            )
            height = 2 * half[2]
        elif isinstance(obs, Cylinder):
            ring = [
                (obs.center[0] + obs.radius * math.cos(a), obs.center[1] + obs.radius * math.sin(a))
                for a in np.linspace(0, 2 * math.pi, CYLINDER_MESH_SEGMENTS, endpoint=False)
            ]
            vis = bullet.createVisualShape(
                pb.GEOM_CYLINDER,
                radius=obs.radius,
                length=obs.height,
                rgbaColor=colour,
                visualFramePosition=(*obs.center, obs.height / 2),
            )
            height = obs.height
        else:
            ring = list(obs.points)
            height = obs.height
            vis = None
        verts, idx = _prism_mesh(ring, height)
        col = bullet.createCollisionShape(
            pb.GEOM_MESH, vertices=verts, indices=idx, flags=pb.GEOM_FORCE_CONCAVE_TRIMESH
        )
        if vis is None:
            vis = bullet.createVisualShape(
                pb.GEOM_MESH, vertices=verts, indices=idx, rgbaColor=colour
            )
        body = bullet.createMultiBody(0, col, vis, (0, 0, 0))
        labels[body] = obs.label
        ids.append(body)

    visual_ids: list[int] = []
    if session.gui:  # pragma: no cover - needs a display
        for zone in spec.light_zones:
            verts, idx = _prism_mesh(zone.polygon, 0.002)
            vis = bullet.createVisualShape(
                pb.GEOM_MESH, vertices=verts, indices=idx, rgbaColor=COLOURS["light_zones"]
            )
            visual_ids.append(bullet.createMultiBody(0, -1, vis, (0, 0, 0.001)))

    return BuiltWorld(
        spec=spec,
        floor_id=floor_id,
        obstacle_ids=tuple(ids),
        labels=MappingProxyType(labels),
        visual_ids=tuple(visual_ids),
    )
