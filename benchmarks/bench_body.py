"""The Pioneer 3-AT as one rigid base and four wheels, against the ten-link body it replaced.

Issue 12, item 4. The ten-link body is urdf/pioneer3at.urdf as of commit e745547 (read with
``git show``), loaded as the simulator loaded it then; the new one is loaded by
:class:`snakeform.robots.pioneer3at.Pioneer3AT`. N = 10 robots stand in a row 1 m apart on an
empty floor; for the stepping they all drive the same arc (v = 0.3 m/s, omega = 0.3 rad/s
through B_eff).

- **stepping**: one control tick of physics (``session.step()``: 8 substeps), CPU time per tick;
- **lidar**: one ``rayTestBatch`` of 10 x 1081 beams over 270 degrees at the scan height
  (0.33 m), from each laser 0.3 m out to 30 m, cast while the robots stand in the row (so the
  two bodies are cast at the same poses), many beams crossing other robots' bodies;
- **solver iterations**: the one-base body's stepping with the session's
  ``SOLVER_ITERATIONS`` (Bullet's default, 10) against PyBullet's default of 50, the other
  settings the same. The two bodies are compared at PyBullet's 50, the setting the issue's
  expected gain was measured with (the ten-link body gains more from fewer iterations).

The two bodies alternate round by round in one process; the figures are medians, and the
gains are medians of per-round ratios old / new. Target (issue 12): about 1.8x on stepping and
1.25 to 1.4x on the lidar.

Prints markdown; writes benchmarks/out/body.json. Run: python benchmarks/bench_body.py [--quick]
"""

from __future__ import annotations

import math
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from common import ROOT, alternate, figure, median, paired_ratio, parse_args, publish

from snakeform.physics import SOLVER_ITERATIONS, PhysicsSession
from snakeform.robots.pioneer3at import WHEEL_JOINTS, DriveParams, Pioneer3AT
from snakeform.types import Pose2D, yaw_quaternion
from snakeform.world import build_world, world_from_mapping

OLD_COMMIT = "e745547"
N_ROBOTS, BEAMS, FOV, RANGE = 10, 1081, math.radians(270), 30.0
LASER = (0.19, 0.0, 0.33)
V, OMEGA = 0.3, 0.3
PYBULLET_SOLVER_ITERATIONS = 50


def old_urdf(directory: Path) -> Path:
    text = subprocess.run(
        ["git", "show", f"{OLD_COMMIT}:urdf/pioneer3at.urdf"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    path = directory / "pioneer3at_ten_links.urdf"
    path.write_text(text)
    return path


class Bench:
    """A session with N robots of one kind driving an arc, and their lidar rays."""

    def __init__(self, kind: str, urdf: Path, solver_iterations: int | None = None):
        self.session = s = PhysicsSession()
        if solver_iterations is not None:
            s.bullet.setPhysicsEngineParameter(numSolverIterations=solver_iterations)
        build_world(s, world_from_mapping({"name": "flat", "floor": {"size": [60, 60]}}, "flat"))
        b, pb = s.bullet, s.pb
        poses = [Pose2D(1.0 * k, 0.0, 0.0) for k in range(N_ROBOTS)]
        p = DriveParams()
        self.torque = p.wheel_torque_max
        self.drive: list[tuple[int, list[int]]] = []
        left = (V - 0.5 * p.effective_track * OMEGA) / 0.11
        right = (V + 0.5 * p.effective_track * OMEGA) / 0.11
        for pose in poses:
            if kind == "new":
                robot = Pioneer3AT(s, pose)
                body, joints = robot.body_id, robot.joint
            else:  # as the simulator loaded the ten-link body
                body = s.load_urdf(
                    urdf, (pose.x, pose.y, 0.2), yaw_quaternion(0.0), pb.URDF_USE_IMPLICIT_CYLINDER
                )
                joints = {
                    b.getJointInfo(body, j)[1].decode(): j for j in range(b.getNumJoints(body))
                }
                for name in WHEEL_JOINTS:
                    b.changeDynamics(
                        body,
                        joints[name],
                        lateralFriction=1.0,
                        rollingFriction=0.0,
                        spinningFriction=0.0,
                    )
            self.drive.append((body, [joints[n] for n in WHEEL_JOINTS]))
        for _ in range(30):  # settle on the wheels, standing
            s.step()
        self.wheel_speeds = [left, right, left, right]
        ang = np.linspace(-FOV / 2, FOV / 2, BEAMS)
        u = np.stack([np.cos(ang), np.sin(ang), np.zeros(BEAMS)], axis=1)
        frm, to = [], []
        for pose in poses:
            o = np.array([pose.x + LASER[0], pose.y + LASER[1], LASER[2]])
            frm.append(o + 0.3 * u)
            to.append(o + RANGE * u)
        self.ray_from = np.concatenate(frm).tolist()
        self.ray_to = np.concatenate(to).tolist()

    def start_driving(self) -> None:
        for body, wheels in self.drive:
            self.session.bullet.setJointMotorControlArray(
                body,
                wheels,
                self.session.pb.VELOCITY_CONTROL,
                targetVelocities=self.wheel_speeds,
                forces=[self.torque] * 4,
            )

    def step(self, ticks: int) -> float:
        t = time.process_time()
        for _ in range(ticks):
            self.session.step()
        return (time.process_time() - t) / ticks

    def scan(self, repeats: int) -> float:
        cast = self.session.bullet.rayTestBatch
        t = time.process_time()
        for _ in range(repeats):
            cast(self.ray_from, self.ray_to)
        return (time.process_time() - t) / repeats


def main() -> None:
    args = parse_args(__doc__.splitlines()[0])
    rounds, ticks, scans = (5, 40, 5) if args.quick else (11, 120, 15)
    with tempfile.TemporaryDirectory() as tmp:
        pybullet = PYBULLET_SOLVER_ITERATIONS
        benches = {
            "old": Bench("old", old_urdf(Path(tmp)), pybullet),
            "new": Bench("new", Path(), pybullet),
            "new, session's iterations": Bench("new", Path()),
        }
        # The scans first, while the robots stand where the rays were laid out.
        casts = {k: b for k, b in benches.items() if k in ("old", "new")}
        rays = alternate({k: (lambda b=b: b.scan(scans)) for k, b in casts.items()}, rounds)
        hits = {
            k: sum(r[0] >= 0 for r in b.session.bullet.rayTestBatch(b.ray_from, b.ray_to))
            for k, b in casts.items()
        }
        for b in benches.values():
            b.start_driving()
        steps = alternate({k: (lambda b=b: b.step(ticks)) for k, b in benches.items()}, rounds)
        for b in benches.values():
            b.session.close()
    step_gain = paired_ratio(steps["old"], steps["new"])
    ray_gain = paired_ratio(rays["old"], rays["new"])
    solver_gain = paired_ratio(steps["new"], steps["new, session's iterations"])
    at = f"{PYBULLET_SOLVER_ITERATIONS} solver iterations"
    figures = [
        figure(
            f"stepping, ten-link body, N = 10, {at}", median(steps["old"]) * 1e3, "ms CPU / tick"
        ),
        figure(
            f"stepping, one-base body, N = 10, {at}", median(steps["new"]) * 1e3, "ms CPU / tick"
        ),
        figure(
            "stepping gain",
            step_gain,
            "x",
            kind="ratio",
            baseline="ten-link body",
            target=(">=", 1.8),
        ),
        figure("lidar, ten-link body, 10 x 1081 beams", median(rays["old"]) * 1e3, "ms CPU"),
        figure("lidar, one-base body, 10 x 1081 beams", median(rays["new"]) * 1e3, "ms CPU"),
        figure(
            "lidar gain",
            ray_gain,
            "x",
            kind="ratio",
            baseline="ten-link body",
            target=(">=", 1.25),
        ),
        figure(
            f"stepping, one-base body, N = 10, {SOLVER_ITERATIONS} solver iterations",
            median(steps["new, session's iterations"]) * 1e3,
            "ms CPU / tick",
        ),
        figure(
            f"stepping gain of {SOLVER_ITERATIONS} solver iterations",
            solver_gain,
            "x",
            kind="ratio",
            baseline=f"{PYBULLET_SOLVER_ITERATIONS} iterations",
        ),
    ]
    publish(
        "body",
        "The one-base Pioneer 3-AT against the ten-link body",
        figures,
        params={"robots": N_ROBOTS, "beams": BEAMS, "rounds": rounds, "ticks": ticks},
        notes=[f"beams that hit a body: old {hits['old']}, new {hits['new']}"],
    )


if __name__ == "__main__":
    main()
