"""``snakeform sweep SWEEP.yaml``: many seeded runs over a grid, on a process pool or Ray.

See :mod:`snakeform.sweep` for the sweep file and the outputs. Exit status: 0 when every run of
the sweep succeeded, 1 when some failed (they are recorded with their error and retried by the
next invocation), 2 on bad input, 130, 143 or 129 when interrupted by SIGINT, SIGTERM or
SIGHUP (finished runs are kept).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from snakeform.commands.args import (
    add_progress_arguments,
    path_arg,
    rate_hz,
    wants_progress,
    workers_count,
)
from snakeform.errors import counted, one_line


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", type=path_arg, help="sweep YAML file (see scenarios/sweeps/)")
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: a process pool on this machine (default); ray: Ray tasks",
    )
    p.add_argument(
        "--workers",
        type=workers_count,
        metavar="N",
        help="parallel runs (default: the cores available, and more is warned of on the local "
        "pool; with --address: the cluster's CPUs)",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="an existing Ray cluster to connect to, e.g. 10.0.0.5:6379 or auto "
        "(default: start a local Ray instance)",
    )
    p.add_argument(
        "--out",
        type=path_arg,
        metavar="DIR",
        help="output directory (default: sweeps/<sweep name>); re-running resumes",
    )
    p.add_argument(
        "--keep-logs", action="store_true", help="keep every run's MCAP log in DIR/logs/"
    )
    p.add_argument(
        "--scan-rate",
        type=rate_hz,
        metavar="HZ",
        help="with --keep-logs: log the lidar scans at HZ (default: every scan; 0: none)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into DIR even when it holds other files or another sweep's results "
        "(without it, only an empty DIR or this sweep's own, to resume)",
    )
    add_progress_arguments(p)


def main(args: argparse.Namespace) -> int:
    from snakeform.errors import InputError
    from snakeform.outputs import check_output_dir, safe_name
    from snakeform.sweep import load_sweep, run_sweep
    from snakeform.sweep.driver import (
        OUTPUT_PATTERNS,
        check_inputs_kept,
        check_options,
        default_workers,
        folder_owner,
    )

    check_options(args.backend, args.workers, args.address, args.keep_logs, args.scan_rate)
    sweep = load_sweep(args.sweep, progress=wants_progress(args))
    out = args.out or Path("sweeps") / safe_name(sweep.name, "sweep")
    owner = folder_owner(out) if out.is_dir() else None
    if owner and owner != sweep.name and not args.force:
        raise InputError(
            "--out",
            "",
            f"{out} holds the results of sweep {owner!r}; "
            f"pass --force to write {sweep.name!r} there",
        )
    copy = out / "sweep.yaml"
    if owner == sweep.name and copy.is_file() and not args.force:
        with contextlib.suppress(OSError):
            if copy.read_bytes() != sweep.path.read_bytes():
                raise InputError(
                    "--out",
                    "",
                    f"{out} holds the results of another version of sweep {sweep.name!r} (its "
                    f"sweep.yaml differs from {args.sweep}); pass --force to write this one "
                    "there (the runs both share are not run again)",
                )
    check_inputs_kept(out, sweep)
    # a sweep resumes in its own folder, which has files
    check_output_dir(out, "--out", force=args.force or owner is not None, names=OUTPUT_PATTERNS)
    cores = default_workers()  # after every check: bad input stays one line
    if args.backend == "local" and args.workers and args.workers > cores:
        print(
            f"snakeform sweep: warning: --workers {args.workers} runs up to {args.workers} "
            f"simulator processes at once on {cores} cores",
            file=sys.stderr,
        )
    summary = run_sweep(
        sweep,
        out,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        keep_logs=args.keep_logs,
        progress=wants_progress(args),
        scan_rate_hz=args.scan_rate,
    )
    # The process's CPU holds the local pool's workers, not Ray's: those are the runs' own.
    cpu = (
        f"{summary.runs_cpu_s:.1f} CPU s in the runs, {summary.cpu_s:.1f} in this process"
        if args.backend == "ray"
        else f"{summary.cpu_s:.1f} CPU s"
    )
    print(
        f"{one_line(sweep.name)}: {counted(summary.total, 'run')} "
        f"({counted(sweep.combinations, 'combination')} x {counted(len(sweep.seeds), 'seed')}); "
        f"{summary.skipped} already done, {summary.executed} run now "
        f"in {summary.wall_s:.1f} s ({cpu}); {summary.failed} failed"
    )
    results = one_line(str(summary.results_csv))
    print(f"results: {results}, {one_line(summary.results_parquet.name)}, summary.md")
    for plot in summary.plots:
        print(f"plot: {one_line(str(plot))}")
    for note in summary.notes:
        print(f"note: {note}")
    if summary.failed:
        print(f"failed runs: see the error column of {results}; re-run to retry")
        return 1
    return 0
