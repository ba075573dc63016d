"""Sensor model costs: the lidar with each backend, camera frames, odometry updates, and the
sensing share of a control tick.

For each world (two_rooms, forest), ten Pioneer 3-AT robots stand in a line 1.5 m apart (a
chain formation, each one seeing its predecessor), with the planar scene of the world and the
robots built as a run builds it. Measured, as medians over alternating rounds (wall time):

- the lidar scan of the first robot and of all ten at once (1081 beams each):
  - with the ``planar`` backend (the default): ``PlanarScene.update`` and ``LidarArray.scan``
    with the scene, per robot;
  - with the ``pybullet`` backend (the reference): ``LidarArray.scan`` against bare
    ``rayTestBatch`` on the very same ray arrays, with one thread and with all; the ratio is
    the wrapper's overhead (target: at most 1.2, worst of the 8 cases);
- one camera frame per follower, with the planar scene's sight lines (the default) and with
  rayTestBatch's, through :func:`observe_many` (one cast for all) and through
  :meth:`Camera.frame` one by one (target: at most 0.1 ms per follower, worst of the worlds);
- one odometry update;
- the sensing of a control tick for the ten robots (lidar, camera, odometry) against the 30 ms
  period, with each backend.

Prints markdown; writes benchmarks/out/sensors.json.
Run: python benchmarks/bench_sensors.py [--quick]
"""

from __future__ import annotations

import math
import sys

import numpy as np
from common import alternate, figure, median, parse_args, publish, table, time_call

from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors.camera import Camera, CameraConfig, observe_many
from snakeform.sensors.lidar import MAX_RAYS_PER_BATCH, LidarArray, LidarConfig
from snakeform.sensors.odometry import OdometryConfig, WheelOdometry
from snakeform.sensors.planar import PlanarScene
from snakeform.types import Pose2D

WORLDS = ("two_rooms", "forest")
N_ROBOTS = 10
SPACING = 1.5  # m, the paper's rho_d
LIDAR_REPEATS = 5  # timed calls per round, of which the median
CAMERA_REPEATS = 300
CONTROL_PERIOD = 0.03


def find_lane(spec, n: int, spacing: float, seed: int = 0) -> list[Pose2D]:
    """n poses on a straight line, leader first, every one on free floor (seeded search)."""
    geo = spec.geometry
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = spec.floor_bounds
    for _ in range(20000):
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        th = rng.uniform(-math.pi, math.pi)
        poses = [
            Pose2D(x - k * spacing * math.cos(th), y - k * spacing * math.sin(th), th)
            for k in range(n)
        ]
        xy = np.array([(p.x, p.y) for p in poses])
        # The lane between robots must be clear too, for the camera to see along it.
        mids = (xy[:-1] + xy[1:]) / 2
        if geo.is_free_many(xy, 0.45).all() and geo.is_free_many(mids, 0.3).all():
            return poses
    raise RuntimeError(f"{spec.name}: no free lane of {n} robots found")


def _ms(fn, repeats: int) -> float:
    """The median wall ms of repeats calls of fn (after one untimed call)."""
    return 1e3 * median(time_call(fn, repeats, warmup=1))


def bench_world(name: str, rounds: int) -> dict[str, list]:
    """Rows of the world's lidar, camera and tick tables (see the module's docstring)."""
    from snakeform.world import build_world, load_world

    spec = load_world(name)
    poses = find_lane(spec, N_ROBOTS, SPACING)
    out: dict[str, list] = {"lidar": [], "camera": [], "tick": []}
    with PhysicsSession() as session:
        built = build_world(session, spec)
        robots = [Pioneer3AT(session, p, DriveMode.KINEMATIC) for p in poses]
        session.bullet.performCollisionDetection()
        scene = PlanarScene.build(session, built, robots, robots[0].geometry.laser[2])
        scene.update(poses)
        rngs = [np.random.default_rng(k) for k in range(N_ROBOTS)]

        for n in (1, N_ROBOTS):
            sub, sub_rngs = poses[:n], rngs[:n]
            planar = LidarArray(session, LidarConfig(), robots[:n], scene)

            def planar_scan(lidar=planar, sub=sub, sub_rngs=sub_rngs):
                scene.update(poses)
                lidar.scan(sub, 0.0, sub_rngs)

            measures = {"planar": lambda f=planar_scan: _ms(f, LIDAR_REPEATS)}
            bullet = {}
            for threads in (1, 0):
                lidar = LidarArray(session, LidarConfig(num_threads=threads), robots[:n])
                bullet[threads] = lidar
                ray_from, ray_to = (a.copy() for a in lidar.rays(sub))

                def bare(
                    ray_from=ray_from,
                    ray_to=ray_to,
                    threads=threads,
                    batch=session.bullet.rayTestBatch,
                ):
                    for lo in range(0, len(ray_from), MAX_RAYS_PER_BATCH):
                        batch(
                            rayFromPositions=ray_from[lo : lo + MAX_RAYS_PER_BATCH],
                            rayToPositions=ray_to[lo : lo + MAX_RAYS_PER_BATCH],
                            numThreads=threads,
                        )

                def wrapped(lidar=lidar, sub=sub, sub_rngs=sub_rngs):
                    lidar.scan(sub, 0.0, sub_rngs)

                measures[("bare", threads)] = lambda f=bare: _ms(f, LIDAR_REPEATS)
                measures[("wrapped", threads)] = lambda f=wrapped: _ms(f, LIDAR_REPEATS)
            # Alternated, so that the machine's load affects every measure alike.
            t = {k: median(v) for k, v in alternate(measures, rounds).items()}
            hits = sum(int(s.hit.sum()) for s in planar.scan(sub, 0.0, sub_rngs))
            out["lidar"].append([name, "planar", n, "-", hits / n, "-", t["planar"] / n, "-"])
            for threads, lidar in bullet.items():
                tb, tw = t[("bare", threads)], t[("wrapped", threads)]
                hits = sum(int(s.hit.sum()) for s in lidar.scan(sub, 0.0, sub_rngs))
                label = "all" if threads == 0 else str(threads)
                out["lidar"].append([name, "pybullet", n, label, hits / n, tb / n, tw / n, tw / tb])
            if n == N_ROBOTS:
                per_tick = {"planar": t["planar"], "pybullet": t[("wrapped", 0)]}

        states = [r.state() for r in robots]
        followers, targets = states[1:], states[:-1]
        ids = [r.body_id for r in robots[:-1]]
        geoms = [r.geometry for r in robots[:-1]]
        factors = [1.0] * (N_ROBOTS - 1)
        odos = [
            WheelOdometry(OdometryConfig(), 0.11, 0.675, np.random.default_rng(k))
            for k in range(N_ROBOTS)
        ]
        odo_ms = _ms(lambda: [o.update(4.0, 4.5, CONTROL_PERIOD) for o in odos], 200)
        for backend, cam_scene in (("planar", scene), ("pybullet", None)):
            cams = [
                Camera(
                    session,
                    CameraConfig(),
                    robots[k].geometry.camera,
                    np.random.default_rng(k),
                    cam_scene,
                    robots[k].body_id,
                )
                for k in range(1, N_ROBOTS)
            ]
            dets = observe_many(cams, None, followers, targets, ids, geoms, factors)
            cam0 = cams[0]
            t = alternate(
                {
                    "many": lambda cams=cams: _ms(
                        lambda: observe_many(cams, None, followers, targets, ids, geoms, factors),
                        CAMERA_REPEATS // rounds,
                    ),
                    "one": lambda cam0=cam0: _ms(
                        lambda: cam0.frame(followers[0], targets[0], ids[0], geoms[0], 1.0),
                        CAMERA_REPEATS // rounds,
                    ),
                },
                rounds,
            )
            many, one = median(t["many"]), median(t["one"])
            visible = sum(d.visible for d in dets)
            out["camera"].append([name, backend, len(cams), visible, many / len(cams), one])
            tick = per_tick[backend] + many + odo_ms
            out["tick"].append(
                [name, backend, N_ROBOTS, odo_ms / N_ROBOTS, tick, tick / (1e3 * CONTROL_PERIOD)]
            )
    return out


def main(argv=None) -> int:
    args = parse_args(__doc__.splitlines()[0], argv)
    rounds = 7 if args.quick else 11
    rows: dict[str, list] = {"lidar": [], "camera": [], "tick": []}
    notes = []
    for name in WORLDS:
        try:
            for key, got in bench_world(name, rounds).items():
                rows[key] += got
        except Exception as e:  # a world that is not available is reported, not fatal
            notes.append(f"World {name} skipped: {type(e).__name__}: {e}")
            print(f"skipping world {name}: {notes[-1]}", file=sys.stderr)
    if not rows["lidar"]:
        print("no world could be measured", file=sys.stderr)
        return 1
    ratios = [r[7] for r in rows["lidar"] if r[1] == "pybullet"]
    cameras = {b: [r for r in rows["camera"] if r[1] == b] for b in ("planar", "pybullet")}
    figures = [
        figure(
            f"pybullet backend: LidarArray.scan / bare rayTestBatch (worst of {len(ratios)})",
            max(ratios),
            "",
            kind="ratio",
            target=("<=", 1.2),
            baseline="bare rayTestBatch on the same rays, same run",
        ),
        figure(
            "planar backend: lidar scan, N = 10, ms per robot (two_rooms)",
            next(r[6] for r in rows["lidar"] if r[1] == "planar" and r[2] == N_ROBOTS),
            "ms",
        ),
    ]
    for backend, got in cameras.items():
        for col, what in ((4, "observe_many"), (5, "Camera.frame one by one")):
            figures.append(
                figure(
                    f"camera, {backend} sight lines, {what}, ms per follower (worst of "
                    f"{len(got)} worlds)",
                    max(r[col] for r in got),
                    "ms",
                    target=("<=", 0.1),
                )
            )
    for r in rows["tick"]:
        if r[0] == "two_rooms":
            figures.append(
                figure(f"sensing share of the 30 ms period, N = 10, {r[1]} backend", r[5], "")
            )
    tables = [
        table(
            "Lidar scans (wall ms; per robot; the ratio: the wrapper's overhead)",
            [
                "world",
                "backend",
                "robots",
                "threads",
                "hits per robot",
                "bare rayTestBatch ms",
                "scan ms",
                "ratio",
            ],
            rows["lidar"],
        ),
        table(
            "Camera frames (wall ms per follower)",
            ["world", "sight lines", "followers", "visible", "observe_many", "frame one by one"],
            rows["camera"],
        ),
        table(
            "Sensing per control tick, ten robots (lidar + camera + odometry, wall ms)",
            [
                "world",
                "backend",
                "robots",
                "odometry ms per robot",
                "sensing ms per tick",
                "share of the 30 ms period",
            ],
            rows["tick"],
        ),
    ]
    publish(
        "sensors",
        "Sensors",
        figures,
        tables,
        params={"worlds": list(WORLDS), "robots": N_ROBOTS, "rounds": rounds},
        notes=[
            f"Ten robots in a lane {SPACING} m apart in each world, kinematic; {rounds} "
            "alternating rounds, medians of wall time. The planar backend is the default "
            "(`sensors.lidar.backend`); the camera's sight lines use its scene when it is on.",
            *notes,
        ],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
