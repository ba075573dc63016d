"""The report's figures: the paths over the map (Fig. 2b), each follower's Fig. 3 and the
timeline of camera detections and controller states.

Matplotlib is used through its object API with the Agg canvas, so nothing global (the pyplot
state, the backend) is touched.
"""

from __future__ import annotations

import contextlib
import math
import os
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from snakeform.analysis.events import LossInterval, collisions_of, events
from snakeform.analysis.run import Run
from snakeform.analysis.series import clearance, follower_series, segments
from snakeform.errors import InputError
from snakeform.log.scene import FOLLOWER_COLOURS, LEADER_COLOUR, STATE_RGB, follower_colour
from snakeform.log.topics import robot_index

STATE_COLOURS = {
    k: "#" + "".join(f"{round(255 * c):02x}" for c in rgb)
    for k, rgb in STATE_RGB.items()
    if k != "leader"
}
# The camera's reasons, in colours apart from the states' (STATE_RGB, shared with the log's
# scene: its ambers, blue and purple), since the timeline's legend holds both.
REASON_COLOURS = {
    "ok": "#4daf4a",
    "out_of_range": "#a6761d",
    "out_of_fov": "#66c2a5",
    "occluded": "#525252",
    "dropout": "#d9d9d9",
    "blur": "#f781bf",
    "light": "#fff7a6",
}
DPI = 110
LIGHT_ZONE_COLOUR = "#ffe066"
# The bounds drawn on a follower's curves: in no robot's colour (FOLLOWER_COLOURS, the leader's),
# told apart by their line styles (constraints dashed, ultimate sets dotted).
BOUND_COLOUR = "black"
# The follower figure's margins and gaps (fractions of its 12 x 10 in).
FOLLOWER_GRID = dict(left=0.065, right=0.99, bottom=0.055, top=0.97, wspace=0.17, hspace=0.16)
# Its panels' titles at a set height: placed automatically, each draw measured every tick label
# of the panel (a third of drawing the figure) to clear top ticks that these panels do not have.
_TITLE = dict(y=1.0)


def _figure(width: float, height: float, constrained: bool = True):
    """A figure of width x height inches; constrained: laid out by matplotlib's constrained
    layout (else the caller places its axes)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=DPI, layout="constrained" if constrained else None)


def save_png(fig, path: Path, source: str | Path, dpi: int = DPI) -> Path:
    """Write ``fig`` as a PNG at ``path``, through a file beside it that replaces it whole.
    InputError naming ``source`` (the log) and the figure when the log's values are beyond
    what a figure can show (a pose of 1e308 m: matplotlib's transforms turn singular, or its
    ticks overflow); no half-made file is left, and a file at ``path`` before is kept."""
    partial = path.with_name(f".{path.name}.partial")
    try:
        with drawable(path, source):
            fig.savefig(partial, format="png", dpi=dpi)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


@contextlib.contextmanager
def drawable(path: Path, source: str | Path) -> Iterator[None]:
    """Inside the block, numpy's and matplotlib's failures at values no figure can show (an
    overflow, a singular transform, an infinite axis limit) are an InputError naming
    ``source`` and the figure at ``path`` (which the block has not written: save_png writes
    it whole or not at all)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            yield
    except (ArithmeticError, ValueError, np.linalg.LinAlgError, RuntimeWarning) as exc:
        raise InputError(
            source,
            path.name,
            f"cannot be drawn: the log's values are beyond what a figure shows "
            f"({type(exc).__name__}: {exc})",
        ) from None


# --- trajectories ------------------------------------------------------------------------------


# A map more than this much longer than the paths in a direction is cropped to them there.
CROP_RATIO = 4.0
# A map flatter than this (height / width: a long hall's full length) is drawn with y
# stretched to it, named on the axis: drawn to scale, its axes were a strip too thin to read.
MIN_MAP_ASPECT = 0.15
# Followers beyond which the map shades them by index (a colour bar) rather than listing each.
LISTED_FOLLOWERS = len(FOLLOWER_COLOURS)


def _view(paths: Sequence[tuple[np.ndarray, np.ndarray]], floor) -> tuple[float, ...]:
    """The map's extent (xmin, xmax, ymin, ymax, m): in each direction the floor's, or the
    paths' box with a margin where the floor is more than CROP_RATIO times longer (a 400 m hall
    and a short run). Each side of the box is at least half its longer one, so a straight
    path keeps the map around it."""
    if not paths:
        return (-1.0, 1.0, -1.0, 1.0) if floor is None else (floor[0], floor[2], floor[1], floor[3])
    xs = np.concatenate([x for x, _ in paths])
    ys = np.concatenate([y for _, y in paths])
    centre = np.array([xs.max() + xs.min(), ys.max() + ys.min()]) / 2.0
    span = np.array([np.ptp(xs), np.ptp(ys)])
    span = np.maximum(span + 2.0 * max(2.0, 0.1 * span.max()), span.max() / 2.0)
    out = []
    for d in (0, 1):
        lo, hi = centre[d] - span[d] / 2.0, centre[d] + span[d] / 2.0
        if floor is not None:
            f_lo, f_hi = floor[d], floor[d + 2]
            if f_hi - f_lo <= CROP_RATIO * span[d]:
                lo, hi = f_lo, f_hi
            else:
                lo, hi = max(lo, f_lo), min(hi, f_hi)
        out += [lo, hi]
    return tuple(out)


def map_stretch(aspect: float) -> float:
    """How much larger y is drawn than x on a map of this height / width: 1 (to scale) down to
    MIN_MAP_ASPECT, then what brings it up to MIN_MAP_ASPECT."""
    return max(1.0, MIN_MAP_ASPECT / max(aspect, 1e-9))


def plot_trajectories(run: Run, path: Path) -> Path:
    """Fig. 2b: the map and every robot's true path. The figure takes the map's proportions;
    a map much larger than the paths is cropped to them (CROP_RATIO), one flatter than
    MIN_MAP_ASPECT has its y stretched (said on the axis); more than
    LISTED_FOLLOWERS followers are shaded by index with a colour bar, not listed."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Patch

    world = run.world
    truths = run.tables([f"/{r}/truth" for r in run.robots])
    drawn = [(k, r, truths[f"/{r}/truth"]) for k, r in enumerate(run.robots)]
    drawn = [(k, r, tab) for k, r, tab in drawn if len(tab)]
    floor = world.floor_bounds if world is not None else None
    with drawable(path, run.path):
        x0, x1, y0, y1 = _view([(tab["pose_x"], tab["pose_y"]) for _, _, tab in drawn], floor)
    followers = len(run.robots) - 1
    shaded = followers > LISTED_FOLLOWERS
    # The axes get about 8.2 of the figure's 10 in beside the legend; the title, the labels
    # (and the colour bar) take the rest of its height.
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    stretch = map_stretch(aspect)
    fig = _figure(10.0, min(max(8.2 * aspect * stretch + 1.0 + 1.0 * shaded, 2.6), 9.0))
    ax = fig.add_subplot()
    handles = []
    if world is not None:
        xmin, ymin, xmax, ymax = floor
        ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin], color="0.6", lw=0.8)
        for zone in world.light_zones:
            xs, ys = zip(*zone.polygon, strict=True)
            ax.fill(xs, ys, color=LIGHT_ZONE_COLOUR, alpha=0.35, lw=0)
        if world.light_zones:
            handles.append(Patch(color=LIGHT_ZONE_COLOUR, alpha=0.35, label="light zone"))
        for label, poly in world.geometry.footprints().items():
            xs, ys = poly.exterior.xy
            wall = label.startswith("walls")
            ax.fill(xs, ys, color="0.25" if wall else "0.55", lw=0)
    cmap, norm = colormaps["viridis"], Normalize(1, max(followers, 2))
    evs = events(run)
    for k, robot, tab in drawn:
        if k == 0:
            colour = LEADER_COLOUR
        else:
            colour = cmap(norm(k)) if shaded else follower_colour(k)
        name = f"{robot} (leader)" if k == 0 else robot
        x, y = tab["pose_x"], tab["pose_y"]
        line = ax.plot(x, y, color=colour, lw=1.4 if k == 0 else 1.1, label=name)[0]
        if k == 0 or not shaded:
            handles.append(line)
        ax.plot(x[:1], y[:1], "o", color=colour, ms=5)
        ax.plot(x[-1:], y[-1:], ">", color=colour, ms=6)
        for e in collisions_of(evs, robot):
            if e.robot != robot:
                continue
            i = min(int(np.searchsorted(tab["time_s"], e.t)), len(tab) - 1)
            ax.plot(x[i], y[i], "x", color="black", ms=9, mew=2)
    with drawable(path, run.path):
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    ax.set_aspect(stretch)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]" if stretch == 1.0 else f"y [m], stretched {stretch:.3g}x")
    title = run.scenario.get("name") or run.path.stem
    ax.set_title(f"{title}: paths over the map (o start, > end, x collision)")
    if shaded:
        bar = fig.colorbar(ScalarMappable(norm, cmap), ax=ax, location="bottom", shrink=0.6)
        bar.set_label("follower (robot_K)")
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save_png(fig, path, run.path)


# --- Fig. 3 per follower -----------------------------------------------------------------------


def _shade_losses(ax, intervals: Sequence[LossInterval], t_end: float) -> None:
    """The leader losses as vertical bands over the panel's height: one collection, since an
    ``axvspan`` per loss (hundreds in a long run) made layout and drawing most of a report."""
    from matplotlib.collections import PolyCollection

    if not intervals:
        return
    bands = []
    for iv in intervals:
        a = iv.start_s
        b = max(t_end if iv.end_s is None else iv.end_s, a + 1e-3)
        bands.append(((a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)))
    shade = PolyCollection(
        bands, facecolors="#f2bf1a", alpha=0.25, linewidths=0, transform=ax.get_xaxis_transform()
    )
    ax.add_collection(shade, autolim=False)


def _bounds(ax, lo: float, hi: float, colour: str, style: str, label: str, scale: float = 1.0):
    ax.axhline(lo * scale, color=colour, ls=style, lw=1.0, label=label)
    ax.axhline(hi * scale, color=colour, ls=style, lw=1.0)


def plot_follower(
    run: Run,
    robot: str,
    path: Path,
    intervals: Sequence[LossInterval],
    b: Mapping[str, float],
) -> Path:
    """Fig. 3 (a)-(f) for one follower."""
    s = follower_series(run, robot)
    cl = clearance(run, robot)
    deg = 180.0 / math.pi
    t_end = float(s.t[-1]) if len(s.t) else 0.0
    # A fixed grid: the constrained layout was 40 % of drawing each follower's figure, which a
    # report draws once per follower.
    fig = _figure(12.0, 10.0, constrained=False)
    axes = fig.subplots(3, 2, sharex=True)
    fig.subplots_adjust(**FOLLOWER_GRID)
    (a_rho, a_alpha), (a_rho_o, a_alpha_o), (a_v, a_w) = axes
    seen = s.visible.astype(bool)
    colour = follower_colour(robot_index(robot))

    a_rho.plot(s.det_t[seen], s.det_rho[seen], ".", color="0.45", ms=1.0, label="camera")
    a_rho.plot(s.t, s.true_rho, color=colour, lw=1.1, label="rho (true)")
    _bounds(a_rho, b["rho_min"], b["rho_max"], BOUND_COLOUR, "--", "constraints (4)")
    _bounds(a_rho, b["rho_ultimate_lo"], b["rho_ultimate_hi"], BOUND_COLOUR, ":", "ultimate bounds")
    a_rho.set_ylabel("rho [m]")
    a_rho.set_title(f"(a) {robot}: distance to {s.predecessor}", **_TITLE)

    a_alpha.plot(s.det_t[seen], s.det_alpha[seen] * deg, ".", color="0.45", ms=1.0, label="camera")
    a_alpha.plot(s.t, s.true_alpha * deg, color=colour, lw=1.1, label="alpha (true)")
    _bounds(a_alpha, b["alpha_min"], b["alpha_max"], BOUND_COLOUR, "--", "constraints (4)", deg)
    _bounds(
        a_alpha,
        b["alpha_ultimate_lo"],
        b["alpha_ultimate_hi"],
        BOUND_COLOUR,
        ":",
        "ultimate bounds",
        deg,
    )
    a_alpha.set_ylabel("alpha [deg]")
    a_alpha.set_title(f"(b) bearing of {s.predecessor}", **_TITLE)

    top = max(2.0 * b["rho_o_sen"], float(np.nanmax(s.rho_o)) if np.isfinite(s.rho_o).any() else 0)
    top = min(top, 4.0 * b["rho_o_sen"])
    # What the lidar should see: the world and the robots but the predecessor (a tree's
    # siblings, the robot behind). Where it stays above the panel, it is not listed.
    view = cl.lidar_view
    if len(cl.t_ns) and (view <= top).any():
        label = "true clearance (world, other robots)"
        a_rho_o.plot(cl.t_ns / 1e9, view, color="0.6", lw=0.8, label=label)
    a_rho_o.plot(s.ctrl_t, s.rho_o, color=colour, lw=1.1, label="rho_o (lidar)")
    a_rho_o.axhline(b["rho_o_safe"], color=BOUND_COLOUR, ls="--", lw=1.0, label="rho_o_safe")
    a_rho_o.axhline(b["rho_o_sen"], color=BOUND_COLOUR, ls="-.", lw=1.0, label="rho_o_sen")
    a_rho_o.set_ylim(0.0, top)
    a_rho_o.set_ylabel("rho_o [m]")
    a_rho_o.set_title("(c) nearest obstacle distance", **_TITLE)

    a_alpha_o.plot(s.ctrl_t, s.alpha_o * deg, color=colour, lw=1.1, label="alpha_o (lidar)")
    _bounds(a_alpha_o, -b["alpha_od"], b["alpha_od"], BOUND_COLOUR, "--", "+/- alpha_od", deg)
    a_alpha_o.set_ylabel("alpha_o [deg]")
    a_alpha_o.set_title("(d) nearest obstacle bearing", **_TITLE)

    a_v.plot(s.t, s.v, color="0.6", lw=0.8, label="v (true)")
    a_v.plot(s.cmd_t, s.cmd_v, color=colour, lw=1.1, label="v_F (command)")
    _bounds(a_v, -b["v_max"], b["v_max"], BOUND_COLOUR, "--", "input bounds (6)")
    a_v.set_ylabel("v_F [m/s]")
    a_v.set_title("(e) forward speed", **_TITLE)

    a_w.plot(s.t, s.omega, color="0.6", lw=0.8, label="omega (true)")
    a_w.plot(s.cmd_t, s.cmd_omega, color=colour, lw=1.1, label="omega_F (command)")
    _bounds(a_w, -b["omega_max"], b["omega_max"], BOUND_COLOUR, "--", "input bounds (6)")
    a_w.set_ylabel("omega_F [rad/s]")
    a_w.set_title("(f) yaw rate", **_TITLE)

    for ax in axes.flat:
        _shade_losses(ax, intervals, t_end)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s] (shaded: leader lost)")
    return save_png(fig, path, run.path)


# --- timeline ---------------------------------------------------------------------------------


def plot_timeline(run: Run, path: Path) -> Path:
    """Per follower: the camera's reason and the controller's state over time."""
    from matplotlib.patches import Patch

    followers = run.followers
    fig = _figure(12.0, 1.2 + 0.9 * max(1, len(followers)))
    ax = fig.add_subplot()
    period = run.control_period_s
    evs = events(run)
    labels, ticks = [], []
    for n, robot in enumerate(followers):
        tabs = run.tables([f"/{robot}/detection", f"/{robot}/controller"])
        det, ctrl = tabs[f"/{robot}/detection"], tabs[f"/{robot}/controller"]
        base = 2.0 * (len(followers) - 1 - n)
        lanes = (
            (base + 1.0, det["time_s"], det["reason"], REASON_COLOURS, "camera"),
            (base + 0.0, ctrl["time_s"], ctrl["state"], STATE_COLOURS, "state"),
        )
        for y, t, values, palette, lane in lanes:
            by_value: dict[str, list[tuple[float, float]]] = {}
            for start, end, value in segments(t, values, period):
                by_value.setdefault(str(value), []).append((start, end - start))
            for value, spans in by_value.items():
                ax.broken_barh(spans, (y + 0.1, 0.8), color=palette.get(value, "0.8"), lw=0)
            labels.append(f"{robot} {lane}")
            ticks.append(y + 0.5)
        for e in collisions_of(evs, robot):
            ax.plot([e.t, e.t], [base, base + 2.0], color="k", lw=1.5)
    ax.set_yticks(ticks, labels, fontsize=8)
    ax.set_xlabel("t [s] (black bars: collisions)")
    ax.set_title("camera detections and controller states")
    handles = [Patch(color=c, label=f"camera: {k}") for k, c in REASON_COLOURS.items()]
    handles += [Patch(color=c, label=f"state: {k}") for k, c in STATE_COLOURS.items()]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ax.set_xlim(left=0.0)
    ax.set_ylim(0.0, 2.0 * max(1, len(followers)))  # the lanes, without autoscale's blank bands
    return save_png(fig, path, run.path)
