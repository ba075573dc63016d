"""What the subcommands share: argument types, the log argument and warnings on stderr.

Each argument type raises :class:`argparse.ArgumentTypeError` with a one-line reason, which
argparse reports as a usage error (exit status 2).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

from snakeform.errors import InputError, warning_line
from snakeform.inputs import parse_yaml
from snakeform.ranges import INT_MAX, MAX_DURATION_S, MAX_EXTENT, MAX_HZ, MAX_ROBOTS, span


def positive_float(text: str) -> float:
    """An argparse type: a finite number of seconds in (0, MAX_DURATION_S]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not 0 < v <= MAX_DURATION_S:
        raise argparse.ArgumentTypeError(
            f"must be a number of seconds {span(0, MAX_DURATION_S, lo_open=True)}, got {text}"
        )
    return v


def finite_float(text: str) -> float:
    """An argparse type: a finite number of at most 1e4 in magnitude (m or degrees)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not -MAX_EXTENT <= v <= MAX_EXTENT:
        raise argparse.ArgumentTypeError(
            f"must be a finite number {span(-MAX_EXTENT, MAX_EXTENT)}, got {text}"
        )
    return v


def rate_hz(text: str) -> float:
    """An argparse type: a rate in Hz in [0, MAX_HZ] (0: never)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a rate in Hz, got {text!r}") from None
    if not 0 <= v <= MAX_HZ:
        raise argparse.ArgumentTypeError(f"must be a rate in Hz {span(0, MAX_HZ)}, got {text}")
    return v


def whole_number(minimum: int, maximum: int = INT_MAX) -> Callable[[str], int]:
    """An argparse type: a whole number in [minimum, maximum], with a one-line error
    otherwise (the default maximum: what a 64-bit integer holds)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text[:80]!r}") from None
        if not minimum <= v <= maximum:
            raise argparse.ArgumentTypeError(
                f"must be a whole number {span(minimum, maximum)}, got {text[:80]}"
            )
        return v

    return parse


non_negative_int = whole_number(0)
positive_int = whole_number(1)
followers = whole_number(0, MAX_ROBOTS - 1)  # formation.followers' own bounds
MAX_WORKERS = 10_000  # Ray refuses a local instance of more than 1e14 CPUs with a traceback
workers_count = whole_number(1, MAX_WORKERS)


def key_value(text: str) -> tuple[str, object]:
    """An argparse type: ``KEY=VALUE``, a dotted scenario key and a value read as YAML
    (``preset=paper``, ``follower.fixes=[]``)."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"must be KEY=VALUE, got {text[:80]!r}")
    try:
        return key, parse_yaml(value, "--set")
    except InputError as e:  # argparse names the flag itself
        where = f"{e.field}: " if e.field else ""
        raise argparse.ArgumentTypeError(f"{where}{e.reason}") from None


def path_arg(text: str) -> Path:
    """A path argument; an empty one is refused (``Path("")`` would read as ``.``)."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path")
    return Path(text)


def add_log_argument(p: argparse.ArgumentParser) -> None:
    """The positional LOG of the commands that read a run's MCAP log."""
    p.add_argument("log", type=path_arg, help="the run's MCAP log (a cut one works too)")


def check_input_log(path: Path, command: str) -> None:
    """Check the log a command reads before it writes anything, so that a bad one is named
    first: InputError for a missing, empty or non-MCAP file, for a snakeform topic whose
    channel names another schema than the one a run writes there (its readers would take the
    wrong columns) or has messages in an encoding snakeform does not decode, and for a metrics
    log (a sweep's, ``RunLog`` content ``metrics``), which holds too little for ``command``."""
    from snakeform.log import metadata as md
    from snakeform.log.reader import decodable, read_summary_info
    from snakeform.log.topics import schema_of

    info = read_summary_info(path, scan_cut=False)
    for c in info.channels:
        expected = schema_of(c.topic)
        if expected is not None and c.schema_name != expected:
            raise InputError(
                path,
                c.topic,
                f"has schema {c.schema_name or '(none)'!r}, where a snakeform log has {expected!r}",
            )
        if expected is not None and not decodable(c.message_encoding, c.schema_name):
            # report left such a channel out, and judged the run without it
            raise InputError(
                path, c.topic, f"cannot decode its {c.message_encoding!r} messages of {expected}"
            )
    meta = info.metadata.get(md.RUN, {})
    if md.run_from_metadata(meta).content == "metrics":
        raise InputError(
            path,
            f"metadata.{md.RUN}.content",
            f"is 'metrics': a sweep's log of only what its metrics read; 'snakeform {command}' "
            "needs a full log (snakeform run, or the sweep with --keep-logs)",
        )


def add_progress_arguments(p: argparse.ArgumentParser) -> None:
    """``--progress`` / ``--no-progress``: by default the bar draws only on a terminal."""
    bar = p.add_mutually_exclusive_group()
    bar.add_argument(
        "--progress", action="store_true", help="show the progress bar even when stderr is no tty"
    )
    bar.add_argument("--no-progress", action="store_true", help="no progress bar")


def wants_progress(args: argparse.Namespace) -> bool:
    """Whether to draw the bar: forced, refused, or (the default) when stderr is a terminal."""
    return args.progress or (not args.no_progress and sys.stderr.isatty())


def add_force_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--force``: overwrite ``what`` (without it the command refuses)."""
    p.add_argument("--force", action="store_true", help=f"overwrite {what}")


@contextlib.contextmanager
def warnings_to_stderr(command: str) -> Iterator[None]:
    """Print each distinct warning raised inside the block as one line on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            seen = set()
            for w in caught:
                if not issubclass(w.category, UserWarning):
                    continue
                line = warning_line(command, w.message, w.category.__name__)
                # A command that reads a damaged file in several passes (export --losses: its
                # tables, then its losses) is told of the damage once, by the first pass.
                key = getattr(w.message, "damage", line)
                if key not in seen:
                    seen.add(key)
                    print(line, file=sys.stderr)
