"""The planar lidar backend against rayTestBatch (issue 12, items 1 and 3).

Part 1, the scan. Ten Pioneer 3-AT robots stand in a free lane 1.5 m apart in ``two_rooms``
(the world of ``two_rooms_door``), 1081 beams each. One round times, in this process's CPU
time, a planar scan of all ten (``PlanarScene.update`` and ``LidarArray.scan`` with the scene)
and a rayTestBatch scan of all ten (``LidarArray.scan`` without); rounds alternate, and the
figure is the median of the per-round ratios (target >= 10).

Part 2, the full run. ``two_rooms_door`` with a chain of nine followers (N = 10), sensing,
controllers and the log on, kinematic and dynamic, with ``sensors.lidar.backend`` planar and
pybullet, alternating; per-tick wall and CPU time of run()'s own ticks (bench_loop.TickClock).
RTF = control period / wall time per tick; the figure is the median of the paired CPU-time
ratios pybullet / planar (the RTF gain; targets >= 4 kinematic, >= 2.5 dynamic), RTFs beside.

Part 3, a profile of planar ticks (kinematic, N = 10, log on) with cProfile: the shares of the
lidar, camera, physics, controllers and logging in the ticks' time.

Prints markdown; writes benchmarks/out/lidar_backends.json.
Run: python benchmarks/bench_lidar_backends.py [--quick]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_loop import TickClock
from bench_sensors import N_ROBOTS, SPACING, find_lane
from common import alternate, figure, median, paired_ratio, paper_chain, publish, table

from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors.lidar import LidarArray, LidarConfig
from snakeform.sensors.planar import PlanarScene
from snakeform.sim import RunOptions, Simulation, run

SCAN_REPEATS = 20  # scans per round

# Where a tick's time goes: cProfile functions (file fragment, function) -> share.
PHASES = {
    "lidar": (("sensors/lidar.py", "scan"), ("sensors/planar.py", "update")),
    "camera": (("sensors/camera.py", "observe_many"),),
    "physics": (("sim/loop.py", "advance"), ("sim/loop.py", "read_states")),
    "contacts and monitors": (("sim/loop.py", "contacts"), ("sim/loop.py", "monitor")),
    "controllers": (("sim/loop.py", "decide"),),
    "logging": (("log/runlog.py", "tick"),),
}


def cpu_per_call(fn, repeats: int) -> float:
    fn()
    c0 = time.process_time()
    for _ in range(repeats):
        fn()
    return (time.process_time() - c0) / repeats


def scan_costs(rounds: int) -> dict[str, list[float]]:
    from snakeform.world import build_world, load_world

    spec = load_world("two_rooms")
    poses = find_lane(spec, N_ROBOTS, SPACING)
    with PhysicsSession() as session:
        built = build_world(session, spec)
        robots = [Pioneer3AT(session, p, DriveMode.KINEMATIC) for p in poses]
        session.bullet.performCollisionDetection()
        cfg = LidarConfig()
        scene = PlanarScene.build(session, built, robots, robots[0].geometry.laser[2])
        planar = LidarArray(session, cfg, robots, scene)
        bullet = LidarArray(session, cfg, robots)
        rngs = [np.random.default_rng(k) for k in range(N_ROBOTS)]

        def planar_scan():
            scene.update(poses)
            planar.scan(poses, 0.0, rngs)

        return alternate(
            {
                "planar": lambda: cpu_per_call(planar_scan, SCAN_REPEATS),
                "pybullet": lambda: cpu_per_call(lambda: bullet.scan(poses, 0.0, rngs), 5),
            },
            rounds,
        )


def run_cost(mode: str, backend: str, duration_s: float, tmp: Path):
    sc = paper_chain(
        N_ROBOTS - 1, mode=mode, duration_s=duration_s, **{"sensors.lidar.backend": backend}
    )
    clock = TickClock()
    run(sc, RunOptions(out=tmp / f"{mode}-{backend}.mcap", should_stop=clock, overwrite=True))
    return clock.cost()


def profile_ticks(ticks: int, tmp: Path) -> dict[str, float]:
    sc = paper_chain(N_ROBOTS - 1, mode="kinematic", duration_s=ticks * 0.03 + 1)
    from snakeform.log.runlog import RunLog

    sim = Simulation(sc, RunOptions(out=tmp / "profile.mcap"))
    log = RunLog.open(tmp / "profile.mcap", sim.header())
    prof = cProfile.Profile()
    try:
        prof.enable()
        for _ in range(ticks):
            log.tick(sim.step())
            sim.advance()
        prof.disable()
    finally:
        log.close(wall_s=1.0, interrupted=None, sim_s=sim.session.time_s)
        sim.close()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # every function's own time
    shares = {}
    for phase, keys in PHASES.items():
        cum = sum(
            v[3]
            for (path, _, fn), v in stats.items()
            for frag, name in keys
            if path.endswith(frag) and fn == name
        )
        shares[phase] = cum / total
    shares["other"] = max(0.0, 1.0 - sum(shares.values()))
    return shares


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer rounds, shorter runs")
    args = ap.parse_args()
    scan_rounds, run_rounds, duration = (3, 1, 6.0) if args.quick else (9, 2, 20.0)

    scans = scan_costs(scan_rounds)
    scan_ratio = paired_ratio(scans["pybullet"], scans["planar"])
    figures = [
        figure(
            "lidar scan, planar vs rayTestBatch, N = 10, CPU",
            scan_ratio,
            "x",
            kind="ratio",
            target=(">=", 10.0),
            baseline="rayTestBatch scan of the same poses, same run",
        )
    ]
    rows = [
        ["scan, N = 10", "planar", 1e3 * median(scans["planar"]), "", ""],
        ["scan, N = 10", "pybullet", 1e3 * median(scans["pybullet"]), "", ""],
    ]
    targets = {"kinematic": 4.0, "dynamic": 2.5}
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        for mode, target in targets.items():
            costs = alternate(
                {
                    b: (lambda b=b, mode=mode: run_cost(mode, b, duration, tmp))
                    for b in ("planar", "pybullet")
                },
                run_rounds,
            )
            gain = paired_ratio(
                [c.cpu_s for c in costs["pybullet"]], [c.cpu_s for c in costs["planar"]]
            )
            figures.append(
                figure(
                    f"full run with log, N = 10, two_rooms_door, {mode}, RTF planar vs pybullet",
                    gain,
                    "x",
                    kind="ratio",
                    target=(">=", target),
                    baseline="the same run with sensors.lidar.backend: pybullet (CPU per tick)",
                )
            )
            for b, cs in costs.items():
                wall = median([c.wall_s for c in cs])
                cpu = median([c.cpu_s for c in cs])
                rows.append([f"run, {mode}", b, 1e3 * cpu, 1e3 * wall, 0.03 / wall])
        shares = profile_ticks(100 if args.quick else 300, tmp)
    tables = [
        table("Costs (medians)", ["what", "backend", "CPU ms", "wall ms per tick", "RTF"], rows),
        table(
            "Where a planar tick goes (kinematic, N = 10, log on; cProfile, cumulative shares)",
            ["phase", "share"],
            [[k, v] for k, v in shares.items()],
        ),
    ]
    publish(
        "lidar_backends",
        "Lidar backends: planar against rayTestBatch",
        figures,
        tables,
        params={"scan_rounds": scan_rounds, "run_rounds": run_rounds, "duration_s": duration},
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
