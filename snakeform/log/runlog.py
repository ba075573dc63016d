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
- ``/robot_K/cmd`` (snakeform.Command): the raw and the saturated command of every robot
  (saturated: after the collision monitor and the drive's limits);
- ``/robot_K/sonar`` (snakeform.Sonar): each ping of the sonar rings, in ``robot_K/base_link``;
- ``/tf`` (foxglove.FrameTransforms): ``world -> robot_K/odom -> robot_K/base_link`` each tick,
  and the static ``robot_K/base_link -> robot_K/laser | robot_K/camera`` every 5 s;
- ``/world`` (foxglove.SceneUpdate): the static geometry, republished every 5 s so a seek shows it;
- ``/robots`` (foxglove.SceneUpdate): a box per robot coloured by its state and the camera's
  field-of-view wedge, at 2 Hz and on every state change;
- ``/events`` (foxglove.Log) and ``/events/typed`` (snakeform.Event): leader_acquired,
  leader_lost, leader_reacquired, path following and recovery start and end, gave_up,
  too_close start and end, collisions, violations of the constraints (4) and (6), and the
  collision monitor's interventions (start and end, with their cause; docs/logs.md lists
  every kind);
- ``/robot_K/measurement`` (snakeform.Measurement): each follower's Measurement exactly as its
  controller received it, with dt, every control tick (what ``snakeform replay`` feeds back);
- ``/sonar`` (foxglove.SceneUpdate): every robot's sonar cones out to their echoes, at 2 Hz;
- ``/robot_K/trail`` (foxglove.SceneUpdate): a follower's remembered trail of its predecessor
  in ``robot_K/odom`` (and the trail law's target on it), when the trail changes
  (:mod:`snakeform.log.trails`).

A transform tree gives each frame one parent, so the truth ``world -> robot_K/base_link`` is
published as ``world -> robot_K/odom`` (the odometry's drift, truth o odom^-1) followed by the
odometry ``robot_K/odom -> robot_K/base_link``: composing the two gives the true pose exactly.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snakeform.agents.follower import FollowerMemory, FollowerState
from snakeform.agents.follower_config import FollowerConfig
from snakeform.agents.params import FollowerParams
from snakeform.errors import OutputError, salvage_hint
from snakeform.formation import Formation
from snakeform.log import metadata as M
from snakeform.log.format import Compression, encode_payload
from snakeform.log.messages import static_frames
from snakeform.log.metadata import LogContent
from snakeform.log.scene import SonarSceneEncoder, robots_scene, world_scene_encoder
from snakeform.log.schemas import payloads as S
from snakeform.log.schemas.fixed import RobotMessageEncoder
from snakeform.log.schemas.followers import FollowerMessageEncoder, SonarEncoder
from snakeform.log.schemas.laser import LaserScanEncoder
from snakeform.log.signals import Interrupted
from snakeform.log.topics import run_topics
from snakeform.log.trails import TrailPublisher
from snakeform.log.writer import Recorder
from snakeform.sensors.clock import SensorClock
from snakeform.tick import TickRecord
from snakeform.types import Pose2D
from snakeform.world import WorldSpec

# The scenes' rates (Hz), on the sensors' clock: at the ticks that reach k / rate s, so a tick
# that does not divide the period still gives the rate on average.
WORLD_RATE_HZ = 0.2
ROBOTS_RATE_HZ = 2.0
SONAR_SCENE_RATE_HZ = 2.0


@dataclass(frozen=True, slots=True)
class RunHeader:
    """What the log needs to know of a run, once, before its first tick (built by the loop).

    names: the robots' names (``robot_K``); predecessor: each one's (None for the leader).
    laser, camera: the sensor mounts (x, y in base_link, z above the floor, m). footprint
    (length, width), height, axle_height: a robot's body (m; every robot is a Pioneer 3-AT).
    fov: the camera's (half_fov rad, d_min m, d_max m). world: the world drawn in the scene.
    scenario_raw: the scenario's validated mapping; scenario_path, world_path: its files,
    attached when they exist. seed, mode, control_period_s (s): the run's; pybullet_version:
    the physics engine's API version. params: each
    follower's controller parameters; spawn: the start poses (``world``); formation: the graph.
    sonar_mounts: each sonar transducer's (x m, y m, bearing rad) in base_link; sonar: the
    rings' (cone rad, range_min m, range_max m); both None without a sonar. follower: the
    followers' settings (policy, tracking law, fixes), logged for replay (None: not logged).
    """

    names: tuple[str, ...]
    predecessor: tuple[int | None, ...]
    laser: tuple[float, float, float]
    camera: tuple[float, float, float]
    footprint: tuple[float, float]
    height: float
    axle_height: float
    fov: tuple[float, float, float]
    world: WorldSpec
    scenario_raw: Mapping[str, Any]
    scenario_path: Path | None
    world_path: Path | None
    seed: int
    mode: str
    control_period_s: float
    pybullet_version: str
    params: Mapping[int, FollowerParams]
    spawn: tuple[Pose2D, ...]
    formation: Formation
    sonar_mounts: tuple[tuple[float, float, float], ...] | None = None
    sonar: tuple[float, float, float] | None = None
    follower: FollowerConfig | None = None


@dataclass(frozen=True, slots=True)
class _RobotChannels:
    """One robot's channel ids (0: not registered: a leader's follower topics, or the scans of
    a log without them) and frame names, made once."""

    truth: int
    odom: int
    scan: int
    cmd: int
    detection: int
    controller: int
    measurement: int
    trail: int
    sonar: int
    odom_frame: str
    base_frame: str

    @classmethod
    def of(cls, name: str, ids: Mapping[str, int]) -> _RobotChannels:
        t = f"/{name}/"
        suffixes = (
            "truth", "odom", "scan", "cmd", "detection", "controller", "measurement", "trail",
            "sonar",
        )  # fmt: skip
        return cls(*(ids.get(t + x, 0) for x in suffixes), f"{name}/odom", f"{name}/base_link")


class RunLog:
    """Writes one run's ticks into an MCAP file through a :class:`Recorder`.

    scan_rate_hz: the lidar scans (``/robot_K/scan``, most of a log's bytes to compress) are
    logged at every scan (None), at the scans that reach the instants k / scan_rate_hz of
    simulated time (the sensors' clock, :mod:`snakeform.sensors.clock`; every scan when the
    rate is the lidar's or more), or not at all (0; the channels are left out too).
    content: ``full``, every topic; ``metrics``, only the topics
    :func:`snakeform.analysis.run_metrics` reads (:data:`~snakeform.log.metadata.LOG_CONTENTS`),
    without the scans: a sweep's log that is read once and deleted, a third of the instructions
    of a full log without the scans (docs/performance.md, "The sweep's lean log").
    """

    def __init__(
        self,
        rec: Recorder,
        header: RunHeader,
        scan_rate_hz: float | None = None,
        content: LogContent = "full",
    ):
        self.rec = rec
        self.header = header
        n = len(header.names)
        self.names = list(header.names)
        self.metrics_only = M.check_content(content) == "metrics"
        self.scans = M.check_scan_rate(scan_rate_hz) != 0.0 and not self.metrics_only
        self._scan_clock = SensorClock(scan_rate_hz) if scan_rate_hz else None
        ids = {
            topic: rec.register(topic, schema)
            for topic, schema in run_topics(n, self.scans, content)
        }
        self._topic_of = {cid: topic for topic, cid in ids.items()}
        # 0: a channel a metrics log leaves out
        self._tf, self._world_id = ids.get("/tf", 0), ids.get("/world", 0)
        self._robots_id, self._sonar_id = ids.get("/robots", 0), ids.get("/sonar", 0)
        self._events_id, self._typed_id = ids.get("/events", 0), ids["/events/typed"]
        self._world_clock = SensorClock(WORLD_RATE_HZ)
        self._robots_clock = SensorClock(ROBOTS_RATE_HZ)
        self._robots_changed = True
        self._states = ["leader"] + [FollowerState.ACQUIRING.value] * (n - 1)
        self._body = (*header.footprint, header.height, header.axle_height)
        self._channels = [_RobotChannels.of(name, ids) for name in self.names]
        self._pred_names = [None if p is None else f"robot_{p}" for p in header.predecessor]
        self._base_frames = [c.base_frame for c in self._channels]
        self._world = world_scene_encoder(header.world)
        lx, ly, lz = header.laser  # the mount's z is above the floor, the scan's in base_link
        self._scan = LaserScanEncoder((lx, ly, lz - header.axle_height))
        self._fixed = RobotMessageEncoder(self.names, header.axle_height)
        self._leader_fixed = RobotMessageEncoder(self.names[:1], header.axle_height)
        self._followers = FollowerMessageEncoder(
            self.names, self._pred_names, header.control_period_s
        )
        self._sonar_enc = self._sonar_scene = None
        if header.sonar is not None and header.sonar_mounts is not None:
            self._sonar_enc = SonarEncoder(self.names, header.sonar_mounts, header.sonar)
            self._sonar_scene = SonarSceneEncoder(
                self.names, header.sonar_mounts, header.sonar[0], 0
            )
        self._trails = TrailPublisher(self.names)
        self._sonar_stamp = [None] * n
        self._sonar_clock = SensorClock(SONAR_SCENE_RATE_HZ)
        self.tee = None  # also given each tick's (t_ns, messages): the live view

    @classmethod
    def open(
        cls,
        path: Path,
        header: RunHeader,
        overwrite: bool = False,
        scan_rate_hz: float | None = None,
        compression: Compression = "zstd",
        content: LogContent = "full",
    ) -> RunLog:
        """Create the log (``overwrite``: replace an existing file, else refuse it) and write
        the header's metadata and attachments; ``scan_rate_hz`` and ``content``: as for the
        class (a metrics log's run record gives its scan rate as 0); ``compression``: the
        chunks' (:class:`Recorder`'s)."""
        M.check_scan_rate(scan_rate_hz)
        if M.check_content(content) == "metrics":
            scan_rate_hz = 0.0
        meta = {
            M.SCENARIO: M.scenario_metadata(header.scenario_raw),
            M.RUN: M.run_metadata(
                seed=header.seed,
                pybullet_version=header.pybullet_version,
                mode=header.mode,
                robots=len(header.names),
                control_period_s=header.control_period_s,
                scan_rate_hz=scan_rate_hz,
                content=content,
            ),
            M.FORMATION: header.formation.to_metadata(),
            M.CONTROLLERS: M.controllers_metadata(header.params),
            M.SPAWN: M.spawn_metadata(header.spawn),
        }
        if header.follower is not None:
            meta[M.FOLLOWER] = M.follower_metadata(header.follower, FollowerMemory.initial())
        attachments = []
        for label, p in (
            ("scenario.yaml", header.scenario_path),
            ("world.yaml", header.world_path),
        ):
            if p is not None and Path(p).is_file():
                attachments.append((label, "application/yaml", Path(p).read_bytes()))
        try:
            rec = Recorder(
                path,
                metadata=meta,
                attachments=attachments,
                overwrite=overwrite,
                compression=compression,
            )
        except OSError as exc:
            raise OutputError(path, exc, None) from None
        try:
            return cls(rec, header, scan_rate_hz, content)
        except OSError as exc:  # registering the channels: a log without a tick, not kept
            rec.abandon()
            Path(os.path.realpath(path)).unlink(missing_ok=True)
            raise OutputError(path, exc, None) from None

    # -- per tick ---------------------------------------------------------------------------
    def tick(self, record: TickRecord) -> None:
        """Write one tick's messages, stamped with its time, in one batch."""
        if self.metrics_only:
            self._tick_metrics(record)
            return
        t = record.t_ns
        out: list[tuple[int, bytes]] = []
        w = out.append
        states, odoms, scans = record.states, record.odometry, record.scans
        raw, sat = record.raw, record.saturated
        transforms: list[bytes] = []
        scan_bytes = None
        if scans is not None and self.scans:
            clock = self._scan_clock
            if clock is None or clock.advance(t / 1e9):
                scan_bytes = self._scan.encode_many(scans, self._base_frames, t)
        fixed = self._fixed.encode(t, states, odoms, raw, sat)
        debug = {k: (f.debug, raw[k], sat[k]) for k, f in record.followers.items() if k}
        follower_msgs = self._followers.encode(t, record.detections, record.measurements, debug)
        pings = self._pings(record.sonar) if record.sonar is not None else {}
        events = record.events
        for k, name in enumerate(self.names):
            ch = self._channels[k]
            truth, odom, cmd, tf_world, tf_odom = fixed[k]
            w((ch.truth, truth))
            w((ch.odom, odom))
            if scan_bytes is not None:
                w((ch.scan, scan_bytes[k]))
            w((ch.cmd, cmd))
            transforms += (tf_world, tf_odom)
            ping = pings.get(k)
            if ping is not None:
                w((ch.sonar, ping))
            fout = record.followers.get(k) if k else None
            if k:
                det, meas, ctrl = follower_msgs.get(k, (None, None, None))
                if det is not None:
                    w((ch.detection, det))
                if meas is not None:
                    w((ch.measurement, meas))
            if fout is not None:
                w((ch.controller, ctrl))
                trail = self._trails.update(t, k, fout.memory.trail, fout.debug.trail_target)
                if trail is not None:
                    w((ch.trail, trail))
                if fout.events:
                    self._follower_events(out, t, name, fout)
                state = fout.debug.state.value
                if state != self._states[k]:
                    self._states[k] = state
                    self._robots_changed = True
            if events:
                self._monitor_events(out, t, k, name, events)
        t_s = t / 1e9
        world_due = self._world_clock.advance(t_s)
        if world_due:
            h = self.header
            static = static_frames(t, self.names, h.laser, h.camera, h.axle_height)
            transforms += map(encode_payload, static)
        w((self._tf, b'{"transforms":[' + b",".join(transforms) + b"]}"))
        if world_due:
            w((self._world_id, self._world(t)))
        if self._robots_clock.advance(t_s) or self._robots_changed:
            self._robots_changed = False
            scene = robots_scene(t, self.names, self._states, self._body, self.header.fov)
            w((self._robots_id, self.rec.encode("/robots", t, scene)))
        if record.sonar is not None and self._sonar_clock.advance(t_s):
            w((self._sonar_id, self._sonar_scene.encode(t, record.sonar)))
        self._contact_events(out, t, record.contacts)
        self._write(t, out)

    def _tick_metrics(self, record: TickRecord) -> None:
        """:meth:`tick` for a metrics log: the leader's truth, the followers' detections and
        controllers and the typed events, each as the full log writes it, in the same order."""
        t = record.t_ns
        raw, sat, followers = record.raw, record.saturated, record.followers
        leader = self._leader_fixed.encode(
            t, record.states[:1], record.odometry[:1], raw[:1], sat[:1]
        )
        out: list[tuple[int, bytes]] = [(self._channels[0].truth, leader[0][0])]
        debug = {k: (f.debug, raw[k], sat[k]) for k, f in followers.items() if k}
        follower_msgs = self._followers.encode(t, record.detections, {}, debug)
        for k, name in enumerate(self.names):
            if k:
                ch = self._channels[k]
                det, _, ctrl = follower_msgs.get(k, (None, None, None))
                if det is not None:
                    out.append((ch.detection, det))
                fout = followers.get(k)
                if fout is not None:
                    out.append((ch.controller, ctrl))
                    if fout.events:
                        self._follower_events(out, t, name, fout)
            if record.events:
                self._monitor_events(out, t, k, name, record.events)
        self._contact_events(out, t, record.contacts)
        self._write(t, out)

    def _write(self, t: int, out: list[tuple[int, bytes]]) -> None:
        """Write a tick's (channel id, bytes) messages at t (ns), and the tee's copy."""
        if self.tee is not None:
            topic_of = self._topic_of
            self.tee(t, [(topic_of[cid], data) for cid, data in out])
        try:
            self.rec.write_encoded(t, out)
            self.rec.maybe_flush(t)
        except OSError as exc:  # a full disk: one line, and the file stays salvageable
            self.rec.abandon()
            raise OutputError(self.rec.path, exc, self.rec.saved_s) from None

    def _pings(self, readings) -> dict[int, bytes]:
        """{robot index: its sonar message} of the robots whose reading is a new ping."""
        new = []
        for k, reading in enumerate(readings):
            if reading.stamp_s != self._sonar_stamp[k]:
                self._sonar_stamp[k] = reading.stamp_s
                new.append((k, reading))
        return dict(zip((k for k, _ in new), self._sonar_enc.encode_many(new), strict=True))

    def _follower_events(self, out, t: int, name: str, fout) -> None:
        """A follower's controller events (its FollowerOutput's) at t (ns), appended to out."""
        for ev in fout.events:
            self._event(
                out,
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

    def _monitor_events(self, out, t: int, k: int, name: str, events) -> None:
        """What the monitors reported of robot k (named ``name``) at t (ns), appended to out."""
        for m in events:
            if m.robot == k:
                self._event(out, t, m.kind, name, None, None, m.reason, m.details, m.level)

    def _contact_events(self, out, t: int, contacts) -> None:
        """A collision event for each contact that began at t (ns), appended to out."""
        for c in contacts:
            robot = self.names[c.robot]
            reason = f"{robot} touched {c.other}"
            details = {"other": c.other}
            self._event(out, t, "collision", robot, None, None, reason, details, level="ERROR")

    def _event(self, out, t, kind, robot, from_state, to_state, reason, details, level="INFO"):
        """Append an event on ``/events/typed`` and its line on ``/events`` (none in a metrics
        log), at t (ns), to out."""
        typed = S.event_msg(
            kind,
            robot=robot,
            from_state=from_state,
            to_state=to_state,
            reason=reason,
            details=details,
        )
        encode = self.rec.encode
        out.append((self._typed_id, encode("/events/typed", t, typed)))
        if self._events_id:
            text = f"{robot}: {kind}" + (f" ({reason})" if reason else "")
            line = S.log_msg(level, text, "snakeform.sim")
            out.append((self._events_id, encode("/events", t, line)))

    def close(
        self,
        wall_s: float,
        interrupted: int | None,
        sim_s: float,
        torn: BaseException | None = None,
    ) -> None:
        """Finish the file: the run's wall-clock and simulated seconds (s) and the signal that
        interrupted it (None: it ran to its end) go into the ``result`` metadata. A log whose
        writing failed (a full disk, a signal mid-write) is closed as it stands, for salvage:
        ``torn``, the second signal's exception, then says so. A failure here is an
        OutputError."""
        try:
            if not self.rec.broken:
                self.rec.add_metadata(M.RESULT, M.result_metadata(wall_s, interrupted, sim_s))
            self.rec.close()
        except OSError as exc:
            self.rec.abandon()
            raise OutputError(self.rec.path, exc, self.rec.saved_s) from None
        except Interrupted as exc:  # a signal while it closes: the file as it stands
            self.rec.abandon()
            torn = exc
            raise
        finally:
            if torn is not None and self.rec.broken:  # cut mid-write: closed as it stands
                hint = salvage_hint(self.rec.path, self.rec.saved_s)
                torn.args = (f"{torn.args[0]}; {hint}",)
