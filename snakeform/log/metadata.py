"""The metadata records of a run's log, each encoder beside its decoder.

:meth:`snakeform.runlog.RunLog.open` writes ``scenario``, ``run``, ``formation``,
``controllers`` and ``spawn`` first; ``RunLog.close`` writes ``result`` last (a cut log has
none). MCAP metadata are str -> str maps: numbers and structures are stored as JSON text or
fixed formats, and the encoders here produce exactly the strings logs have always held, so that
old logs stay readable. The formation's record is :meth:`snakeform.formation.Formation.to_metadata`
/ ``from_metadata``; a follower's parameters are
:meth:`snakeform.agents.params.FollowerParams.to_metadata` / ``from_metadata``.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import orjson

from snakeform import __version__
from snakeform.agents.params import FollowerParams
from snakeform.errors import InputError
from snakeform.log.signals import signal_name
from snakeform.log.topics import robot_name
from snakeform.types import Pose2D

SCENARIO = "scenario"
RUN = "run"
FORMATION = "formation"
CONTROLLERS = "controllers"
SPAWN = "spawn"
RESULT = "result"

Source = str | os.PathLike[str]
_VERSION_KEYS = ("snakeform_version", "pybullet_version", "python_version")


# --- scenario: the resolved scenario, one JSON value per top-level key ---------------------------


def scenario_metadata(raw: Mapping[str, Any]) -> dict[str, str]:
    """The ``scenario`` record: each key of the resolved scenario (SI units, radians) as JSON."""
    return {k: orjson.dumps(v).decode() for k, v in raw.items()}


def scenario_from_metadata(meta: Mapping[str, str], source: Source) -> dict[str, Any]:
    """The resolved scenario back from its record; InputError for a value that is not JSON."""
    out = {}
    for k, v in meta.items():
        try:
            out[k] = orjson.loads(v)
        except orjson.JSONDecodeError:
            raise InputError(source, f"metadata.{SCENARIO}.{k}", "is not JSON") from None
    return out


# --- run: seed, versions, mode, robots, control period --------------------------------------------


@dataclass(frozen=True)
class RunRecord:
    """The ``run`` record decoded. seed: None when absent or not a non-negative integer; mode
    and control_period_s (s): None when absent (or, for the period, not a number); versions:
    those of snakeform, PyBullet and Python the log names; raw: the record as written."""

    seed: int | None
    mode: str | None
    control_period_s: float | None
    versions: Mapping[str, str]
    raw: Mapping[str, str]


def run_metadata(
    *, seed: int, pybullet_version: str, mode: str, robots: int, control_period_s: float
) -> dict[str, str]:
    """The ``run`` record; the snakeform and Python versions and the platform are this
    process's."""
    return {
        "seed": str(seed),
        "snakeform_version": __version__,
        "pybullet_version": pybullet_version,
        "python_version": platform.python_version(),
        "platform": sys.platform,
        "mode": mode,
        "robots": str(robots),
        "control_period_s": repr(control_period_s),
    }


def run_from_metadata(meta: Mapping[str, str]) -> RunRecord:
    """The ``run`` record decoded (an empty mapping for a log without one)."""
    seed = meta.get("seed", "")
    try:
        period: float | None = float(meta["control_period_s"])
    except (KeyError, ValueError):
        period = None
    return RunRecord(
        seed=int(seed) if seed.isdigit() else None,
        mode=meta.get("mode"),
        control_period_s=period,
        versions={k: meta[k] for k in _VERSION_KEYS if k in meta},
        raw=dict(meta),
    )


# --- controllers: each follower's parameters -------------------------------------------------


def controllers_metadata(params: Mapping[int, FollowerParams]) -> dict[str, str]:
    """The ``controllers`` record: robot_K -> the parameters follower K runs with."""
    return {robot_name(k): p.to_metadata() for k, p in params.items()}


def controller_from_metadata(
    meta: Mapping[str, str], robot: str, source: Source
) -> FollowerParams | None:
    """Follower ``robot``'s parameters from the ``controllers`` record; None when it has no
    entry, InputError when its entry is not a set of parameters."""
    raw = meta.get(robot)
    if raw is None:
        return None
    params = FollowerParams.from_metadata(raw)
    if params is None:
        raise InputError(source, f"metadata.{CONTROLLERS}.{robot}", "not a set of parameters")
    return params


# --- spawn: each robot's start pose -----------------------------------------------------------


def spawn_metadata(poses: Sequence[Pose2D]) -> dict[str, str]:
    """The ``spawn`` record: robot_K -> JSON ``[x, y, theta]`` (m, m, rad, in ``world``)."""
    return {robot_name(k): orjson.dumps([p.x, p.y, p.theta]).decode() for k, p in enumerate(poses)}


def spawn_from_metadata(meta: Mapping[str, str], source: Source) -> dict[str, Pose2D]:
    """robot_K -> start pose back from the ``spawn`` record; InputError for a bad entry."""
    out = {}
    for robot, raw in meta.items():
        try:
            x, y, theta = (float(v) for v in orjson.loads(raw))
        except (orjson.JSONDecodeError, TypeError, ValueError):
            raise InputError(source, f"metadata.{SPAWN}.{robot}", "not [x, y, theta]") from None
        out[robot] = Pose2D(x, y, theta)
    return out


# --- result: how the run ended ------------------------------------------------------------------


@dataclass(frozen=True)
class ResultRecord:
    """The ``result`` record decoded: wall_s and sim_s (s; None when unreadable) and
    interrupted (the signal number, None when the run was not interrupted)."""

    wall_s: float | None
    sim_s: float | None
    interrupted: int | None


def result_metadata(wall_s: float, interrupted: int | None, sim_s: float) -> dict[str, str]:
    """The ``result`` record: wall and simulated time (s, 6 decimals) and the signal that
    interrupted the run, by number and name ("" when none)."""
    return {
        "wall_s": f"{wall_s:.6f}",
        "interrupted": "" if interrupted is None else str(interrupted),
        "signal": "" if interrupted is None else signal_name(interrupted),
        "sim_s": f"{sim_s:.6f}",
    }


def result_from_metadata(meta: Mapping[str, str]) -> ResultRecord:
    """The ``result`` record decoded."""

    def num(key: str) -> float | None:
        try:
            return float(meta[key])
        except (KeyError, ValueError):
            return None

    interrupted = meta.get("interrupted", "")
    return ResultRecord(
        wall_s=num("wall_s"),
        sim_s=num("sim_s"),
        interrupted=int(interrupted) if interrupted.strip().isdigit() else None,
    )
