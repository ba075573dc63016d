"""``snakeform run | probe | report | export | salvage | sweep | replay``.

Every subcommand lives in its own module and exposes ``add_arguments(parser)`` and
``main(args) -> int``. Errors the user can fix (:class:`~snakeform.errors.SnakeformError`) print
one line on stderr and exit with status 2; so do argparse's usage errors.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import warnings
from collections.abc import Iterator

from snakeform import __version__
from snakeform.errors import SnakeformError, one_line, warning_printer
from snakeform.log.signals import (
    Interrupted,
    graceful_signals,
    raised_by_signal,
    to_null,
)

# the commands that write what they read from a log
READERS = ("report", "export", "replay", "salvage")
SUBCOMMANDS = {
    "run": ("snakeform.commands.run", "run a scenario and write its MCAP log"),
    "probe": (
        "snakeform.commands.probe",
        "place a robot in a world and print what its sensors see",
    ),
    "sweep": ("snakeform.commands.sweep", "run a grid of seeded scenarios on a pool or Ray"),
    "report": ("snakeform.commands.report", "plots, summary.json and a table of a run's log"),
    "export": ("snakeform.commands.export", "export a log's topics to csv, parquet or npz"),
    "salvage": ("snakeform.commands.salvage", "rewrite the complete records of a cut log"),
    "replay": (
        "snakeform.commands.replay",
        "replay a log's measurements through a changed controller (open-loop)",
    ),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:
        """One line and exit status 2, as every other refusal (argparse would print its usage
        block first); the line says where the usage is."""
        sys.stderr.write(f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="snakeform",
        description="Decentralized leader-follower formations of Pioneer 3-AT robots in PyBullet.",
    )
    parser.add_argument("--version", action="version", version=f"snakeform {__version__}")
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subs.required = True
    for name, (module, help_text) in SUBCOMMANDS.items():
        mod = importlib.import_module(module)
        sp = subs.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(sp)
        sp.set_defaults(_main=mod.main, _parser=sp)
    return parser


class _Quiet:
    """A standard stream that goes quiet when its reader goes away. A write to a pipe whose
    reader has closed (``snakeform export ... | head -1``) points the stream's file descriptor
    at the null device and carries on, so the command finishes its work and its files, and
    exits with its own status, instead of stopping at a broken pipe.

    escape: each character of a line that is not printable is written as its escape
    (:func:`~snakeform.errors.one_line`), so that a path holding a terminal's control
    sequence is shown, not obeyed (stdout; stderr carries the progress bars' carriage
    returns, and its lines escape what they quote themselves)."""

    def __init__(self, stream, escape: bool = False) -> None:
        self._stream = stream
        self._escape = escape

    def write(self, text: str) -> int:
        if self._escape and not text.isprintable():
            text = "\n".join(map(one_line, text.split("\n")))
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._mute()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._mute()

    def _mute(self) -> None:
        to_null([self._stream.fileno()])

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _quiet_streams() -> Iterator[None]:
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Quiet(out, escape=True), _Quiet(err)
    try:
        yield
    finally:
        sys.stdout, sys.stderr = out, err


@contextlib.contextmanager
def _one_line_warnings(command: str):
    """Inside the block, snakeform's own warnings show as one line each, named by the command,
    as its errors are (:func:`~snakeform.errors.warning_printer`)."""
    original = warnings.showwarning
    warnings.showwarning = warning_printer(command, original)
    try:
        yield
    finally:
        warnings.showwarning = original


def main(argv: list[str] | None = None) -> int:
    with _quiet_streams():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:  # the commands' imports take a while: Ctrl-C during them is no traceback either
        parser = build_parser()
    except KeyboardInterrupt:
        print("snakeform: interrupted", file=sys.stderr)
        return 130
    args, extra = parser.parse_known_args(argv)
    if extra:  # named by the command they were given to, not by snakeform's own parser
        given = list(sys.argv[1:] if argv is None else argv)
        before = given[: given.index(args.command)] if args.command in given else []
        own = parser if any(x in before for x in extra) else args._parser
        own.error(f"unrecognized arguments: {' '.join(extra)}")
    # The readers' outputs: SIGTERM and SIGHUP stop them as Ctrl-C does, so that what they
    # had written goes again (outputs.output_dir); run and sweep handle signals themselves.
    stoppable = (
        graceful_signals(defer=False) if args.command in READERS else contextlib.nullcontext()
    )
    try:
        with stoppable, _one_line_warnings(args.command):
            return int(args._main(args) or 0)
    except SnakeformError as e:
        print(f"snakeform {args.command}: error: {one_line(str(e))}", file=sys.stderr)
        return e.exit_code
    except Interrupted as e:  # a signal in the set-up, a second one, or a sweep's: no traceback
        print(f"snakeform {args.command}: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print(f"snakeform {args.command}: interrupted", file=sys.stderr)
        return 130
    except SystemError as e:  # a signal's exception, raised inside a compiled kernel's call
        signalled = raised_by_signal(e)
        if signalled is None:
            raise
        print(f"snakeform {args.command}: {str(signalled) or 'interrupted'}", file=sys.stderr)
        return getattr(signalled, "exit_code", 130)
    except OSError as e:  # a file the checks could not foresee (a full disk, a lost mount)
        where = f"{e.filename}: " if e.filename else ""
        print(
            one_line(f"snakeform {args.command}: error: {where}{(e.strerror or str(e)).lower()}"),
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())
