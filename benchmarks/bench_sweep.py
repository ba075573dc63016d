"""Sweep throughput: 1 worker against 2 workers on the local backend, and Ray's overhead per run.

The same 8 runs each time: open_square in kinematic mode, 2 followers, RUN_S simulated seconds,
seeds 0..7 (the runs differ only in their noise, so they cost the same), each casting its lidar
rays on one thread as sweeps do by default. Each configuration runs
REPEATS times into a fresh out directory; the medians are reported, and the speed-up is also
given from the fastest repeats (the least disturbed by other processes):

- local, 1 worker and 2 workers: the wall time of the whole sweep (pool start-up included) and
  the speed-up wall(1) / wall(2) (target: at least 1.8 on 2 free cores);
- ray, 2 workers, on a local Ray instance started for it after the local sweeps of the repeat
  and shut down after it (ray.init is timed on its own; the sweep's wall time includes Ray
  starting its worker processes, as a local pool's includes spawning its own; the local sweeps
  never share the cores with Ray's daemons): the sweep's wall time and the overhead per run
  against local with 2 workers, (wall_ray - wall_local) / runs.

The machine's load average is recorded: other processes on the cores lower the speed-up.
Prints a markdown table; writes benchmarks/out/sweep.json. Run: python benchmarks/bench_sweep.py
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from snakeform.sweep import load_sweep, read_journal, run_sweep

REPO = Path(__file__).resolve().parent.parent
OUT = Path(__file__).resolve().parent / "out" / "sweep.json"
RUNS = 8
# Long enough that a run costs what a cascade sweep's run does (2 to 8 s of wall time): since
# the planar lidar a 30 s run took about 1 s, and the pool's start-up dominated the speed-up.
RUN_S = 120.0
REPEATS = 3

SWEEP = f"""
name: bench
base: {REPO / "scenarios" / "open_square.yaml"}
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


def main() -> None:
    import ray

    root = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    path = root / "bench.yaml"
    path.write_text(SWEEP)
    sweep = load_sweep(path)
    load0 = os.getloadavg()
    results: dict[str, list[dict]] = {"local1": [], "local2": [], "ray2": []}
    ray_starts: list[float] = []
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        for i in range(REPEATS):
            # Ray's idle daemons take about 5 % of a core: the local sweeps run without them.
            results["local1"].append(timed_sweep(sweep, root, f"l1-{i}", workers=1))
            results["local2"].append(timed_sweep(sweep, root, f"l2-{i}", workers=2))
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
    ray_start = statistics.median(ray_starts)
    load1 = os.getloadavg()
    med = {k: statistics.median(r["wall_s"] for r in v) for k, v in results.items()}
    run_med = {k: statistics.median(r["run_wall_s"] / RUNS for r in v) for k, v in results.items()}
    best = {k: min(r["wall_s"] for r in v) for k, v in results.items()}
    speedup = med["local1"] / med["local2"]
    speedup_best = best["local1"] / best["local2"]
    overhead = (med["ray2"] - med["local2"]) / RUNS
    print(f"{RUNS} runs of open_square, kinematic, 2 followers, {RUN_S:.0f} s each; ")
    print(f"medians of {REPEATS}; load average before {load0[0]:.2f}, after {load1[0]:.2f}\n")
    print("| backend | workers | sweep wall s | runs/min | mean run wall s |")
    print("|---|---:|---:|---:|---:|")
    for key, name, w in (("local1", "local", 1), ("local2", "local", 2), ("ray2", "ray", 2)):
        print(
            f"| {name} | {w} | {med[key]:.2f} | {60 * RUNS / med[key]:.1f} | {run_med[key]:.2f} |"
        )
    print(
        f"\nspeed-up 1 -> 2 local workers: {speedup:.2f}x from the medians, "
        f"{speedup_best:.2f}x from the fastest repeats (target >= 1.8x)"
    )
    print(f"Ray overhead per run against local (2 workers): {overhead * 1000:.0f} ms")
    print(f"Ray local start-up (ray.init, median): {ray_start:.1f} s, not included above")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps(
            {
                "benchmark": "sweep",
                "runs": RUNS,
                "run_sim_s": RUN_S,
                "repeats": REPEATS,
                "results": results,
                "median_wall_s": med,
                "median_run_wall_s": run_med,
                "best_wall_s": best,
                "speedup_1_to_2": speedup,
                "speedup_1_to_2_best": speedup_best,
                "ray_overhead_per_run_s": overhead,
                "ray_init_s": ray_start,
                "loadavg_before": load0,
                "loadavg_after": load1,
                "cpus": os.cpu_count(),
                "python": platform.python_version(),
                "machine": platform.machine(),
            },
            indent=2,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
