"""Logs for the reading-side tests: a real short run, and hand-built logs.

``logged_records(sc, path)`` runs a scenario tick by tick into a log and keeps its records.
``real_log(tmp_path_factory)`` simulates 12 s of the paper's scenario (kinematic, 2 followers,
camera dropouts so that losses and small cascades happen, full-rate 1081-beam scans) once per
test process and returns its path. :class:`LogBuilder` writes a small MCAP with chosen messages
on snakeform's topics, metadata and attachments, validated against the schemas as it is
written, for tests that compare against values computed by hand.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Any

import orjson
import yaml
from mcap.reader import make_reader

from snakeform.agents.params import FollowerParams
from snakeform.log.schemas import payloads as S
from snakeform.log.writer import Recorder

REPO = Path(__file__).resolve().parents[1]


def real_log(tmp_path_factory) -> Path:
    """A 12 s kinematic run of scenarios/paper_two_rooms.yaml with 2 followers (cached)."""
    path = tmp_path_factory.getbasetemp() / "real-run.mcap"
    if not path.exists():
        from snakeform.config import load_scenario
        from snakeform.sim import RunOptions, run

        sc = load_scenario(
            REPO / "scenarios" / "paper_two_rooms.yaml",
            {
                "duration_s": 12.0,
                "mode": "kinematic",
                "formation.followers": 2,
                "sensors.camera.dropout_rate": 0.1,
                "sensors.camera.burst_length": 3.0,
            },
        )
        tmp = path.with_suffix(".partial.mcap")
        run(sc, RunOptions(out=tmp))
        tmp.rename(path)
    return path


def logged_records(sc, path: Path, options=None) -> list:
    """Run scenario ``sc`` tick by tick (``options``: a RunOptions, default RunOptions()), each
    TickRecord written to a log at ``path`` as ``run`` writes it; the records, in order."""
    from snakeform.log.runlog import RunLog
    from snakeform.sim import RunOptions
    from snakeform.sim.loop import recorded

    header, records = recorded(sc, options or RunOptions())
    log = RunLog.open(path, header)
    try:
        for record in records:
            log.tick(record)
    finally:
        sim_s = len(records) * sc.timing.control_period_s  # the session's time after them
        log.close(wall_s=1.0, interrupted=None, sim_s=sim_s)
    return records


def topic_digests(path: Path) -> dict[str, str]:
    """{topic: SHA-256 over its messages' log times and payload bytes, in the file's order}:
    two logs agree on a topic exactly when their digests of it are equal."""
    out: dict[str, hashlib._Hash] = {}
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            h = out.setdefault(channel.topic, hashlib.sha256())
            h.update(f"{msg.log_time}:{hashlib.sha256(msg.data).hexdigest()}\n".encode())
    return {t: h.hexdigest() for t, h in out.items()}


def cut_copy(src: Path, dst: Path, fraction: float = 0.5) -> Path:
    """The first ``fraction`` of ``src``'s bytes, as a kill -9 would leave it."""
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst


def json_scans_copy(src: Path, dst: Path) -> Path:
    """``src`` rewritten as the logs before protobuf scans were: each foxglove.LaserScan as JSON
    against its JSON schema, ranges rounded to 1 mm; every other record as it is."""
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    from snakeform.log.format import LIBRARY, encode_payload
    from snakeform.log.mcap_writer import McapWriter
    from snakeform.log.reader import decode_payload
    from snakeform.log.scanner import ScanStatus, scan_records
    from snakeform.log.schemas.catalogue import json_schema_bytes

    schemas: dict[int, tuple[int, Schema]] = {}
    channels: dict[int, tuple[int, Channel, Schema | None]] = {}
    with open(dst, "wb") as f:
        w = McapWriter(f, compression="zstd", level=None, chunk_size=1 << 24)
        w.start(profile="snakeform", library=LIBRARY)
        for r in scan_records(src, ScanStatus()):
            if isinstance(r, Schema):
                scan = r.encoding == "protobuf"
                data = json_schema_bytes(r.name) if scan else r.data
                schemas[r.id] = (w.register_schema(r.name, "jsonschema", data), r)
            elif isinstance(r, Channel):
                sid, schema = schemas.get(r.schema_id, (0, None))
                cid = w.register_channel(r.topic, "json", sid, dict(r.metadata))
                channels[r.id] = (cid, r, schema)
            elif isinstance(r, Message):
                cid, channel, schema = channels[r.channel_id]
                data = r.data
                if channel.message_encoding == "protobuf":
                    doc = decode_payload("protobuf", schema.name, schema.data, data)
                    doc["ranges"] = [round(x, 3) for x in doc["ranges"]]
                    doc["intensities"] = [int(x) for x in doc["intensities"]]
                    data = encode_payload(doc)
                w.add_message(cid, r.log_time, data, r.publish_time, r.sequence)
            elif isinstance(r, Metadata):
                w.add_metadata(r.name, dict(r.metadata))
            elif isinstance(r, Attachment):
                w.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)
        w.finish()
    return dst


def _twist(v: float, w: float) -> dict[str, float]:
    return {"v": float(v), "omega": float(w)}


class LogBuilder:
    """Collects messages at chosen times (s) and writes them in log-time order.

    edges: the formation, (predecessor, follower) pairs; period_s: the control period written
    to the metadata; world: a world mapping (or YAML text) attached as world.yaml (None: no
    world);
    footprint: (length, width) of the robots' boxes in /robots.
    """

    def __init__(
        self,
        edges: list[tuple[int, int]],
        *,
        period_s: float = 0.5,
        params: FollowerParams | None = None,
        world: dict[str, Any] | str | None = None,
        footprint: tuple[float, float] = (0.5, 0.4),
        name: str = "constructed",
    ):
        self.edges = edges
        self.period_s = period_s
        self.params = params or FollowerParams.paper()
        self.world = world
        self.footprint = footprint
        self.name = name
        self.robots = 1 + len(edges)
        self.messages: list[tuple[int, int, str, str, dict[str, Any]]] = []

    def add(self, t_s: float, topic: str, schema: str, payload: dict[str, Any]) -> None:
        self.messages.append((round(t_s * 1e9), len(self.messages), topic, schema, payload))

    def truth(self, t, robot, x, y, theta, v=0.0, omega=0.0) -> None:
        self.add(
            t,
            f"/{robot}/truth",
            "snakeform.RobotTruth",
            {
                "robot": robot,
                "frame_id": "world",
                "pose": {"x": float(x), "y": float(y), "theta": float(theta)},
                "twist": _twist(v, omega),
            },
        )

    def controller(
        self,
        t,
        robot,
        leader,
        state="tracking",
        rho_o=None,
        alpha_o=None,
        rho=None,
        alpha=None,
        raw=(0.0, 0.0),
        sat=(0.0, 0.0),
        region=None,
    ) -> None:
        if region is None:
            region = "none" if rho_o is None else "tf"
        self.add(
            t,
            f"/{robot}/controller",
            "snakeform.ControllerDebug",
            {
                "robot": robot,
                "leader": leader,
                "state": state,
                "region": region,
                "rho_o": rho_o,
                "alpha_o": alpha_o if rho_o is not None else None,
                "rho": rho,
                "alpha": alpha,
                "b_rho": None,
                "b_alpha": None,
                "grad_b_rho": None,
                "grad_b_alpha": None,
                "path": None,
                "missed_frames": 0,
                "recovery_phase": None,
                "nominal": _twist(*raw),
                "raw": _twist(*raw),
                "saturated": _twist(*sat),
            },
        )

    def cmd(self, t, robot, raw, sat) -> None:
        self.add(
            t,
            f"/{robot}/cmd",
            "snakeform.Command",
            {"robot": robot, "raw": _twist(*raw), "saturated": _twist(*sat)},
        )

    def detection(self, t, robot, target, visible, reason, rho=None, alpha=None) -> None:
        self.add(
            t,
            f"/{robot}/detection",
            "snakeform.Detection",
            {
                "robot": robot,
                "target": target,
                "visible": bool(visible),
                "reason": reason,
                "rho": rho if visible else None,
                "alpha": alpha if visible else None,
                "heading": 0.0 if visible else None,
                "true_rho": 1.5 if rho is None else rho,
                "true_alpha": 0.0 if alpha is None else alpha,
                "true_heading": 0.0,
            },
        )

    def event(self, t, kind, robot, details=None, from_state=None, to_state=None) -> None:
        self.add(
            t,
            "/events/typed",
            "snakeform.Event",
            {
                "kind": kind,
                "robot": robot,
                "from_state": from_state,
                "to_state": to_state,
                "reason": f"{kind} (constructed)",
                "details": dict(details or {}),
            },
        )

    def frames(
        self,
        robot: str,
        t_end: float,
        misses: list[tuple[float, float | None, str]],
        rate_hz: float = 30.0,
    ) -> None:
        """Camera frames at rate_hz from 0 to t_end: the predecessor seen (rho 1.5 m) except in
        the windows [t0, t1) of ``misses`` (t1 None: to the end), missed with their reason."""
        pred = f"robot_{dict((b, a) for a, b in self.edges)[int(robot.split('_')[1])]}"
        for k in range(round(t_end * rate_hz) + 1):
            t = k / rate_hz
            why = [r for t0, t1, r in misses if t0 - 1e-9 <= t and (t1 is None or t < t1 - 1e-9)]
            if why:
                self.detection(t, robot, pred, False, why[0])
            else:
                self.detection(t, robot, pred, True, "ok", 1.5, 0.0)

    def losses(self, robot: str, spans: list[tuple[float, float | None]], t_end: float) -> None:
        """leader_lost / leader_reacquired events for ``spans`` (end None: still lost), and a
        controller message every period with the state they imply (lost on the loss tick,
        path_following after it), from 0 to t_end."""
        for start, end in spans:
            self.event(start, "leader_lost", robot, from_state="tracking", to_state="lost")
            if end is not None:
                self.event(
                    end,
                    "leader_reacquired",
                    robot,
                    {"duration_s": end - start},
                    "path_following",
                    "tracking",
                )
        pred = f"robot_{dict((b, a) for a, b in self.edges)[int(robot.split('_')[1])]}"
        n = round(t_end / self.period_s)
        for k in range(n + 1):
            t = k * self.period_s
            state = "tracking"
            for start, end in spans:
                if start <= t + 1e-9 and (end is None or t < end - 1e-9):
                    state = "lost" if abs(t - start) < 1e-9 else "path_following"
            self.controller(t, robot, pred, state)

    def write(self, path: Path, *, finish: bool = True, nulls: bool = False) -> Path:
        """Write the file; ``finish=False`` leaves it without its result metadata. Absent
        fields (None) are left out of the messages, as snakeform writes them; ``nulls=True``
        writes them null, unvalidated, as logs written before did."""
        world_yaml = yaml.safe_dump(self.world) if isinstance(self.world, dict) else self.world
        scenario = {
            "name": self.name,
            "world": "constructed-world.yaml",
            "seed": 7,
            "duration_s": max((m[0] for m in self.messages), default=0) / 1e9,
            "mode": "kinematic",
            "timing": {"control_period_s": self.period_s, "physics_substeps": 8},
            "formation": {"followers": len(self.edges), "edges": [list(e) for e in self.edges]},
            "controller": dataclasses.asdict(self.params),
            "recovery": "align_and_sweep",
        }
        meta = {
            "scenario": {k: orjson.dumps(v).decode() for k, v in scenario.items()},
            "run": {
                "seed": "7",
                "mode": "kinematic",
                "robots": str(self.robots),
                "control_period_s": repr(self.period_s),
                "snakeform_version": "test",
            },
            "formation": {
                "nodes": ",".join(str(k) for k in range(self.robots)),
                "edges": ";".join(f"{a}->{b}" for a, b in self.edges),
                "kind": "chain" if all(b == a + 1 for a, b in self.edges) else "tree",
            },
        }
        attachments = []
        if world_yaml is not None:
            attachments.append(("world.yaml", "application/yaml", world_yaml.encode()))
        length, width = self.footprint
        robots_scene = {
            "deletions": [],
            "entities": [
                {
                    "timestamp": {"sec": 0, "nsec": 0},
                    "frame_id": f"robot_{k}/base_link",
                    "id": f"robot_{k}",
                    "lifetime": {"sec": 0, "nsec": 0},
                    "frame_locked": True,
                    "metadata": [],
                    "cubes": [
                        {
                            "pose": {
                                "position": {"x": 0.0, "y": 0.0, "z": 0.2},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                            },
                            "size": {"x": length, "y": width, "z": 0.4},
                            "color": {"r": 0.5, "g": 0.5, "b": 0.5, "a": 1.0},
                        }
                    ],
                }
                for k in range(self.robots)
            ],
        }
        self.add(0.0, "/robots", "foxglove.SceneUpdate", robots_scene)
        with Recorder(
            path, metadata=meta, attachments=attachments, validate=not nulls, overwrite=True
        ) as rec:
            for _, _, topic, schema, _ in self.messages:
                rec.register(topic, schema)
            for t_ns, _, topic, _, payload in sorted(self.messages, key=lambda m: (m[0], m[1])):
                rec.write(topic, t_ns, payload if nulls else S.present(payload))
            if finish:
                end = max((m[0] for m in self.messages), default=0)
                rec.add_metadata(
                    "result",
                    {"wall_s": "1.250000", "interrupted": "", "sim_s": f"{end / 1e9:.6f}"},
                )
        return path


def hold_fraction(flags: list[bool]) -> float:
    """Fraction of equally spaced samples that are True (each holds one period)."""
    return sum(flags) / len(flags)


def rel_polar(xf, yf, thf, xl, yl) -> tuple[float, float]:
    """(rho, alpha) of a leader at (xl, yl) seen from a follower at (xf, yf, thf), by hand."""
    dx, dy = xl - xf, yl - yf
    bx = math.cos(thf) * dx + math.sin(thf) * dy
    by = -math.sin(thf) * dx + math.cos(thf) * dy
    return math.hypot(dx, dy), math.atan2(by, bx)


def rewritten(log: Path, out: Path, edit_meta=None, edit_payload=None, drop=(), without=()) -> Path:
    """``log`` rewritten through a Recorder, its metadata passed through ``edit_meta`` (a
    mapping of records, changed in place) and each payload through ``edit_payload(topic,
    log_time, data) -> data``; the messages of the topics in ``drop`` left out (their channels
    kept), and the topics in ``without`` left out, channels too."""
    with open(log, "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    if edit_meta is not None:
        edit_meta(meta)
    with open(log, "rb") as f, Recorder(out, metadata=meta) as rec:
        for schema, channel, msg in make_reader(f).iter_messages():
            if channel.topic in without:
                continue
            rec.register(channel.topic, schema.name)
            if channel.topic in drop:
                continue
            data = (
                msg.data
                if edit_payload is None
                else edit_payload(channel.topic, msg.log_time, msg.data)
            )
            rec.write(channel.topic, msg.log_time, data)
    return out
