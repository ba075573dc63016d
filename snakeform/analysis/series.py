"""Per-follower time series read from a run's tables: poses, the true rho and alpha of (2),
the controller's and the camera's records, the commands, and the true clearance."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from snakeform.analysis.run import Run


@dataclass(frozen=True)
class FollowerSeries:
    """What the report plots for one follower; times in s, lengths in m, angles in rad.

    Truth (``t``): the follower's true pose and body twist at the ticks where its
    predecessor's truth is logged too, and the true rho and alpha of (2) recomputed from the
    two true poses (distance between the reference points; bearing of the predecessor in the
    follower's base_link). Controller (``ctrl_t``): state, region, the measured nearest
    obstacle (rho_o, alpha_o; NaN: none), the measured rho and alpha fed to law (9) (NaN when
    not tracking). Commands (``cmd_t``): the saturated command sent to the drive and the raw one.
    Camera (``det_t``): visible, reason and the measured rho, alpha (NaN when not visible).
    """

    robot: str
    predecessor: str
    t: np.ndarray
    t_ns: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    true_rho: np.ndarray
    true_alpha: np.ndarray
    ctrl_t: np.ndarray
    ctrl_t_ns: np.ndarray
    state: np.ndarray
    region: np.ndarray
    rho_o: np.ndarray
    alpha_o: np.ndarray
    rho: np.ndarray
    alpha: np.ndarray
    cmd_t: np.ndarray
    cmd_v: np.ndarray
    cmd_omega: np.ndarray
    cmd_raw_v: np.ndarray
    cmd_raw_omega: np.ndarray
    det_t: np.ndarray
    visible: np.ndarray
    reason: np.ndarray
    det_rho: np.ndarray
    det_alpha: np.ndarray


def true_rho_alpha(
    xf: np.ndarray, yf: np.ndarray, thf: np.ndarray, xl: np.ndarray, yl: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's (2) from true poses: rho (m) between the follower (xf, yf, heading thf) and
    its leader (xl, yl), and the leader's bearing alpha (rad) in the follower's base_link."""
    dx, dy = xl - xf, yl - yf
    c, s = np.cos(thf), np.sin(thf)
    return np.hypot(dx, dy), np.arctan2(-s * dx + c * dy, c * dx + s * dy)


def follower_series(run: Run, robot: str) -> FollowerSeries:
    """The time series of one follower (see :class:`FollowerSeries`)."""
    pred = run.predecessor(robot)
    if pred is None:
        raise ValueError(f"{robot} is the leader, not a follower")
    tabs = run.tables(
        [f"/{robot}/truth", f"/{pred}/truth", f"/{robot}/controller", f"/{robot}/detection"]
        + [f"/{robot}/cmd"]
    )
    me, lead = tabs[f"/{robot}/truth"], tabs[f"/{pred}/truth"]
    _, i, j = np.intersect1d(
        me["time_ns"], lead["time_ns"], assume_unique=False, return_indices=True
    )
    xf, yf, thf = me["pose_x"][i], me["pose_y"][i], me["pose_theta"][i]
    rho, alpha = true_rho_alpha(xf, yf, thf, lead["pose_x"][j], lead["pose_y"][j])
    ctrl, det, cmd = (
        tabs[f"/{robot}/controller"],
        tabs[f"/{robot}/detection"],
        tabs[f"/{robot}/cmd"],
    )
    return FollowerSeries(
        robot=robot,
        predecessor=pred,
        t=me["time_s"][i],
        t_ns=me["time_ns"][i],
        x=xf,
        y=yf,
        theta=thf,
        v=me["twist_v"][i],
        omega=me["twist_omega"][i],
        true_rho=rho,
        true_alpha=alpha,
        ctrl_t=ctrl["time_s"],
        ctrl_t_ns=ctrl["time_ns"],
        state=ctrl["state"],
        region=ctrl["region"],
        rho_o=ctrl["rho_o"],
        alpha_o=ctrl["alpha_o"],
        rho=ctrl["rho"],
        alpha=ctrl["alpha"],
        cmd_t=cmd["time_s"],
        cmd_v=cmd["saturated_v"],
        cmd_omega=cmd["saturated_omega"],
        cmd_raw_v=cmd["raw_v"],
        cmd_raw_omega=cmd["raw_omega"],
        det_t=det["time_s"],
        visible=det["visible"],
        reason=det["reason"],
        det_rho=det["rho"],
        det_alpha=det["alpha"],
    )


def hold_weights(t: np.ndarray, period_s: float) -> np.ndarray:
    """How long each sample holds (s): until the next sample, and ``period_s`` for the last.
    The time fractions of the summary weight the samples by these."""
    t = np.asarray(t, dtype=float)
    if not len(t):
        return np.zeros(0)
    return np.append(np.diff(t), period_s)


def segments(t: np.ndarray, values: np.ndarray, period_s: float) -> list[tuple[float, float, Any]]:
    """Runs of equal values as (start_s, end_s, value); a sample holds until the next one."""
    out: list[tuple[float, float, Any]] = []
    n = len(t)
    if not n:
        return out
    vals = list(values)
    start = 0
    for k in range(1, n + 1):
        if k == n or vals[k] != vals[start]:
            end = float(t[k]) if k < n else float(t[-1]) + period_s
            out.append((float(t[start]), end, vals[start]))
            start = k
    return out


def rectangle_distance(
    px: np.ndarray,
    py: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    yaw: np.ndarray,
    length: float,
    width: float,
) -> np.ndarray:
    """Distance (m) from points (px, py) to rectangles of ``length`` x ``width`` (m) centred at
    (cx, cy) with heading yaw (rad); 0 inside."""
    dx, dy = px - cx, py - cy
    c, s = np.cos(yaw), np.sin(yaw)
    lx, ly = np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)
    return np.hypot(np.maximum(lx - 0.5 * length, 0.0), np.maximum(ly - 0.5 * width, 0.0))


@dataclass(frozen=True)
class Clearance:
    """True clearance of one robot at its truth ticks ``t_ns``, m, from its centre (the truth
    pose's point, base_link's origin): ``static`` to the nearest surface of the world's walls
    and obstacles (WorldGeometry.clearance_many; NaN without a world), ``robots`` to the
    nearest point of any other robot's footprint rectangle (true poses at the same tick,
    predecessor included; inf when alone), ``total`` the smaller of the two. ``lidar_view``
    leaves the predecessor out, as the follower's obstacle returns do while it tracks: the
    true counterpart of the measured rho_o."""

    t_ns: np.ndarray
    static: np.ndarray
    robots: np.ndarray
    total: np.ndarray
    lidar_view: np.ndarray


@dataclass(frozen=True)
class TruthGrid:
    """Every robot's true pose on one time axis: ``t_ns`` the sorted log times (ns) at which any
    robot's truth is logged, ``x``, ``y`` (m, ``world``) and ``theta`` (rad) one row per robot
    (the run's order), NaN where that robot has no truth at that time (its first row of a time
    logged twice)."""

    t_ns: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray


def truth_grid(run: Run) -> TruthGrid:
    """The run's :class:`TruthGrid`, made once per run."""

    def make() -> TruthGrid:
        truths = run.tables([f"/{r}/truth" for r in run.robots])
        tabs = [truths[f"/{r}/truth"] for r in run.robots]
        t_ns = np.unique(np.concatenate([tab["time_ns"] for tab in tabs]))
        grid = np.full((3, len(tabs), len(t_ns)), np.nan)
        for k, tab in enumerate(tabs):
            times, first = np.unique(tab["time_ns"], return_index=True)
            at = np.searchsorted(t_ns, times)
            for row, name in zip(grid, ("pose_x", "pose_y", "pose_theta"), strict=True):
                row[k, at] = tab[name][first]
        return TruthGrid(t_ns, *grid)

    return run.cached("truth_grid", make)


# The other robots whose distances one array holds at a time, which bounds a 100-chain's
# temporaries (robots x ticks) to a few MB.
_ROBOTS_PER_BLOCK = 16


def clearance(run: Run, robot: str) -> Clearance:
    """The true clearance of ``robot`` over its truth (see :class:`Clearance`), made once per
    run and robot (the summary's metrics and the robot's figure both read it). The other robots
    come from :func:`truth_grid`, a block of them per numpy call: one intersection of times per
    pair of robots made a 100-chain's report quadratic in Python calls."""
    return run.cached(("clearance", robot), lambda: _clearance(run, robot))


def _clearance(run: Run, robot: str) -> Clearance:
    me = run.table(f"/{robot}/truth")
    xy = np.column_stack([me["pose_x"], me["pose_y"]])
    world = run.world
    static = world.geometry.clearance_many(xy) if world is not None else np.full(len(me), np.nan)
    length, width = run.footprint
    grid = truth_grid(run)
    at = np.searchsorted(grid.t_ns, me["time_ns"])
    others = [k for k, r in enumerate(run.robots) if r != robot]
    pred = run.predecessor(robot)
    pred_k = run.robots.index(pred) if pred in run.robots else -1
    robots = np.full(len(me), np.inf)
    lidar = np.full(len(me), np.inf)
    for i in range(0, len(others), _ROBOTS_PER_BLOCK):
        block = others[i : i + _ROBOTS_PER_BLOCK]
        d = rectangle_distance(
            me["pose_x"],
            me["pose_y"],
            grid.x[block][:, at],
            grid.y[block][:, at],
            grid.theta[block][:, at],
            length,
            width,
        )
        d[np.isnan(d)] = np.inf  # a robot without truth at that tick is not there
        robots = np.minimum(robots, d.min(axis=0))
        seen = [j for j, k in enumerate(block) if k != pred_k]
        if seen:
            lidar = np.minimum(lidar, d[seen].min(axis=0))
    return Clearance(me["time_ns"], static, robots, np.fmin(static, robots), np.fmin(static, lidar))
