"""``snakeform report LOG --out DIR``: paper-style plots, summary.json and a text table.

See :mod:`snakeform.report` for the files and :mod:`snakeform.analysis` for the figures. A
cut log is reported up to its last complete chunk, with a one-line warning on stderr.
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
        "--out",
        type=path_arg,
        metavar="DIR",
        help="output folder (default: the log's path without .mcap, plus -report)",
    )
    p.add_argument(
        "--window",
        type=positive_float,
        default=20.0,
        metavar="S",
        help="tail window of the summary's rho/alpha bounds, s (default 20)",
    )
    p.add_argument(
        "--cascade-window",
        type=positive_float,
        default=5.0,
        metavar="S",
        help="W: a loss joins its predecessor's cascade within W s of its end (default 5)",
    )
    p.add_argument(
        "--blip",
        type=positive_float,
        default=0.2,
        metavar="S",
        help="a camera miss run shorter than S s is a blip, not a loss (default 0.2)",
    )
    p.add_argument("--no-plots", action="store_true", help="write summary.json only")
    add_force_argument(p, "the files of an --out folder that already holds files")


REPORT_FILES = ("summary.json", "*.png")
"""What a report writes in its folder (the figures' names follow the formation)."""


def main(args: argparse.Namespace) -> int:
    from snakeform.outputs import check_output_dir, writing_to
    from snakeform.report.write import write_report

    out = args.out or args.log.with_name(args.log.stem + "-report")
    check_input_log(args.log, "report")  # the input first: a bad log is named before --out
    check_output_dir(out, "--out", args.force, inputs=(args.log,), names=REPORT_FILES)
    with warnings_to_stderr("report"), writing_to(out):
        result = write_report(
            args.log,
            out,
            window_s=args.window,
            cascade_window_s=args.cascade_window,
            blip_s=args.blip,
            plots=not args.no_plots,
        )
    print(result.table)
    print(f"wrote {_listed([p.name for p in result.files])} to {one_line(str(out))}")
    return 0


LISTED_FILES = 6  # a long chain's report writes a figure per follower: the line names a few


def _listed(names: list[str]) -> str:
    """The files' names, or for many the first and last few and how many in all."""
    if len(names) <= LISTED_FILES:
        return ", ".join(names)
    head, tail = names[: LISTED_FILES - 2], names[-2:]
    return f"{len(names)} files: {', '.join(head)}, ..., {', '.join(tail)}"
