"""Which casts the planar scene runs: the compiled kernels (:mod:`~snakeform.sensors.planar_kernel`)
or numpy's (the reference, and the fallback where numba is missing).

``SNAKEFORM_PLANAR_KERNEL`` (environment): ``auto`` (default) casts with the kernels in scenes
of at least :data:`KERNEL_FROM_ROBOTS` robots and in runs of at least
:data:`KERNEL_FROM_ROBOT_TICKS` robot-ticks (robots times control ticks); ``numba`` always;
``numpy`` never. A scene that will use them loads them when it is built, so a run's set-up pays
the load, not its first tick. Read on every cast, so a test can switch between the two.
"""

from __future__ import annotations

import importlib
import os
import warnings

from snakeform.errors import InputError

KERNEL_ENV = "SNAKEFORM_PLANAR_KERNEL"  # auto (default) | numba | numpy: which casts run
# In auto, a scene of this many robots, or a run of this many robot-ticks, casts with the compiled
# kernels: loading them costs about 0.65 s of set-up per process (numba's import and the cached
# machine code), and they save 0.4 to 0.5 ms of CPU per robot per tick, so they pay back from
# about 1500 robot-ticks (docs/performance.md). From 6 robots a tick's casts are worth compiling
# however short the run, so that its ticks run at their speed.
KERNEL_FROM_ROBOTS = 6
KERNEL_FROM_ROBOT_TICKS = 2000
_MODULE: list = []  # [module or None], once imported


def kernel_module():
    """:mod:`snakeform.sensors.planar_kernel`, imported and its cached machine code loaded, or
    None where numba is missing."""
    if not _MODULE:
        try:
            planar_kernel = importlib.import_module("snakeform.sensors.planar_kernel")
        except ImportError:
            planar_kernel = None
        else:
            try:
                planar_kernel.warm_up()
            except OSError as exc:  # a full disk, a file-size limit: the run goes on uncached
                _uncached(planar_kernel)
                reason = (exc.strerror or str(exc)).lower()
                warnings.warn(
                    f"the compiled kernels' cache could not be written ({reason}): they are "
                    "compiled in memory for this run",
                    KernelCacheWarning,
                    stacklevel=2,
                )
                planar_kernel.warm_up()
        _MODULE.append(planar_kernel)
    return _MODULE[0]


class KernelCacheWarning(UserWarning):
    """numba could not write the kernels' machine code to its cache."""


def _uncached(planar_kernel) -> None:
    """Turn off numba's on-disk cache of every kernel (they then compile in memory)."""
    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    from snakeform.sensors import tick_kernel

    for module in (planar_kernel, tick_kernel):
        for obj in vars(module).values():
            if isinstance(obj, CPUDispatcher):
                obj._cache = NullCache()


def wants_kernel(robots: int, ticks: int | None = None) -> bool:
    """Whether a scene of this many robots, in a run of this many control ticks (None: not
    known), casts with the compiled kernels (``KERNEL_ENV``). Another value of the variable
    raises InputError naming it."""
    mode = os.environ.get(KERNEL_ENV, "auto")
    if mode not in ("auto", "numba", "numpy"):
        raise InputError("environment", KERNEL_ENV, f"expected auto, numba or numpy, got {mode!r}")
    if mode != "auto":
        return mode == "numba"
    long_run = ticks is not None and robots * ticks >= KERNEL_FROM_ROBOT_TICKS
    return robots >= KERNEL_FROM_ROBOTS or long_run


def loaded():
    """The kernels' module when a scene has loaded it and ``KERNEL_ENV`` is not ``numpy``, else
    None: for the work that follows the casts (the lidar's noise, the nearest obstacles), which
    runs compiled where the casts do."""
    if not _MODULE or os.environ.get(KERNEL_ENV, "auto") == "numpy":
        return None
    return _MODULE[0]
