"""The MCAP log's costs: logging overhead, bytes per robot-minute, export speed and memory.

1. **Overhead.** ``scenarios/two_rooms_door.yaml`` with N = 10 robots (9 followers:
   common.paper_chain), kinematic mode, the scenario's seed, sensors and controllers on,
   full-rate scans (1081 beams per robot per tick): :func:`snakeform.sim.run` with a log
   against the very same run without one, alternating in the same benchmark run. Each run is
   timed as a whole (log set-up and closing included) in wall-clock and in this process's CPU
   time; the overhead is the median of the per-round ratios, headline on CPU time (the machine
   is shared: other processes stretch wall time in bursts), wall time beside it, and the
   main thread's CPU time (the recorder compresses and writes chunks on a worker thread, so
   this is what a free second core leaves on the simulation's path). Target: at most 1.15.
   Its two runs (kinematic and dynamic, every scan logged) alternate for more rounds than
   the other variants (8 with ``--quick``, else 11): its rounds ranged over 0.89-1.62.
   Beside them, the ratio of CPU per tick of the loop alone (``TickClock``: set-up, the log's
   opening and closing excluded), which is what the log costs a long run: the whole run's
   ratio is diluted by the set-up's CPU, which a short run's is mostly. And where a logged
   run's extra CPU goes: the log's ticks on the main thread (``RunLog.tick``, timed), the
   other threads (the worker's compression), and the simulation's own main-thread work against
   the bare run's (what the log's work beside it costs the simulation's own: on the shared
   machine, this difference of two runs is no finer than their noise, about 1 ms a tick).
   Three lidars: the ``planar`` backend (the default: the headline), the ``pybullet``
   backend's ``rayTestBatch`` (a slower tick, so the log is a smaller share of it), and the
   planar backend with ``sensors.lidar.beams: 108`` (10x smaller scans: what the other
   topics cost); and the planar backend's full scans logged at SLOW_SCANS_HZ
   (``RunOptions.scan_rate_hz``, ``snakeform run --scan-rate``) and not logged at all, the
   lidar still scanning every tick: what the scans' rate in the log costs. No target for
   these three. And the same two planar runs (full scans, scans at SLOW_SCANS_HZ) in
   ``dynamic`` mode, the scenarios' default and the mode in which the issue measured the log's
   1.12x before the speed-ups (this benchmark at its first version): the target applies to
   its full-scan run too.
   **The log alone.** The headline run's ticks, recorded without a log
   (:func:`snakeform.sim.loop.recorded`), are written through :class:`~snakeform.log.runlog.RunLog`
   on their own at each scan rate, alternating: the log's CPU per tick without the simulation's
   noise around it, and the overhead it implies against the headline's bare tick. That is a floor,
   not a run's figure: beside the kinematic simulation the log has cost about as much as alone,
   beside the dynamic one more (docs/performance.md). With them, every scan written as before the
   lanes (every channel in one lane, zstd's dfast setting): the ratio of its CPU to the lanes', per
   round, and its file's size. And a sweep's log, read for its metrics and deleted: the metrics
   log in lz4 chunks, and the log a sweep wrote before it (every topic but the scans, lz4).
2. **Size.** The logged run's file bytes per robot per simulated minute (target: at most
   5 MB; beside it, the same with the scans at SLOW_SCANS_HZ), with each topic group's share
   of the uncompressed messages, and the logged run's chunks
   recompressed with other zstd settings (size and CPU time per tick).
3. **Export throughput.** ``snakeform.analysis.export.export`` of that log, every topic with arrays
   kept, to csv, parquet and npz (and parquet without the scans' arrays): MB of log per second
   of wall time and of CPU time (medians over repeats).
4. **Memory.** A log of 1 GB (``--quick``: 256 MB) is made by replaying the logged run's
   messages end to end with shifted times (the same payloads and zstd level as the simulator
   writes), then exported to parquet and to npz, each in a fresh process that reports its
   peak RSS (its own high-water mark, ``VmHWM``; ``ru_maxrss`` would count this process's
   resident size at the fork too). Target: under 500 MB for 1 GB.

Prints markdown; writes benchmarks/out/logging.json.
Run: python benchmarks/bench_logging.py [--quick]
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

from bench_loop import TickClock
from common import (
    DOOR_SCENARIO,
    ROOT,
    alternate,
    figure,
    median,
    paired_ratio,
    paper_chain,
    parse_args,
    publish,
    table,
)
from log_files import (
    MB,
    ONE_LANE,
    ROBOTS,
    SWEEP_LOGS,
    compression_rows,
    export_in_subprocess,
    log_alone,
    raw_bytes_by_group,
    replay,
)

from snakeform import analysis as A
from snakeform.log.runlog import RunLog
from snakeform.sim import RunOptions, run

SCENARIO = DOOR_SCENARIO
MODE = "kinematic"
SLOW_SCANS_HZ = 10.0  # the scans' rate in the lower-rate variant's log (run --scan-rate)
TARGETED = ((MODE, "planar"), ("dynamic", "planar"))  # the variants the 1.15x target is for


class _TimedTicks:
    """Wraps RunLog.tick for one run: the main thread's CPU s spent in it (the log's encoding
    and write path; the worker thread's compression is not in it)."""

    def __init__(self) -> None:
        self.cpu_s = 0.0
        self._tick = RunLog.tick

    def __enter__(self) -> _TimedTicks:
        tick, clock = self._tick, time.thread_time

        def timed(log, record):
            t = clock()
            try:
                tick(log, record)
            finally:
                self.cpu_s += clock() - t

        RunLog.tick = timed
        return self

    def __exit__(self, *exc) -> None:
        RunLog.tick = self._tick


def timed_run(
    scenario, out: Path | None, scan_rate_hz: float | None = None
) -> tuple[float, float, float, float, float]:
    """(wall s, CPU s of the process's threads, CPU s of the main thread) of one run, the
    CPU s of all threads per tick of its loop alone (set-up and closing excluded), and the
    main thread's CPU s in the log's ticks (0 without a log)."""
    clock = TickClock()
    with _TimedTicks() as ticks:
        t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
        options = RunOptions(out=out, should_stop=clock, scan_rate_hz=scan_rate_hz, overwrite=True)
        run(scenario, options)
        whole = time.perf_counter() - t0, time.process_time() - c0, time.thread_time() - m0
    return (*whole, clock.cost().cpu_s, ticks.cpu_s)


def extra_cpu(logged, bare, ticks: int) -> list[float]:
    """Where a logged run's extra CPU goes, ms per tick (medians of the rounds' paired
    differences, timed_run's tuples): all threads, log minus bare; the log's ticks on the main
    thread; the other threads (the worker's compression and writing); and the simulation's own
    main-thread work, log minus bare (what the log's work beside it slows it by)."""

    def per_tick(values) -> float:
        return 1e3 * median(list(values)) / ticks

    pairs = list(zip(logged, bare, strict=True))
    return [
        per_tick(lg[1] - b[1] for lg, b in pairs),
        per_tick(lg[4] for lg, _ in pairs),
        per_tick((lg[1] - lg[2]) - (b[1] - b[2]) for lg, b in pairs),
        per_tick((lg[2] - lg[4]) - b[2] for lg, b in pairs),
    ]


def main() -> int:
    args = parse_args(__doc__.splitlines()[0])
    duration = 8.0 if args.quick else 15.0
    # The reference lidar's runs take ten times longer, and its ratio has room to spare.
    rounds, bullet_rounds = (4, 2) if args.quick else (6, 3)
    # The two runs with the target: more rounds, for a ratio whose rounds ranged 0.89-1.62.
    target_rounds = 8 if args.quick else 11
    big_target = (256 if args.quick else 1024) * MB
    export_repeats = 1 if args.quick else 2
    scenario = paper_chain(ROBOTS - 1, duration_s=duration, mode=MODE)
    small = paper_chain(ROBOTS - 1, duration_s=duration, mode=MODE, **{"sensors.lidar.beams": 108})
    bullet = paper_chain(
        ROBOTS - 1, duration_s=duration, mode=MODE, **{"sensors.lidar.backend": "pybullet"}
    )
    dynamic = paper_chain(ROBOTS - 1, duration_s=duration, mode="dynamic")
    work = Path(tempfile.mkdtemp(prefix="bench-logging-"))
    log = work / "run.mcap"
    try:
        # 1. overhead -------------------------------------------------------------------------
        variants = {
            (MODE, "planar"): (scenario, None),
            (MODE, "rayTestBatch"): (bullet, None),
            (MODE, "planar, 108 beams"): (small, None),
            (MODE, f"planar, scans logged at {SLOW_SCANS_HZ:g} Hz"): (scenario, SLOW_SCANS_HZ),
            (MODE, "planar, no scans logged"): (scenario, 0.0),
            ("dynamic", "planar"): (dynamic, None),
            ("dynamic", f"planar, scans logged at {SLOW_SCANS_HZ:g} Hz"): (dynamic, SLOW_SCANS_HZ),
        }
        measures = {}
        for name, (sc, rate) in variants.items():
            measures[(name, "no_log")] = lambda sc=sc: timed_run(sc, None)
            measures[(name, "log")] = lambda sc=sc, rate=rate: timed_run(sc, log, rate)
        # One untimed run first: compiling the planar casts, or loading them from numba's
        # cache, goes into a process's first run (6 s of CPU on a fresh checkout), which would
        # otherwise be the first round's run without a log.
        timed_run(small, None)
        timed_run(paper_chain(ROBOTS - 1, duration_s=1.0, mode="dynamic"), None)
        slow = {k: m for k, m in measures.items() if k[0][1] == "rayTestBatch"}
        times = alternate({k: m for k, m in measures.items() if k not in slow}, rounds)
        times.update(alternate(slow, bullet_rounds))
        targeted = {k: m for k, m in measures.items() if k[0] in TARGETED}
        for k, extra in alternate(targeted, target_rounds - rounds).items():
            times[k] += extra
        ratios = {}
        overhead_rows, split_rows = [], []
        sc_ticks = {
            name: round(sc.duration_s / sc.timing.control_period_s)
            for name, (sc, _) in variants.items()
        }
        for name in variants:
            logged, bare = times[(name, "log")], times[(name, "no_log")]
            ratios[name] = tuple(
                paired_ratio([t[i] for t in logged], [t[i] for t in bare]) for i in (1, 0, 2, 3)
            )
            overhead_rows += [
                [*name, k, i + 1, w, c, m, 1e3 * tick, duration / w]
                for k, ts in (("no_log", bare), ("log", logged))
                for i, (w, c, m, tick, _) in enumerate(ts)
            ]
            split_rows.append([*name, *extra_cpu(logged, bare, sc_ticks[name])])
        # The log alone, on the recorded ticks of the headline run: what an encoder change
        # moves, without the simulation's noise around it.
        rates = {"every scan": None, f"at {SLOW_SCANS_HZ:g} Hz": SLOW_SCANS_HZ, "none": 0.0}
        options = {name: {"scan_rate_hz": rate} for name, rate in rates.items()}
        options.update(SWEEP_LOGS)
        alone_rows = log_alone(scenario, log, options, rounds + 1)
        bare_tick = median([1e3 * t[3] for t in times[((MODE, "planar"), "no_log")]])
        alone = {
            name: (
                median([r[2] for r in alone_rows if r[0] == name]),
                median([r[3] for r in alone_rows if r[0] == name]),
            )
            for name in (*options, ONE_LANE)
        }
        one_lane_size = median([r[4] for r in alone_rows if r[0] == ONE_LANE])
        lanes_gain = paired_ratio(
            [r[2] for r in alone_rows if r[0] == ONE_LANE],
            [r[2] for r in alone_rows if r[0] == "every scan"],
        )

        # 2. size ------------------------------------------------------------------------------
        minutes = duration / 60.0
        timed_run(scenario, log, SLOW_SCANS_HZ)
        slow_per_robot_minute = log.stat().st_size / ROBOTS / minutes / MB
        # The last run written was a variant's: log the full scans again for the size.
        timed_run(scenario, log)
        size = log.stat().st_size
        per_robot_minute = size / ROBOTS / minutes / MB
        groups = raw_bytes_by_group(log)
        raw_total = sum(groups.values())
        size_rows = [
            [g, b / ROBOTS / minutes / MB, 100.0 * b / raw_total]
            for g, b in sorted(groups.items(), key=lambda kv: -kv[1])
        ]
        ticks = round(duration / scenario.timing.control_period_s)
        zstd_rows = compression_rows(log, ticks, minutes)

        # 3. export throughput -----------------------------------------------------------------
        export_rows = []
        cases = [(f, "keep") for f in A.FORMATS] + [("parquet", "drop")]
        throughput = {}
        for fmt, arrays in cases:
            walls, cpus = [], []
            for _ in range(export_repeats):
                out = work / f"export-{fmt}-{arrays}"
                t0, c0 = time.perf_counter(), time.process_time()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = A.export(log, out, fmt, arrays=arrays)
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
                written = sum(f.path.stat().st_size for f in res.files)
                shutil.rmtree(out)
            name = fmt if arrays == "keep" else f"{fmt}, no arrays"
            throughput[name] = size / MB / median(walls)
            export_rows.append(
                [name, size / MB / median(walls), size / MB / median(cpus), written / MB]
            )

        # 4. memory on a big log ---------------------------------------------------------------
        big = work / "big.mcap"
        reps, gen_s = replay(log, big, big_target)
        big_size = big.stat().st_size
        log.unlink()
        memory_rows = []
        peak = {}
        for fmt in ("parquet", "npz"):
            out = work / f"big-{fmt}"
            rss, wall, cpu = export_in_subprocess(big, out, fmt)
            shutil.rmtree(out)
            peak[fmt] = rss
            memory_rows.append([fmt, big_size / MB, rss, big_size / MB / wall, wall, cpu])
        big.unlink()
    finally:
        shutil.rmtree(work, ignore_errors=True)

    gb = big_size >= 1e9
    rss_name = (
        "peak RSS exporting a 1 GB log"
        if gb
        else f"peak RSS exporting a {big_size / MB:.0f} MB log"
    )
    figures = []
    for (mode, name), (cpu_ratio, wall_ratio, main_ratio, loop_ratio) in ratios.items():
        figures.append(
            figure(
                f"logging overhead, N = 10 {mode}, lidar {name} (CPU time)",
                cpu_ratio,
                "x",
                kind="ratio",
                baseline="the same run without a log",
                target=None if "," in name else ("<=", 1.15),
            )
        )
        figures.append(
            figure(
                f"logging overhead, N = 10 {mode}, lidar {name} (main thread's CPU time)",
                main_ratio,
                "x",
                kind="ratio",
                baseline="the same run without a log",
            )
        )
        figures.append(
            figure(
                f"logging overhead, N = 10 {mode}, lidar {name} (CPU per tick of the loop)",
                loop_ratio,
                "x",
                kind="ratio",
                baseline="the same run without a log, set-up and closing excluded",
            )
        )
        figures.append(
            figure(
                f"logging overhead, N = 10 {mode}, lidar {name} (wall time)",
                wall_ratio,
                "x",
                kind="ratio",
                baseline="the same run without a log",
            )
        )
    for name, (cpu_ms, main_ms) in alone.items():
        figures.append(
            figure(
                f"the log alone, N = 10 {MODE}, scans logged: {name} (CPU of all threads)",
                cpu_ms,
                "ms per tick",
            )
        )
        figures.append(
            figure(
                f"the log alone, N = 10 {MODE}, scans logged: {name} (implied overhead)",
                1.0 + cpu_ms / bare_tick,
                "x",
                kind="ratio",
                baseline=f"the headline's CPU per tick without a log ({bare_tick:.2f} ms)",
            )
        )
        figures.append(
            figure(
                f"the log alone, N = 10 {MODE}, scans logged: {name} (main thread's CPU)",
                main_ms,
                "ms per tick",
            )
        )
    figures += [
        figure(
            "log size per robot per simulated minute (full-rate scans)",
            per_robot_minute,
            "MB",
            target=("<=", 5.0),
        ),
        figure(
            f"log size per robot per simulated minute (scans at {SLOW_SCANS_HZ:g} Hz)",
            slow_per_robot_minute,
            "MB",
        ),
        figure(
            "log size per robot per simulated minute, the log alone: one lane, as before the lanes",
            one_lane_size,
            "MB",
        ),
        figure(
            "the log alone, N = 10 kinematic, every scan: CPU of one lane (before) over two",
            lanes_gain,
            "x",
            kind="ratio",
            baseline="the same ticks written with the scans' chunks apart, alternating",
        ),
        figure("export throughput, parquet", throughput["parquet"], "MB/s of log"),
        figure("export throughput, csv", throughput["csv"], "MB/s of log"),
        figure("export throughput, npz", throughput["npz"], "MB/s of log"),
        figure(
            f"{rss_name} to parquet",
            peak["parquet"],
            "MB",
            target=("<", 500.0) if gb else None,
        ),
        figure(f"{rss_name} to npz", peak["npz"], "MB", target=("<", 500.0) if gb else None),
    ]
    notes = [
        f"Overhead: {rounds} alternating rounds ({bullet_rounds} for rayTestBatch, "
        f"{target_rounds} for the two planar runs with every scan, the target's) of "
        f"{duration:g} s simulated, N = {ROBOTS}, "
        f"{MODE} (and dynamic for the planar lidar), seed {scenario.seed}, for each lidar. "
        f"The log alone: {rounds + 1} alternating rounds on the recorded ticks. Size: the "
        f"logged run's {size / MB:.1f} MB file (1081 beams, chunks compressed with the "
        f"default zstd settings; the uncompressed messages are {raw_total / size:.1f}x larger).",
        f"Memory: the {size / MB:.1f} MB log replayed {reps} times into a "
        f"{big_size / MB:.0f} MB log in {gen_s:.0f} s, then exported with the default row "
        f"budget ({A.DEFAULT_BUDGET_BYTES // 2**20} MiB of buffered rows), every topic, "
        "scans' arrays kept.",
    ]
    publish(
        "logging",
        "Logging: overhead, size, export",
        figures,
        tables=[
            table(
                "Runs (s; RTF = simulated / wall)",
                ["mode", "lidar", "log", "round", "wall s", "CPU s", "main thread CPU s"]
                + ["loop CPU ms/tick", "RTF"],
                overhead_rows,
            ),
            table(
                "Where the logged run's extra CPU goes (ms per tick; medians of the rounds' "
                "paired differences, set-up included)",
                ["mode", "lidar", "all threads, log - bare", "the log's ticks (main thread)"]
                + ["other threads (compression)", "the simulation's own work, log - bare"],
                split_rows,
            ),
            table(
                "The log alone: the headline run's recorded ticks written through RunLog "
                "(CPU ms per tick)",
                ["scans logged", "round", "all threads", "main thread", "MB per robot-minute"],
                alone_rows,
            ),
            table(
                "The run's chunks recompressed (file MB per robot-minute; CPU per tick)",
                ["zstd setting", "MB", "CPU ms per tick"],
                zstd_rows,
            ),
            table(
                "Uncompressed messages by topic, per robot per simulated minute",
                ["topic", "MB", "share %"],
                size_rows,
            ),
            table(
                "Export of the N = 10 log (every topic)",
                ["format", "MB/s (wall)", "MB/s (CPU)", "MB written"],
                export_rows,
            ),
            table(
                "Export of the big log in a fresh process",
                ["format", "log MB", "peak RSS MB", "MB/s (wall)", "wall s", "CPU s"],
                memory_rows,
            ),
        ],
        params={
            "scenario": str(SCENARIO.relative_to(ROOT)),
            "robots": ROBOTS,
            "mode": MODE,
            "duration_s": duration,
            "rounds": rounds,
            "target_rounds": target_rounds,
            "rayTestBatch_rounds": bullet_rounds,
            "quick": args.quick,
            "big_log_bytes": big_size,
        },
        notes=notes,
    )
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    sys.exit(main())
