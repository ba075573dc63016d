"""Sweep throughput: 1 worker against 2 workers on the local backend, the machine's own ceiling
for two processes at once, and Ray's overhead per run.

The same 8 runs each time: open_square in kinematic mode, 2 followers, RUN_S simulated seconds,
seeds 0..7 (the runs differ only in their noise, so they cost the same), each casting its lidar
rays on one thread as sweeps do by default. Each repeat measures, in this order:

- local, 1 worker and 2 workers: the wall time of the whole sweep (pool start-up included) and
  the speed-up wall(1) / wall(2) (target: at least 1.8 on 2 free cores); the headline is the
  median of the repeats' own ratios;
- the ceiling: one run of the sweep (``run_one``, seed 0) timed in a process of its own, then
  two such runs at once in two processes (each warmed up by a short run first, then started
  together at a barrier). ceiling = 2 x wall(alone) / wall(the slower of the two): the speed-up
  two processes of this very work get from the machine, with no pool, no scheduling and no
  waiting. A busy second core slows the first on these virtual machines (shared caches, clock),
  so the ceiling is below 2, and the sweep's efficiency, speed-up / ceiling, says how much of it
  the pool delivers;
- ray, 2 workers, on a local Ray instance started for it after the local sweeps of the repeat
  and shut down after it (ray.init is timed on its own; the sweep's wall time includes Ray
  starting its worker processes, as a local pool's includes spawning its own; the local sweeps
  never share the cores with Ray's daemons): the sweep's wall time and the overhead per run
  against local with 2 workers, (wall_ray - wall_local) / runs.

The machine's load average is recorded: other processes on the cores lower the speed-up and the
ceiling alike. Prints markdown; writes benchmarks/out/sweep.json.
Run: python benchmarks/bench_sweep.py [--quick]
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import queue
import shutil
import tempfile
import time
from pathlib import Path

from common import ROOT, figure, median, parse_args, publish, table

from snakeform.sweep import load_sweep, read_journal, run_sweep
from snakeform.sweep.backends import run_one
from snakeform.sweep.spec import expand

RUNS = 8
# Long enough that a run costs what a cascade sweep's run does (2 to 8 s of wall time): since
# the planar lidar a 30 s run took about 1 s, and the pool's start-up dominated the speed-up.
RUN_S = 120.0
REPEATS = 3  # --quick (make bench): 2
WARM_UP_S = 5.0  # the simulated seconds of each ceiling process's untimed first run

SWEEP = f"""
name: bench
base: {ROOT / "scenarios" / "open_square.yaml"}
duration_s: {RUN_S}
seeds: {RUNS}
overrides:
  mode: kinematic
grid:
  formation.followers: [2]
"""


def timed_sweep(sweep, root: Path, tag: str, **kw) -> dict:
    out = root / tag
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    s = run_sweep(sweep, out, progress=False, **kw)
    wall = time.perf_counter() - t0
    rows = list(read_journal(out / "results.jsonl").values())
    assert s.executed == RUNS and s.failed == 0, (s, [r["error"] for r in rows])
    return {"wall_s": wall, "run_wall_s": sum(r["wall_s"] for r in rows)}


def _ceiling_process(spec, warm, barrier, results) -> None:
    run_one(warm)
    barrier.wait(timeout=600)
    row = run_one(spec)
    if row["status"] != "ok":
        raise SystemExit(f"ceiling run failed: {row['error']}")
    results.put(row["wall_s"])


def runs_at_once(spec, n: int) -> list[float]:
    """The wall times (s) of n runs of spec, each in its own process, started together."""
    ctx = multiprocessing.get_context("spawn")
    warm = dataclasses.replace(
        spec, overrides=(*spec.overrides, ("duration_s", WARM_UP_S)), duration_s=WARM_UP_S
    )
    barrier, results = ctx.Barrier(n), ctx.Queue()
    procs = [
        ctx.Process(target=_ceiling_process, args=(spec, warm, barrier, results)) for _ in range(n)
    ]
    for p in procs:
        p.start()
    walls: list[float] = []
    while len(walls) < n:
        try:
            walls.append(results.get(timeout=1.0))
        except queue.Empty:
            failed = [p.exitcode for p in procs if p.exitcode not in (None, 0)]
            if failed:
                for p in procs:
                    p.terminate()
                raise RuntimeError(f"a ceiling process exited with {failed}") from None
    for p in procs:
        p.join()
    return walls


def main() -> None:
    import ray

    repeats = 2 if parse_args(__doc__.splitlines()[0]).quick else REPEATS
    root = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    path = root / "bench.yaml"
    path.write_text(SWEEP)
    sweep = load_sweep(path)
    spec = expand(sweep)[0]
    load0 = os.getloadavg()
    results: dict[str, list[dict]] = {"local1": [], "local2": [], "ray2": []}
    ceilings: list[tuple[float, float, float]] = []  # alone, the slower twin, the faster twin
    ray_starts: list[float] = []
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        for i in range(repeats):
            # Ray's idle daemons take about 5 % of a core: the local sweeps run without them.
            results["local1"].append(timed_sweep(sweep, root, f"l1-{i}", workers=1))
            results["local2"].append(timed_sweep(sweep, root, f"l2-{i}", workers=2))
            (alone,) = runs_at_once(spec, 1)
            twins = sorted(runs_at_once(spec, 2), reverse=True)
            ceilings.append((alone, *twins))
            t0 = time.perf_counter()
            ray.init(
                num_cpus=2,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                log_to_driver=False,
                logging_level="ERROR",
            )
            ray_starts.append(time.perf_counter() - t0)
            try:
                results["ray2"].append(
                    timed_sweep(sweep, root, f"r2-{i}", backend="ray", workers=2)
                )
            finally:
                ray.shutdown()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    load1 = os.getloadavg()
    walls = {k: [r["wall_s"] for r in v] for k, v in results.items()}
    speedups = [a / b for a, b in zip(walls["local1"], walls["local2"], strict=True)]
    ceiling = [2 * alone / slow for alone, slow, _ in ceilings]
    efficiency = [s / c for s, c in zip(speedups, ceiling, strict=True)]
    overhead = (median(walls["ray2"]) - median(walls["local2"])) / RUNS
    figures = [
        figure(
            "sweep, 2 workers vs 1, local pool (wall time)",
            median(speedups),
            "x",
            "ratio",
            (">=", 1.8),
            baseline="the same sweep with 1 worker, same repeat",
        ),
        figure(
            "two runs at once vs one, separate processes (the machine's ceiling)",
            median(ceiling),
            "x",
            "ratio",
            baseline="one run alone, same repeat",
        ),
        figure(
            "sweep efficiency: speed-up / ceiling",
            median(efficiency),
            "",
            "ratio",
            baseline="the ceiling, same repeat",
        ),
        figure("Ray overhead per run against the local pool, 2 workers", 1e3 * overhead, "ms"),
        figure("Ray local start-up (ray.init)", median(ray_starts), "s"),
    ]
    runs = {k: [r["run_wall_s"] / RUNS for r in v] for k, v in results.items()}
    sweeps = table(
        "Sweeps: wall s of the whole sweep (pool start-up included), and of its mean run",
        ["repeat", "local, 1 worker", "local, 2 workers", "speed-up", "ray, 2 workers"]
        + ["mean run: local 1", "local 2", "ray 2"],
        [
            [i + 1, walls["local1"][i], walls["local2"][i], speedups[i], walls["ray2"][i]]
            + [runs[k][i] for k in ("local1", "local2", "ray2")]
            for i in range(repeats)
        ],
    )
    twins = table(
        "The ceiling: one run's wall s alone and with a twin beside it",
        ["repeat", "alone", "slower twin", "faster twin", "ceiling", "sweep efficiency"],
        [[i + 1, *c, ceiling[i], efficiency[i]] for i, c in enumerate(ceilings)],
    )
    publish(
        "sweep",
        "Sweep: 1 worker against 2, and Ray",
        figures,
        [sweeps, twins],
        params={"runs": RUNS, "run_sim_s": RUN_S, "repeats": repeats},
        notes=[
            f"{RUNS} runs of open_square, kinematic, 2 followers, {RUN_S:g} s simulated each; "
            f"{repeats} repeats; load average before {load0[0]:.2f}, after {load1[0]:.2f}. "
            "The ceiling runs one of those runs (seed 0) alone and twice at once in two "
            "processes: 2 x wall(alone) / wall(the slower twin)."
        ],
    )


if __name__ == "__main__":
    main()
