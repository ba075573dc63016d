"""The run's own message payloads (the generic builders are in
:mod:`snakeform.log.schemas.payloads`)."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from snakeform.agents.follower import FollowerDebug
from snakeform.log.schemas import payloads as S
from snakeform.types import Twist


def controller_msg(
    robot: str, leader: str, d: FollowerDebug, raw: Twist, saturated: Twist
) -> dict[str, Any]:
    """The snakeform.ControllerDebug payload of one follower tick (without its timestamp); the
    fields that are None (no obstacle, not tracking, no path ...) are left out."""
    f = S.finite_or_none
    path = None
    if d.path is not None:
        p = d.path
        path = {
            "vx": p.vx,
            "vy": p.vy,
            "vtheta": p.vtheta,
            "delta": p.delta,
            "l": p.l,
            "l_dot": p.l_dot,
        }
    return S.present(
        {
            "robot": robot,
            "leader": leader,
            "state": d.state.value,
            "region": d.region.value,
            "rho_o": f(d.rho_o),
            "alpha_o": f(d.alpha_o) if math.isfinite(d.rho_o) else None,
            "rho": f(d.rho),
            "alpha": f(d.alpha),
            "b_rho": f(d.b_rho),
            "b_alpha": f(d.b_alpha),
            "grad_b_rho": f(d.grad_b_rho),
            "grad_b_alpha": f(d.grad_b_alpha),
            "path": path,
            "missed_frames": d.missed_frames,
            "recovery_phase": d.recovery_phase,
            "nominal": d.nominal.as_dict(),
            "raw": raw.as_dict(),
            "saturated": saturated.as_dict(),
        }
    )


def static_frames(
    t: int,
    names: Sequence[str],
    laser: tuple[float, float, float],
    camera: tuple[float, float, float],
    axle_height: float,
) -> list[dict[str, Any]]:
    """The static transforms ``robot_K/base_link -> robot_K/laser | robot_K/camera`` at t (ns):
    laser and camera are the mounts (x, y in base_link, z above the floor, m); base_link sits
    axle_height (m) above the floor."""
    out = []
    lx, ly, lz = laser
    cx, cy, cz = camera
    ah = axle_height
    for name in names:
        out.append(
            S.frame_transform_msg(t, f"{name}/base_link", f"{name}/laser", lx, ly, 0.0, lz - ah)
        )
        out.append(
            S.frame_transform_msg(t, f"{name}/base_link", f"{name}/camera", cx, cy, 0.0, cz - ah)
        )
    return out


@functools.lru_cache(maxsize=8)
def _mount_columns(mounts: tuple[tuple[float, float, float], ...]) -> dict[str, list[float]]:
    """The sonar message's x, y and bearing lists of the mounts (shared: never modify them)."""
    return {
        "x": [m[0] for m in mounts],
        "y": [m[1] for m in mounts],
        "bearing": [m[2] for m in mounts],
    }


def sonar_msg(
    robot: str,
    frame: str,
    reading,
    mounts: Sequence[tuple[float, float, float]],
    limits: tuple[float, float, float],
) -> dict[str, Any]:
    """The snakeform.Sonar payload of one ping (a SonarReading), stamped with the ping's time.
    mounts: (x m, y m, bearing rad) per transducer in frame; limits: (cone rad, range_min m,
    range_max m). Ranges are rounded to 1 mm (the noise is 10 mm): the log budget."""
    cone, lo, hi = limits
    return {
        "timestamp": S.stamp(round(reading.stamp_s * 1e9)),
        "robot": robot,
        "frame_id": frame,
        "range_min": lo,
        "range_max": hi,
        "cone": cone,
        **_mount_columns(tuple(map(tuple, mounts))),
        "ranges": np.round(reading.ranges, 3).tolist(),
        "hit": reading.hit.tolist(),
    }
