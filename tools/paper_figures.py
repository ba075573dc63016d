"""The figures docs/paper-reproduction.md gives for a run of scenarios/paper_two_rooms.yaml.

Prints, for robot_1 of each log: the report's figures (summary.json), Algorithm 1's active
intervals with the regions in each, the least measured rho_o with its time, the leader's
largest bearing (as the camera saw it, and true), the losses (times, durations, causes), when
the follower enters the empty room, and its true rho and alpha once settled there (10 s
after, to the end).

Run: .venv/bin/python tools/paper_figures.py LOG.mcap [LOG.mcap ...]
"""

from __future__ import annotations

import argparse
import math
from itertools import groupby

import numpy as np

from snakeform.analysis import Run, follower_series, loss_intervals, summarize

ROBOT = "robot_1"
# The follower is in the empty room once past x = 3 m, and settled there 10 s later, as
# tests/test_paper_reproduction.py judges it.
EMPTY_ROOM_X, SETTLE_S = 3.0, 10.0


def _runs(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """[start, end] times (s) of the runs of consecutive samples where ``on`` holds."""
    out, i = [], 0
    for value, group in groupby(on):
        n = len(list(group))
        if value:
            out.append((float(t[i]), float(t[i + n - 1])))
        i += n
    return out


def active_spans(s) -> list[tuple[float, float]]:
    """[start, end] (s) of each stretch of Algorithm 1 active (a region other than none) in a
    follower's series (:func:`snakeform.analysis.follower_series`)."""
    return _runs(s.ctrl_t, s.region != "none")


def nearest_obstacle(s) -> tuple[float, float]:
    """The least measured rho_o (m) in a follower's series and when it was measured (s)."""
    rho_o = np.where(np.isfinite(s.rho_o), s.rho_o, np.inf)
    k = int(np.argmin(rho_o))
    return float(rho_o[k]), float(s.ctrl_t[k])


def figures(path: str) -> list[str]:
    f = summarize(path).followers[ROBOT]
    s = follower_series(Run(path), ROBOT)
    tail = f.tail
    reacquire = f.reacquire_time_mean_s  # None: no loss was reacquired
    mean = "-" if reacquire is None else f"{reacquire:.2f} s"
    lines = [
        f"collisions {f.collisions}; max |v| {f.max_abs_v:.3f} m/s (raw {f.max_abs_v_raw:.3f}), "
        f"max |omega| {f.max_abs_omega:.3f} rad/s (raw {f.max_abs_omega_raw:.3f})",
        f"losses {f.loss_events}, recovered {f.recovered}, gave up {f.gave_up}; causes "
        f"{dict(f.loss_causes)}; blips {f.blips}; mean reacquire {mean}",
        f"tracking {100 * f.tracking_fraction:.1f} %, "
        f"inside (4) {100 * f.constraint_fraction:.1f} %",
        f"tail rho {tail.rho_min:.2f} to {tail.rho_max:.2f} m, alpha "
        f"{math.degrees(tail.alpha_min):.1f} to {math.degrees(tail.alpha_max):.1f} deg",
        f"min clearance {f.min_clearance:.3f} m",
    ]
    iv, iw = int(np.argmax(np.abs(s.cmd_v))), int(np.argmax(np.abs(s.cmd_omega)))
    lines.append(f"max |v| at {s.cmd_t[iv]:.1f} s, max |omega| at {s.cmd_t[iw]:.1f} s")
    rho_o, at = nearest_obstacle(s)
    lines.append(f"min rho_o {rho_o:.3f} m at {at:.1f} s")
    spans = active_spans(s)
    total = sum(b - a for a, b in spans)
    parts = []
    for a, b in spans:
        inside = (s.ctrl_t >= a) & (s.ctrl_t <= b)
        t_in, r_in = s.ctrl_t[inside], s.region[inside]
        regions = sorted(
            (x, f"{str(r).upper()} {x:.1f}-{y:.1f}")
            for r in dict.fromkeys(r_in)
            for x, y in _runs(t_in, r_in == r)
        )
        parts.append(f"{a:.1f} to {b:.1f} s ({', '.join(text for _, text in regions)})")
    lines.append(f"Algorithm 1 active: {', '.join(parts) or 'never'}; {total:.1f} s in all")
    seen = np.isfinite(s.det_alpha)
    if seen.any():
        j = int(np.argmax(np.where(seen, np.abs(s.det_alpha), -1.0)))
        peak = math.degrees(abs(s.det_alpha[j]))
        lines.append(f"largest bearing seen {peak:.1f} deg at {s.det_t[j]:.1f} s")
    k = int(np.argmax(np.abs(s.true_alpha)))
    lines.append(
        f"largest true bearing {math.degrees(abs(s.true_alpha[k])):.1f} deg at {s.t[k]:.1f} s"
    )
    for iv in loss_intervals(Run(path))[ROBOT]:
        end = "open" if iv.end_s is None else f"{iv.end_s:.2f}"
        kind = "blip" if iv.is_blip(f.blip_s) else "loss"
        lines.append(
            f"{kind} {iv.start_s:.2f} to {end} s ({iv.miss_s:.2f} s unseen), cause {iv.cause}, "
            f"states {'/'.join(iv.states)}"
        )
    past = np.nonzero(s.x > EMPTY_ROOM_X)[0]
    if past.size:
        t_in = s.t[past[0]]
        settled = s.t >= t_in + SETTLE_S
        rho, alpha = s.true_rho[settled], s.true_alpha[settled]
        lines.append(
            f"enters the empty room (x > {EMPTY_ROOM_X:g} m) at {t_in:.1f} s; settled: true rho "
            f"{rho.min():.3f} to {rho.max():.3f} m, "
            f"alpha {alpha.min():.3f} to {alpha.max():.3f} rad"
        )
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("logs", nargs="+")
    args = p.parse_args(argv)
    for path in args.logs:
        print(f"== {path}")
        for line in figures(path):
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
