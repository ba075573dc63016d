"""The world file's schema: strict pydantic models of its YAML, defaults included.

Only the loader sees these; callers get the frozen dataclasses of :mod:`snakeform.world.spec`.
Key by key, the format is documented in docs/worlds.md.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AllowInfNan, BaseModel, BeforeValidator, ConfigDict, Field, Strict
from pydantic_core import PydanticCustomError

from snakeform.ranges import INT_MAX, MAX_EXTENT

FLOOR_FRICTION = 0.8
"""Default lateral friction coefficient of the floor (PyBullet multiplies it with the tyres')."""
DEFAULT_WALL_THICKNESS = 0.1  # m
DEFAULT_WALL_HEIGHT = 1.0  # m
DEFAULT_RANDOM_HEIGHT = 0.8  # m
MAX_DENSITY = 10.0  # random obstacles per square metre
DEFAULT_MIN_GAP = 1.2  # m: > 2 x rho_o_safe (0.5 m), so a follower fits between any two

Number = Annotated[float, Strict(), AllowInfNan(False), Field(ge=-MAX_EXTENT, le=MAX_EXTENT)]
"""A finite number of at most MAX_EXTENT (m, or degrees for yaw_deg) in magnitude."""
MIN_LENGTH = 1e-3  # m: the least size, thickness, radius or height (thinner outlines degenerate)
PositiveNumber = Annotated[Number, Field(ge=MIN_LENGTH)]
"""A length of at least MIN_LENGTH (m): sizes, thicknesses, radii, heights."""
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


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FloorModel(StrictModel):
    """The floor: size (x, y) in m, centred on the ``world`` origin; Coulomb friction."""

    size: Size2
    friction: NonNegativeNumber = FLOOR_FRICTION


class WallModel(StrictModel):
    """A wall from one (x, y) point to another (m, ``world``), thickness and height in m."""

    from_: Point = Field(alias="from")
    to: Point
    thickness: PositiveNumber = DEFAULT_WALL_THICKNESS
    height: PositiveNumber = DEFAULT_WALL_HEIGHT


class BoxModel(StrictModel):
    """A box: centre (x, y) m in ``world``, size (x, y, z) m, yaw in degrees about z."""

    center: Point
    size: Size3
    yaw_deg: Number = 0.0


class CylinderModel(StrictModel):
    """An upright cylinder: centre (x, y) m in ``world``, radius and height in m."""

    center: Point
    radius: PositiveNumber
    height: PositiveNumber


class PolygonModel(StrictModel):
    """An upright prism over a simple polygon of (x, y) points (m, ``world``), height in m."""

    points: list[Point]
    height: PositiveNumber


class LightZoneModel(StrictModel):
    """A polygon of (x, y) points (m, ``world``) where the camera's detection probability is
    scaled by detection_factor (0, 1]."""

    polygon: list[Point]
    detection_factor: Annotated[Number, Field(gt=0, le=1)]


class KeepClearModel(StrictModel):
    """A disc (centre (x, y) m in ``world``, radius m) that random obstacles keep out of."""

    center: Point
    radius: PositiveNumber


class RandomModel(StrictModel):
    """Random clutter (docs/worlds.md): its own seed, density per m^2 of region (m, ``world``),
    kinds, size_range (box sides and cylinder diameters, m), height (m), keep_clear discs and
    the least gap (m) to everything else."""

    seed: Annotated[int, Strict(), Field(ge=0, le=INT_MAX)]
    density: Annotated[Number, Field(ge=0, le=MAX_DENSITY)]
    region: Region
    kinds: Annotated[list[Literal["box", "cylinder"]], Field(min_length=1)] = Field(
        default_factory=lambda: ["box", "cylinder"]
    )
    size_range: Range2
    height: PositiveNumber = DEFAULT_RANDOM_HEIGHT
    keep_clear: list[KeepClearModel] = Field(default_factory=list)
    min_gap: NonNegativeNumber = DEFAULT_MIN_GAP


class WorldModel(StrictModel):
    name: Annotated[str, Strict(), Field(min_length=1)] | None = None
    floor: FloorModel
    walls: list[WallModel] = Field(default_factory=list)
    boxes: list[BoxModel] = Field(default_factory=list)
    cylinders: list[CylinderModel] = Field(default_factory=list)
    polygons: list[PolygonModel] = Field(default_factory=list)
    light_zones: list[LightZoneModel] = Field(default_factory=list)
    random_obstacles: RandomModel | None = None
