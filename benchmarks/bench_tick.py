"""Where a tick goes: the profile of a full run's tick at N = 10, with its log, in both modes.

``scenarios/two_rooms_door.yaml`` with N = 10 robots (9 followers: common.paper_chain), its
seed, sensors, controllers, collision monitor and the log with every scan, run by
:func:`snakeform.sim.run` as ``snakeform run`` runs it, in dynamic and in kinematic mode
(alternating rounds). Each phase is timed in the main thread's CPU time (``time.thread_time``)
by a wrapper around the call that does it:

- physics: ``Simulation.advance`` (dynamic: PyBullet's substeps; kinematic: the teleports and
  the collision pass);
- lidar: ``LidarArray.scan`` (the casts, the noise); sonar: ``SonarArray.ping``; camera: the
  followers' frames (``observe_many``); the planar scenes' update (``PlanarScene.update``, the
  robots' sections in the lidar's and the sonar's scenes); the rest of ``Simulation.sense``
  (odometry);
- controllers: ``Simulation.decide`` (measurements, the followers' and the leader's laws);
  the collision monitor: ``Team.guard``;
- the log on the main thread: ``RunLog.tick`` (the tick's messages and their records);
- the rest of the main thread's tick (states, drives, contacts, constraint monitors, the
  tick's record): the loop's main-thread CPU less the phases above;
- the log's worker thread (its chunks' compression and writing): the process's CPU less the
  main thread's, over the loop.

The loop is the span of run()'s ticks (``RunOptions.should_stop`` polled each tick; set-up and
the log's closing excluded). Figures are medians over the rounds, ms of CPU per tick, and each
phase's share of the tick's CPU (both threads). No target.

Prints markdown; writes benchmarks/out/tick.json. Run: python benchmarks/bench_tick.py [--quick]
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from bench_loop import TickClock
from common import alternate, figure, median, paper_chain, parse_args, publish, table

import snakeform.sim.loop as loop_module
from snakeform.log.runlog import RunLog
from snakeform.sensors.lidar import LidarArray
from snakeform.sensors.planar import PlanarScene
from snakeform.sensors.sonar import SonarArray
from snakeform.sim import RunOptions, run
from snakeform.sim.loop import Simulation
from snakeform.sim.team import Team

ROBOTS = 10
MODES = ("dynamic", "kinematic")
# (phase, owner, attribute): the calls timed; sense's own time is less the four inside it.
TIMED = (
    ("physics", Simulation, "advance"),
    ("lidar", LidarArray, "scan"),
    ("sonar", SonarArray, "ping"),
    ("camera", loop_module, "observe_many"),
    ("scenes", PlanarScene, "update"),
    ("sense", Simulation, "sense"),
    ("controllers", Simulation, "decide"),
    ("collision monitor", Team, "guard"),
    ("the log (main thread)", RunLog, "tick"),
)
INSIDE_SENSE = ("lidar", "sonar", "camera", "scenes")
ROWS = (
    ("physics", "physics: PyBullet's substeps (kinematic: teleports and the collision pass)"),
    ("lidar", "lidar (planar casts and noise, all robots)"),
    ("camera", "camera (all followers' frames)"),
    ("sonar", "sonar (all robots' rings)"),
    ("scenes", "planar scenes' update (robots' sections)"),
    ("odometry", "the rest of sensing (odometry)"),
    ("controllers", "controllers (measurements, followers, leader)"),
    ("collision monitor", "collision monitor"),
    ("the log (main thread)", "the log on the main thread (`RunLog.tick`)"),
    ("rest", "the rest of the main thread (states, drives, contacts, monitors, record)"),
    ("worker", "the log's worker thread (zstd, writing)"),
)


@contextlib.contextmanager
def _timed(spent: dict[str, float]) -> Iterator[None]:
    """Each TIMED call adds its main-thread CPU seconds to spent[phase] (nested calls count in
    both: sense holds the four inside it)."""
    saved = []
    clock = time.thread_time
    for phase, owner, name in TIMED:
        original = getattr(owner, name)
        saved.append((owner, name, original))

        def wrapper(*args, _f=original, _phase=phase, **kwargs):
            t0 = clock()
            try:
                return _f(*args, **kwargs)
            finally:
                spent[_phase] += clock() - t0

        setattr(owner, name, wrapper)
    try:
        yield
    finally:
        for owner, name, original in reversed(saved):
            setattr(owner, name, original)


def profile(scenario, log: Path) -> dict[str, float]:
    """ms of CPU per tick of each phase of ROWS, and the tick's total, of one logged run."""
    spent = dict.fromkeys((p for p, _, _ in TIMED), 0.0)
    clock = TickClock()
    with _timed(spent):
        run(scenario, RunOptions(out=log, should_stop=clock, overwrite=True))
    ticks = clock.polls - 1
    (_, p0, m0), (_, p1, m1) = clock.first, clock.last
    per_tick = {k: 1e3 * v / clock.polls for k, v in spent.items()}
    out = {k: per_tick[k] for k, _ in ROWS if k in per_tick}
    out["odometry"] = per_tick["sense"] - sum(per_tick[k] for k in INSIDE_SENSE)
    main = 1e3 * (m1 - m0) / ticks
    out["rest"] = main - sum(per_tick[k] for k in per_tick if k not in INSIDE_SENSE)
    out["worker"] = 1e3 * ((p1 - p0) - (m1 - m0)) / ticks
    out["total"] = 1e3 * (p1 - p0) / ticks
    return out


def main(argv=None) -> int:
    args = parse_args(__doc__.splitlines()[0], argv)
    rounds = 3 if args.quick else 5
    duration = 8.0 if args.quick else 15.0
    scenarios = {m: paper_chain(ROBOTS - 1, duration_s=duration, mode=m) for m in MODES}
    with tempfile.TemporaryDirectory(prefix="bench-tick-") as tmp:
        log = Path(tmp) / "run.mcap"
        run(paper_chain(ROBOTS - 1, duration_s=1.0, mode="kinematic"), RunOptions(out=log))
        got = alternate(
            {m: (lambda sc=sc: profile(sc, log)) for m, sc in scenarios.items()}, rounds
        )
    med = {m: {k: median([r[k] for r in got[m]]) for k in got[m][0]} for m in MODES}
    rows = []
    for key, label in (*ROWS, ("total", "total (both threads)")):
        row = [label]
        for m in MODES:
            ms = med[m][key]
            row += [ms, f"{100 * ms / med[m]['total']:.0f} %"]
        rows.append(row)
    figures = [
        figure(
            f"tick, N = {ROBOTS}, {m}, with the log (CPU of both threads)",
            med[m]["total"],
            "ms per tick",
            "median",
        )
        for m in MODES
    ]
    for m in MODES:
        log_ms = med[m]["the log (main thread)"] + med[m]["worker"]
        figures.append(
            figure(
                f"the log's share of the tick, N = {ROBOTS}, {m}",
                100 * log_ms / med[m]["total"],
                "%",
                "median",
            )
        )
    publish(
        "tick",
        f"Where a tick goes: N = {ROBOTS}, two_rooms_door, with the log",
        figures,
        [
            table(
                f"CPU ms per tick by phase (medians of {rounds} alternating rounds of "
                f"{duration:g} s)",
                ["phase", "dynamic, ms", "share", "kinematic, ms", "share"],
                rows,
            )
        ],
        params={"robots": ROBOTS, "duration_s": duration, "rounds": rounds, "quick": args.quick},
        notes=[
            f"scenarios/two_rooms_door.yaml, N = {ROBOTS} (9 followers), seed 1, sensors, "
            "controllers, the collision monitor and the log with every scan; each phase timed in "
            "the main thread's CPU by a wrapper around its call, the log's worker thread as the "
            "process's CPU less the main thread's; shares of the tick's CPU in both threads."
        ],
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
