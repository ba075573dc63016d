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
import math
import os
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import annotated_types as at

from snakeform.agents.follower_config import ELSEWHERE, TRACKING_LAWS, FollowerConfig
from snakeform.agents.leader import LeaderParams
from snakeform.agents.params import FollowerParams, check_design, listed, sanity_violations
from snakeform.agents.recovery import policy_names
from snakeform.agents.safety import SafetyParams
from snakeform.errors import InputError, cut
from snakeform.formation import from_edges
from snakeform.inputs import check_kind, named_path, read_yaml, require_mapping
from snakeform.physics import Timing
from snakeform.presets import apply_preset
from snakeform.ranges import (
    MAX_EXTENT,
    MAX_RAYS_PER_TICK,
    MAX_ROBOTS,
    Angle,
    Followers,
    HalfTurn,
    Metres,
    Seconds,
    Seed,
    span,
)
from snakeform.robots.pioneer3at import DriveMode, DriveParams
from snakeform.scenario_checks import (
    check_bearing,
    check_edges,
    check_fan,
    check_spawn,
    check_ticks,
)
from snakeform.sections import build_dataclass
from snakeform.sensors.camera import CameraConfig
from snakeform.sensors.lidar import LidarConfig
from snakeform.sensors.odometry import OdometryConfig
from snakeform.sensors.sonar import SonarConfig
from snakeform.types import Pose2D
from snakeform.world import WorldSpec, load_world, resolve_world

REPO_DIR = Path(__file__).resolve().parent.parent
SCENARIO_DIR = REPO_DIR / "scenarios"

MAX_WAYPOINTS = 10_000
RobotId = Annotated[int, at.Interval(ge=0, le=MAX_ROBOTS - 1)]


@dataclass(frozen=True, slots=True)
class TimingConfig:
    """control_period_s (s) and the whole number of physics substeps per period; or
    physics_dt_s (s), which must divide the period exactly."""

    control_period_s: Annotated[float, at.Interval(ge=1e-4, le=10.0)] = 0.03
    physics_substeps: Annotated[int, at.Interval(ge=1, le=1000)] | None = None
    physics_dt_s: Annotated[float, at.Interval(ge=1e-5, le=10.0)] | None = None


@dataclass(frozen=True, slots=True)
class RunLength:
    """The scenario's top-level numbers: seed (of every random draw of the run; a world's
    random clutter has its own ``random_obstacles.seed``, so a world is one map whatever the
    scenario's seed) and duration_s (s)."""

    duration_s: Seconds
    seed: Seed = 0


@dataclass(frozen=True, slots=True)
class StartPose:
    """A pose in ``world``: x, y in metres, yaw in radians (YAML: yaw_deg)."""

    x: Metres
    y: Metres
    yaw: Angle = 0.0
    ANGLE_FIELDS: typing.ClassVar[frozenset[str]] = frozenset({"yaw"})


@dataclass(frozen=True, slots=True)
class LeaderConfig:
    """The leader's start pose and route (waypoints in ``world``, metres) and its params."""

    start: Pose2D
    route: tuple[tuple[float, float], ...]
    params: LeaderParams


@dataclass(frozen=True, slots=True)
class FormationConfig:
    """A chain of ``followers`` behind robot_0, or an explicit list of (predecessor, follower)
    edges for a tree. sibling_spread (rad; YAML sibling_spread_deg): the bearing between
    neighbouring followers that share one predecessor (see formation.setpoints). spawn: where
    the followers start: ``behind`` (the search around each predecessor, snakeform.spawn) or
    ``along_route`` (the chain 0 -> 1 -> ... -> N on a line, snakeform.spawn_route).
    spawn_path: along_route's line behind the leader's start, waypoints in ``world`` (m);
    none: the route extended backwards from the start."""

    followers: Followers = 1
    edges: tuple[tuple[RobotId, RobotId], ...] | None = None
    # Two siblings 45 degrees apart stand clear of each other's rho_o_sen at the paper's rho_d;
    # at 25 they avoided each other nearly all the time, and stopped (docs/scenarios.md).
    sibling_spread: HalfTurn = math.radians(45.0)
    spawn: str = "behind"
    spawn_path: tuple[tuple[Metres, Metres], ...] | None = None
    ANGLE_FIELDS: typing.ClassVar[frozenset[str]] = frozenset({"sibling_spread"})


@dataclass(frozen=True, slots=True)
class SensorsConfig:
    lidar: LidarConfig
    camera: CameraConfig
    odometry: OdometryConfig
    sonar: SonarConfig = SonarConfig()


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
    safety: SafetyParams = SafetyParams()


SECTIONS: tuple[tuple[str, type], ...] = (
    ("timing", TimingConfig),
    ("leader.start", StartPose),
    ("leader", LeaderParams),
    ("formation", FormationConfig),
    ("controller", FollowerParams),
    ("follower", FollowerConfig),
    ("sensors.lidar", LidarConfig),
    ("sensors.camera", CameraConfig),
    ("sensors.odometry", OdometryConfig),
    ("sensors.sonar", SonarConfig),
    ("drive", DriveParams),
    ("safety", SafetyParams),
)
"""Each scenario section's dotted prefix and the dataclass it builds (docs, fuzzing)."""

TOP_KEYS = (
    "preset",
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
    "safety",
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
    apply_preset(data, src)
    check_kind(data, src, "scenario")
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
    if not name.strip():  # as a world's; it named the log 'scenario-0.mcap' and began ': 2 robots'
        raise InputError(src, "name", "is empty: give the scenario a name, or leave it out")
    world_ref = need("world", (str,))
    if not world_ref.strip():
        raise InputError(src, "world", "is empty: give a world file or a shipped world's name")
    world_path = named_path(world_ref, src, "world", lambda t: resolve_world(t, base_dir, src))
    if not os.path.lexists(world_path):  # the scenario's field, not the world's file, is wrong
        raise InputError(src, "world", f"{world_ref}: world file not found ({world_path})")
    world = load_world(world_path)
    length = build_dataclass(
        RunLength, {k: data[k] for k in ("seed", "duration_s") if k in data}, src, ""
    )
    seed, duration = length.seed, float(length.duration_s)
    mode_s = need("mode", (str,), "dynamic")
    try:
        mode = DriveMode(mode_s)
    except ValueError:
        raise InputError(src, "mode", f"must be dynamic or kinematic, got {cut(mode_s)}") from None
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
    check_ticks(duration, timing.control_period_s, src)

    leader_raw = data.get("leader")
    if not isinstance(leader_raw, Mapping):
        raise InputError(src, "leader", "is required: a mapping with start and route")
    leader_raw = dict(leader_raw)
    start = build_dataclass(StartPose, leader_raw.pop("start", None), src, "leader.start")
    route_raw = leader_raw.pop("route", None)
    route = _route(route_raw, src)
    lparams = build_dataclass(LeaderParams, leader_raw, src, "leader", also=("start", "route"))
    start_pose = Pose2D(start.x, start.y, start.yaw)
    route = ((start.x, start.y),) + route
    if lparams.loop and route[-1] != route[0]:  # a loop drives back to its start, then again
        route += (route[0],)
    leader = LeaderConfig(start_pose, route, lparams)

    formation = build_dataclass(FormationConfig, data.get("formation"), src, "formation")
    if formation.followers < 0:
        raise InputError(src, "formation.followers", f"must be >= 0, got {formation.followers}")
    if formation.edges is not None:
        check_edges(formation, data.get("formation") or {}, src)
        tree = from_edges(formation.edges, src)
    check_spawn(formation, world, src)

    ctrl_raw = data.get("controller")
    if ctrl_raw is not None and not isinstance(ctrl_raw, Mapping):
        what = type(ctrl_raw).__name__
        raise InputError(src, "controller", f"must be a mapping of keys, got a {what}")
    ctrl_raw = dict(ctrl_raw or {})
    preset = ctrl_raw.pop("preset", "paper")
    if preset != "paper":
        raise InputError(src, "controller.preset", f"unknown preset {cut(preset)} (known: paper)")
    base = FollowerParams.paper()
    tracking = ctrl_raw.pop("tracking", "paper")
    if tracking not in TRACKING_LAWS:
        known = " | ".join(TRACKING_LAWS)
        raise InputError(src, "controller.tracking", f"must be {known}, got {cut(tracking)}")
    also = ("preset", "tracking")
    controller = build_dataclass(FollowerParams, ctrl_raw, src, "controller", base=base, also=also)
    check_bearing(controller, src)
    if formation.edges is not None:
        check_fan(tree, formation.sibling_spread, controller, src)
    follower_raw = data.get("follower")
    if isinstance(follower_raw, Mapping):  # one place for each, or a file's key hid the other
        for key, where in ELSEWHERE.items():
            if key in follower_raw:
                raise InputError(src, f"follower.{key}", f"is set as {where}")
    follower = build_dataclass(FollowerConfig, follower_raw, src, "follower", elsewhere=ELSEWHERE)
    follower = dataclasses.replace(follower, tracking=tracking)
    recovery = need("recovery", (str,), follower.recovery)
    if recovery not in policy_names():
        known = ", ".join(policy_names())
        raise InputError(src, "recovery", f"unknown policy {cut(recovery)} (known: {known})")
    follower = dataclasses.replace(follower, recovery=recovery)
    sens_raw = data.get("sensors")
    sens_raw = {} if sens_raw is None else sens_raw  # [], 0 or "" is no mapping either
    if not isinstance(sens_raw, Mapping):
        raise InputError(src, "sensors", f"must be a mapping, got {type(sens_raw).__name__}")
    for key in [k for k in sens_raw if k not in ("lidar", "camera", "odometry", "sonar")]:
        why = "unknown key (allowed: camera, lidar, odometry, sonar)"
        raise InputError(src, f"sensors.{key}", why)
    sensors = SensorsConfig(
        build_dataclass(LidarConfig, sens_raw.get("lidar"), src, "sensors.lidar"),
        build_dataclass(CameraConfig, sens_raw.get("camera"), src, "sensors.camera"),
        build_dataclass(OdometryConfig, sens_raw.get("odometry"), src, "sensors.odometry"),
        build_dataclass(SonarConfig, sens_raw.get("sonar"), src, "sensors.sonar"),
    )
    drive = build_dataclass(DriveParams, data.get("drive"), src, "drive")
    robots = 1 + (len(formation.edges) if formation.edges is not None else formation.followers)
    rays = robots * sensors.lidar.beams
    if rays > MAX_RAYS_PER_TICK:
        why = f"{sensors.lidar.beams} beams x {robots} robots = {rays} rays per tick, more than "
        raise InputError(src, "sensors.lidar.beams", f"{why}the limit of {MAX_RAYS_PER_TICK}")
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
        safety=safety_params(data.get("safety"), src),
    )
    check_scenario(scenario, src)
    return dataclasses.replace(scenario, raw=resolved_mapping(scenario))


SAFETY_SWITCHES = {False: False, "off": False, True: True, "on": True}


def safety_params(value: Any, src: str) -> SafetyParams:
    """The ``safety`` key: a mapping of :class:`SafetyParams`, or a switch (``off``/``on``,
    false/true: YAML 1.1 reads a bare ``off`` as false, YAML 1.2 as the string)."""
    if value is None or isinstance(value, Mapping):
        return build_dataclass(SafetyParams, value, src, "safety")
    if isinstance(value, bool | str) and value in SAFETY_SWITCHES:
        return SafetyParams(enabled=SAFETY_SWITCHES[value])
    raise InputError(src, "safety", f"must be on, off or a mapping, got {cut(value)}")


def _route(route_raw: Any, src: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(route_raw, list) or not route_raw:
        raise InputError(src, "leader.route", "is required: a non-empty list of [x, y] waypoints")
    if len(route_raw) > MAX_WAYPOINTS:
        raise InputError(
            src, "leader.route", f"has {len(route_raw)} waypoints, more than {MAX_WAYPOINTS}"
        )
    out = []
    for i, wp in enumerate(route_raw):
        ok = (
            isinstance(wp, list)
            and len(wp) == 2
            and all(isinstance(c, int | float) and not isinstance(c, bool) for c in wp)
        )
        if not ok:
            raise InputError(src, f"leader.route[{i}]", f"must be [x, y] in metres, got {cut(wp)}")
        if not all(math.isfinite(c) and abs(c) <= MAX_EXTENT for c in wp):
            raise InputError(
                src,
                f"leader.route[{i}]",
                f"each coordinate must be a number {span(-MAX_EXTENT, MAX_EXTENT)} m, "
                f"got {cut(wp)}",
            )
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
            f"({s.leader.start.x}, {s.leader.start.y}) is closer to an obstacle than the "
            f"robot's radius, {radius:.2f} m (half its footprint's diagonal)",
        )
    for i, (x, y) in enumerate(s.leader.route[1:]):
        if not geo.inside_floor(x, y):
            raise InputError(src, f"leader.route[{i}]", f"({x}, {y}) is outside the floor")
        if not geo.is_free(x, y, 0.3):
            raise InputError(src, f"leader.route[{i}]", f"({x}, {y}) is inside an obstacle")
    # --allow-unsafe-params waives the design conditions, never the sanity ones: without those
    # the laws are undefined (a barrier divides by rho_d - rho_min).
    insane = sanity_violations(s.controller)
    if insane:
        why = f"parameters the laws are undefined for: {listed(insane)}"
        raise InputError(src, "controller", why)
    if not s.allow_unsafe_params:
        bad = check_design(s.controller)
        if bad:
            raise InputError(
                src,
                "controller",
                f"parameters violate the design conditions: {listed(bad)} "
                "(pass --allow-unsafe-params to run anyway)",
            )
        v_lead, v_known = s.leader.params.v_max, s.controller.v_leader_max
        # Theorem 1 assumes |v_L| <= v_L_bar (paper note 29); a leader alone is followed by none
        if v_lead > v_known and s.formation.followers:
            raise InputError(
                src,
                "leader.v_max",
                f"{v_lead:g} m/s is faster than controller.v_leader_max ({v_known:g} m/s), the "
                "leader's speed the followers are designed for (pass --allow-unsafe-params "
                "to run anyway)",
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
        "safety": _plain(s.safety),
    }
