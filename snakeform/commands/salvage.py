"""``snakeform salvage CUT.mcap OUT.mcap``: rewrite every complete record of a cut log."""

from __future__ import annotations

import argparse

from snakeform.commands.args import path_arg
from snakeform.errors import InputError, one_line


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("cut", type=path_arg, help="the cut (or damaged) MCAP log")
    p.add_argument("out", type=path_arg, help="the valid, indexed MCAP file to write")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")


def _t(ns: int | None) -> str:
    return "-" if ns is None else f"{ns / 1e9:.3f} s"


def main(args: argparse.Namespace) -> int:
    from snakeform.log.salvage import salvage
    from snakeform.log.scanner import open_mcap
    from snakeform.outputs import check_output_file, writing_to

    open_mcap(args.cut).close()
    if args.out.exists() and args.out.resolve() == args.cut.resolve():
        raise InputError("OUT", "", f"{args.out} is the input; salvage writes a new file")
    check_output_file(args.out, "OUT", args.force, ".mcap", inputs=(args.cut,))

    with writing_to(args.out):
        r = salvage(args.cut, args.out)
    if r.was_complete:
        state = "the input was complete (footer present); rewritten as is"
    else:
        state = f"the input stops at byte {r.stopped_at_byte} ({r.reason})"
    print(f"{one_line(str(r.input_path))}: {state}")
    print(
        f"recovered {r.messages_recovered} messages from {_t(r.first_log_time_ns)} to "
        f"{_t(r.last_log_time_ns)}, {r.channels_recovered} channels, {r.schemas_recovered} "
        f"schemas, {r.metadata_recovered} metadata records, {r.attachments_recovered} "
        "attachments"
    )
    for chunk in r.damaged_chunks:
        print(f"skipped a damaged chunk: {chunk}")
    if r.orphan_messages:
        print(f"dropped {r.orphan_messages} messages whose channel record was lost")
    print(f"wrote {one_line(str(r.output_path))}")
    return 0
