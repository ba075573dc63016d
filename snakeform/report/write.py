"""``snakeform report``: the paper-style plots, summary.json and the text table of one run.

Files written into the output folder:

- ``trajectories.png``: the world's footprints (walls, obstacles, light zones) and every
  robot's true path, the leader in green and the followers in red and other colours (Fig. 2b);
- ``robot_K_fig3.png``, one per follower, six panels as the paper's Fig. 3: (a) rho and (b)
  alpha against time, true (recomputed from the truth poses) and measured (camera frames that
  saw the leader), with the constraints (4) and the ultimate bounds of Theorem 1; (c) rho_o and
  (d) alpha_o, measured, with rho_o_safe, rho_o_sen and +/- alpha_od, beside the true
  clearance to walls, obstacles and the robots other than the leader (what the lidar should
  see while tracking); (e) v_F and (f) omega_F, the saturated command and the true
  body twist, with the input bounds (6). Leader losses are shaded;
- ``timeline.png``: per follower, the camera's detection reason and the controller's state
  over time, and the collisions;
- ``summary.json``: :meth:`snakeform.analysis.summary.RunSummary.to_dict`.

The figures are drawn by :mod:`snakeform.report.plots`, the table by :mod:`snakeform.report.text`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import orjson

from snakeform.analysis.events import BLIP_S
from snakeform.analysis.run import Run, as_run
from snakeform.analysis.summary import RunSummary, summarize
from snakeform.errors import InputError
from snakeform.report.plots import plot_follower, plot_timeline, plot_trajectories
from snakeform.report.text import text_table


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` produced: the summary, the files written and the text table."""

    summary: RunSummary
    files: tuple[Path, ...]
    table: str


def write_report(
    log: str | os.PathLike[str] | Run,
    out_dir: str | os.PathLike[str],
    *,
    window_s: float = 20.0,
    cascade_window_s: float = 5.0,
    blip_s: float = BLIP_S,
    plots: bool = True,
) -> ReportResult:
    """Write summary.json (and, with ``plots``, the PNGs) of a run's log into ``out_dir``.

    window_s: the tail window of the summary (s); cascade_window_s: W of the cascades (s);
    blip_s: a miss run shorter than this is a blip, not a loss (s).
    """
    run = as_run(log)
    summary = summarize(run, window_s, cascade_window_s, blip_s)  # reads the truth tables, once
    if not any(len(t) for t in run.tables([f"/{r}/truth" for r in run.robots]).values()):
        raise InputError(run.path, "", "no messages: the log records no tick, nothing to report")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    path = out / "summary.json"
    path.write_bytes(orjson.dumps(summary.to_dict(), option=orjson.OPT_INDENT_2) + b"\n")
    files.append(path)
    if plots:
        files.append(plot_trajectories(run, out / "trajectories.png"))
        for robot in run.followers:
            files.append(
                plot_follower(
                    run,
                    robot,
                    out / f"{robot}_fig3.png",
                    summary.cascades.intervals[robot],
                    summary.bounds[robot],
                )
            )
        if run.followers:
            files.append(plot_timeline(run, out / "timeline.png"))
    return ReportResult(summary, tuple(files), text_table(summary))
