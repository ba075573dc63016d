"""The simulation loop: schedules the phases of a control tick; holds no math.

One tick (control period 0.03 s by default):

1. read the true state of every robot (ground truth feeds the sensors and the log only);
2. sense, for every robot, at the same instant: lidar scans (one batched ray cast), the sonar
   rings, the camera's view of each follower's predecessor, wheel odometry;
3. build each follower's :class:`~snakeform.types.Measurement`;
4. compute every command with the pure controllers (leader and followers);
5. pass every command through the collision monitor (:mod:`snakeform.sim.guard`);
6. saturate and hand each command to its drive;
7. detect the contacts that began and check the constraint monitors: with all the above, the
   tick's :class:`~snakeform.tick.TickRecord`;
8. log the record (:mod:`snakeform.log.runlog`);
9. advance the physics by one control period.

The same :func:`run` serves the CLI, the tests and the sweeps.
"""

from __future__ import annotations

import gc
import time
from dataclasses import replace

import numpy as np

from snakeform.config import Scenario
from snakeform.formation import Formation, chain, follower_params, from_edges, setpoints
from snakeform.log.runlog import RunHeader, RunLog
from snakeform.log.signals import Interrupted, raised_by_signal
from snakeform.measurement import mask_radius_for
from snakeform.physics import PYBULLET_API_VERSION, PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.robots.shapes import body_footprint
from snakeform.sensors.camera import Camera, observe_many
from snakeform.sensors.lidar import LidarArray
from snakeform.sensors.odometry import WheelOdometry
from snakeform.sensors.planar import PlanarScene, body_section, check_world
from snakeform.sensors.sonar import SONAR_MOUNTS, SonarArray, body_outline
from snakeform.sim.contacts import ContactMonitor
from snakeform.sim.guard import SafetyLayer
from snakeform.sim.monitors import ConstraintMonitor
from snakeform.sim.options import RunOptions, RunResult
from snakeform.sim.team import Decision, Guarded, Team
from snakeform.spawn import place_followers
from snakeform.tick import Contact, MonitorEvent, TickRecord
from snakeform.types import Detection, LidarScan, Pose2D, RobotState, SonarReading, Twist
from snakeform.world import build_world

# The GUI's debug lines are redrawn every GUI_EVERY ticks (0.15 s): each redraw is a round trip
# to PyBullet's render thread.
GUI_EVERY = 5
SENSOR_STREAMS = ("lidar", "camera", "odometry", "sonar")  # each robot's generators, in order
ROBOT_COLOURS = (
    (0.1, 0.6, 0.1, 1.0),
    (0.8, 0.15, 0.1, 1.0),
)


def formation_of(scenario: Scenario) -> Formation:
    src = str(scenario.path) if scenario.path else "<scenario>"
    if scenario.formation.edges is not None:
        return from_edges(scenario.formation.edges, src)
    return chain(scenario.formation.followers)


def robot_rngs(seed: int, n_robots: int) -> list[dict[str, np.random.Generator]]:
    """Independent generators per robot and per sensor, all derived from the scenario's seed.

    Adding a robot never changes the streams of the robots before it, nor the sonar's the
    other sensors' (it is the fourth child, after them)."""
    root, out = np.random.SeedSequence(seed), []
    for k in range(n_robots):
        streams = np.random.SeedSequence(root.entropy, spawn_key=(k,)).spawn(len(SENSOR_STREAMS))
        rngs = map(np.random.default_rng, streams)
        out.append(dict(zip(SENSOR_STREAMS, rngs, strict=True)))
    return out


class Simulation:
    """A scenario instantiated in a physics session: the world, the robots, their sensors, the
    monitors, and the :class:`~snakeform.sim.team.Team` that decides for them.

    Construct, then call :meth:`step` and :meth:`advance` repeatedly, or use :func:`run`; the
    phases (:meth:`read_states`, :meth:`sense`, :meth:`decide`, :meth:`guard`,
    :meth:`actuate`, :meth:`contacts`, :meth:`monitor`) may also be called one by one, in that
    order. A log
    receives each tick's record (:mod:`snakeform.log.runlog`). ``ticks`` is the run's length in
    control ticks (its duration over the control period), which :func:`run` steps through.
    """

    def __init__(self, scenario: Scenario, options: RunOptions = RunOptions()):
        self.scenario = scenario
        self.options = options
        self.session = PhysicsSession(scenario.timing, gui=options.gui)
        try:
            self._build()
        except BaseException:
            self.session.close()  # a refused spawn must not leave a client (or a window) open
            raise

    def _build(self) -> None:
        scenario, options = self.scenario, self.options
        self.ticks = ticks = round(scenario.duration_s / scenario.timing.control_period_s)
        self.world = build_world(self.session, scenario.world)
        self.formation = formation_of(scenario)
        n = self.formation.size
        self.setpoints = setpoints(
            self.formation, scenario.controller.rho_d, scenario.formation.sibling_spread
        )
        self.params = {
            k: follower_params(scenario.controller, self.setpoints[k]) for k in range(1, n)
        }
        # The leader first: every robot is a Pioneer 3-AT, and the spawn needs its geometry.
        self.robots: list[Pioneer3AT] = [self._make_robot(0, scenario.leader.start)]
        geometry = self.robots[0].geometry
        planar = options.sensors and scenario.sensors.lidar.backend == "planar"
        if planar:  # refuse a world the planar scene cannot stand for before the spawn search
            check_world(scenario.world, geometry.laser[2])
        spawn = place_followers(scenario, self.formation, self.setpoints, geometry)
        self.robots += [self._make_robot(k, spawn[k]) for k in range(1, n)]
        self.spawn = spawn
        self.body_to_robot = {r.body_id: k for k, r in enumerate(self.robots)}
        self.rngs = robot_rngs(scenario.seed, n)
        geom = self.robots[0].geometry
        laser_xy = (geom.laser[0], geom.laser[1])
        mask = mask_radius_for(geom.footprint_radius)
        sens = scenario.sensors
        footprint = body_footprint(self.session, self.robots[0].body_id)
        safety = (
            SafetyLayer(scenario.safety, footprint, laser_xy, sens.sonar.cone, n)
            if scenario.safety.enabled
            else None
        )
        self.team = Team(
            scenario,
            self.params,
            laser_xy,
            mask,
            options.controllers,
            safety=safety,
            lane_half_width=geom.footprint_radius,
        )
        # The planar backend's one scene: the lidar and the cameras read it, sense() moves it.
        self.scene = (
            PlanarScene.build(self.session, self.world, self.robots, geom.laser[2], ticks=ticks)
            if planar
            else None
        )
        # The sonar casts on a planar scene of its own, at the rings' height.
        self.sonar: SonarArray | None = None
        self.sonar_readings: list[SonarReading] | None = None
        self._sonar_scene: PlanarScene | None = None
        if options.sensors and sens.sonar.enabled:
            z = sens.sonar.height
            outline = body_outline(body_section(self.session, self.robots[0].body_id, z))
            self._sonar_scene = PlanarScene.build(
                self.session, self.world, self.robots, z, section=outline, ticks=ticks
            )
            self.sonar = SonarArray(sens.sonar, self._sonar_scene, [r.body_id for r in self.robots])
        self.lidar = (
            LidarArray(self.session, sens.lidar, self.robots, self.scene)
            if options.sensors
            else None
        )
        self.cameras: dict[int, Camera] = {}
        self.odometry: list[WheelOdometry] = []
        for k, r in enumerate(self.robots):
            self.odometry.append(
                WheelOdometry(
                    sens.odometry,
                    r.geometry.wheel_radius,
                    scenario.drive.effective_track,
                    self.rngs[k]["odometry"],
                )
            )
            if k > 0:
                self.cameras[k] = Camera(
                    self.session,
                    sens.camera,
                    r.geometry.camera,
                    self.rngs[k]["camera"],
                    scene=self.scene,
                    body_id=r.body_id,
                )
        self.odom_poses = [Pose2D(0.0, 0.0, 0.0) for _ in range(n)]
        self._states = [r.state() for r in self.robots]
        self.collisions: list[Contact] = []
        self.contact_monitor = ContactMonitor(
            self.session, self.body_to_robot, self.world.labels, self.world.floor_id
        )
        self.constraint_monitor = ConstraintMonitor(self.formation.predecessor, scenario.controller)
        # Followers in camera order, with their predecessors: the sensing phase's fixed lists.
        self._camera_list = list(self.cameras.values())
        self._camera_robots = list(self.cameras)
        self._camera_targets = [self.formation.predecessor[k] for k in self._camera_robots]
        self._camera_target_ids = [self.robots[p].body_id for p in self._camera_targets]
        self._camera_target_geoms = [self.robots[p].geometry for p in self._camera_targets]
        if scenario.mode is DriveMode.KINEMATIC:
            # Teleported bodies never rest on the floor and contacts() ignores the floor, so
            # robot-floor pairs are only work for the collision detection: skip them.
            for r in self.robots:
                self.session.ignore_contacts(self.world.floor_id, r.body_id)

    # -- phases -----------------------------------------------------------------------------
    def _make_robot(self, k: int, pose: Pose2D) -> Pioneer3AT:
        """Robot k at pose (``world``), with the leader's or the followers' speed limits."""
        sc = self.scenario
        if k == 0:
            limits = (sc.leader.params.v_max, sc.leader.params.omega_max)
        else:
            limits = (sc.controller.v_max, sc.controller.omega_max)
        drive = replace(sc.drive, v_max=limits[0], omega_max=limits[1])
        return Pioneer3AT(self.session, pose, sc.mode, drive, colour=ROBOT_COLOURS[min(k, 1)])

    def read_states(self) -> list[RobotState]:
        """Every robot's true state: pose in ``world``, twist in its ``base_link``."""
        self._states = [r.state() for r in self.robots]
        return self._states

    def sense(self, states: list[RobotState]) -> tuple[list[LidarScan] | None, dict, list[Pose2D]]:
        """This tick's sensing from the true states: (every robot's scan, each in its
        ``robot_K/laser``, or None without a lidar; follower index -> camera Detection of its
        predecessor, None when no frame is due; every robot's odometry pose in its
        ``robot_K/odom``). The sonar's readings are kept for :meth:`guard`."""
        t = self.session.time_s
        dt = self.scenario.timing.control_period_s
        scans = None
        poses = [s.pose for s in states]
        for scene in (self.scene, self._sonar_scene):
            if scene is not None:
                scene.update(poses)
        if self.lidar is not None:
            scans = self.lidar.scan(poses, t, [g["lidar"] for g in self.rngs])
        if self.sonar is not None:
            self.sonar_readings = self.sonar.ping(poses, t, [g["sonar"] for g in self.rngs])
        detections: dict[int, Detection | None] = {}
        if self.options.sensors:
            if self._camera_list:
                # All cameras at once: one ray batch (same results as one by one).
                followers = [states[k] for k in self._camera_robots]
                xy = np.array([(s.pose.x, s.pose.y) for s in followers])
                factors = self.scenario.world.geometry.detection_factor_many(xy)
                seen = observe_many(
                    self._camera_list,
                    t,
                    followers,
                    [states[p] for p in self._camera_targets],
                    self._camera_target_ids,
                    self._camera_target_geoms,
                    factors,
                )
                detections = dict(zip(self._camera_robots, seen, strict=True))
            # Odometry integrates the wheel motion of the period that just ended.
            if self.session.tick > 0:
                for k, r in enumerate(self.robots):
                    wl, wr = r.wheel_speeds()
                    self.odom_poses[k] = self.odometry[k].update(wl, wr, dt)
        return scans, detections, self.odom_poses

    def decide(self, states, scans, detections, odoms) -> Decision:
        """Commands for every robot: raw commands, follower outputs, the leader's output."""
        return self.team.decide(self.session.time_s, states, scans, detections, odoms)

    def guard(self, raw: list[Twist], scans: list[LidarScan] | None) -> Guarded:
        """The collision monitor over the raw commands (m/s, rad/s in each ``base_link``), with
        this tick's scans and sonar: (the commands it lets through, its events)."""
        return self.team.guard(self.session.time_s, raw, scans, self.sonar_readings)

    def actuate(self, raw: list[Twist]) -> list[Twist]:
        """Hand each command to its drive; the yaw-rate loop uses the twist read this tick."""
        states = self._states
        return [r.apply(c, s.twist) for r, c, s in zip(self.robots, raw, states, strict=True)]

    def advance(self) -> None:
        if self.scenario.mode is DriveMode.KINEMATIC:
            for r in self.robots:
                r.advance_kinematic()
            self.session.advance_kinematic()
        else:
            self.session.step()

    def contacts(self) -> list[Contact]:
        """Contacts that began this tick between a robot and anything but the floor."""
        new = self.contact_monitor.new_contacts(self.session.time_s)
        self.collisions.extend(new)
        return new

    def monitor(self, states: list[RobotState], raw: list[Twist]) -> list[MonitorEvent]:
        """What the constraint monitors report this tick (true states, raw commands)."""
        return self.constraint_monitor.check(states, raw)

    def step(self) -> TickRecord:
        """One tick up to the physics step: read, sense, decide, actuate, then the contacts and
        the monitors; returns the tick's record. Call :meth:`advance` next."""
        s = self.session
        states = self.read_states()
        scans, detections, odoms = self.sense(states)
        raw, outputs, lout = self.decide(states, scans, detections, odoms)
        safe, safety_events = self.guard(raw, scans)
        sat = self.actuate(safe)
        contacts = self.contacts()
        events = self.monitor(states, raw) + safety_events
        return TickRecord(
            tick=s.tick,
            t_s=s.time_s,
            t_ns=s.time_ns,
            states=tuple(states),
            scans=None if scans is None else tuple(scans),
            detections=detections,
            odometry=tuple(odoms),
            followers=outputs,
            leader=lout,
            raw=tuple(raw),
            saturated=tuple(sat),
            contacts=tuple(contacts),
            events=tuple(events),
            sonar=None if self.sonar_readings is None else tuple(self.sonar_readings),
            measurements=self.team.measurements,
        )

    def header(self) -> RunHeader:
        """What the log needs to know of this run before its first tick."""
        sc, g = self.scenario, self.robots[0].geometry
        cam = sc.sensors.camera
        return RunHeader(
            names=tuple(f"robot_{k}" for k in range(len(self.robots))),
            predecessor=self.formation.predecessor,
            laser=g.laser,
            camera=g.camera,
            footprint=g.footprint,
            height=g.height,
            axle_height=g.axle_height,
            fov=(cam.half_fov, cam.d_min, cam.d_max),
            world=sc.world,
            scenario_raw=sc.raw,
            scenario_path=sc.path,
            world_path=sc.world_path,
            seed=sc.seed,
            mode=sc.mode.value,
            control_period_s=sc.timing.control_period_s,
            pybullet_version=PYBULLET_API_VERSION,
            params=self.params,
            follower=sc.follower,
            spawn=self.spawn,
            formation=self.formation,
            sonar_mounts=SONAR_MOUNTS if self.sonar is not None else None,
            sonar=(sc.sensors.sonar.cone, sc.sensors.sonar.range_min, sc.sensors.sonar.range_max)
            if self.sonar is not None
            else None,
        )

    def close(self) -> None:
        self.session.close()


def run(scenario: Scenario, options: RunOptions = RunOptions()) -> RunResult:
    """Run a scenario to its duration (or until options.should_stop fires) and return the result.

    With ``options.out``, the MCAP log is finished cleanly however the run ends, including on an
    exception, so that what was recorded stays readable.
    """
    # The set-up builds some 150 000 objects that live as long as the run; the collector's
    # passes over them while it builds them are wasted (0.1-0.2 s of CPU at N = 10), so it
    # waits until they are frozen below.
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _run(scenario, options, collecting)
    finally:
        if collecting:
            gc.enable()


def _run(scenario: Scenario, options: RunOptions, collecting: bool) -> RunResult:
    sim = Simulation(scenario, options)
    n_ticks = sim.ticks
    should_stop = options.should_stop or options.stop
    if options.stop is not None:
        options.stop.defer = True  # from here on a first signal finishes the log cleanly
    try:
        if options.stop is not None:  # a signal a ctypes callback swallowed in the set-up
            options.stop.check()
        log = None
        if options.out is not None:
            o = options
            log = RunLog.open(
                o.out, sim.header(), o.overwrite, o.scan_rate_hz, o.log_compression, o.log_content
            )
    except BaseException:
        sim.close()
        raise
    if log is not None:
        log.tee = options.tee
    bar = None
    total_s = round(n_ticks * scenario.timing.control_period_s, 2)
    if options.progress:
        from tqdm import tqdm

        bar = tqdm(
            total=total_s,
            unit="sim s",
            leave=False,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}<{remaining}]",
        )
    overlay = None
    if options.gui:  # pragma: no cover - needs a display
        from snakeform.sim.gui import GuiOverlay

        overlay = GuiOverlay(
            sim.session, sim.robots, scenario.sensors.camera, sim.robots[0].geometry.laser[2]
        )
    interrupted = None
    torn: Interrupted | None = None  # a second signal's, said with the salvage it may need
    tick = 0
    # The set-up's objects live as long as the run: frozen, the collector's full passes (90 ms at
    # N = 10) skip them; unfrozen at the end, so that a sweep's worker frees its past runs.
    gc.freeze()
    if collecting:
        gc.enable()
    wall0 = time.perf_counter()
    try:
        for tick in range(n_ticks):
            if should_stop is not None:
                interrupted = should_stop()
                if interrupted is not None:
                    break
            record = sim.step()
            if log is not None:
                log.tick(record)
            if options.observe is not None:
                options.observe(record)
            if overlay is not None and tick % GUI_EVERY == 0:  # pragma: no cover - display
                overlay.update([s.pose for s in record.states], record.followers)
            sim.advance()
            paced = tick % GUI_EVERY == 0 or tick == n_ticks - 1
            if (overlay is not None or options.realtime) and paced:
                # Held to the end of the tick just stepped: to its start, a run ended early.
                ahead = sim.session.time_s - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
            if bar is not None and tick % 33 == 0:
                bar.update(round(min(sim.session.time_s, total_s) - bar.n, 2))
        else:
            tick = n_ticks
    except Interrupted as exc:  # a second signal: the result record still names it
        interrupted, torn = exc.signum, exc
        raise
    except SystemError as exc:  # the second signal, raised inside a compiled kernel's call
        signalled = raised_by_signal(exc)
        if not isinstance(signalled, Interrupted):
            raise
        interrupted, torn = signalled.signum, signalled
        raise signalled from None
    finally:
        wall = time.perf_counter() - wall0
        gc.unfreeze()
        final = tuple(sim.read_states())
        if bar is not None:
            bar.close()
        if log is not None:
            log.close(wall_s=wall, interrupted=interrupted, sim_s=sim.session.time_s, torn=torn)
        sim.close()
    return RunResult(
        scenario=scenario.name,
        seed=scenario.seed,
        mode=scenario.mode.value,
        robots=len(sim.robots),
        ticks=tick,
        sim_s=tick * scenario.timing.control_period_s,
        wall_s=wall,
        log_path=options.out,
        interrupted=interrupted,
        collisions=tuple(sim.collisions),
        final_states=final,
    )


def recorded(
    scenario: Scenario, options: RunOptions = RunOptions()
) -> tuple[RunHeader, list[TickRecord]]:
    """A run of scenario without a log, and what its log would be written from: the run's
    header and every tick's record, stepped as :func:`run` steps them (options: the run's;
    its output and callbacks are not used), for offline work on the log (its benchmarks,
    counting its instructions)."""
    sim = Simulation(scenario, options)
    try:
        header, records = sim.header(), []
        for _ in range(sim.ticks):
            records.append(sim.step())
            sim.advance()
        return header, records
    finally:
        sim.close()
