"""The Pioneer 3-AT: load the URDF, turn (v, omega) commands into wheel motion, read the true state.

Two fidelity modes:

- ``dynamic`` (default): the four wheels are driven by PyBullet velocity motors with the motors'
  torque limit, behind a rate limiter on (v, omega) that stands for the robot's acceleration limits
  (the real firmware ramps too), so the robot has inertia and does not stop dead. Skid steering
  slips, so the (v, omega) -> wheel-speed conversion uses an *effective* track width, larger than
  the geometric one, calibrated so that commanded rates are met in steady state on the default
  floor friction (see docs/robot.md and tools/calibrate_drive.py).
- ``kinematic``: the unicycle model (1) is integrated exactly over each control period and the body
  is teleported; PyBullet still detects contacts and casts rays against it.

Both modes saturate the command to |v| <= v_max, |omega| <= omega_max and return the saturated
command so that the caller can log it beside the raw one. The body is one rigid base (chassis,
deck and sensor housings) and four wheels; geometry (wheel radius, track) is read from the
loaded body by joint *name*, and the sensor frames from the URDF's ``<sensor>`` elements.
"""

from __future__ import annotations

import enum
import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from snakeform.physics import URDF_DIR, PhysicsSession
from snakeform.ranges import (
    Accel,
    AngularSpeed,
    Friction,
    NonNegative,
    NonNegativeGain,
    Positive,
    PositiveMetres,
    Speed,
)
from snakeform.robots.shapes import body_footprint
from snakeform.types import Pose2D, RobotState, Twist, quaternion_yaw, yaw_quaternion

URDF_PATH = URDF_DIR / "pioneer3at.urdf"
WHEEL_JOINTS = (
    "front_left_wheel_joint",
    "front_right_wheel_joint",
    "rear_left_wheel_joint",
    "rear_right_wheel_joint",
)
LEFT_WHEELS = ("front_left_wheel_joint", "rear_left_wheel_joint")
SENSOR_FRAMES = ("laser", "camera")


@functools.cache
def sensor_frames(path: Path = URDF_PATH) -> dict[str, tuple[float, float, float]]:
    """The origins (x, y, z, m, in ``base_link``) of the URDF's ``<sensor>`` elements by name.

    The chassis, deck and sensor housings are one link, so the laser and camera frames are not
    links: the file states them as sensors on base_link, which PyBullet does not load.
    """
    frames = {}
    for sensor in ET.parse(path).getroot().iter("sensor"):
        parent, origin = sensor.find("parent"), sensor.find("origin")
        if parent is None or parent.get("link") != "base_link" or origin is None:
            raise RuntimeError(f"{path}: sensor {sensor.get('name')!r} is not on base_link")
        x, y, z = (float(v) for v in origin.get("xyz", "0 0 0").split())
        frames[sensor.get("name")] = (x, y, z)
    missing = [n for n in SENSOR_FRAMES if n not in frames]
    if missing:
        raise RuntimeError(f"{path}: missing sensor frames {missing}")
    return frames


class DriveMode(enum.StrEnum):
    DYNAMIC = "dynamic"
    KINEMATIC = "kinematic"


@dataclass(frozen=True, slots=True)
class DriveParams:
    """Drive limits and the skid-steer calibration.

    v_max (m/s), omega_max (rad/s): command saturation (the paper's v_F_bar, omega_F_bar).
    accel_max (m/s^2), alpha_max (rad/s^2): acceleration limits of the dynamic mode.
    wheel_torque_max (N m): each wheel motor's torque limit.
    effective_track (m): the skid-steer track width B_eff in omega = (v_r - v_l) / B_eff;
    calibrated for the default floor friction (0.8 x 1.0) in docs/robot.md.
    wheel_friction: lateral friction coefficient of the tyres (PyBullet multiplies it with the
    floor's).
    yaw_rate_kp (1), yaw_rate_ki (1/s), yaw_rate_i_max (rad/s): the gyro-aided yaw-rate loop of
    the dynamic mode. Skid steering slips more in some manoeuvres than in others, so the
    firmware-style loop corrects the wheel-speed difference with the measured yaw rate, as the
    Pioneer's gyro correction does; kp = ki = 0 turns it off (open loop through B_eff only).
    gyro_odometry: in the dynamic mode the odometry's heading rate is the gyro's (the body's
    yaw rate) and only its distance the wheels', as the Pioneer's gyro-corrected odometry
    reports them; False: both from the wheels through B_eff (paper note 76).
    """

    v_max: Speed = 0.7
    omega_max: AngularSpeed = 2.0
    accel_max: Accel = 1.0
    alpha_max: Accel = 6.0
    wheel_torque_max: Positive = 6.0
    effective_track: PositiveMetres = 0.98
    wheel_friction: Friction = 1.0
    yaw_rate_kp: NonNegativeGain = 0.3
    yaw_rate_ki: NonNegativeGain = 3.0
    yaw_rate_i_max: NonNegative = 0.5
    gyro_odometry: bool = True


def saturate(cmd: Twist, v_max: float, omega_max: float) -> Twist:
    """Clip a command to |v| <= v_max (m/s) and |omega| <= omega_max (rad/s)."""
    v, w = cmd.v, cmd.omega
    if -v_max <= v <= v_max and -omega_max <= w <= omega_max:
        return cmd  # already within the limits (NaN fails the test and is clipped as before)
    return Twist(min(max(v, -v_max), v_max), min(max(w, -omega_max), omega_max))


def unicycle_step(pose: Pose2D, cmd: Twist, dt: float) -> Pose2D:
    """Exact integration of the unicycle model (1) over dt seconds at a constant command."""
    th = pose.theta
    if abs(cmd.omega) < 1e-9:
        return Pose2D(pose.x + cmd.v * dt * math.cos(th), pose.y + cmd.v * dt * math.sin(th), th)
    th1 = th + cmd.omega * dt
    r = cmd.v / cmd.omega
    return Pose2D(
        pose.x + r * (math.sin(th1) - math.sin(th)),
        pose.y - r * (math.cos(th1) - math.cos(th)),
        math.remainder(th1, math.tau),
    )


@dataclass(frozen=True, slots=True)
class RobotGeometry:
    """Geometry read from the URDF, in metres, in ``base_link``.

    wheel_radius, track (lateral distance between left and right wheel centres), wheelbase,
    axle_height (base_link's height above the floor), footprint (length, width) of the
    rectangle around every collision shape, footprint_radius (half diagonal), laser (x, y, z)
    and camera (x, y, z) frame origins (z above the floor), height (the body's top above the
    floor).
    """

    wheel_radius: float
    track: float
    wheelbase: float
    axle_height: float
    footprint: tuple[float, float]
    footprint_radius: float
    laser: tuple[float, float, float]
    camera: tuple[float, float, float]
    height: float


class Pioneer3AT:
    """One Pioneer 3-AT body in a physics session.

    pose is in ``world``; commands are body-frame (v m/s, omega rad/s).
    """

    def __init__(
        self,
        session: PhysicsSession,
        pose: Pose2D,
        mode: DriveMode = DriveMode.DYNAMIC,
        params: DriveParams | None = None,
        colour: tuple[float, float, float, float] | None = None,
    ):
        self.session = session
        self.mode = DriveMode(mode)
        self.params = params or DriveParams()
        b, pb = session.bullet, session.pb
        self._b = b
        # The client's methods, bound once: BulletClient looks each one up on every access.
        self._get_base = b.getBasePositionAndOrientation
        self._get_velocity = b.getBaseVelocity
        self._reset_base = b.resetBasePositionAndOrientation
        self._set_motors = b.setJointMotorControlArray
        self._get_joints = b.getJointStates
        self._velocity_control = pb.VELOCITY_CONTROL
        self.body_id = session.load_urdf(
            URDF_PATH,
            (pose.x, pose.y, 0.0),
            yaw_quaternion(pose.theta),
            flags=pb.URDF_USE_IMPLICIT_CYLINDER | pb.URDF_USE_INERTIA_FROM_FILE,
        )
        self.joint = {}
        for j in range(b.getNumJoints(self.body_id)):
            self.joint[b.getJointInfo(self.body_id, j)[1].decode()] = j
        missing = [n for n in WHEEL_JOINTS if n not in self.joint]
        if missing:
            raise RuntimeError(f"{URDF_PATH}: missing wheel joints {missing}")
        self.wheel_ids = [self.joint[n] for n in WHEEL_JOINTS]
        # PyBullet places and reports the base by its centre of mass; base_link's origin sits
        # at the axle height, centred between the wheels.
        self._com = tuple(b.getDynamicsInfo(self.body_id, -1)[3])
        self._z0 = 0.11 + 0.002
        self._teleport(Pose2D(pose.x, pose.y, 0.0))  # extents are measured axis-aligned
        self.geometry = self._read_geometry()
        self._z0 = self.geometry.axle_height + 0.002
        self._teleport(pose)
        # PyBullet arms a velocity motor on every revolute joint; disable them before driving.
        b.setJointMotorControlArray(
            self.body_id,
            self.wheel_ids,
            pb.VELOCITY_CONTROL,
            targetVelocities=[0.0] * 4,
            forces=[0.0] * 4,
        )
        for w in self.wheel_ids:
            b.changeDynamics(
                self.body_id,
                w,
                lateralFriction=self.params.wheel_friction,
                rollingFriction=0.0,
                spinningFriction=0.0,
                # Only touching points load the solver: a rolling tyre leaves speculative points
                # (up to 2 mm off the floor) behind in its manifold, and solving those too drags
                # the robot backwards when it turns in place (4 cm/s) and costs solver time.
                contactProcessingThreshold=0.0,
            )
        if colour is not None:
            b.changeVisualShape(self.body_id, -1, rgbaColor=colour)
        self._pose = pose
        self._ramped = Twist(0.0, 0.0)
        self._yaw_i = 0.0
        self._last_cmd = Twist(0.0, 0.0)
        # The wheel motors' targets (rad/s) and torque limit (N m) as last sent: a motor holds
        # its setting, so an unchanged one is not sent again.
        self._motors: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _read_geometry(self) -> RobotGeometry:
        b = self._b
        # PyBullet gives a joint's origin relative to its parent's centre of mass.
        cx, cy, cz = self._com

        def frame(joint: str) -> tuple[float, float, float]:
            x, y, z = b.getJointInfo(self.body_id, self.joint[joint])[14]
            return (x + cx, y + cy, z + cz)

        pos = {n: frame(n) for n in WHEEL_JOINTS}
        # Implicit cylinders report (length, radius, ...); the tread is the widest radius.
        shapes = b.getCollisionShapeData(self.body_id, self.joint[WHEEL_JOINTS[0]])
        radius = max(float(shape[3][1]) for shape in shapes)
        fl, rl, fr = (
            pos["front_left_wheel_joint"],
            pos["rear_left_wheel_joint"],
            pos["front_right_wheel_joint"],
        )
        track = fl[1] - fr[1]
        wheelbase = fl[0] - rl[0]
        length, width, height = self._extents(radius)
        frames = sensor_frames()
        laser, camera = frames["laser"], frames["camera"]
        return RobotGeometry(
            wheel_radius=radius,
            track=track,
            wheelbase=wheelbase,
            axle_height=radius,
            footprint=(length, width),
            footprint_radius=0.5 * math.hypot(length, width),
            laser=(laser[0], laser[1], laser[2] + radius),
            camera=(camera[0], camera[1], camera[2] + radius),
            height=height,
        )

    def _extents(self, radius: float) -> tuple[float, float, float]:
        """Length and width of the rectangle around every collision shape (the one the lidar's
        beams start outside of), and the height of the top of base_link's boxes above the
        floor, m: exact, without PyBullet's collision margins."""
        x0, x1, y0, y1 = body_footprint(self.session, self.body_id)
        cz = self._com[2]
        top = max(
            cz + shape[5][2] + 0.5 * shape[3][2]
            for shape in self._b.getCollisionShapeData(self.body_id, -1)
        )
        return (round(x1 - x0, 6), round(y1 - y0, 6), round(radius + top, 6))

    def mass(self) -> float:
        """Total mass in kg, summed over the links."""
        b = self._b
        return sum(
            b.getDynamicsInfo(self.body_id, j)[0] for j in range(-1, b.getNumJoints(self.body_id))
        )

    def apply(self, raw: Twist, measured: Twist | None = None) -> Twist:
        """Saturate a body-frame command and hand it to the drive; return the saturated command.

        In dynamic mode the command is ramped at the acceleration limits, corrected by the
        yaw-rate loop with ``measured`` (the body twist read this tick: its omega stands for the
        gyro), converted to wheel speeds with the effective track and held by the wheel motors
        until the next call. In kinematic mode it is held and integrated exactly by
        :meth:`advance_kinematic`.
        """
        p = self.params
        cmd = saturate(raw, p.v_max, p.omega_max)
        self._last_cmd = cmd
        if self.mode is DriveMode.DYNAMIC:
            dt = self.session.timing.control_period_s
            r = self._ramped
            dv = min(max(cmd.v - r.v, -p.accel_max * dt), p.accel_max * dt)
            dw = min(max(cmd.omega - r.omega, -p.alpha_max * dt), p.alpha_max * dt)
            self._ramped = r = Twist(r.v + dv, r.omega + dw)
            omega = r.omega
            if measured is not None and (p.yaw_rate_kp or p.yaw_rate_ki):
                err = r.omega - measured.omega
                i = self._yaw_i + p.yaw_rate_ki * err * dt
                self._yaw_i = i = min(max(i, -p.yaw_rate_i_max), p.yaw_rate_i_max)
                omega = r.omega + p.yaw_rate_kp * err + i
            half = 0.5 * p.effective_track * omega
            rad = self.geometry.wheel_radius
            left, right = (r.v - half) / rad, (r.v + half) / rad
            motors = (left, right, p.wheel_torque_max)
            if motors != self._motors:
                self._set_motors(
                    self.body_id,
                    self.wheel_ids,
                    self._velocity_control,
                    targetVelocities=[left, right, left, right],
                    forces=[p.wheel_torque_max] * 4,
                )
                self._motors = motors
        return cmd

    def advance_kinematic(self) -> None:
        """Kinematic mode: integrate (1) over one control period and teleport the body."""
        self._pose = unicycle_step(self._pose, self._last_cmd, self.session.timing.control_period_s)
        self._teleport(self._pose)

    def _teleport(self, pose: Pose2D) -> None:
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        cx, cy, cz = self._com
        self._reset_base(
            self.body_id,
            (pose.x + c * cx - s * cy, pose.y + s * cx + c * cy, self._z0 + cz),
            yaw_quaternion(pose.theta),
        )

    def state(self) -> RobotState:
        """The true pose in ``world`` and twist in ``base_link``."""
        if self.mode is DriveMode.KINEMATIC:
            return RobotState(self._pose, self._last_cmd)
        (x, y, _), (qx, qy, qz, qw) = self._get_base(self.body_id)
        (vx, vy, _), (_, _, wz) = self._get_velocity(self.body_id)
        theta = quaternion_yaw(qx, qy, qz, qw)
        c, s = math.cos(theta), math.sin(theta)
        cx, cy, _ = self._com
        x, y = x - (c * cx - s * cy), y - (s * cx + c * cy)
        return RobotState(Pose2D(x, y, theta), Twist(vx * c + vy * s, wz))

    def wheel_speeds(self) -> tuple[float, float]:
        """(left, right) wheel angular speeds in rad/s as the odometry reads them: from the
        held command through the effective track (kinematic); in dynamic mode their mean from
        the joint states and, with ``gyro_odometry``, their difference from the gyro (the
        body's yaw rate times B_eff), else from the joint states too."""
        p, r = self.params, self.geometry.wheel_radius
        if self.mode is DriveMode.KINEMATIC:
            c = self._last_cmd
            half = 0.5 * p.effective_track * c.omega
            return (c.v - half) / r, (c.v + half) / r
        fl, fr, rl, rr = self._get_joints(self.body_id, self.wheel_ids)
        left, right = 0.5 * (fl[1] + rl[1]), 0.5 * (fr[1] + rr[1])
        if not p.gyro_odometry:
            return left, right
        # Bullet's skid-steer turns the body at 0.5 to 1.7 times the wheels' rate through B_eff,
        # by heading (docs/robot.md): a heading from the wheels misreads every turn.
        mean = 0.5 * (left + right)
        half = 0.5 * p.effective_track * self._get_velocity(self.body_id)[1][2] / r
        return mean - half, mean + half

    @property
    def last_command(self) -> Twist:
        """The saturated command currently held by the drive."""
        return self._last_cmd
