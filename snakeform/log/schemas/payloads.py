"""Builders of payloads that match snakeform's schemas (:mod:`.catalogue`).

Strict JSON: numbers are finite, and no field is ever ``null`` (the open-source Foxglove
viewers cannot type a nullable field: :mod:`.viewer`). A field that may be absent (no obstacle,
predecessor not visible, ...) is left out of the message (:func:`present`); its schema leaves it
out of ``required``. orjson writes NaN and +-Infinity as ``null``, which then fails validation:
callers turn a non-finite "absent" into None themselves (see :func:`finite_or_none`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from snakeform.log.schemas.blocks import JsonDict
from snakeform.types import Detection, DetectionReason, LidarScan, RobotState, Twist, yaw_quaternion

RANGE_QUANTUM_M = 2.0**-8
"""The logged scans' range grid (m): every range is a whole multiple of it."""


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


def present(payload: dict[str, Any]) -> dict[str, Any]:
    """payload without its None values: the fields a message leaves out when they are absent."""
    return {k: v for k, v in payload.items() if v is not None}


def yaw_quaternion_msg(theta: float) -> JsonDict:
    """foxglove.Quaternion of a rotation by ``theta`` rad about z."""
    x, y, z, w = yaw_quaternion(theta)
    return {"x": x, "y": y, "z": z, "w": w}


def pose_msg(x: float, y: float, theta: float, z: float = 0.0) -> JsonDict:
    """foxglove.Pose of a planar pose (m, m, rad) lifted to height z (m)."""
    return {"position": {"x": x, "y": y, "z": z}, "orientation": yaw_quaternion_msg(theta)}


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
    resolution_m: float = RANGE_QUANTUM_M,
) -> JsonDict:
    """foxglove.LaserScan payload (without timestamp) of a scan.

    frame_id: the frame the scan is expressed in (typically ``robot_K/base_link``); mount:
    (x, y, z) of the lidar in that frame, m. Ranges are rounded to whole multiples of
    ``resolution_m`` (RANGE_QUANTUM_M, 2^-8 m, by default: far below the lidar's noise; a power
    of two, see :mod:`.laser`); 0 keeps them as they are. Misses keep range_max.
    intensities are 1.0 for a hit and 0.0 for a miss, so Foxglove can colour misses apart.
    """
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    if resolution_m > 0:
        ranges = np.round(ranges / resolution_m) * resolution_m
        if math.frexp(resolution_m)[0] != 0.5:
            # Re-round in decimal so that e.g. 1.234 is not 1.2340000000000002.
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
    return twist.as_dict()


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
    """snakeform.Detection payload (without timestamp): rho (m) and alpha (rad), the paper's
    distance and bearing of the predecessor in the follower's ``base_link``, and heading (rad,
    theta_L - theta_F) as :class:`~snakeform.types.Detection` holds them; left out when not
    visible."""
    return present(
        {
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
    )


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
    """snakeform.Event payload (without timestamp); robot, from_state and to_state are left
    out when None."""
    return present(
        {
            "kind": kind,
            "robot": robot,
            "from_state": from_state,
            "to_state": to_state,
            "reason": reason,
            "details": dict(details or {}),
        }
    )


LOG_LEVELS = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}


def log_msg(level: str, message: str, name: str, file: str = "", line: int = 0) -> JsonDict:
    """foxglove.Log payload (without timestamp); level is a name of LOG_LEVELS."""
    try:
        level_value = LOG_LEVELS[level]
    except KeyError:
        raise ValueError(f"unknown log level {level!r}; known: {', '.join(LOG_LEVELS)}") from None
    return {"level": level_value, "message": message, "name": name, "file": file, "line": line}
