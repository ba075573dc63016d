"""What a run writes to its MCAP log, topic by topic (Foxglove-ready).

Topics (K is the robot index; robot_0 is the leader):

- ``/robot_K/truth`` (snakeform.RobotTruth): true pose in ``world`` and body twist, every tick;
- ``/robot_K/odom`` (foxglove.PoseInFrame): the wheel-odometry pose in ``robot_K/odom``;
- ``/robot_K/scan`` (foxglove.LaserScan): the lidar scan, in ``robot_K/base_link`` with the
  laser's mount pose;
- ``/robot_K/detection`` (snakeform.Detection): each camera frame of a follower, with the
  noise-free truth beside it;
- ``/robot_K/controller`` (snakeform.ControllerDebug): state, region, rho_o/alpha_o, barrier
  values, path-following errors, nominal, raw and saturated commands;
- ``/robot_K/cmd`` (snakeform.Command): the raw and the saturated command of every robot;
- ``/tf`` (foxglove.FrameTransforms): ``world -> robot_K/odom -> robot_K/base_link`` each tick,
  and the static ``robot_K/base_link -> robot_K/laser | robot_K/camera`` every 5 s;
- ``/world`` (foxglove.SceneUpdate): the static geometry, republished every 5 s so a seek shows it;
- ``/robots`` (foxglove.SceneUpdate): a box per robot coloured by its state and the camera's
  field-of-view wedge, at 2 Hz and on every state change;
- ``/events`` (foxglove.Log) and ``/events/typed`` (snakeform.Event): leader_lost,
  leader_reacquired, recovery start and end, gave_up, collisions, and violations of the
  constraints (4) and (6).

A transform tree gives each frame one parent, so the truth ``world -> robot_K/base_link`` is
published as ``world -> robot_K/odom`` (the odometry's drift, truth o odom^-1) followed by the
odometry ``robot_K/odom -> robot_K/base_link``: composing the two gives the true pose exactly.
"""

from __future__ import annotations

import dataclasses
import math
import platform
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import orjson
import shapely

from snakeform import __version__
from snakeform import schemas as S
from snakeform.agents.follower import FollowerDebug, FollowerOutput, FollowerState
from snakeform.agents.params import within_constraints
from snakeform.gui import STATE_RGB
from snakeform.recording import Recorder
from snakeform.types import Detection, LidarScan, Pose2D, RobotState, Twist

if TYPE_CHECKING:
    from snakeform.config import Scenario
    from snakeform.sim import Contact, Simulation

WORLD_PERIOD_NS = 5_000_000_000
ROBOTS_PERIOD_NS = 500_000_000
STATE_COLOURS = {k: (*rgb, 0.9) for k, rgb in STATE_RGB.items()}


def _colour(rgba) -> dict[str, float]:
    r, g, b, a = rgba
    return {"r": r, "g": g, "b": b, "a": a}


def _twist(t: Twist) -> dict[str, float]:
    return {"v": t.v, "omega": t.omega}


def controller_msg(
    robot: str, leader: str, d: FollowerDebug, raw: Twist, saturated: Twist
) -> dict[str, Any]:
    """The snakeform.ControllerDebug payload of one follower tick (without its timestamp)."""
    f = S.finite_or_none
    path = None
    if d.path is not None:
        p = d.path
        path = {
            "vx": p.vx,
            "vy": p.vy,
            "vtheta": p.vtheta,
            "delta": p.delta,
            "l": p.l,
            "l_dot": p.l_dot,
        }
    return {
        "robot": robot,
        "leader": leader,
        "state": d.state.value,
        "region": d.region.value,
        "rho_o": f(d.rho_o),
        "alpha_o": f(d.alpha_o) if math.isfinite(d.rho_o) else None,
        "rho": f(d.rho),
        "alpha": f(d.alpha),
        "b_rho": f(d.b_rho),
        "b_alpha": f(d.b_alpha),
        "grad_b_rho": f(d.grad_b_rho),
        "grad_b_alpha": f(d.grad_b_alpha),
        "path": path,
        "missed_frames": d.missed_frames,
        "recovery_phase": d.recovery_phase,
        "nominal": _twist(d.nominal),
        "raw": _twist(raw),
        "saturated": _twist(saturated),
    }


def _entity(t_ns: int, frame: str, ident: str, **prims) -> dict[str, Any]:
    ent = {
        "timestamp": S.stamp(t_ns),
        "frame_id": frame,
        "id": ident,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [],
    }
    for kind in (
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ):
        ent[kind] = prims.get(kind, [])
    return ent


def _pose3(x: float, y: float, z: float, yaw: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": S.yaw_quaternion(yaw)}


def _extruded(points, height: float, rgba) -> dict[str, Any]:
    """A prism over a (possibly non-convex) polygon, as a triangle list."""
    poly = shapely.Polygon(points)
    tris = shapely.constrained_delaunay_triangles(poly)
    pts: list[dict[str, float]] = []
    for tri in shapely.get_parts(tris):
        coords = list(tri.exterior.coords)[:3]
        for z in (height,):
            pts.extend({"x": x, "y": y, "z": z} for x, y in coords)
    ring = list(poly.exterior.coords)
    for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True):
        a, b = {"x": x0, "y": y0, "z": 0.0}, {"x": x1, "y": y1, "z": 0.0}
        c, d = {"x": x1, "y": y1, "z": height}, {"x": x0, "y": y0, "z": height}
        pts.extend([a, b, c, a, c, d])
    return {
        "pose": _pose3(0, 0, 0),
        "points": pts,
        "color": _colour(rgba),
        "colors": [],
        "indices": [],
    }


def world_scene(scenario: Scenario, t_ns: int) -> dict[str, Any]:
    """The static geometry of the world as one foxglove.SceneUpdate."""
    w = scenario.world
    grey, wall, obst = (0.55, 0.55, 0.55, 1.0), (0.7, 0.7, 0.72, 1.0), (0.55, 0.4, 0.25, 1.0)
    fx, fy = w.floor_size
    cubes = [
        {
            "pose": _pose3(0, 0, -0.005),
            "size": {"x": fx, "y": fy, "z": 0.01},
            "color": _colour((0.9, 0.9, 0.88, 1.0)),
        }
    ]
    for wl in w.walls:
        (cx, cy) = wl.center
        cubes.append(
            {
                "pose": _pose3(cx, cy, wl.height / 2, wl.yaw),
                "size": {"x": wl.length, "y": wl.thickness, "z": wl.height},
                "color": _colour(wall),
            }
        )
    for b in w.boxes:
        cubes.append(
            {
                "pose": _pose3(b.center[0], b.center[1], b.size[2] / 2, b.yaw),
                "size": {"x": b.size[0], "y": b.size[1], "z": b.size[2]},
                "color": _colour(obst),
            }
        )
    cylinders = [
        {
            "pose": _pose3(c.center[0], c.center[1], c.height / 2),
            "size": {"x": 2 * c.radius, "y": 2 * c.radius, "z": c.height},
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": _colour(obst),
        }
        for c in w.cylinders
    ]
    triangles = [_extruded(p.points, p.height, grey) for p in w.polygons]
    triangles += [_extruded(z.polygon, 0.01, (1.0, 0.9, 0.2, 0.25)) for z in w.light_zones]
    ent = _entity(t_ns, "world", "world", cubes=cubes, cylinders=cylinders, triangles=triangles)
    ent["frame_locked"] = False
    return {"deletions": [], "entities": [ent]}


def _fov_wedge(half_fov: float, d_min: float, d_max: float) -> list[dict[str, float]]:
    pts = []
    steps = 12
    for i in range(steps + 1):
        a = -half_fov + 2 * half_fov * i / steps
        pts.append({"x": d_max * math.cos(a), "y": d_max * math.sin(a), "z": 0.0})
    for i in range(steps, -1, -1):
        a = -half_fov + 2 * half_fov * i / steps
        pts.append({"x": d_min * math.cos(a), "y": d_min * math.sin(a), "z": 0.0})
    pts.append(pts[0])
    return pts


class RunLog:
    """Writes one run's ticks into an MCAP file through a :class:`Recorder`."""

    def __init__(self, rec: Recorder, scenario: Scenario, sim: Simulation):
        self.rec = rec
        self.scenario = scenario
        self.sim = sim
        n = len(sim.robots)
        self.names = [f"robot_{k}" for k in range(n)]
        topics = []
        for k, name in enumerate(self.names):
            topics += [
                (f"/{name}/truth", "snakeform.RobotTruth"),
                (f"/{name}/odom", "foxglove.PoseInFrame"),
                (f"/{name}/scan", "foxglove.LaserScan"),
                (f"/{name}/cmd", "snakeform.Command"),
            ]
            if k > 0:
                topics += [
                    (f"/{name}/detection", "snakeform.Detection"),
                    (f"/{name}/controller", "snakeform.ControllerDebug"),
                ]
        topics += [
            ("/tf", "foxglove.FrameTransforms"),
            ("/world", "foxglove.SceneUpdate"),
            ("/robots", "foxglove.SceneUpdate"),
            ("/events", "foxglove.Log"),
            ("/events/typed", "snakeform.Event"),
        ]
        for topic, schema in topics:
            rec.register(topic, schema)
        self._next_world = 0
        self._next_robots = 0
        self._states = ["leader"] + [FollowerState.ACQUIRING.value] * (n - 1)
        self._in_4 = [True] * n
        self._over_6 = [False] * n
        g = sim.robots[0].geometry
        self._laser = g.laser
        self._camera = g.camera

    @classmethod
    def open(cls, path: Path, scenario: Scenario, sim: Simulation) -> RunLog:
        import pybullet

        meta = {
            "scenario": {k: orjson.dumps(v).decode() for k, v in scenario.raw.items()},
            "run": {
                "seed": str(scenario.seed),
                "snakeform_version": __version__,
                "pybullet_version": str(pybullet.getAPIVersion()),
                "python_version": platform.python_version(),
                "platform": sys.platform,
                "mode": scenario.mode.value,
                "robots": str(len(sim.robots)),
                "control_period_s": repr(scenario.timing.control_period_s),
            },
            "formation": sim.formation.to_metadata(),
            "controllers": {
                f"robot_{k}": orjson.dumps(dataclasses.asdict(p)).decode()
                for k, p in sim.params.items()
            },
            "spawn": {
                f"robot_{k}": orjson.dumps([p.x, p.y, p.theta]).decode()
                for k, p in enumerate(sim.spawn)
            },
        }
        attachments = []
        for label, p in (("scenario.yaml", scenario.path), ("world.yaml", scenario.world_path)):
            if p is not None and Path(p).is_file():
                attachments.append((label, "application/yaml", Path(p).read_bytes()))
        rec = Recorder(path, metadata=meta, attachments=attachments, overwrite=True)
        return cls(rec, scenario, sim)

    # -- per tick ---------------------------------------------------------------------------
    def tick(
        self,
        sim: Simulation,
        states: list[RobotState],
        scans: list[LidarScan] | None,
        detections: dict[int, Detection | None],
        odoms: list[Pose2D],
        raw: list[Twist],
        sat: list[Twist],
        outputs: dict[int, FollowerOutput],
        lout,
        contacts: list[Contact],
    ) -> None:
        t = sim.session.time_ns
        w = self.rec.write
        p = self.scenario.controller
        transforms = []
        for k, name in enumerate(self.names):
            st = states[k]
            w(f"/{name}/truth", t, S.robot_truth_msg(name, st))
            o = odoms[k]
            w(
                f"/{name}/odom",
                t,
                {"frame_id": f"{name}/odom", "pose": S.pose_msg(o.x, o.y, o.theta)},
            )
            if scans is not None:
                w(f"/{name}/scan", t, S.laser_scan_msg(scans[k], f"{name}/base_link", self._laser))
            w(f"/{name}/cmd", t, S.command_msg(name, raw[k], sat[k]))
            drift = st.pose.compose(o.inverse())
            transforms.append(
                S.frame_transform_msg(t, "world", f"{name}/odom", drift.x, drift.y, drift.theta)
            )
            transforms.append(
                S.frame_transform_msg(t, f"{name}/odom", f"{name}/base_link", o.x, o.y, o.theta)
            )
            if k == 0:
                continue
            pred = f"robot_{sim.formation.predecessor[k]}"
            det = detections.get(k)
            if det is not None:
                w(f"/{name}/detection", t, S.detection_msg(name, pred, det))
            out = outputs.get(k)
            if out is not None:
                w(f"/{name}/controller", t, controller_msg(name, pred, out.debug, raw[k], sat[k]))
                for ev in out.events:
                    self._event(
                        t,
                        ev.kind.value,
                        name,
                        ev.from_state.value,
                        ev.to_state.value,
                        ev.reason,
                        {"duration_s": S.finite_or_none(ev.duration_s)}
                        if ev.duration_s is not None
                        else {},
                    )
                state = out.debug.state.value
                if state != self._states[k]:
                    self._states[k] = state
                    self._next_robots = t
            self._constraints(t, k, name, states, raw[k], p)
        if t >= self._next_world:
            transforms += self._static_frames(t)
        w("/tf", t, {"transforms": transforms})
        if t >= self._next_world:
            w("/world", t, world_scene(self.scenario, t))
            self._next_world = t + WORLD_PERIOD_NS
        if t >= self._next_robots:
            w("/robots", t, self._robots_scene(t))
            self._next_robots = t + ROBOTS_PERIOD_NS
        for c in contacts:
            self._event(
                t,
                "collision",
                self.names[c.robot],
                None,
                None,
                f"{self.names[c.robot]} touched {c.other}",
                {"other": c.other},
                level="ERROR",
            )
        self.rec.maybe_flush(t)

    def _constraints(self, t, k, name, states, raw: Twist, p) -> None:
        pred = states[self.sim.formation.predecessor[k]].pose
        rel = states[k].pose.relative(pred)
        rho, alpha = math.hypot(rel.x, rel.y), math.atan2(rel.y, rel.x)
        inside = within_constraints(rho, alpha, p)
        if inside != self._in_4[k]:
            self._in_4[k] = inside
            kind = "constraint_4_restored" if inside else "constraint_4_violated"
            self._event(
                t,
                kind,
                name,
                None,
                None,
                f"true rho {rho:.3f} m, alpha {math.degrees(alpha):.1f} deg",
                {"rho": rho, "alpha": alpha},
                level="INFO" if inside else "WARNING",
            )
        over = abs(raw.v) > p.v_max + 1e-9 or abs(raw.omega) > p.omega_max + 1e-9
        if over != self._over_6[k]:
            self._over_6[k] = over
            if over:
                self._event(
                    t,
                    "constraint_6_violated",
                    name,
                    None,
                    None,
                    f"raw command v {raw.v:.3f} m/s, omega {raw.omega:.3f} rad/s "
                    "exceeds the input bounds (saturated)",
                    {"v": raw.v, "omega": raw.omega},
                    level="WARNING",
                )

    def _event(self, t, kind, robot, from_state, to_state, reason, details, level="INFO"):
        self.rec.write(
            "/events/typed",
            t,
            S.event_msg(
                kind,
                robot=robot,
                from_state=from_state,
                to_state=to_state,
                reason=reason,
                details=details,
            ),
        )
        text = f"{robot}: {kind}" + (f" ({reason})" if reason else "")
        self.rec.write("/events", t, S.log_msg(level, text, "snakeform.sim"))

    def _static_frames(self, t: int) -> list[dict[str, Any]]:
        out = []
        lx, ly, lz = self._laser
        cx, cy, cz = self._camera
        ah = self.sim.robots[0].geometry.axle_height
        for name in self.names:
            out.append(
                S.frame_transform_msg(t, f"{name}/base_link", f"{name}/laser", lx, ly, 0.0, lz - ah)
            )
            out.append(
                S.frame_transform_msg(
                    t, f"{name}/base_link", f"{name}/camera", cx, cy, 0.0, cz - ah
                )
            )
        return out

    def _robots_scene(self, t: int) -> dict[str, Any]:
        g = self.sim.robots[0].geometry
        length, width = g.footprint
        cam = self.scenario.sensors.camera
        ents = []
        for k, name in enumerate(self.names):
            colour = _colour(STATE_COLOURS[self._states[k]])
            cube = {
                "pose": _pose3(0, 0, g.height / 2 - g.axle_height),
                "size": {"x": length, "y": width, "z": g.height},
                "color": colour,
            }
            text = {
                "pose": _pose3(0, 0, g.height + 0.2),
                "billboard": True,
                "font_size": 14.0,
                "scale_invariant": True,
                "color": _colour((0, 0, 0, 1)),
                "text": f"{name} {self._states[k]}",
            }
            ents.append(_entity(t, f"{name}/base_link", name, cubes=[cube], texts=[text]))
            if k > 0:
                wedge = {
                    "type": 0,
                    "pose": _pose3(0, 0, 0),
                    "thickness": 0.02,
                    "scale_invariant": False,
                    "points": _fov_wedge(cam.half_fov, cam.d_min, cam.d_max),
                    "color": _colour((0.2, 0.5, 1.0, 0.8)),
                    "colors": [],
                    "indices": [],
                }
                ents.append(_entity(t, f"{name}/camera", f"{name}/fov", lines=[wedge]))
        return {"deletions": [], "entities": ents}

    def close(self, wall_s: float, interrupted: int | None) -> None:
        self.rec.add_metadata(
            "result",
            {
                "wall_s": f"{wall_s:.6f}",
                "interrupted": "" if interrupted is None else str(interrupted),
                "sim_s": f"{self.sim.session.time_s:.6f}",
            },
        )
        self.rec.close()
