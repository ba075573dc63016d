"""User-facing errors: bad input is reported in one line and exits with status 2."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def one_line(text: str) -> str:
    """text with each character that is not printable (a newline, a tab, a NUL in a path)
    written as its escape, so that an error stays one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def cut(value, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters (an error line stays one short line); a
    tuple (a YAML list, as the validators hold it) is shown as the list it was written as."""
    text = repr(_lists(value))
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return " ".join(text.split())


def _lists(value):
    return [_lists(v) for v in value] if isinstance(value, tuple) else value


def counted(n: int, noun: str) -> str:
    """``n noun``, the noun in the plural (an added s) unless n is 1: '1 run', '8 runs'."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


_PACKAGE = str(Path(__file__).resolve().parent) + os.sep


def is_own_warning(filename: str) -> bool:
    """Whether a warning raised from ``filename`` is snakeform's own (its package folder's)."""
    return str(filename).startswith(_PACKAGE)


def first_line(message) -> str:
    """A warning's or an exception's message up to its first line break ('' for none)."""
    text = str(message)
    return text.splitlines()[0] if text else ""


def warning_line(command: str, message, category_name: str) -> str:
    """The one line snakeform prints for one of its own warnings: ``snakeform COMMAND:
    warning: ...``, its message's first line (the category's name for an empty one)."""
    text = first_line(message) if str(message) else category_name
    return f"snakeform {command}: warning: {one_line(text)}"


def warning_printer(command: str, fallback):
    """A ``warnings.showwarning`` that prints the warnings snakeform's own code raises as one
    line (:func:`warning_line`, as its errors are printed), and hands any other to
    ``fallback`` (Python's own form)."""

    def show(message, category, filename, lineno, file=None, line=None):
        if not is_own_warning(filename):
            return fallback(message, category, filename, lineno, file, line)
        try:
            print(warning_line(command, message, category.__name__), file=file or sys.stderr)
        except OSError:  # a closed stream, as Python's own printer allows
            pass

    show.snakeform = True
    return show


class SnakeformError(Exception):
    """An error the user can fix: bad arguments, files or parameters.

    The CLI prints ``str(error)`` on one line and exits with status 2, without a traceback.
    """

    exit_code = 2


class InputError(SnakeformError):
    """A bad value in an input file or argument.

    source: the file (or ``"--flag"`` for a CLI argument); field: the dotted path of the
    offending field inside it ('' when the whole file is at fault); reason: what is wrong.
    """

    def __init__(self, source: str | Path, field: str, reason: str):
        self.source = str(source)
        self.field = field
        self.reason = reason
        where = f"{self.source}: {field}" if field else self.source
        super().__init__(one_line(f"{where}: {reason}"))

    def __reduce__(self):  # pickled whole: raised in a worker process (the report's figures)
        return type(self), (self.source, self.field, self.reason)


class SweepError(SnakeformError):
    """A sweep cannot proceed (e.g. another sweep holds the out directory, Ray is missing)."""


def salvage_hint(path: str | Path, sim_s: float | None) -> str:
    """What recovers a log closed as it stands (a failed or torn write), up to sim_s (s)."""
    upto = "its whole chunks" if sim_s is None else f"the log up to t = {sim_s:.2f} s"
    return f"{upto} can be recovered with `snakeform salvage {path} FIXED.mcap`"


class OutputError(SnakeformError):
    """A file could not be written (a full disk, a vanished folder): one line naming the file
    and the cause; what was written up to ``sim_s`` (s) can be recovered with ``salvage``
    (None: the file could not be made, so there is nothing to recover)."""

    def __init__(self, path: str | Path, exc: OSError, sim_s: float | None):
        self.path = str(path)
        reason = (exc.strerror or str(exc)).lower()
        text = f"{self.path}: cannot write: {reason}"
        if sim_s is not None:
            text += f"; {salvage_hint(self.path, sim_s)}"
        super().__init__(one_line(text))
