"""Leader-loss cascades (issue 7): losses that spread down the formation, and the per-run
figures of them."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from snakeform.analysis.events import SEEING_STATES, LossInterval, events, loss_intervals
from snakeform.analysis.run import Run, as_run


@dataclass(frozen=True)
class Cascade:
    """A cascade of leader losses. It starts with the loss ``root`` (of follower root.robot)
    and takes in every loss of a follower whose predecessor's loss, already in the cascade,
    was still on or had ended at most W seconds before it began. robots: the followers
    reached, in the order their losses began; depth: how many (the cascade depth); levels:
    the longest line of successive followers in it (equal to depth in a chain)."""

    root: LossInterval
    intervals: tuple[LossInterval, ...]
    robots: tuple[str, ...]
    depth: int
    levels: int

    @property
    def start_s(self) -> float:
        return self.root.start_s

    def to_dict(self) -> dict[str, Any]:
        return {
            "root": self.root.robot,
            "start_s": self.start_s,
            "robots": list(self.robots),
            "depth": self.depth,
            "levels": self.levels,
        }


def find_cascades(
    intervals: Mapping[str, Sequence[LossInterval]],
    predecessor: Callable[[str], str | None],
    window_s: float = 5.0,
) -> tuple[Cascade, ...]:
    """Group loss intervals into cascades (see :class:`Cascade`).

    A loss B of follower j joins the loss A of its predecessor k when
    ``A.start <= B.start <= A.end + window_s`` (A.end = inf while A is on); with several such
    losses of k, the latest-starting one. A loss that joins none starts a cascade. Cascades are
    returned by start time.
    """
    if not window_s >= 0:
        raise ValueError(f"window_s must be >= 0, got {window_s}")
    parent: dict[int, int] = {}
    flat = [iv for ivs in intervals.values() for iv in ivs]
    index = {id(iv): n for n, iv in enumerate(flat)}
    for n, b in enumerate(flat):
        k = predecessor(b.robot)
        best = None
        for a in intervals.get(k, ()) if k is not None else ():
            end = math.inf if a.end_s is None else a.end_s
            if a.start_s <= b.start_s <= end + window_s and (
                best is None or a.start_s > best.start_s
            ):
                best = a
        if best is not None:
            parent[n] = index[id(best)]
    children: dict[int, list[int]] = {}
    for c, p in parent.items():
        children.setdefault(p, []).append(c)
    out = []
    for n, iv in enumerate(flat):
        if n in parent:
            continue
        members, levels, stack = [], 0, [(n, 1)]
        while stack:
            m, level = stack.pop()
            members.append(flat[m])
            levels = max(levels, level)
            stack += [(c, level + 1) for c in children.get(m, ())]
        members.sort(key=lambda x: (x.start_s, x.robot))
        robots = tuple(dict.fromkeys(x.robot for x in members))
        out.append(Cascade(iv, tuple(members), robots, len(robots), levels))
    out.sort(key=lambda c: (c.start_s, c.root.robot))
    return tuple(out)


@dataclass(frozen=True)
class CascadeMetrics:
    """Per-run leader-loss figures (issue 7). window_s: W, s. cascades and depth_counts (depth
    -> number of cascades); max_depth: 0 without losses. all_tracking_after_s: from the start
    of the last loss until every follower is tracking again (no loss on); 0.0 without losses,
    None when the log ends first. survived: every follower is tracking (or too_close) at the
    end of the log (its last controller state; a follower without any is not) and no
    collision happened.
    collisions: every collision event of the run; gave_up: gave_up events; loss_events;
    recovered; mean_reacquire_s / max_reacquire_s: over recovered losses (None without any).
    end_states: each follower's last controller state."""

    window_s: float
    intervals: Mapping[str, tuple[LossInterval, ...]]
    cascades: tuple[Cascade, ...]
    max_depth: int
    depth_counts: Mapping[int, int]
    all_tracking_after_s: float | None
    survived: bool
    collisions: int
    gave_up: int
    loss_events: int
    recovered: int
    mean_reacquire_s: float | None
    max_reacquire_s: float | None
    end_states: Mapping[str, str | None]

    def to_dict(self) -> dict[str, Any]:
        return {
            "window_s": self.window_s,
            "max_depth": self.max_depth,
            "depth_counts": {str(k): v for k, v in sorted(self.depth_counts.items())},
            "all_tracking_after_s": self.all_tracking_after_s,
            "survived": self.survived,
            "collisions": self.collisions,
            "gave_up": self.gave_up,
            "loss_events": self.loss_events,
            "recovered": self.recovered,
            "mean_reacquire_s": self.mean_reacquire_s,
            "max_reacquire_s": self.max_reacquire_s,
            "end_states": dict(self.end_states),
            "cascades": [c.to_dict() for c in self.cascades],
        }


def cascade_metrics(
    run: Run | str | os.PathLike[str],
    window_s: float = 5.0,
    intervals: Mapping[str, Sequence[LossInterval]] | None = None,
) -> CascadeMetrics:
    """The cascade figures of a run (see :class:`CascadeMetrics`)."""
    run = as_run(run)
    if intervals is None:
        intervals = loss_intervals(run)
    intervals = {k: tuple(v) for k, v in intervals.items()}
    cascades = find_cascades(intervals, run.predecessor, window_s)
    depth_counts: dict[int, int] = {}
    for c in cascades:
        depth_counts[c.depth] = depth_counts.get(c.depth, 0) + 1
    flat = [iv for ivs in intervals.values() for iv in ivs]
    if not flat:
        after: float | None = 0.0
    elif any(iv.end_s is None for iv in flat):
        after = None
    else:
        last = max(iv.start_s for iv in flat)
        after = max(iv.end_s for iv in flat) - last  # type: ignore[type-var]
    end_states: dict[str, str | None] = {}
    for r in run.followers:
        ctrl = run.table(f"/{r}/controller")
        end_states[r] = str(ctrl["state"][-1]) if len(ctrl) else None
    evs = events(run)
    n_coll = sum(1 for e in evs if e.kind == "collision")
    tracking_at_end = all(st in SEEING_STATES for st in end_states.values())
    done = [iv.duration_s for iv in flat if iv.duration_s is not None]
    return CascadeMetrics(
        window_s=window_s,
        intervals=intervals,
        cascades=cascades,
        max_depth=max((c.depth for c in cascades), default=0),
        depth_counts=depth_counts,
        all_tracking_after_s=after,
        survived=bool(tracking_at_end and n_coll == 0),
        collisions=n_coll,
        gave_up=sum(1 for e in evs if e.kind == "gave_up"),
        loss_events=len(flat),
        recovered=len(done),
        mean_reacquire_s=float(np.mean(done)) if done else None,
        max_reacquire_s=float(np.max(done)) if done else None,
        end_states=end_states,
    )
