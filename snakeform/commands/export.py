"""``snakeform export LOG --format csv|parquet|npz --out DIR [--topics ...] [--losses]``: one file
per topic, and with ``--losses`` the run's losses and blips.

Files are named after their topic (``/robot_1/truth`` -> ``robot_1.truth.csv``); the columns
are described in :mod:`snakeform.analysis`. A cut log is exported up to its last complete
chunk, with a one-line warning on stderr.
"""

from __future__ import annotations

import argparse

from snakeform.commands.args import (
    add_force_argument,
    add_log_argument,
    check_input_log,
    path_arg,
    positive_float,
    warnings_to_stderr,
)
from snakeform.errors import one_line


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_log_argument(p)
    p.add_argument(
        "--format",
        required=True,
        metavar="FMT",
        help="csv, parquet or npz",
    )
    p.add_argument("--out", type=path_arg, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help="only these topics (e.g. /robot_1/truth /events/typed); default: all",
    )
    p.add_argument(
        "--no-arrays",
        action="store_true",
        help="leave out array fields (the scans' ranges and intensities)",
    )
    p.add_argument(
        "--losses",
        action="store_true",
        help="also write losses.FMT and blips.FMT: the run's leader losses and blips",
    )
    p.add_argument(
        "--blip",
        type=positive_float,
        metavar="S",
        help="with --losses: a camera miss run shorter than S s is a blip (default 0.2)",
    )
    add_force_argument(p, "the files of an --out folder that already holds files")


def main(args: argparse.Namespace) -> int:
    from snakeform.analysis import BLIP_S
    from snakeform.analysis.export import export
    from snakeform.errors import InputError
    from snakeform.outputs import check_output_dir, writing_to

    if args.blip is not None and not args.losses:
        raise InputError("--blip", "", "is only used with --losses")
    check_input_log(args.log, "export")
    names = (f"*.{args.format}",)
    check_output_dir(args.out, "--out", args.force, inputs=(args.log,), names=names)

    with warnings_to_stderr("export"), writing_to(args.out):
        result = export(
            args.log,
            args.out,
            args.format,
            args.topics,
            arrays="drop" if args.no_arrays else "keep",
            losses=args.losses,
            blip_s=BLIP_S if args.blip is None else args.blip,
        )
    rows = sum(f.rows for f in result.files)
    width = max((len(f.path.name) for f in result.files), default=0)
    for f in result.files:
        print(f"  {f.path.name:<{width}}  {f.rows:>8} rows  ({f.topic})")
    cut = "" if result.complete else " (cut log: complete chunks only)"
    to = one_line(str(result.out_dir))
    print(f"wrote {len(result.files)} {result.format} files, {rows} rows, to {to}{cut}")
    return 0
