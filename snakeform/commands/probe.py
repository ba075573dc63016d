"""``snakeform probe WORLD --at X Y THETA_DEG [--target X Y THETA_DEG]``: what the sensors see.

Places a Pioneer 3-AT at ``--at`` (kinematic mode; nothing is stepped, contacts and the
broadphase are refreshed once), optionally a second one at ``--target``, casts one lidar scan and
takes one camera frame of the target. The camera's Markov chain is in its good state (a single
frame) and the follower is at rest (omega = 0), so blur never fires; the world's light-zone
factor at ``--at`` still applies, drawn from the seeded generator.

``--json`` prints one JSON object, a contract::

    {"lidar": {"angle_min": rad, "angle_increment": rad, "range_min": m, "range_max": m,
               "ranges": [m, ...],
               "nearest": {"rho": m | null, "alpha": rad | null}},
     "detection": {"visible": bool, "reason": str, "rho": m | null, "alpha": rad | null}}

``ranges`` are in the laser frame (misses read range_max). ``nearest`` is the nearest return
measured from the robot's centre in its base_link, nothing masked (null when no beam hits).
``detection`` is the camera's verdict on the target with rho, alpha between the reference points
(null unless visible); without ``--target`` it is
``{"visible": false, "reason": "no_target", "rho": null, "alpha": null}``.

A pose off the floor, too close to its edge or overlapping an obstacle (or the other robot), and
any world file error, raise :class:`~snakeform.errors.InputError` (exit status 2).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from snakeform.commands.args import finite_float, non_negative_int
from snakeform.errors import InputError
from snakeform.measurement import nearest_obstacle, sector_minima
from snakeform.physics import CONTACT_BODY_B, CONTACT_DISTANCE, PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.robots.shapes import body_footprint
from snakeform.sensors.camera import Camera, CameraConfig
from snakeform.sensors.lidar import LidarArray, LidarConfig
from snakeform.types import Pose2D
from snakeform.world import BuiltWorld, WorldSpec, build_world, load_world

NO_TARGET = "no_target"
SUMMARY_SECTOR_DEG = 30.0  # width of the human summary's sectors


@dataclass(frozen=True, slots=True)
class _Extras:
    hits: int
    sectors: tuple[tuple[float, float, float], ...]  # (lo rad, hi rad, min distance m)
    detection_factor: float
    true_rho: float | None
    true_alpha: float | None


def _check_pose(spec: WorldSpec, pose: Pose2D, flag: str) -> None:
    geo = spec.geometry
    hx, hy = spec.floor_size[0] / 2, spec.floor_size[1] / 2
    if not (math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.theta)):
        raise InputError(flag, "", f"pose must be finite numbers, got {pose}")
    if not geo.inside_floor(pose.x, pose.y):
        raise InputError(
            flag,
            "",
            f"({pose.x:g}, {pose.y:g}) m is outside the floor of {spec.name} "
            f"(x in [{-hx:g}, {hx:g}], y in [{-hy:g}, {hy:g}])",
        )


def _check_placed(
    session: PhysicsSession,
    world: BuiltWorld,
    robot: Pioneer3AT,
    pose: Pose2D,
    flag: str,
    others: dict[int, str],
) -> None:
    """Refuse a robot that overlaps an obstacle, another robot or the floor's edge."""
    spec = world.spec
    geo = spec.geometry
    x0, x1, y0, y1 = body_footprint(session, robot.body_id)
    inscribed = min(x1, -x0, y1, -y0)
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    corners = [(pose.x + c * a - s * b, pose.y + s * a + c * b) for a in (x0, x1) for b in (y0, y1)]
    on_floor = all(geo.inside_floor(x, y) for x, y in corners)  # a corner too, at any heading
    if not on_floor or not geo.is_free(pose.x, pose.y, inscribed):
        label, dist = geo.nearest_obstacle(pose.x, pose.y)
        if dist <= inscribed:
            where = "inside" if dist == 0.0 else f"{dist:.3f} m from"
            raise InputError(
                flag,
                "",
                f"a robot at ({pose.x:g}, {pose.y:g}) m would overlap {label} (its centre "
                f"{where} it; the robot needs {inscribed:.3f} m)",
            )
        raise InputError(
            flag, "", f"a robot at ({pose.x:g}, {pose.y:g}) m would stick out of the floor"
        )
    deepest: dict[int, float] = {}  # body -> its deepest contact point's penetration (m)
    for c in session.bullet.getContactPoints(bodyA=robot.body_id):
        other, depth = c[CONTACT_BODY_B], -c[CONTACT_DISTANCE]
        if other == world.floor_id or other == robot.body_id or depth <= 0.0:
            continue
        if other in others and flag == "--at":
            continue  # an overlap of the two robots is the target's fault
        deepest[other] = max(depth, deepest.get(other, 0.0))
    if deepest:
        other = max(deepest, key=deepest.__getitem__)
        what = world.label_of(other) or others.get(other, f"body {other}")
        raise InputError(
            flag,
            "",
            f"a robot at ({pose.x:g}, {pose.y:g}) m, {math.degrees(pose.theta):g} deg "
            f"would overlap {what} (by {deepest[other]:.3f} m)",
        )


def _probe(
    spec: WorldSpec,
    at: Pose2D,
    target: Pose2D | None,
    noise: bool,
    seed: int,
    lidar_cfg: LidarConfig | None,
    camera_cfg: CameraConfig | None,
) -> tuple[dict[str, Any], _Extras]:
    _check_pose(spec, at, "--at")
    if target is not None:
        _check_pose(spec, target, "--target")
    lidar_cfg = lidar_cfg or LidarConfig(noise=noise)
    camera_cfg = camera_cfg or CameraConfig(noise=noise)
    lidar_rng, camera_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2)
    )
    with PhysicsSession() as session:
        world = build_world(session, spec)
        robot = Pioneer3AT(session, at, DriveMode.KINEMATIC)
        other = None
        if target is not None:
            other = Pioneer3AT(session, target, DriveMode.KINEMATIC)
        session.bullet.performCollisionDetection()
        names = {robot.body_id: "the robot at --at"}
        if other is not None:
            names[other.body_id] = "the robot at --target"
        _check_placed(session, world, robot, at, "--at", names)
        if other is not None:
            _check_placed(session, world, other, target, "--target", names)

        scan = LidarArray(session, lidar_cfg, [robot]).scan([at], 0.0, [lidar_rng])[0]
        laser_xy = (robot.geometry.laser[0], robot.geometry.laser[1])
        near = nearest_obstacle(scan, laser_xy, None, 0.0)
        step = math.radians(SUMMARY_SECTOR_DEG)
        half = 0.5 * lidar_cfg.fov
        edges = np.arange(-half, half + 1e-9, step)
        if edges[-1] < half - 1e-9:
            edges = np.append(edges, half)
        bounds = list(zip(edges[:-1], edges[1:], strict=True))
        minima = sector_minima(scan, laser_xy, bounds)

        factor = spec.geometry.detection_factor(at.x, at.y)
        if other is None:
            detection = {"visible": False, "reason": NO_TARGET, "rho": None, "alpha": None}
            true_rho = true_alpha = None
        else:
            camera = Camera(session, camera_cfg, robot.geometry.camera, camera_rng)
            det = camera.frame(
                robot.state(),
                other.state(),
                other.body_id,
                other.geometry,
                factor,
                chain_bad=False,
            )
            detection = {
                "visible": det.visible,
                "reason": det.reason.value,
                "rho": det.rho,
                "alpha": det.alpha,
            }
            true_rho, true_alpha = det.true_rho, det.true_alpha

    result = {
        "lidar": {
            "angle_min": scan.angle_min,
            "angle_increment": scan.angle_increment,
            "range_min": scan.range_min,
            "range_max": scan.range_max,
            "ranges": [float(r) for r in scan.ranges],
            "nearest": {
                "rho": near.rho_o if math.isfinite(near.rho_o) else None,
                "alpha": near.alpha_o if math.isfinite(near.rho_o) else None,
            },
        },
        "detection": detection,
    }
    extras = _Extras(
        int(np.count_nonzero(scan.hit)),
        tuple((float(lo), float(hi), d) for (lo, hi), d in zip(bounds, minima, strict=True)),
        factor,
        true_rho,
        true_alpha,
    )
    return result, extras


def probe(
    world_spec: WorldSpec,
    at: Pose2D,
    target: Pose2D | None = None,
    noise: bool = True,
    seed: int = 0,
    *,
    lidar_cfg: LidarConfig | None = None,
    camera_cfg: CameraConfig | None = None,
) -> dict[str, Any]:
    """Probe a world: one lidar scan from a robot at ``at`` and one camera frame of a robot at
    ``target`` (poses in ``world``). Returns the ``--json`` contract (module docstring).

    lidar_cfg, camera_cfg: sensor configs (default: the defaults, with ``noise``).
    Raises InputError for a pose off the floor or overlapping an obstacle or the other robot.
    """
    return _probe(world_spec, at, target, noise, seed, lidar_cfg, camera_cfg)[0]


def format_summary(result: dict[str, Any], extras: _Extras, world: str, at: Pose2D) -> str:
    """The human-readable summary of a probe."""
    lid, det = result["lidar"], result["detection"]
    lines = [
        f"world {world}, robot at ({at.x:g}, {at.y:g}) m, heading {math.degrees(at.theta):g} deg",
        f"lidar: {len(lid['ranges'])} beams over "
        f"{math.degrees(-lid['angle_min']):g} deg each side, {extras.hits} hits "
        f"({lid['range_min']:g}..{lid['range_max']:g} m)",
    ]
    near = lid["nearest"]
    if near["rho"] is None:
        lines.append("  nearest return: none")
    else:
        lines.append(
            f"  nearest return from the centre: rho {near['rho']:.3f} m, "
            f"alpha {math.degrees(near['alpha']):+.1f} deg"
        )
    lines.append("  sector (deg, base_link)   nearest from the centre")
    for lo, hi, d in extras.sectors:
        dist = "-" if not math.isfinite(d) else f"{d:.3f} m"
        lines.append(f"  {math.degrees(lo):+7.1f} .. {math.degrees(hi):+7.1f}   {dist}")
    if det["reason"] == NO_TARGET:
        lines.append("camera: no target (give --target X Y THETA_DEG)")
    else:
        lines.append(
            f"camera: target {'VISIBLE' if det['visible'] else 'not visible'} "
            f"({det['reason']}); true rho {extras.true_rho:.3f} m, "
            f"alpha {math.degrees(extras.true_alpha):+.2f} deg; light factor "
            f"{extras.detection_factor:g}"
        )
        if det["visible"]:
            lines.append(
                f"  reported rho {det['rho']:.3f} m, alpha {math.degrees(det['alpha']):+.2f} deg"
            )
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("world", metavar="WORLD", help="a shipped world's name or a world file")
    parser.add_argument(
        "--at",
        nargs=3,
        type=finite_float,
        required=True,
        metavar=("X", "Y", "THETA_DEG"),
        help="the robot's pose in world: x, y in metres and heading in degrees",
    )
    parser.add_argument(
        "--target",
        nargs=3,
        type=finite_float,
        metavar=("X", "Y", "THETA_DEG"),
        help="a second robot for the camera to look at",
    )
    parser.add_argument("--no-noise", action="store_true", help="noise-free sensors")
    parser.add_argument("--json", action="store_true", help="print the JSON contract")
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, metavar="K", help="noise seed (default 0)"
    )


def _pose(values) -> Pose2D:
    x, y, th = values
    return Pose2D(float(x), float(y), math.radians(float(th)))


def main(args: argparse.Namespace) -> int:
    """Run the probe; print the summary or the JSON. Raises InputError on bad input."""
    spec = load_world(args.world)
    at = _pose(args.at)
    target = _pose(args.target) if args.target is not None else None
    result, extras = _probe(spec, at, target, not args.no_noise, args.seed, None, None)
    if args.json:
        print(json.dumps(result, allow_nan=False))
    else:
        print(format_summary(result, extras, spec.name, at))
    return 0
