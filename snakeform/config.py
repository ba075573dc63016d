"""Scenario files: YAML -> validated, typed configuration.

Every section is validated against the frozen dataclass that consumes it, through a strict
pydantic model derived from the dataclass's own annotations, so there is one source of truth for
each setting. Unknown keys, wrong types and out-of-range values fail with an
:class:`~snakeform.errors.InputError` naming the file and the dotted field.

Angles are given in YAML in degrees with a ``_deg`` suffix and held in radians inside: a field
listed in the dataclass's ``ANGLE_FIELDS`` (or in :data:`ANGLE_FIELDS` here) is read from
``<name>_deg``. Paths inside a scenario are resolved relative to the scenario file.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ConfigDict, ValidationError, create_model

from snakeform.agents.follower import TRACKING_LAWS, FollowerConfig
from snakeform.agents.leader import LeaderParams
from snakeform.agents.params import FollowerParams, check_design
from snakeform.agents.recovery import policy_names
from snakeform.errors import InputError
from snakeform.formation import from_edges, is_chain
from snakeform.inputs import dotted, read_yaml, require_mapping, validation_error
from snakeform.physics import Timing
from snakeform.robots.pioneer3at import DriveMode, DriveParams
from snakeform.sensors.camera import CameraConfig
from snakeform.sensors.lidar import LidarConfig
from snakeform.sensors.odometry import OdometryConfig
from snakeform.types import Pose2D
from snakeform.world import WorldSpec, load_world, resolve_world

REPO_DIR = Path(__file__).resolve().parent.parent
SCENARIO_DIR = REPO_DIR / "scenarios"

ANGLE_FIELDS: dict[type, frozenset[str]] = {
    FollowerParams: frozenset({"alpha_min", "alpha_max", "alpha_d", "alpha_od", "theta_delta"}),
    LeaderParams: frozenset({"turn_in_place"}),
    FollowerConfig: frozenset(
        {
            n
            for n in ("align_tolerance", "sweep_amplitude")
            if n in {f.name for f in dataclasses.fields(FollowerConfig)}
        }
    ),
}


def angle_fields(cls: type) -> frozenset[str]:
    return ANGLE_FIELDS.get(cls) or getattr(cls, "ANGLE_FIELDS", frozenset())


def _tuples(x: Any) -> Any:
    if isinstance(x, list):
        return tuple(_tuples(i) for i in x)
    if isinstance(x, dict):
        return {k: _tuples(v) for k, v in x.items()}
    return x


@functools.cache
def _model_for(cls: type):
    hints = typing.get_type_hints(cls, include_extras=True)
    spec = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = ...
        spec[f.name] = (hints[f.name], default)
    return create_model(
        f"{cls.__name__}Model",
        __config__=ConfigDict(strict=True, extra="forbid", arbitrary_types_allowed=True),
        **spec,
    )


def build_dataclass(cls: type, data: Any, source: str | Path, prefix: str, base=None):
    """Validate a YAML mapping into the frozen dataclass ``cls``.

    ``base``: an instance whose values are the defaults (a preset); otherwise the dataclass's
    own defaults apply. Angles listed in ANGLE_FIELDS are read from ``<name>_deg`` in degrees.
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise InputError(source, prefix, f"must be a mapping, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    angles = angle_fields(cls)
    values: dict[str, Any] = {}
    if base is not None:
        values.update({n: getattr(base, n) for n in names})
    renamed: dict[str, str] = {}
    for key, value in data.items():
        key = str(key)
        if key.endswith("_deg") and key[:-4] in angles:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(source, dotted((key,), prefix), "must be a number of degrees")
            values[key[:-4]] = math.radians(value)
            renamed[key[:-4]] = key
        elif key in angles:
            raise InputError(
                source, dotted((key,), prefix), f"angles are given in degrees: use {key}_deg"
            )
        elif key in names:
            values[key] = value
        else:
            allowed = sorted([n for n in names if n not in angles] + [f"{n}_deg" for n in angles])
            raise InputError(
                source, dotted((key,), prefix), f"unknown key (allowed: {', '.join(allowed)})"
            )
    model = _model_for(cls)
    try:
        checked = model.model_validate(_tuples(values))
    except ValidationError as e:
        raise validation_error(source, e, model, prefix, renamed) from None
    kwargs = {n: getattr(checked, n) for n in names}
    try:
        obj = cls(**kwargs)
        validate = getattr(obj, "validate", None)
        if callable(validate):
            validate()
    except (ValueError, TypeError) as e:
        raise InputError(source, prefix, str(e)) from None
    return obj


@dataclass(frozen=True, slots=True)
class TimingConfig:
    """control_period_s (s) and the whole number of physics substeps per period; or
    physics_dt_s (s), which must divide the period exactly."""

    control_period_s: float = 0.03
    physics_substeps: int | None = None
    physics_dt_s: float | None = None


@dataclass(frozen=True, slots=True)
class StartPose:
    """A pose in ``world``: x, y in metres, yaw in radians (YAML: yaw_deg)."""

    x: float
    y: float
    yaw: float = 0.0
    ANGLE_FIELDS: typing.ClassVar[frozenset[str]] = frozenset({"yaw"})


@dataclass(frozen=True, slots=True)
class LeaderConfig:
    """The leader's start pose and route (waypoints in ``world``, metres) and its params."""

    start: Pose2D
    route: tuple[tuple[float, float], ...]
    params: LeaderParams


SPAWN_MODES = ("behind", "along_route")


@dataclass(frozen=True, slots=True)
class FormationConfig:
    """A chain of ``followers`` behind robot_0, or an explicit list of (predecessor, follower)
    edges for a tree. sibling_spread (rad; YAML sibling_spread_deg): the bearing between
    neighbouring followers that share one predecessor (see formation.setpoints). spawn: where
    the followers start: ``behind`` (the search around each predecessor, snakeform.spawn) or
    ``along_route`` (a chain on a line, snakeform.spawn_route). spawn_path: along_route's line
    behind the leader's start, waypoints in ``world`` (m); none: the route extended backwards
    from the start."""

    followers: int = 1
    edges: tuple[tuple[int, int], ...] | None = None
    sibling_spread: float = math.radians(25.0)
    spawn: str = "behind"
    spawn_path: tuple[tuple[float, float], ...] | None = None
    ANGLE_FIELDS: typing.ClassVar[frozenset[str]] = frozenset({"sibling_spread"})


@dataclass(frozen=True, slots=True)
class SensorsConfig:
    lidar: LidarConfig
    camera: CameraConfig
    odometry: OdometryConfig


@dataclass(frozen=True, slots=True)
class Scenario:
    """A fully resolved scenario. ``raw`` is the validated YAML mapping with every default
    filled in (written to the log's metadata); ``files`` maps attachment names to file paths."""

    name: str
    path: Path | None
    world_path: Path
    world: WorldSpec
    seed: int
    duration_s: float
    mode: DriveMode
    timing: Timing
    leader: LeaderConfig
    formation: FormationConfig
    controller: FollowerParams
    follower: FollowerConfig
    recovery: str
    sensors: SensorsConfig
    drive: DriveParams
    allow_unsafe_params: bool
    raw: dict


TOP_KEYS = (
    "name",
    "world",
    "seed",
    "duration_s",
    "mode",
    "timing",
    "leader",
    "formation",
    "controller",
    "follower",
    "recovery",
    "sensors",
    "drive",
    "allow_unsafe_params",
)


def set_dotted(data: dict, dotted: str, value: Any, source: str) -> None:
    """Set ``a.b.c`` in a nested mapping (used by CLI overrides and sweeps). The path's parent
    mappings are created when missing; validation then catches unknown keys."""
    parts = dotted.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise InputError(source, ".".join(parts[: i + 1]), "is not a mapping")
        node = nxt
    node[parts[-1]] = value


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file. ``overrides`` maps dotted paths to values and is
    applied before validation (``--followers`` is ``formation.followers``)."""
    path = Path(path)
    return scenario_from_mapping(read_scenario(path), path, overrides)


def read_scenario(path: str | Path) -> dict[str, Any]:
    """A scenario file's YAML mapping, read strictly (:mod:`snakeform.inputs`), not validated."""
    return require_mapping(read_yaml(path), path, "a scenario")


def scenario_from_mapping(
    data: Mapping[str, Any], path: Path | None, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    src = str(path) if path is not None else "<scenario>"
    data = copy.deepcopy(dict(data))
    for field, value in (overrides or {}).items():
        set_dotted(data, field, value, src)
    for key in data:
        if key not in TOP_KEYS:
            raise InputError(src, str(key), f"unknown key (allowed: {', '.join(TOP_KEYS)})")
    base_dir = path.parent if path is not None else Path.cwd()

    def need(key, types, default=dataclasses.MISSING):
        if key not in data:
            if default is dataclasses.MISSING:
                raise InputError(src, key, "is required")
            return default
        v = data[key]
        if isinstance(v, bool) and bool not in types or not isinstance(v, types):
            names = "/".join(t.__name__ for t in types)
            raise InputError(src, key, f"must be {names}, got {type(v).__name__}")
        return v

    name = need("name", (str,), path.stem if path is not None else "scenario")
    world_ref = need("world", (str,))
    world_path = resolve_world(world_ref, base_dir).resolve()
    world = load_world(world_path)
    seed = need("seed", (int,), 0)
    if seed < 0:
        raise InputError(src, "seed", f"must be >= 0, got {seed}")
    duration = float(need("duration_s", (int, float)))
    if not duration > 0:
        raise InputError(src, "duration_s", f"must be > 0, got {duration}")
    mode_s = need("mode", (str,), "dynamic")
    try:
        mode = DriveMode(mode_s)
    except ValueError:
        raise InputError(src, "mode", f"must be dynamic or kinematic, got {mode_s!r}") from None
    tc = build_dataclass(TimingConfig, data.get("timing"), src, "timing")
    if tc.physics_substeps is not None and tc.physics_dt_s is not None:
        raise InputError(src, "timing", "give physics_substeps or physics_dt_s, not both")
    if tc.physics_dt_s is not None:
        timing = Timing.from_rates(tc.control_period_s, tc.physics_dt_s, src)
    else:
        n = tc.physics_substeps if tc.physics_substeps is not None else 8
        if n < 1:
            raise InputError(src, "timing.physics_substeps", f"must be >= 1, got {n}")
        timing = Timing.from_rates(tc.control_period_s, tc.control_period_s / n, src)

    leader_raw = data.get("leader")
    if not isinstance(leader_raw, Mapping):
        raise InputError(src, "leader", "is required: a mapping with start and route")
    leader_raw = dict(leader_raw)
    start = build_dataclass(StartPose, leader_raw.pop("start", None), src, "leader.start")
    route_raw = leader_raw.pop("route", None)
    route = _route(route_raw, src)
    lparams = build_dataclass(LeaderParams, leader_raw, src, "leader")
    start_pose = Pose2D(start.x, start.y, start.yaw)
    leader = LeaderConfig(start_pose, ((start.x, start.y),) + route, lparams)

    formation = build_dataclass(FormationConfig, data.get("formation"), src, "formation")
    if formation.followers < 0:
        raise InputError(src, "formation.followers", f"must be >= 0, got {formation.followers}")
    if formation.edges is not None:
        from_edges(formation.edges, src)
    _check_spawn(formation, world, src)

    ctrl_raw = dict(data.get("controller") or {})
    preset = ctrl_raw.pop("preset", None)
    if preset not in (None, "paper"):
        raise InputError(src, "controller.preset", f"unknown preset {preset!r} (known: paper)")
    base = FollowerParams.paper() if preset == "paper" else None
    tracking = ctrl_raw.pop("tracking", "paper")
    if tracking not in TRACKING_LAWS:
        known = " | ".join(TRACKING_LAWS)
        raise InputError(src, "controller.tracking", f"must be {known}, got {tracking!r}")
    controller = build_dataclass(FollowerParams, ctrl_raw, src, "controller", base=base)
    follower_raw = data.get("follower")
    if isinstance(follower_raw, Mapping) and "tracking" in follower_raw:
        raise InputError(src, "follower.tracking", "is set as controller.tracking")
    follower = build_dataclass(FollowerConfig, follower_raw, src, "follower")
    follower = dataclasses.replace(follower, tracking=tracking)
    recovery = need("recovery", (str,), follower.recovery)
    if recovery not in policy_names():
        raise InputError(
            src, "recovery", f"unknown policy {recovery!r} (known: {', '.join(policy_names())})"
        )
    follower = dataclasses.replace(follower, recovery=recovery)
    sens_raw = data.get("sensors") or {}
    if not isinstance(sens_raw, Mapping):
        raise InputError(src, "sensors", "must be a mapping")
    for key in sens_raw:
        if key not in ("lidar", "camera", "odometry"):
            raise InputError(
                src, f"sensors.{key}", "unknown key (allowed: camera, lidar, odometry)"
            )
    sensors = SensorsConfig(
        build_dataclass(LidarConfig, sens_raw.get("lidar"), src, "sensors.lidar"),
        build_dataclass(CameraConfig, sens_raw.get("camera"), src, "sensors.camera"),
        build_dataclass(OdometryConfig, sens_raw.get("odometry"), src, "sensors.odometry"),
    )
    drive = build_dataclass(DriveParams, data.get("drive"), src, "drive")
    allow_unsafe = need("allow_unsafe_params", (bool,), False)
    scenario = Scenario(
        name=name,
        path=path,
        world_path=world_path,
        world=world,
        seed=seed,
        duration_s=duration,
        mode=mode,
        timing=timing,
        leader=leader,
        formation=formation,
        controller=controller,
        follower=follower,
        recovery=recovery,
        sensors=sensors,
        drive=drive,
        allow_unsafe_params=allow_unsafe,
        raw={},
    )
    check_scenario(scenario, src)
    return dataclasses.replace(scenario, raw=resolved_mapping(scenario))


def _check_spawn(f: FormationConfig, world: WorldSpec, src: str) -> None:
    if f.spawn not in SPAWN_MODES:
        known = " | ".join(SPAWN_MODES)
        raise InputError(src, "formation.spawn", f"must be {known}, got {f.spawn!r}")
    if f.spawn_path is not None and f.spawn != "along_route":
        raise InputError(src, "formation.spawn_path", "goes with spawn: along_route")
    if f.spawn == "along_route" and f.edges is not None and not is_chain(from_edges(f.edges, src)):
        raise InputError(src, "formation.spawn", "along_route places a chain, not a tree")
    for i, (x, y) in enumerate(f.spawn_path or ()):
        if not world.geometry.inside_floor(x, y):
            raise InputError(src, f"formation.spawn_path[{i}]", f"({x}, {y}) is off the floor")


def _route(route_raw: Any, src: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(route_raw, list) or not route_raw:
        raise InputError(src, "leader.route", "is required: a non-empty list of [x, y] waypoints")
    out = []
    for i, wp in enumerate(route_raw):
        ok = (
            isinstance(wp, list)
            and len(wp) == 2
            and all(isinstance(c, int | float) and not isinstance(c, bool) for c in wp)
        )
        if not ok:
            raise InputError(src, f"leader.route[{i}]", f"must be [x, y] in metres, got {wp!r}")
        out.append((float(wp[0]), float(wp[1])))
    return tuple(out)


def check_scenario(s: Scenario, src: str) -> None:
    """Cross-checks: the start and waypoints are free, and the design conditions hold."""
    geo = s.world.geometry
    radius = 0.5 * math.hypot(0.508, 0.497)
    if not geo.inside_floor(s.leader.start.x, s.leader.start.y):
        raise InputError(src, "leader.start", "is outside the floor")
    if not geo.is_free(s.leader.start.x, s.leader.start.y, radius):
        raise InputError(
            src,
            "leader.start",
            f"({s.leader.start.x}, {s.leader.start.y}) is inside or touching "
            f"an obstacle (robot radius {radius:.2f} m)",
        )
    for i, (x, y) in enumerate(s.leader.route[1:]):
        if not geo.inside_floor(x, y):
            raise InputError(src, f"leader.route[{i}]", f"({x}, {y}) is outside the floor")
        if not geo.is_free(x, y, 0.3):
            raise InputError(src, f"leader.route[{i}]", f"({x}, {y}) is inside an obstacle")
    if not s.allow_unsafe_params:
        bad = check_design(s.controller)
        if bad:
            listed = "; ".join(v.message for v in bad)
            raise InputError(
                src,
                "controller",
                f"parameters violate the design conditions: {listed} "
                "(pass --allow-unsafe-params to run anyway)",
            )


def _plain(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, tuple | list):
        return [_plain(i) for i in x]
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if hasattr(x, "value") and isinstance(x.value, str):
        return x.value
    return x


def resolved_mapping(s: Scenario) -> dict:
    """The scenario with every default filled in, in SI units (radians), JSON-ready."""
    return {
        "name": s.name,
        "world": str(s.world_path),
        "seed": s.seed,
        "duration_s": s.duration_s,
        "mode": s.mode.value,
        "timing": {
            "control_period_s": s.timing.control_period_s,
            "physics_substeps": s.timing.substeps,
        },
        "leader": _plain(s.leader),
        "formation": _plain(s.formation),
        "controller": {**_plain(s.controller), "tracking": s.follower.tracking},
        "follower": {k: v for k, v in _plain(s.follower).items() if k != "tracking"},
        "recovery": s.recovery,
        "sensors": _plain(s.sensors),
        "drive": _plain(s.drive),
        "allow_unsafe_params": s.allow_unsafe_params,
    }
