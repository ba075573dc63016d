"""Leader-loss cascades: losses that spread down the formation, and the per-run figures of
them (issues 7 and 14; the definitions are docs/cascades.md's).

Two rules group losses (:func:`find_cascades`). ``causal`` (the default, issue 14): a loss of
follower j joins a loss of its predecessor k only when its cause is geometric (the predecessor
left the view or the range, or was hidden: :data:`GEOMETRIC_CAUSES`), since only those can
come from k's own reaction to its loss; an independent dropout, light or blur miss of j is
not caused by k. ``coincident`` (issue 7): any loss of j that begins while k is lost or
within W after, kept to compare. Blips (miss runs shorter than blip_s) take part in neither
rule's cascades under :func:`cascade_metrics`'s causal figures; the coincident column keeps
every declared loss, as before.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from snakeform.analysis.events import (
    BLIP_S,
    GEOMETRIC_CAUSES,
    SEEING_STATES,
    Blip,
    LossInterval,
    blips,
    events,
    loss_intervals,
    span_s,
    split_losses,
)
from snakeform.analysis.run import Run, as_run

CascadeRule = Literal["causal", "coincident"]


@dataclass(frozen=True)
class Cascade:
    """A cascade of leader losses. It starts with the loss ``root`` (of follower root.robot)
    and takes in every loss of a follower whose predecessor's loss, already in the cascade,
    was still on or had ended at most W seconds before it began (under the ``causal`` rule
    only a loss with a geometric cause). robots: the followers reached, in the order their
    losses began; depth: how many (the cascade depth); levels: the longest line of successive
    followers in it (equal to depth in a chain; less in a tree)."""

    root: LossInterval
    intervals: tuple[LossInterval, ...]
    robots: tuple[str, ...]
    depth: int
    levels: int

    @property
    def start_s(self) -> float:
        return self.root.start_s

    @property
    def recovery_s(self) -> float | None:
        """From the root loss's start until every loss in the cascade has ended, s (None when
        one is still on at the end of the log): the time until the whole chain tracks again."""
        if any(iv.end_s is None for iv in self.intervals):
            return None
        return span_s(self.start_s, max(iv.end_s for iv in self.intervals))  # type: ignore[type-var]

    @property
    def survived(self) -> bool:
        """Every loss in it ended in a reacquisition, none after a give-up."""
        return all(iv.recovered and not iv.gave_up for iv in self.intervals)

    @property
    def gave_up(self) -> int:
        """How many of its losses had a gave_up event."""
        return sum(1 for iv in self.intervals if iv.gave_up)

    def to_dict(self) -> dict[str, Any]:
        return {
            "root": self.root.robot,
            "start_s": self.start_s,
            "robots": list(self.robots),
            "depth": self.depth,
            "levels": self.levels,
            "causes": [iv.cause for iv in self.intervals],
            "recovery_s": self.recovery_s,
            "survived": self.survived,
            "gave_up": self.gave_up,
        }


def find_cascades(
    intervals: Mapping[str, Sequence[LossInterval]],
    predecessor: Callable[[str], str | None],
    window_s: float = 5.0,
    rule: CascadeRule = "causal",
) -> tuple[Cascade, ...]:
    """Group loss intervals into cascades (see :class:`Cascade`).

    A loss B of follower j joins the loss A of its predecessor k when
    ``A.start <= B.start <= A.end + window_s`` (A.end = inf while A is on) and, under the
    ``causal`` rule, B's cause is in :data:`GEOMETRIC_CAUSES`; with several such losses of k,
    the latest-starting one. A loss that joins none starts a cascade. Several followers of one
    predecessor (a tree) may all join its loss. Cascades are returned by start time.
    """
    if not window_s >= 0:
        raise ValueError(f"window_s must be >= 0, got {window_s}")
    if rule not in ("causal", "coincident"):
        raise ValueError(f"rule must be causal or coincident, got {rule!r}")
    parent: dict[int, int] = {}
    flat = [iv for ivs in intervals.values() for iv in ivs]
    index = {id(iv): n for n, iv in enumerate(flat)}
    for n, b in enumerate(flat):
        k = predecessor(b.robot)
        if rule == "causal" and b.cause not in GEOMETRIC_CAUSES:
            continue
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
    """Per-run leader-loss figures (issues 7 and 14). window_s: W, s; blip_s: the blip
    threshold, s. intervals: each follower's losses (declared loss intervals that are not
    blips); blips: each follower's blips (:func:`~snakeform.analysis.events.blips`).
    cascades (causal rule, over the losses) and depth_counts (depth -> number of cascades);
    max_depth: 0 without losses. Of the causal cascades of depth >= 2 (the chains in which a
    loss spread): chain_cascades, how many; chain_recovery_mean_s / chain_recovery_max_s, the
    time until the whole chain tracks again (:attr:`Cascade.recovery_s`), over those that
    recovered before the log ended (None without any); chain_survived, how many of them
    every loss recovered from; chain_gave_up, the give-ups inside them.
    coincident_max_depth / coincident_cascades: the issue 7 rule over every declared loss,
    blips included, for comparison.
    all_tracking_after_s: from the start of the last loss until every follower is tracking
    again (no loss on); None without losses (a 0.0 would pull a sweep's mean down) and when
    the log ends first. survived: every follower is tracking (or too_close) at the end of the
    log (its last controller state; a follower without any is not) and no collision happened.
    collisions: every collision event of the run; gave_up: gave_up events; loss_events;
    recovered; mean_reacquire_s / max_reacquire_s: over recovered losses (None without any);
    loss_causes: cause -> number of losses; blip_count. end_states: each follower's last
    controller state."""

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
    blip_s: float = BLIP_S
    blips: Mapping[str, tuple[Blip, ...]] = dataclasses.field(default_factory=dict)
    loss_causes: Mapping[str, int] = dataclasses.field(default_factory=dict)
    chain_cascades: int = 0
    chain_recovery_mean_s: float | None = None
    chain_recovery_max_s: float | None = None
    chain_survived: int = 0
    chain_gave_up: int = 0
    coincident_max_depth: int = 0
    coincident_cascades: int = 0

    @property
    def blip_count(self) -> int:
        return sum(len(b) for b in self.blips.values())

    def to_dict(self) -> dict[str, Any]:
        return {
            "window_s": self.window_s,
            "blip_s": self.blip_s,
            "max_depth": self.max_depth,
            "depth_counts": {str(k): v for k, v in sorted(self.depth_counts.items())},
            "chain_cascades": self.chain_cascades,
            "chain_recovery_mean_s": self.chain_recovery_mean_s,
            "chain_recovery_max_s": self.chain_recovery_max_s,
            "chain_survived": self.chain_survived,
            "chain_gave_up": self.chain_gave_up,
            "coincident_max_depth": self.coincident_max_depth,
            "coincident_cascades": self.coincident_cascades,
            "all_tracking_after_s": self.all_tracking_after_s,
            "survived": self.survived,
            "collisions": self.collisions,
            "gave_up": self.gave_up,
            "loss_events": self.loss_events,
            "blips": self.blip_count,
            "loss_causes": dict(sorted(self.loss_causes.items())),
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
    blip_s: float = BLIP_S,
) -> CascadeMetrics:
    """The cascade figures of a run (see :class:`CascadeMetrics`). intervals: every declared
    loss interval per follower (default: :func:`loss_intervals` of the run); the blips are
    split off here."""
    run = as_run(run)
    if intervals is None:
        intervals = loss_intervals(run)
    declared = {k: tuple(v) for k, v in intervals.items()}
    losses = {k: split_losses(v, blip_s)[0] for k, v in declared.items()}
    cascades = find_cascades(losses, run.predecessor, window_s, "causal")
    coincident = find_cascades(declared, run.predecessor, window_s, "coincident")
    depth_counts: dict[int, int] = {}
    for c in cascades:
        depth_counts[c.depth] = depth_counts.get(c.depth, 0) + 1
    chains = [c for c in cascades if c.depth >= 2]
    closed = [c.recovery_s for c in chains if c.recovery_s is not None]
    flat = [iv for ivs in losses.values() for iv in ivs]
    after: float | None = None
    if flat and all(iv.end_s is not None for iv in flat):
        last = max(iv.start_s for iv in flat)
        after = span_s(last, max(iv.end_s for iv in flat))  # type: ignore[type-var]
    end_states: dict[str, str | None] = {}
    for r in run.followers:
        ctrl = run.table(f"/{r}/controller")
        end_states[r] = str(ctrl["state"][-1]) if len(ctrl) else None
    evs = events(run)
    n_coll = sum(1 for e in evs if e.kind == "collision")
    tracking_at_end = all(st in SEEING_STATES for st in end_states.values())
    done = [iv.duration_s for iv in flat if iv.duration_s is not None]
    causes: dict[str, int] = {}
    for iv in flat:
        causes[iv.cause] = causes.get(iv.cause, 0) + 1
    return CascadeMetrics(
        window_s=window_s,
        intervals=losses,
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
        blip_s=blip_s,
        blips=blips(run, declared, blip_s),
        loss_causes=causes,
        chain_cascades=len(chains),
        chain_recovery_mean_s=float(np.mean(closed)) if closed else None,
        chain_recovery_max_s=float(max(closed)) if closed else None,
        chain_survived=sum(1 for c in chains if c.survived),
        chain_gave_up=sum(c.gave_up for c in chains),
        coincident_max_depth=max((c.depth for c in coincident), default=0),
        coincident_cascades=len(coincident),
    )
