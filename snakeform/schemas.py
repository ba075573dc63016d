"""JSON schemas of the messages snakeform records, and builders of payloads that match them.

Two families:

- ``foxglove.*``: written from Foxglove's own JSON schemas (github.com/foxglove/schemas,
  ``schemas/jsonschema``) with the same titles, field names, types and enum values, so that
  Foxglove Studio recognises and renders the topics. They are inlined (no ``$ref``), as
  Foxglove's are. Ours are stricter in two harmless ways: sub-objects list their fields as
  ``required`` and refuse unknown keys (``additionalProperties: false``), which turns a misspelt
  field into a validation failure in the tests instead of a silently empty panel.
- ``snakeform.*``: what Foxglove has no schema for (ground truth, camera detections, controller
  internals, commands, state-machine events).

Every message schema with a top-level ``timestamp`` uses Foxglove's time shape ``{sec, nsec}``
(non-negative integers, nsec < 1e9). ``foxglove.FrameTransforms`` and ``foxglove.SceneUpdate``
carry their timestamps per transform and per entity, as in Foxglove.

Strict JSON: numbers are finite. orjson writes NaN and +-Infinity as ``null``; a field that may
be null says so (``["number", "null"]``) and means "absent" (no obstacle, predecessor not
visible, ...). Callers must encode "absent" as ``None`` themselves (see :func:`finite_or_none`):
``math.inf`` in a numeric-only field becomes ``null`` and fails validation.

Schemas are built on demand by pure functions (cached); nothing is computed at import.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Any

import numpy as np
import orjson

from snakeform.types import Detection, DetectionReason, LidarScan, RobotState, Twist

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

JsonDict = dict[str, Any]

_NUMBER: JsonDict = {"type": "number"}
_NULLABLE_NUMBER: JsonDict = {"type": ["number", "null"]}
_STRING: JsonDict = {"type": "string"}
_BOOL: JsonDict = {"type": "boolean"}


# --- building blocks, shaped as Foxglove's --------------------------------------------------


def _obj(
    properties: Mapping[str, JsonDict],
    *,
    required: Sequence[str] | None = None,
    title: str | None = None,
    description: str | None = None,
) -> JsonDict:
    """An object schema; ``required`` defaults to every property."""
    out: JsonDict = {}
    if title is not None:
        out["title"] = title
    if description is not None:
        out["description"] = description
    out["type"] = "object"
    out["properties"] = dict(properties)
    out["required"] = list(properties) if required is None else list(required)
    out["additionalProperties"] = False
    return out


def _with_description(schema: JsonDict, description: str) -> JsonDict:
    return {**schema, "description": description}


def _time(description: str) -> JsonDict:
    return _obj(
        {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        title="time",
        description=description,
    )


def _duration(description: str) -> JsonDict:
    return _obj(
        {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        title="duration",
        description=description,
    )


def _vector3(description: str = "Vector in 3D space") -> JsonDict:
    return _obj(
        {"x": _NUMBER, "y": _NUMBER, "z": _NUMBER},
        title="foxglove.Vector3",
        description=description,
    )


def _point3() -> JsonDict:
    return _obj(
        {"x": _NUMBER, "y": _NUMBER, "z": _NUMBER},
        title="foxglove.Point3",
        description="A point representing a position in 3D space",
    )


def _quaternion(description: str = "Quaternion denoting orientation in 3D space") -> JsonDict:
    return _obj(
        {"x": _NUMBER, "y": _NUMBER, "z": _NUMBER, "w": _NUMBER},
        title="foxglove.Quaternion",
        description=description,
    )


def _pose(description: str = "A position and orientation in 3D space") -> JsonDict:
    return _obj(
        {"position": _vector3("Point denoting position in 3D space"), "orientation": _quaternion()},
        title="foxglove.Pose",
        description=description,
    )


def _color(description: str = "A color in RGBA format") -> JsonDict:
    c = {"type": "number", "minimum": 0, "maximum": 1}
    return _obj({"r": c, "g": c, "b": c, "a": c}, title="foxglove.Color", description=description)


def _enum(title: str, description: str, values: Sequence[tuple[str, int]]) -> JsonDict:
    return {
        "title": title,
        "description": description,
        "oneOf": [{"title": name, "const": value} for name, value in values],
    }


def _array(items: JsonDict, description: str) -> JsonDict:
    return {"type": "array", "items": items, "description": description}


def _indices() -> JsonDict:
    return _array({"type": "integer", "minimum": 0}, "Indices into `points` and `colors`")


# --- foxglove.* -------------------------------------------------------------------------------


def _laser_scan() -> JsonDict:
    return _obj(
        {
            "timestamp": _time("Timestamp of scan"),
            "frame_id": _with_description(_STRING, "Frame of reference"),
            "pose": _pose("Origin of scan relative to frame of reference"),
            "start_angle": _with_description(_NUMBER, "Bearing of first point, in radians"),
            "end_angle": _with_description(_NUMBER, "Bearing of last point, in radians"),
            "ranges": _array(_NUMBER, "Distance of detections from origin"),
            "intensities": _array(_NUMBER, "Intensity of detections"),
        },
        title="foxglove.LaserScan",
        description="A single scan from a planar laser range-finder",
    )


def _frame_transform() -> JsonDict:
    return _obj(
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": _with_description(_STRING, "Name of the parent frame"),
            "child_frame_id": _with_description(_STRING, "Name of the child frame"),
            "translation": _vector3("Translation component of the transform"),
            "rotation": _quaternion("Rotation component of the transform"),
        },
        title="foxglove.FrameTransform",
        description="A transform between two reference frames in 3D space",
    )


def _frame_transforms() -> JsonDict:
    return _obj(
        {"transforms": _array(_frame_transform(), "Array of transforms")},
        title="foxglove.FrameTransforms",
        description="An array of FrameTransform messages",
    )


def _pose_in_frame() -> JsonDict:
    return _obj(
        {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": _with_description(_STRING, "Frame of reference for pose"),
            "pose": _pose("Pose in 3D space"),
        },
        title="foxglove.PoseInFrame",
        description="A timestamped pose for an object or reference frame in 3D space",
    )


def _poses_in_frame() -> JsonDict:
    return _obj(
        {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": _with_description(_STRING, "Frame of reference for pose"),
            "poses": _array(_pose(), "Poses in 3D space"),
        },
        title="foxglove.PosesInFrame",
        description="An array of timestamped poses for an object or reference frame in 3D space",
    )


def _log() -> JsonDict:
    levels = [("UNKNOWN", 0), ("DEBUG", 1), ("INFO", 2), ("WARNING", 3), ("ERROR", 4), ("FATAL", 5)]
    return _obj(
        {
            "timestamp": _time("Timestamp of log message"),
            "level": _enum("foxglove.LogLevel", "Log level", levels),
            "message": _with_description(_STRING, "Log message"),
            "name": _with_description(_STRING, "Process or node name"),
            "file": _with_description(_STRING, "Filename"),
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        },
        title="foxglove.Log",
        description="A log message",
    )


def _scene_update() -> JsonDict:
    line_types = [("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)]
    primitives: dict[str, JsonDict] = {
        "arrows": _obj(
            {
                "pose": _pose(),
                "shaft_length": _NUMBER,
                "shaft_diameter": _NUMBER,
                "head_length": _NUMBER,
                "head_diameter": _NUMBER,
                "color": _color(),
            },
            title="foxglove.ArrowPrimitive",
        ),
        "cubes": _obj(
            {
                "pose": _pose(),
                "size": _vector3("Size of the cube along each axis"),
                "color": _color(),
            },
            title="foxglove.CubePrimitive",
        ),
        "spheres": _obj(
            {
                "pose": _pose(),
                "size": _vector3("Size (diameter) along each axis"),
                "color": _color(),
            },
            title="foxglove.SpherePrimitive",
        ),
        "cylinders": _obj(
            {
                "pose": _pose(),
                "size": _vector3("Size of the cylinder's bounding box"),
                "bottom_scale": _NUMBER,
                "top_scale": _NUMBER,
                "color": _color(),
            },
            title="foxglove.CylinderPrimitive",
        ),
        "lines": _obj(
            {
                "type": _enum(
                    "foxglove.LineType", "Drawing primitive to use for lines", line_types
                ),
                "pose": _pose(),
                "thickness": _NUMBER,
                "scale_invariant": _BOOL,
                "points": _array(_point3(), "Points along the line"),
                "color": _color(),
                "colors": _array(_color(), "Per-point colors"),
                "indices": _indices(),
            },
            required=["type", "pose", "thickness", "scale_invariant", "points", "color"],
            title="foxglove.LinePrimitive",
        ),
        "triangles": _obj(
            {
                "pose": _pose(),
                "points": _array(_point3(), "Vertices, as a list of triples"),
                "color": _color(),
                "colors": _array(_color(), "Per-vertex colors"),
                "indices": _indices(),
            },
            required=["pose", "points", "color"],
            title="foxglove.TriangleListPrimitive",
        ),
        "texts": _obj(
            {
                "pose": _pose(),
                "billboard": _BOOL,
                "font_size": _NUMBER,
                "scale_invariant": _BOOL,
                "color": _color(),
                "text": _STRING,
            },
            title="foxglove.TextPrimitive",
        ),
        "models": _obj(
            {
                "pose": _pose(),
                "scale": _vector3("Scale factor along each axis"),
                "color": _color(),
                "override_color": _BOOL,
                "url": _STRING,
                "media_type": _STRING,
                "data": {"type": "string", "contentEncoding": "base64"},
            },
            required=["pose", "scale", "color", "override_color"],
            title="foxglove.ModelPrimitive",
        ),
    }
    entity = _obj(
        {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": _STRING,
            "id": _STRING,
            "lifetime": _duration("Zero means until replaced or deleted"),
            "frame_locked": _BOOL,
            "metadata": _array(
                _obj({"key": _STRING, "value": _STRING}, title="foxglove.KeyValuePair"),
                "Key-value pairs",
            ),
            **{k: _array(v, f"{k} primitives") for k, v in primitives.items()},
        },
        required=["timestamp", "frame_id", "id", "lifetime", "frame_locked"],
        title="foxglove.SceneEntity",
    )
    deletion = _obj(
        {
            "timestamp": _time("Only matching entities earlier than this are deleted"),
            "type": _enum(
                "foxglove.SceneEntityDeletionType",
                "Type of deletion action",
                [("MATCHING_ID", 0), ("ALL", 1)],
            ),
            "id": _STRING,
        },
        title="foxglove.SceneEntityDeletion",
    )
    return _obj(
        {
            "deletions": _array(deletion, "Scene entities to delete"),
            "entities": _array(entity, "Scene entities to add or replace"),
        },
        title="foxglove.SceneUpdate",
        description="An update to the entities displayed in a 3D scene",
    )


# --- snakeform.* ------------------------------------------------------------------------------


def _twist(description: str) -> JsonDict:
    return _obj(
        {
            "v": _with_description(_NUMBER, "forward speed, m/s"),
            "omega": _with_description(_NUMBER, "yaw rate, rad/s, counter-clockwise"),
        },
        title="snakeform.Twist",
        description=description,
    )


def _robot_truth() -> JsonDict:
    return _obj(
        {
            "timestamp": _time("Simulated time of the state"),
            "robot": _with_description(_STRING, "Robot name, e.g. robot_1"),
            "frame_id": {"const": "world", "description": "Frame of the pose"},
            "pose": _obj(
                {
                    "x": _with_description(_NUMBER, "m"),
                    "y": _with_description(_NUMBER, "m"),
                    "theta": _with_description(_NUMBER, "heading, rad, wrapped to (-pi, pi]"),
                },
                title="snakeform.Pose2D",
            ),
            "twist": _twist("Body-frame velocity (base_link)"),
        },
        title="snakeform.RobotTruth",
        description="Ground truth of one robot, from the physics engine; never fed to a controller",
    )


def _detection() -> JsonDict:
    measured = ("rho", "alpha", "heading")
    return {
        **_obj(
            {
                "timestamp": _time("Simulated time of the camera frame"),
                "robot": _with_description(_STRING, "The observing follower"),
                "target": _with_description(_STRING, "The predecessor it tracks"),
                "visible": _BOOL,
                "reason": {"enum": [r.value for r in DetectionReason]},
                "rho": _with_description(_NULLABLE_NUMBER, "distance, m; null when not visible"),
                "alpha": _with_description(_NULLABLE_NUMBER, "bearing in base_link, rad"),
                "heading": _with_description(_NULLABLE_NUMBER, "theta_L - theta_F, rad"),
                "true_rho": _with_description(_NUMBER, "noise-free rho, m"),
                "true_alpha": _with_description(_NUMBER, "noise-free alpha, rad"),
                "true_heading": _with_description(_NUMBER, "noise-free heading, rad"),
            },
            title="snakeform.Detection",
            description="The follower camera's report of its predecessor (paper eq. 2)",
        ),
        # Measured values are numbers exactly when the target is visible.
        "if": {"properties": {"visible": {"const": True}}},
        "then": {"properties": {k: _NUMBER for k in measured}},
        "else": {"properties": {k: {"type": "null"} for k in measured}},
    }


def _controller_debug() -> JsonDict:
    def nn(text: str) -> JsonDict:
        return _with_description(_NULLABLE_NUMBER, text)

    path = _obj(
        {
            "vx": _with_description(_NUMBER, "follower x in the virtual-target frame {V}, m"),
            "vy": _with_description(_NUMBER, "follower y in {V}, m"),
            "vtheta": _with_description(_NUMBER, "follower heading in {V}, rad"),
            "delta": _with_description(_NUMBER, "approach angle delta of (12), rad"),
            "l": _with_description(_NUMBER, "virtual target's arc length along the path, m"),
            "l_dot": _with_description(_NUMBER, "its rate (11), m/s"),
        },
        title="snakeform.PathErrors",
    )
    return _obj(
        {
            "timestamp": _time("Simulated time of the control tick"),
            "robot": _STRING,
            "leader": _with_description(_STRING, "the predecessor being tracked"),
            "state": {
                "type": "string",
                "enum": [
                    "acquiring",
                    "tracking",
                    "lost",
                    "path_following",
                    "recovery",
                    "gave_up",
                ],
                "description": "State machine state at the end of the tick",
            },
            "region": {
                "type": "string",
                "enum": ["none", "tf", "tb", "sf", "sb"],
                "description": "Obstacle region of Algorithm 1",
            },
            "rho_o": nn("nearest obstacle distance from the centre, m; null: no obstacle"),
            "alpha_o": nn("nearest obstacle bearing in base_link, rad; null: no obstacle"),
            "rho": nn("leader distance fed to law (9), m; null when not tracking"),
            "alpha": nn("leader bearing fed to law (9), rad; null when not tracking"),
            "b_rho": nn("barrier B_rho (7)"),
            "b_alpha": nn("barrier B_alpha (8)"),
            "grad_b_rho": nn("gradient of B_rho, 1/m"),
            "grad_b_alpha": nn("gradient of B_alpha, 1/rad"),
            "path": {
                "oneOf": [{"type": "null"}, path],
                "description": "path-following errors; null when not following a path",
            },
            "missed_frames": {"type": "integer", "minimum": 0},
            "recovery_phase": {"type": ["string", "null"]},
            "nominal": _twist("Tracking or path-following command before Algorithm 1"),
            "raw": _twist("Command before saturation"),
            "saturated": _twist("Command after saturation"),
        },
        title="snakeform.ControllerDebug",
        description="A follower controller's internals at one control tick",
    )


def _command() -> JsonDict:
    return _obj(
        {
            "timestamp": _time("Simulated time of the command"),
            "robot": _STRING,
            "raw": _twist("Command before saturation"),
            "saturated": _twist("Command applied to the wheels"),
        },
        title="snakeform.Command",
        description="The velocity command of one robot, before and after saturation",
    )


def _event() -> JsonDict:
    nullable_string = {"type": ["string", "null"]}
    return _obj(
        {
            "timestamp": _time("Simulated time of the event"),
            "kind": {
                "type": "string",
                "minLength": 1,
                "description": "e.g. state_change, collision, run_end",
            },
            "robot": {**nullable_string, "description": "null for run-wide events"},
            "from_state": nullable_string,
            "to_state": nullable_string,
            "reason": _STRING,
            "details": {"type": "object", "description": "Free-form, strict JSON"},
        },
        title="snakeform.Event",
        description="A discrete event: state transition, collision, end of run, ...",
    )


_BUILDERS = {
    "foxglove.LaserScan": _laser_scan,
    "foxglove.FrameTransform": _frame_transform,
    "foxglove.FrameTransforms": _frame_transforms,
    "foxglove.PoseInFrame": _pose_in_frame,
    "foxglove.PosesInFrame": _poses_in_frame,
    "foxglove.SceneUpdate": _scene_update,
    "foxglove.Log": _log,
    "snakeform.RobotTruth": _robot_truth,
    "snakeform.Detection": _detection,
    "snakeform.ControllerDebug": _controller_debug,
    "snakeform.Command": _command,
    "snakeform.Event": _event,
}

SCHEMA_NAMES: tuple[str, ...] = tuple(_BUILDERS)


def schema(name: str) -> JsonDict:
    """The JSON schema called ``name`` (a fresh copy). Unknown names raise ValueError."""
    return orjson.loads(schema_bytes(name))


@cache
def schema_bytes(name: str) -> bytes:
    """The schema called ``name`` as the bytes stored in the MCAP Schema record."""
    try:
        build = _BUILDERS[name]
    except KeyError:
        raise ValueError(f"unknown schema {name!r}; known: {', '.join(SCHEMA_NAMES)}") from None
    return orjson.dumps(build())


def has_top_level_timestamp(name: str) -> bool:
    """Whether messages of schema ``name`` carry their own ``timestamp`` field."""
    return "timestamp" in schema(name)["properties"]


# --- payload builders -------------------------------------------------------------------------


def stamp(t_ns: int) -> JsonDict:
    """Foxglove time ``{sec, nsec}`` of a simulated time in ns (>= 0)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    if sec < 0:
        raise ValueError(f"negative time {t_ns} ns")
    return {"sec": sec, "nsec": nsec}


def finite_or_none(x: float | None) -> float | None:
    """``x`` as a float, or None when it is None, NaN or infinite (e.g. rho_o with no obstacle)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def yaw_quaternion(theta: float) -> JsonDict:
    """foxglove.Quaternion of a rotation by ``theta`` rad about z."""
    half = 0.5 * theta
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def pose_msg(x: float, y: float, theta: float, z: float = 0.0) -> JsonDict:
    """foxglove.Pose of a planar pose (m, m, rad) lifted to height z (m)."""
    return {"position": {"x": x, "y": y, "z": z}, "orientation": yaw_quaternion(theta)}


def frame_transform_msg(
    t_ns: int, parent: str, child: str, x: float, y: float, theta: float, z: float = 0.0
) -> JsonDict:
    """foxglove.FrameTransform: the pose of frame ``child`` in frame ``parent`` at t_ns."""
    p = pose_msg(x, y, theta, z)
    return {
        "timestamp": stamp(t_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": p["position"],
        "rotation": p["orientation"],
    }


def laser_scan_msg(
    scan: LidarScan,
    frame_id: str,
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
    *,
    resolution_m: float = 0.001,
) -> JsonDict:
    """foxglove.LaserScan payload (without timestamp) of a scan.

    frame_id: the frame the scan is expressed in (typically ``robot_K/base_link``); mount:
    (x, y, z) of the lidar in that frame, m. Ranges are rounded to ``resolution_m`` (1 mm by
    default): far below lidar noise, and it halves the compressed size. Misses keep range_max.
    intensities are 1.0 for a hit and 0.0 for a miss, so Foxglove can colour misses apart.
    """
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    if resolution_m > 0:
        ranges = np.round(ranges / resolution_m) * resolution_m
        # Re-round in decimal so that the JSON holds e.g. 1.234 and not 1.2340000000000002.
        decimals = max(0, -math.floor(math.log10(resolution_m)))
        ranges = np.round(ranges, decimals)
    n = ranges.shape[0]
    return {
        "frame_id": frame_id,
        "pose": pose_msg(mount[0], mount[1], 0.0, mount[2]),
        "start_angle": float(scan.angle_min),
        "end_angle": float(scan.angle_min + (n - 1) * scan.angle_increment),
        "ranges": np.ascontiguousarray(ranges),
        "intensities": np.ascontiguousarray(np.asarray(scan.hit, dtype=np.uint8)),
    }


def twist_msg(twist: Twist) -> JsonDict:
    """snakeform.Twist of a Twist (m/s, rad/s)."""
    return {"v": float(twist.v), "omega": float(twist.omega)}


def robot_truth_msg(robot: str, state: RobotState) -> JsonDict:
    """snakeform.RobotTruth payload (without timestamp)."""
    p = state.pose
    return {
        "robot": robot,
        "frame_id": "world",
        "pose": {"x": float(p.x), "y": float(p.y), "theta": float(p.theta)},
        "twist": twist_msg(state.twist),
    }


def detection_msg(robot: str, target: str, det: Detection) -> JsonDict:
    """snakeform.Detection payload (without timestamp)."""
    return {
        "robot": robot,
        "target": target,
        "visible": bool(det.visible),
        "reason": DetectionReason(det.reason).value,
        "rho": finite_or_none(det.rho),
        "alpha": finite_or_none(det.alpha),
        "heading": finite_or_none(det.heading),
        "true_rho": float(det.true_rho),
        "true_alpha": float(det.true_alpha),
        "true_heading": float(det.true_heading),
    }


def command_msg(robot: str, raw: Twist, saturated: Twist) -> JsonDict:
    """snakeform.Command payload (without timestamp)."""
    return {"robot": robot, "raw": twist_msg(raw), "saturated": twist_msg(saturated)}


def event_msg(
    kind: str,
    *,
    robot: str | None = None,
    from_state: str | None = None,
    to_state: str | None = None,
    reason: str = "",
    details: Mapping[str, Any] | None = None,
) -> JsonDict:
    """snakeform.Event payload (without timestamp)."""
    return {
        "kind": kind,
        "robot": robot,
        "from_state": from_state,
        "to_state": to_state,
        "reason": reason,
        "details": dict(details or {}),
    }


LOG_LEVELS = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}


def log_msg(level: str, message: str, name: str, file: str = "", line: int = 0) -> JsonDict:
    """foxglove.Log payload (without timestamp); level is a name of LOG_LEVELS."""
    try:
        level_value = LOG_LEVELS[level]
    except KeyError:
        raise ValueError(f"unknown log level {level!r}; known: {', '.join(LOG_LEVELS)}") from None
    return {"level": level_value, "message": message, "name": name, "file": file, "line": line}
