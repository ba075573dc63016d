"""The run's typed events (``/events/typed``) and the leader-loss intervals built from them."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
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
    it (``details.other``); a robot-robot contact is logged once, by the higher index."""
    return [
        e
        for e in evs
        if e.kind == "collision" and (e.robot == robot or e.details.get("other") == robot)
    ]


@dataclass(frozen=True)
class LossInterval:
    """One loss of the leader by a follower: from its leader_lost event (start_s) to its
    leader_reacquired event (end_s; None when the log ends first). cause: the reason of the
    last camera frame at or before the loss that did not see the leader ("" when none was
    logged). reasons: (reason, count) of every camera frame after the last frame that saw the
    leader before the loss, up to the end; states: the controller states visited during the
    loss, in order; gave_up: a gave_up event fell inside it."""

    robot: str
    start_s: float
    end_s: float | None
    cause: str
    reasons: tuple[tuple[str, int], ...]
    states: tuple[str, ...]
    gave_up: bool

    @property
    def duration_s(self) -> float | None:
        return None if self.end_s is None else self.end_s - self.start_s

    @property
    def recovered(self) -> bool:
        return self.end_s is not None

    def to_dict(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "duration_s": self.duration_s,
            "cause": self.cause,
            "reasons": dict(self.reasons),
            "states": list(self.states),
            "gave_up": self.gave_up,
        }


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
            cause = str(dreason[missed[-1]]) if len(missed) else ""
            inside = (dt > after) & (dt < stop)
            reasons: dict[str, int] = {}
            for r in dreason[inside]:
                reasons[str(r)] = reasons.get(str(r), 0) + 1
            in_ctrl = (ct >= start) & (ct < stop)
            states = tuple(dict.fromkeys(str(s) for s in cstate[in_ctrl]))
            intervals.append(
                LossInterval(
                    robot, start, end, cause, tuple(sorted(reasons.items())), states, gave_up
                )
            )
        out[robot] = tuple(intervals)
    return out
