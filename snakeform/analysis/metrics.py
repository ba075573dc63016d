"""The per-follower figures of summary.json: clearances, command extremes, losses, time
fractions, the tail of rho and alpha, and the bounds the report draws.

The constraint fraction is recomputed from the true poses, not read from the log's
``constraint_4_*`` events: those are written only by logs of recent runs, and their rho and
alpha come from another (scalar) computation, so reading them would change figures.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from snakeform.agents.params import FollowerParams, ultimate_bounds, within_constraints
from snakeform.analysis.events import (
    BLIP_S,
    SEEING_STATES,
    LossInterval,
    blips,
    collisions_of,
    events,
    loss_intervals,
    split_losses,
)
from snakeform.analysis.run import Run
from snakeform.analysis.series import FollowerSeries, clearance, follower_series, hold_weights


def _finite_min(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.min()) if len(a) else None


def _finite_max(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.max()) if len(a) else None


def _abs_max(a: np.ndarray) -> float | None:
    return _finite_max(np.abs(np.asarray(a, dtype=float)))


@dataclass(frozen=True)
class TailStats:
    """True rho (m) and alpha (rad) over the last ``window_s`` of a follower's truth
    (``t_start_s`` to ``t_end_s``), on the ticks where Theorem 1 makes its claim: tracking,
    with Algorithm 1 idle (region none) and no measured obstacle within rho_o_sen (controller
    rho_o null or > rho_o_sen); ``samples`` of them (None values when 0). Region TF holds
    until rho_o passes rho_o_sen by the hysteresis (paper note 49): those ticks, avoidance's,
    were counted, and a follower steering round an obstacle read as out of its ultimate set."""

    window_s: float
    t_start_s: float | None
    t_end_s: float | None
    samples: int
    rho_min: float | None
    rho_max: float | None
    alpha_min: float | None
    alpha_max: float | None


@dataclass(frozen=True)
class FollowerSummary:
    """The summary.json figures of one follower. Units: s, m, m/s, rad, rad/s.

    collisions: collision events involving it (see :func:`collisions_of`). min_rho_o: the
    least measured obstacle distance (controller rho_o; None if no obstacle was ever seen).
    min_clearance: the least TRUE clearance (see :class:`Clearance`: centre to the nearest
    surface of a wall, an obstacle or another robot's footprint), with its two parts
    min_clearance_static and min_clearance_robots. max_abs_v, max_abs_omega: of the saturated
    command sent to the drive (``/robot_K/cmd``); *_raw: before saturation; *_measured: of
    the true body twist. loss_events: leader_lost events that are not blips (their miss run
    lasted blip_s or more, or is still on); recovered: those ended by a leader_reacquired;
    gave_up: gave_up events. reacquire_time_*: over the recovered losses (None without any).
    blips: its camera's miss runs shorter than blip_s (s), declared as losses or not
    (:func:`~snakeform.analysis.events.blips`); loss_causes: cause -> number of losses.
    acquired_s: when it first saw its predecessor (the first controller sample out of state
    acquiring; None if it never did). tracking_fraction: time in state
    tracking or too_close (SEEING_STATES) / duration (controller
    samples weighted by :func:`hold_weights`); constraint_fraction: time with the true rho and
    alpha inside (4) / duration (truth samples, likewise). duration_s: of its truth.
    """

    robot: str
    predecessor: str
    collisions: int
    min_rho_o: float | None
    min_clearance: float | None
    min_clearance_static: float | None
    min_clearance_robots: float | None
    max_abs_v: float | None
    max_abs_omega: float | None
    max_abs_v_raw: float | None
    max_abs_omega_raw: float | None
    max_abs_v_measured: float | None
    max_abs_omega_measured: float | None
    loss_events: int
    recovered: int
    gave_up: int
    reacquire_time_mean_s: float | None
    reacquire_time_max_s: float | None
    acquired_s: float | None
    tracking_fraction: float | None
    constraint_fraction: float | None
    duration_s: float
    tail: TailStats
    blips: int = 0
    blip_s: float = BLIP_S
    loss_causes: Mapping[str, int] = field(default_factory=dict)


def tail_stats(s: FollowerSeries, params: FollowerParams, window_s: float = 20.0) -> TailStats:
    """See :class:`TailStats`."""
    if not window_s > 0:
        raise ValueError(f"window_s must be > 0, got {window_s}")
    if not len(s.t):
        return TailStats(window_s, None, None, 0, None, None, None, None)
    t_end = float(s.t[-1])
    t_start = max(float(s.t[0]), t_end - window_s)
    in_window = s.t >= t_end - window_s
    k = np.searchsorted(s.ctrl_t_ns, s.t_ns)
    has_ctrl = k < len(s.ctrl_t_ns)
    has_ctrl[has_ctrl] = s.ctrl_t_ns[k[has_ctrl]] == s.t_ns[has_ctrl]
    at = k[has_ctrl]  # each truth tick's controller tick
    clear = np.zeros(len(s.t), dtype=bool)
    clear[has_ctrl] = (  # a NaN rho_o (no obstacle) counts as clear
        (s.region[at] == "none") & (s.state[at] == "tracking") & ~(s.rho_o[at] <= params.rho_o_sen)
    )
    sel = in_window & clear
    n = int(sel.sum())
    if not n:
        return TailStats(window_s, t_start, t_end, 0, None, None, None, None)
    r, a = s.true_rho[sel], s.true_alpha[sel]
    return TailStats(
        window_s, t_start, t_end, n, float(r.min()), float(r.max()), float(a.min()), float(a.max())
    )


def follower_summary(
    run: Run,
    robot: str,
    window_s: float = 20.0,
    intervals: Sequence[LossInterval] | None = None,
    blip_s: float = BLIP_S,
) -> FollowerSummary:
    """The summary.json figures of one follower (see :class:`FollowerSummary`). intervals:
    its declared loss intervals (default: :func:`loss_intervals`)."""
    p = run.params_of(robot)
    s = follower_series(run, robot)
    evs = events(run)
    if intervals is None:
        intervals = loss_intervals(run)[robot]
    n_blips = len(blips(run, {robot: tuple(intervals)}, blip_s)[robot])
    intervals = split_losses(intervals, blip_s)[0]
    causes: dict[str, int] = {}
    for iv in intervals:
        causes[iv.cause] = causes.get(iv.cause, 0) + 1
    done = [iv.duration_s for iv in intervals if iv.duration_s is not None]
    period = run.control_period_s
    w_ctrl = hold_weights(s.ctrl_t, period)
    w_truth = hold_weights(s.t, period)
    inside = np.array(
        [within_constraints(r, a, p) for r, a in zip(s.true_rho, s.true_alpha, strict=True)],
        dtype=bool,
    )
    cl = clearance(run, robot)
    acquired = np.flatnonzero(s.state != "acquiring")
    return FollowerSummary(
        robot=robot,
        predecessor=s.predecessor,
        collisions=len(collisions_of(evs, robot)),
        min_rho_o=_finite_min(s.rho_o),
        min_clearance=_finite_min(cl.total),
        min_clearance_static=_finite_min(cl.static),
        min_clearance_robots=_finite_min(cl.robots),
        max_abs_v=_abs_max(s.cmd_v),
        max_abs_omega=_abs_max(s.cmd_omega),
        max_abs_v_raw=_abs_max(s.cmd_raw_v),
        max_abs_omega_raw=_abs_max(s.cmd_raw_omega),
        max_abs_v_measured=_abs_max(s.v),
        max_abs_omega_measured=_abs_max(s.omega),
        loss_events=len(intervals),
        recovered=len(done),
        gave_up=sum(1 for e in evs if e.kind == "gave_up" and e.robot == robot),
        reacquire_time_mean_s=float(np.mean(done)) if done else None,
        reacquire_time_max_s=float(np.max(done)) if done else None,
        acquired_s=float(s.ctrl_t[acquired[0]]) if len(acquired) else None,
        tracking_fraction=float(w_ctrl[np.isin(s.state, SEEING_STATES)].sum() / w_ctrl.sum())
        if len(w_ctrl)
        else None,
        constraint_fraction=float(w_truth[inside].sum() / w_truth.sum()) if len(w_truth) else None,
        duration_s=float(w_truth.sum()),
        tail=tail_stats(s, p, window_s),
        blips=n_blips,
        blip_s=blip_s,
        loss_causes=dict(sorted(causes.items())),
    )


def bounds(params: FollowerParams) -> dict[str, float]:
    """The lines the report draws: constraints (4), ultimate bounds (Theorem 1), the obstacle
    distances and the input bounds (6). m, rad, m/s, rad/s."""
    rho_lo, rho_hi, alpha_lo, alpha_hi = ultimate_bounds(params)
    return {
        "rho_min": params.rho_min,
        "rho_max": params.rho_max,
        "alpha_min": params.alpha_min,
        "alpha_max": params.alpha_max,
        "rho_d": params.rho_d,
        "alpha_d": params.alpha_d,
        "rho_ultimate_lo": rho_lo,
        "rho_ultimate_hi": rho_hi,
        "alpha_ultimate_lo": alpha_lo,
        "alpha_ultimate_hi": alpha_hi,
        "rho_o_safe": params.rho_o_safe,
        "rho_o_sen": params.rho_o_sen,
        "alpha_od": params.alpha_od,
        "v_max": params.v_max,
        "omega_max": params.omega_max,
    }


# The leader stays put while it keeps within STAY_M (m) of where it ends (turning in place, or
# creeping, as it waits for a robot in its way), and is stalled when it stays put this long (s)
# at the end of the log short of its route's end.
STAY_M, STALL_S = 0.3, 5.0


@dataclass(frozen=True)
class LeaderSummary:
    """How far the leader got: ``driven_m`` (m, its true path's length) of its route's
    ``route_m`` (m, one lap of a looping route), ``route_done`` (it ended within its waypoint
    tolerance of the route's end, having driven most of the route; False for a looping route),
    and ``still_from_s`` (s: the time from which it stayed within STAY_M of where it ended, to
    the end of the log). ``stalled``: it stayed put so for the last STALL_S or more, its route
    not done (a chain that blocks its leader, as in a deadlock, and no collision nor loss says
    so)."""

    driven_m: float
    route_m: float
    route_done: bool
    still_from_s: float
    stalled: bool


def leader_summary(run: Run) -> LeaderSummary:
    """See :class:`LeaderSummary`; from the leader's truth and the scenario's route."""
    leader = run.scenario.get("leader") or {}
    route = np.asarray(leader.get("route") or [], dtype=float).reshape(-1, 2)
    params = leader.get("params") or {}
    route_m = float(np.hypot(*np.diff(route, axis=0).T).sum()) if len(route) > 1 else 0.0
    truth = run.table(f"/{run.robots[0]}/truth")
    if not len(truth):
        return LeaderSummary(0.0, route_m, False, 0.0, False)
    x, y, t = truth["pose_x"], truth["pose_y"], truth["time_s"]
    driven = float(np.hypot(np.diff(x), np.diff(y)).sum())
    away = np.flatnonzero(np.hypot(x - x[-1], y - y[-1]) > STAY_M)
    still_from = float(t[away[-1] + 1]) if len(away) else float(t[0])
    tolerance = float(params.get("waypoint_tolerance", 0.25))
    at_end = len(route) > 0 and math.hypot(x[-1] - route[-1][0], y[-1] - route[-1][1]) <= tolerance
    done = bool(at_end and not params.get("loop", False) and driven >= 0.5 * route_m)
    stalled = not done and float(t[-1]) - still_from >= STALL_S
    return LeaderSummary(driven, route_m, done, still_from, stalled)
