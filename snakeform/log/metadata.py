"""The metadata records of a run's log, each encoder beside its decoder.

:meth:`snakeform.log.runlog.RunLog.open` writes ``scenario``, ``run``, ``formation``,
``controllers``, ``follower`` and ``spawn`` first; ``RunLog.close`` writes ``result`` last (a
cut log has none). MCAP metadata are str -> str maps: numbers and structures are stored as JSON
text or fixed formats, and the encoders here produce exactly the strings logs have always
held, so that old logs stay readable. The formation's record is
:meth:`snakeform.formation.Formation.to_metadata` / ``from_metadata``; a follower's parameters
are :meth:`snakeform.agents.params.FollowerParams.to_metadata` / ``from_metadata``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import orjson

from snakeform import __version__
from snakeform.agents.avoidance import Region
from snakeform.agents.follower import FollowerMemory, FollowerState
from snakeform.agents.follower_config import FollowerConfig
from snakeform.agents.params import (
    FollowerParams,
    listed,
    sanity_violations,
    ultimate_bounds,
)
from snakeform.errors import InputError
from snakeform.inputs import is_decimal
from snakeform.log.signals import signal_name
from snakeform.log.topics import robot_name
from snakeform.ranges import INT_MAX
from snakeform.types import Pose2D

SCENARIO = "scenario"
RUN = "run"
FORMATION = "formation"
CONTROLLERS = "controllers"
SPAWN = "spawn"
FOLLOWER = "follower"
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


LogContent = Literal["full", "metrics"]


@dataclass(frozen=True)
class RunRecord:
    """The ``run`` record decoded. seed: None when absent or not a non-negative integer; mode
    and control_period_s (s): None when absent (or, for the period, not a number); versions:
    those of snakeform, PyBullet and Python the log names; raw: the record as written;
    scan_rate_hz: the scans' rate in the log (Hz; 0: no scans), None for every scan (``every``,
    or a log from before the key); content: what topics the log holds, ``full`` (every topic,
    and a log from before the key) or ``metrics`` (:data:`LOG_CONTENTS`)."""

    seed: int | None
    mode: str | None
    control_period_s: float | None
    versions: Mapping[str, str]
    raw: Mapping[str, str]
    scan_rate_hz: float | None = None
    content: LogContent = "full"


LOG_CONTENTS: tuple[LogContent, ...] = ("full", "metrics")
"""What a run's log holds: ``full``, every topic; ``metrics``, only what
:func:`snakeform.analysis.run_metrics` reads (:data:`snakeform.log.topics.METRICS_RUN_TOPICS`
and ``METRICS_ROBOT_TOPICS``): a sweep's log that is read once and deleted."""


def check_content(content: str) -> str:
    """A log's content (one of :data:`LOG_CONTENTS`); ValueError otherwise."""
    if content not in LOG_CONTENTS:
        raise ValueError(f"log content must be one of {LOG_CONTENTS}, not {content!r}")
    return content


def check_scan_rate(scan_rate_hz: float | None) -> float | None:
    """A scans' rate for the log (the run record's ``scan_rate_hz``): None (every scan) or a
    finite number of Hz, at least 0; ValueError otherwise."""
    if scan_rate_hz is None:
        return None
    rate = float(scan_rate_hz)
    if not (math.isfinite(rate) and rate >= 0.0):
        raise ValueError(f"scan_rate_hz must be a finite number >= 0 (Hz), got {scan_rate_hz!r}")
    return rate


def run_metadata(
    *,
    seed: int,
    pybullet_version: str,
    mode: str,
    robots: int,
    control_period_s: float,
    scan_rate_hz: float | None = None,
    content: LogContent = "full",
) -> dict[str, str]:
    """The ``run`` record; the snakeform and Python versions and the platform are this
    process's. ``scan_rate_hz``: the scans' rate in the log (``RunLog``), written ``every``
    for every scan (logs before it have no such key, and every scan). ``content``: the
    log's topics (:data:`LOG_CONTENTS`), written only for a ``metrics`` log."""
    extra = {} if check_content(content) == "full" else {"content": content}
    return {
        "seed": str(seed),
        "snakeform_version": __version__,
        "pybullet_version": pybullet_version,
        "python_version": platform.python_version(),
        "platform": sys.platform,
        "mode": mode,
        "robots": str(robots),
        "control_period_s": repr(control_period_s),
        "scan_rate_hz": "every" if scan_rate_hz is None else repr(float(scan_rate_hz)),
        **extra,
    }


def _whole(text: str, top: int) -> int | None:
    """The whole number 0..top that text is in decimal, else None: a seed past 64 bits (a log
    edited by hand) reached the report's JSON as an integer orjson cannot write."""
    if not is_decimal(text) or len(text) > 20:
        return None
    value = int(text)
    return value if value <= top else None


def run_from_metadata(meta: Mapping[str, str]) -> RunRecord:
    """The ``run`` record decoded (an empty mapping for a log without one)."""
    seed = meta.get("seed", "")
    try:
        period: float | None = float(meta["control_period_s"])
    except (KeyError, ValueError):
        period = None
    try:
        scan_rate = check_scan_rate(float(meta.get("scan_rate_hz", "every")))
    except ValueError:  # "every", not a number, or not a rate
        scan_rate = None
    content = meta.get("content", "full")
    return RunRecord(
        scan_rate_hz=scan_rate,
        content=content if content in LOG_CONTENTS else "full",
        seed=_whole(seed, INT_MAX),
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
    field = f"metadata.{CONTROLLERS}.{robot}"
    params = FollowerParams.from_metadata(raw)
    if params is None:
        raise InputError(source, field, "not a set of parameters")
    return checked_params(params, source, field)


def checked_params(params: FollowerParams, source: Source, field: str) -> FollowerParams:
    """params, if a log's readers can use them: InputError (naming ``field`` of ``source``)
    when they break a sanity condition (the laws, which replay runs, are undefined) or the
    paper's ultimate bounds, which the report draws, are not defined for them. (A run with
    --allow-unsafe-params may break the design conditions; its log still reads.)"""
    insane = sanity_violations(params)
    if insane:
        raise InputError(source, field, f"not usable parameters: {listed(insane)}")
    try:
        ultimate_bounds(params)
    except (ArithmeticError, ValueError) as exc:  # sqrt of a negative, an overflow
        why = "a number overflows" if isinstance(exc, OverflowError) else exc
        reason = f"not usable parameters: their bounds fail ({why})"
        raise InputError(source, field, reason) from None
    return params


# --- follower: the followers' resolved settings and the memory they start from -----------------

_MEMORY_PLAIN = ("hold", "loss", "recovery", "trail")


def _inf_as_text(x: Any) -> Any:
    # JSON has no infinity (orjson writes null): an unbounded timeout is kept as "inf".
    return "inf" if isinstance(x, float) and x == float("inf") else x


def follower_metadata(config: FollowerConfig, memory: FollowerMemory) -> dict[str, str]:
    """The ``follower`` record: ``config``, every field of the followers' FollowerConfig (SI,
    radians; the policy, the tracking law, the fixes), and ``initial_memory``, the memory each
    follower's controller starts from, as JSON."""
    cfg = {f.name: _inf_as_text(getattr(config, f.name)) for f in dataclasses.fields(config)}
    mem = {
        "state": memory.state.value,
        "missed_frames": memory.missed_frames,
        "l": memory.l,
        "region": memory.region.value,
        **{
            k: None if getattr(memory, k) is None else repr(getattr(memory, k))
            for k in _MEMORY_PLAIN
        },
    }
    return {"config": orjson.dumps(cfg).decode(), "initial_memory": orjson.dumps(mem).decode()}


def follower_from_metadata(
    meta: Mapping[str, str], source: Source
) -> tuple[FollowerConfig, FollowerMemory]:
    """The FollowerConfig and the initial FollowerMemory back from the ``follower`` record;
    InputError for a record that is absent, not JSON, not a FollowerConfig, or a memory that
    carries more than a state (a hold, a loss, a trail: not restorable from text)."""

    def load(key: str) -> Any:
        try:
            value = orjson.loads(meta[key])
        except KeyError:
            raise InputError(source, f"metadata.{FOLLOWER}.{key}", "missing") from None
        except orjson.JSONDecodeError:
            raise InputError(source, f"metadata.{FOLLOWER}.{key}", "is not JSON") from None
        if not isinstance(value, dict):
            raise InputError(source, f"metadata.{FOLLOWER}.{key}", "is not a JSON object")
        return value

    raw = load("config")
    known = {f.name for f in dataclasses.fields(FollowerConfig)}
    unknown = sorted(set(raw) - known)
    if unknown:
        field = f"metadata.{FOLLOWER}.config.{unknown[0]}"
        raise InputError(source, field, "unknown to this version of the follower")
    raw = {k: float("inf") if v == "inf" else v for k, v in raw.items()}
    if isinstance(raw.get("fixes"), list):
        raw["fixes"] = tuple(raw["fixes"])
    try:
        config = FollowerConfig(**raw)
    except (TypeError, ValueError) as exc:
        raise InputError(source, f"metadata.{FOLLOWER}.config", str(exc)) from None
    mem = load("initial_memory")
    field = f"metadata.{FOLLOWER}.initial_memory"
    if any(mem.get(k) is not None for k in _MEMORY_PLAIN):
        raise InputError(source, field, "holds more than a state; cannot restore it")
    try:
        memory = dataclasses.replace(
            FollowerMemory.initial(),
            state=FollowerState(mem["state"]),
            missed_frames=int(mem["missed_frames"]),
            l=float(mem["l"]),
            region=Region(mem["region"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(source, field, f"not a follower memory ({exc})") from None
    return config, memory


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
        interrupted=_whole(interrupted.strip(), 255),
    )
