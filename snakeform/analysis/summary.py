"""What ``snakeform report`` writes to summary.json (:func:`summarize`, :class:`RunSummary`)
and the one row of a sweep's results (:func:`run_metrics`)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson

from snakeform.analysis.cascades import CascadeMetrics, cascade_metrics
from snakeform.analysis.events import BLIP_S, loss_intervals
from snakeform.analysis.metrics import (
    FollowerSummary,
    LeaderSummary,
    bounds,
    follower_summary,
    leader_summary,
)
from snakeform.analysis.run import Run, as_run
from snakeform.log.signals import signal_name
from snakeform.log.topics import METRICS_LEADER_TOPICS, METRICS_ROBOT_TOPICS, METRICS_RUN_TOPICS

METRIC_COLUMNS = (
    "collisions",
    "loss_events",
    "max_cascade_depth",
    "mean_reacquire_s",
    "survived",
    "gave_up",
)


def run_metrics(
    path: str | os.PathLike[str], window_s: float = 5.0, blip_s: float = BLIP_S
) -> dict[str, Any]:
    """One row of a sweep's results, computed from a run's log (see
    :class:`~snakeform.analysis.cascades.CascadeMetrics` for the definitions).

    The sweep's metric columns (:data:`METRIC_COLUMNS`): collisions (int, every collision
    event), loss_events (int, losses that are not blips of less than ``blip_s``, s),
    max_cascade_depth (int, causal cascades with window W = ``window_s``, s),
    mean_reacquire_s (float s or None), survived (bool), gave_up (int). Extras, all scalars:
    followers (int), recovered (int), max_reacquire_s (float or None), cascades (int),
    cascade_depth_counts (JSON text, depth -> count), all_tracking_after_s (float or None),
    blips (int), loss_causes (JSON text, cause -> count), chain_cascades, chain_survived,
    chain_gave_up (int), chain_recovery_mean_s, chain_recovery_max_s (float s or None),
    coincident_max_depth, coincident_cascades (int: the issue 7 rule, to compare),
    leader_stalled (bool: the leader stood still for the last ``STALL_S`` or more short of its
    route's end, :class:`~snakeform.analysis.metrics.LeaderSummary`), leader_driven_m (float, m:
    the leader's true path length), sim_s (float, s: the last log time of the topics read, i.e.
    the last control tick), log_complete (bool: the log has its footer, and no span of it was
    lost to a damaged chunk, skipped by a salvage or by this read).
    """
    run = Run(path)
    # What a metrics log holds (a sweep's, RunLog content "metrics") is what is read here.
    run.tables(
        list(METRICS_RUN_TOPICS)
        + [f"/{run.robots[0]}/{kind}" for kind in METRICS_LEADER_TOPICS]
        + [f"/{r}/{kind}" for r in run.followers for kind in METRICS_ROBOT_TOPICS]
    )
    m = cascade_metrics(run, window_s, blip_s=blip_s)
    leader = leader_summary(run)
    row = {
        "collisions": m.collisions,
        "loss_events": m.loss_events,
        "max_cascade_depth": m.max_depth,
        "mean_reacquire_s": m.mean_reacquire_s,
        "survived": m.survived,
        "gave_up": m.gave_up,
        "followers": len(run.followers),
        "recovered": m.recovered,
        "max_reacquire_s": m.max_reacquire_s,
        "cascades": len(m.cascades),
        "cascade_depth_counts": orjson.dumps(
            {str(k): v for k, v in sorted(m.depth_counts.items())}
        ).decode(),
        "all_tracking_after_s": m.all_tracking_after_s,
        "blips": m.blip_count,
        "loss_causes": orjson.dumps(dict(sorted(m.loss_causes.items()))).decode(),
        "chain_cascades": m.chain_cascades,
        "chain_survived": m.chain_survived,
        "chain_gave_up": m.chain_gave_up,
        "chain_recovery_mean_s": m.chain_recovery_mean_s,
        "chain_recovery_max_s": m.chain_recovery_max_s,
        "coincident_max_depth": m.coincident_max_depth,
        "coincident_cascades": m.coincident_cascades,
        "leader_stalled": leader.stalled,
        "leader_driven_m": leader.driven_m,
        "sim_s": run.tables_end_s(),
        "log_complete": run.complete and not run.lost and not run.damaged,
    }
    return row


# --- the whole summary ------------------------------------------------------------------------


def _jsonable(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


@dataclass(frozen=True)
class RunSummary:
    """What summary.json holds: ``run`` (the log and the run's metadata), ``wall_s``,
    ``bounds`` (robot -> the constraints, ultimate bounds and input bounds it ran with, as
    drawn on the plots),
    ``followers`` (robot -> :class:`FollowerSummary`), ``cascades`` (:class:`CascadeMetrics`),
    ``loss_intervals`` (robot -> list of losses), ``blips`` (robot -> list) and ``leader``
    (:class:`LeaderSummary`: how far it got, and whether it stalled short of its route's end)."""

    run: Mapping[str, Any]
    wall_s: float | None
    bounds: Mapping[str, Mapping[str, float]]
    followers: Mapping[str, FollowerSummary]
    cascades: CascadeMetrics
    leader: LeaderSummary

    def to_dict(self) -> dict[str, Any]:
        return {
            "run": _jsonable(self.run),
            "wall_s": _jsonable(self.wall_s),
            "bounds": _jsonable(self.bounds),
            "followers": {k: _jsonable(v) for k, v in self.followers.items()},
            "cascades": _jsonable(self.cascades.to_dict()),
            "loss_intervals": {
                r: [iv.to_dict() for iv in ivs] for r, ivs in self.cascades.intervals.items()
            },
            "blips": {r: [b.to_dict() for b in bs] for r, bs in self.cascades.blips.items()},
            "leader": _jsonable(self.leader),
        }


def run_info(run: Run) -> dict[str, Any]:
    """The run's metadata as the summary reports it."""
    sc = run.scenario
    rec = run.run_record
    result = run.result or {}
    signum = result.get("interrupted")
    return {
        "log": str(run.path),
        "complete": run.complete,
        # False for a run cut short by a crash or a kill, its file salvaged (no result record)
        "run_ended": run.result is not None,
        # the spans a salvage lost to damaged chunks (s), inside a file that is complete again
        "lost": [span.text() for span in run.lost],
        # the spans of damaged chunks this read skipped (s): the file was not salvaged
        "damaged": [span.text() for span in run.damaged],
        "scenario": sc.get("name"),
        "world": sc.get("world"),
        "seed": rec.seed if rec.seed is not None else sc.get("seed"),
        "mode": rec.mode if rec.mode is not None else sc.get("mode"),
        "recovery": sc.get("recovery"),
        "duration_s": sc.get("duration_s"),
        "robots": len(run.robots),
        "formation": dict(run.metadata.get("formation", {})),
        "control_period_s": run.control_period_s,
        "versions": dict(rec.versions),
        "sim_s": result.get("sim_s"),
        "wall_s": result.get("wall_s"),
        "interrupted": signum,
        "signal": None if signum is None else signal_name(signum),
        "log_end_s": run.end_time_s,
    }


def summarize(
    run: Run | str | os.PathLike[str],
    window_s: float = 20.0,
    cascade_window_s: float = 5.0,
    blip_s: float = BLIP_S,
) -> RunSummary:
    """Everything summary.json reports, for every follower (see :class:`RunSummary`); blip_s
    (s): the blip threshold."""
    run = as_run(run)
    run.load()
    intervals = loss_intervals(run)
    followers = {r: follower_summary(run, r, window_s, intervals[r], blip_s) for r in run.followers}
    info = run_info(run)
    return RunSummary(
        run=info,
        wall_s=info["wall_s"],
        bounds={r: bounds(run.params_of(r)) for r in run.followers},
        followers=followers,
        cascades=cascade_metrics(run, cascade_window_s, intervals, blip_s),
        leader=leader_summary(run),
    )
