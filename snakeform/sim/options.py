"""How a run is asked for and what it returns: :class:`RunOptions` and :class:`RunResult`
(:func:`snakeform.sim.run` takes the one and gives the other)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from snakeform.log.format import Compression
from snakeform.log.metadata import LogContent
from snakeform.log.signals import StopRequest
from snakeform.tick import Contact, TickRecord
from snakeform.types import RobotState


@dataclass(frozen=True, slots=True)
class RunOptions:
    """How to run a scenario (not what to simulate).

    out: the MCAP log to write (None: no log). gui: open PyBullet's window. progress: show a
    progress bar on stderr. sensors: simulate lidar, camera and odometry (off only for bare
    benchmarks of the drive). controllers: run the followers' controllers (off: followers hold
    still). should_stop: polled every tick; returning a signal number ends the run early and
    cleanly (the log is finished). stop: the CLI's signal state (log.signals.StopRequest):
    signals end the set-up at once, and are deferred to the next tick once the log is open;
    it is polled like should_stop. overwrite: replace an existing log (the CLI refuses one
    without --force before the run starts). tee: also given every tick's logged messages
    (the live view, :mod:`snakeform.log.live`). realtime: hold the run to the wall clock.
    observe: called with every tick's TickRecord, log or no log (a figure of a run too long
    to log, e.g. the give-ups of a 100-chain: tools/run_chains.py --no-log). scan_rate_hz: the
    scans' rate in the log, Hz (None: every scan; 0: none, e.g. a sweep's log read for metrics).
    log_compression: the log's chunk compression (``zstd``; ``lz4`` or ``none`` cost its
    writer thread less CPU for a bigger file: a sweep's log that is read once and deleted).
    log_content: ``full`` (every topic) or ``metrics`` (only what
    :func:`snakeform.analysis.run_metrics` reads, no scans: that same sweep's log).
    """

    out: Path | None = None
    gui: bool = False
    progress: bool = False
    sensors: bool = True
    controllers: bool = True
    should_stop: Callable[[], int | None] | None = None
    stop: StopRequest | None = None
    overwrite: bool = False
    tee: Callable[[int, list], None] | None = None
    realtime: bool = False
    observe: Callable[[TickRecord], None] | None = None
    scan_rate_hz: float | None = None
    log_compression: Compression = "zstd"
    log_content: LogContent = "full"


@dataclass(frozen=True, slots=True)
class RunResult:
    """The outcome of one run.

    sim_s, wall_s: simulated and wall-clock seconds; rtf = sim_s / wall_s. collisions: contacts
    that began during the run (a contact persisting over ticks counts once). interrupted: the
    signal number that stopped the run early, or None.
    """

    scenario: str
    seed: int
    mode: str
    robots: int
    ticks: int
    sim_s: float
    wall_s: float
    log_path: Path | None
    interrupted: int | None
    collisions: tuple[Contact, ...] = field(default=())
    final_states: tuple[RobotState, ...] = field(default=())

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf
