"""The run's typed events (``/events/typed``) and the leader-loss intervals built from them."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson

from snakeform.analysis.run import Run


@dataclass(frozen=True)
class Event:
    """One snakeform.Event: time (s), kind, robot (None: run-wide), states, reason, details."""

    t: float
    kind: str
    robot: str | None
    from_state: str | None
    to_state: str | None
    reason: str
    details: Mapping[str, Any]


SEEING_STATES = ("tracking", "too_close")
"""The controller states in which a follower sees its predecessor: too_close (paper note 47)
is not a loss and ends one."""


def span_s(start_s: float, end_s: float) -> float:
    """end_s - start_s (s), rounded to the nanosecond the log's times have: 0.3, not the
    0.3000000000000007 the difference of two float seconds gives."""
    return round(end_s - start_s, 9)


def events(run: Run) -> tuple[Event, ...]:
    tab = run.events
    out = []
    for k in range(len(tab)):
        details = tab["details"][k]
        out.append(
            Event(
                float(tab["time_s"][k]),
                str(tab["kind"][k]),
                tab["robot"][k],
                tab["from_state"][k],
                tab["to_state"][k],
                tab["reason"][k] or "",
                orjson.loads(details) if details else {},
            )
        )
    return tuple(out)


def collisions_of(evs: Iterable[Event], robot: str) -> list[Event]:
    """Collision events involving ``robot``: reported by it, or by another robot that touched
    it (``details.other``); a robot-robot contact is logged once, by the lower index."""
    return [
        e
        for e in evs
        if e.kind == "collision" and (e.robot == robot or e.details.get("other") == robot)
    ]


GEOMETRIC_CAUSES = frozenset({"out_of_fov", "out_of_range", "occluded"})
"""Loss causes that a predecessor's own motion can produce: only these join a cascade."""

BLIP_S = 0.2
"""Default blip threshold, s: a miss run shorter than this is a blip, not a loss."""


@dataclass(frozen=True)
class LossInterval:
    """One loss of the leader by a follower: from its leader_lost event (start_s) to its
    leader_reacquired event (end_s; None when the log ends first). miss_start_s: the first
    missed camera frame of the miss run that led to it (start_s when none was logged); the
    loss lasts from there (:attr:`miss_s`). cause: the reason of most of its missed frames,
    from miss_start_s to end_s (ties: the reason seen first; with no missed frame, the last
    missed frame at or before start_s; "" when none was logged). reasons: (reason, count) of
    every camera frame after the last frame that saw the leader before the loss, up to the
    end; states: the controller states visited during the loss, in order; gave_up: a gave_up
    event fell inside it."""

    robot: str
    start_s: float
    end_s: float | None
    cause: str
    reasons: tuple[tuple[str, int], ...]
    states: tuple[str, ...]
    gave_up: bool
    miss_start_s: float | None = None

    @property
    def duration_s(self) -> float | None:
        return None if self.end_s is None else span_s(self.start_s, self.end_s)

    @property
    def miss_s(self) -> float | None:
        """From the first missed frame to the reacquisition, s (None while open)."""
        first = self.start_s if self.miss_start_s is None else self.miss_start_s
        return None if self.end_s is None else span_s(first, self.end_s)

    @property
    def recovered(self) -> bool:
        return self.end_s is not None

    @property
    def geometric(self) -> bool:
        """The cause is geometric (:data:`GEOMETRIC_CAUSES`)."""
        return self.cause in GEOMETRIC_CAUSES

    def is_blip(self, blip_s: float = BLIP_S) -> bool:
        """A recovered loss whose miss run lasted less than blip_s (s)."""
        miss = self.miss_s
        return miss is not None and miss < blip_s

    def to_dict(self) -> dict[str, Any]:
        return _row(self, _LOSS_FIELDS)


@dataclass(frozen=True)
class Blip:
    """A miss run shorter than blip_s: frames from start_s (the first missed frame) up to the
    frame that saw the leader again at end_s (s); frames: how many missed; cause: the reason
    of most of them (ties: the first seen)."""

    robot: str
    start_s: float
    end_s: float
    frames: int
    cause: str

    @property
    def duration_s(self) -> float:
        return span_s(self.start_s, self.end_s)

    def to_dict(self) -> dict[str, Any]:
        return _row(self, _BLIP_FIELDS)


_LOSS_FIELDS = (
    "robot",
    "start_s",
    "end_s",
    "duration_s",
    "miss_start_s",
    "miss_s",
    "cause",
    "reasons",
    "states",
    "gave_up",
)
_BLIP_FIELDS = ("robot", "start_s", "end_s", "duration_s", "frames", "cause")


def _row(obj: Any, columns: Sequence[str]) -> dict[str, Any]:
    """obj's attributes named by columns, as plain JSON-ready values (pairs to a dict)."""
    row: dict[str, Any] = {}
    for name in columns:
        value = getattr(obj, name)
        if name == "reasons":
            value = dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        row[name] = value
    return row


def _main_reason(reasons: Iterable[Any]) -> str:
    counts: dict[str, int] = {}
    for r in reasons:
        counts[str(r)] = counts.get(str(r), 0) + 1
    return max(counts, key=lambda k: counts[k]) if counts else ""  # max keeps the first of ties


def split_losses(
    intervals: Iterable[LossInterval], blip_s: float = BLIP_S
) -> tuple[tuple[LossInterval, ...], tuple[LossInterval, ...]]:
    """(losses, blips) of declared loss intervals: a blip's miss run is shorter than blip_s."""
    if not blip_s >= 0:
        raise ValueError(f"blip_s must be >= 0, got {blip_s}")
    ivs = tuple(intervals)
    return (
        tuple(iv for iv in ivs if not iv.is_blip(blip_s)),
        tuple(iv for iv in ivs if iv.is_blip(blip_s)),
    )


def blips(
    run: Run,
    intervals: Mapping[str, Sequence[LossInterval]] | None = None,
    blip_s: float = BLIP_S,
) -> dict[str, tuple[Blip, ...]]:
    """Every follower's blips (see :class:`Blip`): its camera's miss runs shorter than blip_s
    (s), whether or not they declared a loss, from its first frame that saw the leader on. A
    miss run inside a loss that is not a blip (leader seen but outside (4)) is part of it.
    intervals: the declared loss intervals per follower (default: :func:`loss_intervals`);
    given, only its followers are read."""
    if not blip_s >= 0:
        raise ValueError(f"blip_s must be >= 0, got {blip_s}")
    if intervals is None:
        intervals = loss_intervals(run)
    out: dict[str, tuple[Blip, ...]] = {}
    for robot in intervals:
        det = run.table(f"/{robot}/detection")
        t, vis, reason = det["time_s"], np.asarray(det["visible"], dtype=bool), det["reason"]
        long = [
            (iv.miss_start_s if iv.miss_start_s is not None else iv.start_s, iv.end_s)
            for iv in intervals.get(robot, ())
            if not iv.is_blip(blip_s)
        ]
        found = []
        missing = ~vis
        if vis.any():
            missing[: int(np.argmax(vis))] = False  # before the first sighting: acquiring
        else:
            missing[:] = False
        edges = np.diff(missing.astype(np.int8), prepend=0, append=0)
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if b == len(t):
                break  # the log ends inside it: its length is unknown
            t0, t1 = float(t[a]), float(t[b])
            inside = any(lo <= t0 and (hi is None or t0 < hi) for lo, hi in long)
            if t1 - t0 < blip_s and not inside:
                found.append(Blip(robot, t0, t1, int(b - a), _main_reason(reason[a:b])))
        out[robot] = tuple(found)
    return out


def loss_intervals(run: Run) -> dict[str, tuple[LossInterval, ...]]:
    """Every follower's loss intervals, from its leader_lost / leader_reacquired events, with
    their causes from its camera frames and controller states (see :class:`LossInterval`)."""
    evs = events(run)
    out: dict[str, tuple[LossInterval, ...]] = {}
    for robot in run.followers:
        tabs = run.tables([f"/{robot}/detection", f"/{robot}/controller"])
        det, ctrl = tabs[f"/{robot}/detection"], tabs[f"/{robot}/controller"]
        spans: list[list[Any]] = []  # [start, end, gave_up]
        for e in evs:
            if e.robot != robot:
                continue
            if e.kind == "leader_lost" and (not spans or spans[-1][1] is not None):
                spans.append([e.t, None, False])
            elif e.kind == "leader_reacquired" and spans and spans[-1][1] is None:
                spans[-1][1] = e.t
            elif e.kind == "gave_up" and spans and spans[-1][1] is None:
                spans[-1][2] = True
        dt, dvis, dreason = det["time_s"], det["visible"], det["reason"]
        ct, cstate = ctrl["time_s"], ctrl["state"]
        intervals = []
        for start, end, gave_up in spans:
            stop = math.inf if end is None else end
            seen = np.flatnonzero(dvis & (dt < start))
            after = dt[seen[-1]] if len(seen) else -math.inf
            missed = np.flatnonzero(~dvis & (dt <= start))
            first = np.flatnonzero(~dvis & (dt > after) & (dt <= start))
            miss_start = float(dt[first[0]]) if len(first) else start
            run_misses = ~dvis & (dt >= miss_start) & (dt < stop)
            cause = _main_reason(dreason[run_misses]) or (
                str(dreason[missed[-1]]) if len(missed) else ""
            )
            inside = (dt > after) & (dt < stop)
            reasons: dict[str, int] = {}
            for r in dreason[inside]:
                reasons[str(r)] = reasons.get(str(r), 0) + 1
            in_ctrl = (ct >= start) & (ct < stop)
            states = tuple(dict.fromkeys(str(s) for s in cstate[in_ctrl]))
            intervals.append(
                LossInterval(
                    robot,
                    start,
                    end,
                    cause,
                    tuple(sorted(reasons.items())),
                    states,
                    gave_up,
                    miss_start,
                )
            )
        out[robot] = tuple(intervals)
    return out
