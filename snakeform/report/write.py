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
They are drawn in parallel, one forked process per core up to one per figure, after the log is
read: each figure is the same file as drawn alone (the test suite checks it).
"""

from __future__ import annotations

import multiprocessing
import os
import re
import signal
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson

from snakeform.analysis.events import BLIP_S
from snakeform.analysis.run import Run, as_run
from snakeform.analysis.summary import RunSummary, summarize
from snakeform.errors import InputError
from snakeform.outputs import output_dir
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
    workers: int | None = None,
) -> ReportResult:
    """Write summary.json (and, with ``plots``, the PNGs) of a run's log into ``out_dir``.

    window_s: the tail window of the summary (s); cascade_window_s: W of the cascades (s);
    blip_s: a miss run shorter than this is a blip, not a loss (s). workers: the processes
    that draw the figures (None: as :func:`draw_figures` picks; 1: this one, in turn).
    """
    run = as_run(log)
    summary = summarize(run, window_s, cascade_window_s, blip_s)  # reads the truth tables, once
    if not any(len(t) for t in run.tables([f"/{r}/truth" for r in run.robots]).values()):
        # truth in an encoding snakeform does not read is not 'no tick'
        foreign = [
            c
            for c in run.head.channels
            if c.topic.endswith("/truth") and c.topic not in run.topics and c.message_count
        ]
        if foreign:
            c = foreign[0]
            raise InputError(
                run.path,
                c.topic,
                f"cannot decode {c.message_encoding!r} messages of schema {c.schema_name!r}: "
                "nothing to report",
            )
        raise InputError(run.path, "", "no messages: the log records no tick, nothing to report")
    out = Path(out_dir)
    files = []
    figures: list[Path] = []
    jobs: list[_Job] = []
    if plots:
        figures = [out / "trajectories.png"]
        jobs = [(plot_trajectories, (run, figures[0]))]
        for robot in run.followers:
            figures.append(out / f"{robot}_fig3.png")
            intervals, bounds = summary.cascades.intervals[robot], summary.bounds[robot]
            jobs.append((plot_follower, (run, robot, figures[-1], intervals, bounds)))
        if run.followers:
            figures.append(out / "timeline.png")
            jobs.append((plot_timeline, (run, figures[-1])))
    # the figures first: values they cannot show stop the report before summary.json; a
    # report that stops (an error, a signal) leaves none of its files
    with output_dir(out):
        try:
            files += draw_figures(jobs, workers)
        except InputError:
            for path in figures:  # those --force was overwriting too
                path.unlink(missing_ok=True)
            raise
        path = out / "summary.json"
        path.write_bytes(orjson.dumps(summary.to_dict(), option=orjson.OPT_INDENT_2) + b"\n")
    files.insert(0, path)
    _warn_stale_figures(out, files)
    return ReportResult(summary, tuple(files), text_table(summary))


# The names of a report's figures, whichever formation it drew.
_FIGURE = re.compile(r"robot_\d+_fig3\.png|trajectories\.png|timeline\.png")
SHOWN_STALE = 4  # the stale figures a warning names


def _warn_stale_figures(out: Path, files: Sequence[Path]) -> None:
    """Warn of the report figures in out that this report did not write: an earlier report's,
    of a longer chain or with plots, which --force let this one write beside (never removed:
    they are the user's files)."""
    written = {p.name for p in files}
    try:
        stale = sorted(
            (n for n in os.listdir(out) if _FIGURE.fullmatch(n) and n not in written),
            key=lambda n: [int(x) if x.isdigit() else x for x in re.split(r"(\d+)", n)],
        )
    except OSError:
        return
    if stale:
        named = ", ".join(stale[:SHOWN_STALE]) + (", ..." if len(stale) > SHOWN_STALE else "")
        warnings.warn(
            f"{out} also holds {len(stale)} figure(s) of an earlier report that this one did not "
            f"draw ({named}); remove them, or report into a fresh --out",
            stacklevel=2,
        )


_Job = tuple[Callable[..., Path], tuple[Any, ...]]
# The jobs of the pool being run: set before it forks its workers, which inherit them (a Run's
# tables are not sent through a pipe).
_JOBS: Sequence[_Job] = ()


def _draw(index: int) -> Path:
    function, args = _JOBS[index]
    return function(*args)


def _ignore_interrupt() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def draw_figures(jobs: Sequence[_Job], workers: int | None = None) -> list[Path]:
    """Run each (plot function, its arguments) job; their files in the jobs' order.

    workers: the processes that draw them, forked from this one once the log is read (None:
    one per core this process may use, up to one per job). One process draws them here, in
    turn: when asked, on one core, in a daemonic process (a multiprocessing pool's worker)
    and where fork is not available.
    """
    n = len(jobs) if workers is None else workers
    if workers is None and hasattr(os, "sched_getaffinity"):
        n = min(n, len(os.sched_getaffinity(0)))
    can_fork = "fork" in multiprocessing.get_all_start_methods()
    if n <= 1 or len(jobs) <= 1 or not can_fork or multiprocessing.current_process().daemon:
        return [function(*args) for function, args in jobs]
    import matplotlib.figure  # noqa: F401  (imported once here, inherited by every worker)

    global _JOBS
    _JOBS = jobs
    context = multiprocessing.get_context("fork")
    pool = ProcessPoolExecutor(min(n, len(jobs)), mp_context=context, initializer=_ignore_interrupt)
    try:
        return list(pool.map(_draw, range(len(jobs))))
    finally:
        # After a failure or Ctrl-C, the figures not started are dropped; those being drawn
        # are finished, so that no file is left half written.
        pool.shutdown(cancel_futures=True)
        _JOBS = ()
