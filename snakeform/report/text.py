"""The short text table ``snakeform report`` prints."""

from __future__ import annotations

import math
from typing import Any

from snakeform.analysis.summary import RunSummary
from snakeform.errors import counted
from snakeform.log.signals import signal_name


def _f(x: Any, fmt: str) -> str:
    """x in format fmt; "-" for None, and no minus on a value that rounds to zero (-0.0)."""
    if x is None:
        return "-"
    out = format(x, fmt)
    try:
        zero = out.startswith("-") and float(out) == 0.0
    except ValueError:  # not a number's text
        zero = False
    return out[1:] if zero else out


def _log_state(run) -> str:
    """The log's state in a word or three: complete, CUT (no footer: read as it stands), or
    salvaged (a whole file, but its run never recorded its end: a crash or a kill cut it), and
    the spans a salvage lost to damaged chunks, or this read skipped."""
    if not run.get("complete"):
        return "CUT"
    state = "complete" if run.get("run_ended", True) else "salvaged, its run CUT,"
    lost, damaged = run.get("lost") or [], run.get("damaged") or []
    if lost:
        state = f"salvaged WITH GAPS (damaged chunks lost {_spans(lost)}), {state}"
    if damaged:
        state = f"DAMAGED (chunks skipped: {_spans(damaged)}), {state}"
    return state


def _spans(spans: list[str]) -> str:
    return ", ".join(spans[:3]) + (f" and {len(spans) - 3} more" if len(spans) > 3 else "")


def _stopped(run) -> str:
    """Where a signal stopped the run before its duration, in words ("" when none did)."""
    signum = run.get("interrupted")
    if signum is None:
        return ""
    at, of = _f(run.get("sim_s"), ".2f"), _f(run.get("duration_s"), "g")
    return f" (the run was stopped by {signal_name(signum)} at {at} of {of} s)"


def _all_tracking(c) -> str:
    """When every follower tracked again after the last loss, in words."""
    if c.all_tracking_after_s is not None:
        return f"all tracking again {c.all_tracking_after_s:.2f} s after the last loss"
    return "no loss" if not c.loss_events else "not all tracking again before the end"


def text_table(summary: RunSummary) -> str:
    """The short table ``snakeform report`` prints: one line per follower."""
    head = (
        f"{'follower':<9} {'coll':>4} {'min_rho_o':>9} {'min_clear':>9} {'max|v|':>6} "
        f"{'max|w|':>6} {'losses':>6} {'blips':>5} {'recov':>5} {'gaveup':>6} {'reacq_s':>7} "
        f"{'track%':>6} {'in(4)%':>6} {'tail rho [m]':>13} {'tail alpha [deg]':>16}"
    )
    lines = [head, "-" * len(head)]
    deg = 180.0 / math.pi
    for name, f in summary.followers.items():
        t = f.tail
        rho = f"{_f(t.rho_min, '.2f')}..{_f(t.rho_max, '.2f')}"
        alpha = (
            f"{_f(None if t.alpha_min is None else t.alpha_min * deg, '.1f')}.."
            f"{_f(None if t.alpha_max is None else t.alpha_max * deg, '.1f')}"
        )
        track = None if f.tracking_fraction is None else 100 * f.tracking_fraction
        inside = None if f.constraint_fraction is None else 100 * f.constraint_fraction
        lines.append(
            f"{name:<9} {f.collisions:>4} {_f(f.min_rho_o, '.3f'):>9} "
            f"{_f(f.min_clearance, '.3f'):>9} {_f(f.max_abs_v, '.3f'):>6} "
            f"{_f(f.max_abs_omega, '.3f'):>6} {f.loss_events:>6} {f.blips:>5} {f.recovered:>5} "
            f"{f.gave_up:>6} {_f(f.reacquire_time_mean_s, '.2f'):>7} {_f(track, '.1f'):>6} "
            f"{_f(inside, '.1f'):>6} {rho:>13} {alpha:>16}"
        )
    never = [name for name, f in summary.followers.items() if f.acquired_s is None]
    if never:
        lines.append(f"never saw its predecessor (state acquiring): {', '.join(never)}")
    c = summary.cascades
    run = summary.run
    lines.append("")
    lines.append(
        f"{run.get('scenario')}: {counted(run.get('robots') or 0, 'robot')}, "
        f"{run.get('mode')}, seed {run.get('seed')}; log {_log_state(run)} up to "
        f"{_f(run.get('log_end_s'), '.2f')} s{_stopped(run)}; wall {_f(summary.wall_s, '.1f')} s"
    )
    causes = ", ".join(f"{k} {v}" for k, v in sorted(c.loss_causes.items())) or "none"
    lines.append(f"losses (miss runs >= {c.blip_s:g} s) by cause: {causes}; blips {c.blip_count}")
    lines.append(
        f"causal cascades (W = {c.window_s:g} s): max depth {c.max_depth}, depths "
        f"{dict(sorted(c.depth_counts.items())) or '{}'}; coincident max depth "
        f"{c.coincident_max_depth}; {_all_tracking(c)}; collisions "
        f"{c.collisions}; gave up {c.gave_up}; survived {'yes' if c.survived else 'no'}"
    )
    lead = summary.leader
    if lead.stalled:  # no collision, loss or give-up says it: the formation stood still
        lines.append(
            f"leader STALLED: still from {lead.still_from_s:.1f} s to the end, short of its "
            f"route's end ({lead.driven_m:.1f} m driven of its {lead.route_m:.1f} m route)"
        )
    return "\n".join(lines)
