"""SIGINT, SIGTERM and SIGHUP as a stop request that the loop polls at a safe point (see
:mod:`snakeform.log.writer` for the pattern). SIGHUP too, so that a run whose terminal closes
finishes its log."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass


class Interrupted(BaseException):
    """Raised by :meth:`StopRequest.check` after SIGINT, SIGTERM or SIGHUP. Like
    KeyboardInterrupt it is not an Exception, so ``except Exception`` does not swallow it.
    exit_code is 128 + signum."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.exit_code = 128 + signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


class SignalInterrupt(Interrupted, KeyboardInterrupt):
    """Interrupted that is a KeyboardInterrupt too (a sweep's SIGTERM or SIGHUP,
    :mod:`snakeform.sweep`): code that stops on Ctrl-C stops on it alike, and the CLI exits
    128 + signum, naming it, as for any Interrupted."""


def raised_by_signal(exc: BaseException) -> BaseException | None:
    """The Interrupted or KeyboardInterrupt that ``exc`` is, or that it was raised from: a
    signal's handler that raises inside a call from compiled code (numba's dispatcher, its
    cache's unpickling) surfaces as a SystemError caused by it. None: no signal's."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Interrupted | KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def signal_name(signum: int) -> str:
    """``SIGINT`` for 2, ``SIGTERM`` for 15; ``signal N`` for a number without a name."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


@dataclass
class StopRequest:
    """Set by the handlers of :func:`graceful_signals`; polled by the loop.

    defer: while True the first signal only sets the request (the loop polls it at a safe
    point); while False (set-up, the spawn search) it raises Interrupted at once, since there
    is nothing to finish yet. The run loop switches it on while its log is open.
    """

    signum: int | None = None
    defer: bool = True

    def __call__(self) -> int | None:
        """The pending signal number, or None: usable as ``RunOptions.should_stop``."""
        return self.signum

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self) -> None:
        """Raise Interrupted if a signal arrived. Call it where stopping is safe."""
        if self.signum is not None:
            raise Interrupted(self.signum)


@contextlib.contextmanager
def graceful_signals(
    signums: Sequence[int] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP),
    defer: bool = True,
    interrupt: Callable[[int], BaseException] = Interrupted,
) -> Iterator[StopRequest]:
    """Turn the given signals into a :class:`StopRequest` for the duration of the block.

    The first signal only sets the request (when ``stop.defer``, see StopRequest); the loop
    raises it at its next ``check()``. A further signal while the request is pending raises
    ``interrupt(signum)`` (Interrupted) immediately. The previous handlers are restored on
    exit. Must be entered in the main thread (a Python rule).
    """
    stop = StopRequest(defer=defer)
    ttys = _terminals()

    def handler(signum: int, frame: object) -> None:
        if signum == signal.SIGHUP:
            _mute_hung_up(ttys)
        if stop.signum is not None or not stop.defer:
            stop.signum = stop.signum or signum
            raise interrupt(signum)
        stop.signum = signum

    def unraisable(info) -> None:
        # A handler's exception raised inside a ctypes callback (numba's, as it compiles) is
        # printed with its traceback and dropped; the request keeps the signal, said once.
        if not isinstance(info.exc_value, Interrupted | KeyboardInterrupt):
            hook(info)

    previous = {s: signal.signal(s, handler) for s in signums}
    hook, sys.unraisablehook = sys.unraisablehook, unraisable
    try:
        yield stop
    finally:
        sys.unraisablehook = hook
        for s, h in previous.items():
            signal.signal(s, h)


def _terminals() -> tuple[int, ...]:
    """The standard output and error file descriptors that are terminals."""
    return tuple(fd for fd in (1, 2) if os.isatty(fd))


def to_null(fds: Sequence[int]) -> None:
    """Point the file descriptors fds at the null device, for good: what is written to them
    from then on goes nowhere and succeeds (a reader or a terminal that went away)."""
    if not fds:
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(null, fd)
    finally:
        os.close(null)


def _mute_hung_up(fds: Sequence[int]) -> None:
    """Point those of fds that are no longer terminals (their terminal hung up) at the null
    device. A write to a hung-up terminal fails with EIO, which would make the closing lines of
    a run that finished its log an error, and its exit status 1 instead of 129; a SIGHUP sent
    while the terminal lives (``kill -HUP``) leaves the streams as they are."""
    to_null([fd for fd in fds if not os.isatty(fd)])
