"""The JSON bytes of the followers' messages of a tick and of the sonar pings, from byte templates.

:class:`FollowerMessageEncoder` writes, for each follower, exactly the bytes the recorder
writes for the dict payloads of ``/robot_K/detection`` (:func:`.payloads.detection_msg`),
``/robot_K/measurement`` (:func:`.measurement.measurement_msg`) and ``/robot_K/controller``
(:func:`snakeform.log.messages.controller_msg`), stamped with the tick's time (the test suite
checks it). The values of all followers go through one orjson call
(:func:`.templates.texts`); each message is its template, made once per follower and shape
(a controller with or without its path errors and its recovery phase, a measurement with or
without a detection, and which other absent fields each leaves out: no message writes null,
:mod:`.viewer`), formatted with its values' texts. A shape's absent fields are not among its
values: a null found in the texts costs a pass over the message's values, and the recovery
phase, None outside a recovery, would cost it in every message. :class:`SonarEncoder` does the
same for ``/robot_K/sonar``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np
import orjson

from snakeform.agents.follower import FollowerDebug
from snakeform.log.format import ORJSON_OPTIONS, encode_payload
from snakeform.log.messages import controller_msg, sonar_msg
from snakeform.log.schemas.measurement import MeasurementEncoder, measurement_msg
from snakeform.log.schemas.own import CONTROLLER_OPTIONAL
from snakeform.log.schemas.payloads import detection_msg
from snakeform.log.schemas.templates import marks, template, texts
from snakeform.types import Detection, DetectionReason, Measurement, Twist

_PATH = ("vx", "vy", "vtheta", "delta", "l", "l_dot")
# Each message's values in the order they appear, with the path errors (when present) after
# grad_b_alpha; the fields a message leaves out when absent are _OPTIONAL.
_CONTROLLER_HEAD = ("state", "region", "rho_o", "alpha_o", "rho", "alpha", "b_rho", "b_alpha")
_CONTROLLER_HEAD += ("grad_b_rho", "grad_b_alpha")
_CONTROLLER_TAIL = ("missed_frames", "recovery_phase")
_TWIST = tuple(f"{t}.{c}" for t in ("nominal", "raw", "saturated") for c in ("v", "omega"))
_DETECTION_KEYS = ("visible", "reason", "rho", "alpha", "heading")
_DETECTION_KEYS += ("true_rho", "true_alpha", "true_heading")
_OPTIONAL = frozenset(CONTROLLER_OPTIONAL) | {"rho", "alpha", "heading"}
_NULL = b"null"


def _controller_tail(with_phase: bool) -> tuple[str, ...]:
    """The fields after the path errors: the recovery phase, the last of them, only with it."""
    return _CONTROLLER_TAIL if with_phase else _CONTROLLER_TAIL[:-1]


def _controller_fields(shape: tuple[bool, bool]) -> tuple[str, ...]:
    """The fields of a controller message of shape (with path errors, with a recovery phase)
    whose values _controller_values gives, in its order."""
    with_path, with_phase = shape
    path = tuple(f"path.{k}" for k in _PATH) if with_path else ()
    return (*_CONTROLLER_HEAD, *path, *_controller_tail(with_phase), *_TWIST)


def _controller_payload(robot: str, leader: str | None, shape: tuple[bool, bool], gone):
    """controller_msg's shape with placeholders (timestamp, state ... saturated), the fields in
    gone left out (and the recovery phase, when the shape has none); and its number of
    placeholders."""
    with_path, with_phase = shape
    it = iter(marks(64))
    doc: dict[str, Any] = {"timestamp": {"sec": next(it), "nsec": next(it)}}
    doc.update(robot=robot, leader=leader)
    for key in _CONTROLLER_HEAD:
        if key not in gone:
            doc[key] = next(it)
    if with_path:
        doc["path"] = {k: next(it) for k in _PATH}
    for key in _controller_tail(with_phase):
        if key not in gone:
            doc[key] = next(it)
    for key in ("nominal", "raw", "saturated"):
        doc[key] = {"v": next(it), "omega": next(it)}
    return doc, int(next(it)[1:-1])


def _f(x: Any) -> float | None:
    """None stays None; a float's text is orjson's, null for a non-finite one as for None."""
    return None if x is None else float(x)


def _controller_values(
    d: FollowerDebug, raw: Twist, sat: Twist
) -> tuple[tuple[bool, bool], list[Any]]:
    """The message's shape (with path errors, with a recovery phase) and its values in
    _controller_fields' order; a None or non-finite float writes null, and a null field is
    left out (finite_or_none's None in controller_msg). The enums are orjson's to write: it
    writes their values."""
    f = _f
    p = d.path
    path = () if p is None else (p.vx, p.vy, p.vtheta, p.delta, p.l, p.l_dot)
    # Outside a recovery its phase is None: a shape of its own, not a null to find each tick.
    phase = () if d.recovery_phase is None else (d.recovery_phase,)
    # fmt: off
    return (p is not None, bool(phase)), [
        d.state, d.region, f(d.rho_o), f(d.alpha_o) if math.isfinite(d.rho_o) else None,
        f(d.rho), f(d.alpha), f(d.b_rho), f(d.b_alpha), f(d.grad_b_rho), f(d.grad_b_alpha),
        *path, d.missed_frames, *phase,
        d.nominal.v, d.nominal.omega, raw.v, raw.omega, sat.v, sat.omega,
    ]
    # fmt: on


def _detection_values(det: Detection) -> list[Any]:
    f = _f
    reason = det.reason
    if reason.__class__ is not DetectionReason:
        reason = DetectionReason(reason)
    # fmt: off
    return [
        bool(det.visible), reason, f(det.rho), f(det.alpha),
        f(det.heading), float(det.true_rho), float(det.true_alpha), float(det.true_heading),
    ]
    # fmt: on


class FollowerMessageEncoder:
    """Encodes the detection, measurement and controller messages of robots ``names``
    (``robot_K``), each follower's predecessor named in ``leaders`` (None for the leader),
    measurements stepped with control period dt (s). A message's template is made once per
    follower, shape and set of null values (the fields it leaves out), when first needed; the
    nulls are found in the texts of the tick's one orjson call."""

    def __init__(self, names: Sequence[str], leaders: Sequence[str | None], dt: float) -> None:
        self._names = list(names)
        self._leaders = list(leaders)
        self._dt = dt
        # (slot, robot, shape[, nulls]) -> template, or None: a null the message cannot leave
        # out; the key of a message without nulls has no mask
        self._templates: dict[tuple, bytes | None] = {}
        self._measurement = MeasurementEncoder(dt)

    def _template(self, slot: int, k: int, shape: Any, nulls: bytes) -> bytes | None:
        if slot == 1:
            return self._measurement.template(self._names[k], (shape, nulls))
        fields = _controller_fields(shape) if slot == 2 else _DETECTION_KEYS
        gone = frozenset(f for f, null in zip(fields, nulls, strict=True) if null)
        if not gone <= _OPTIONAL:
            return None
        if slot == 2:
            doc, slots = _controller_payload(self._names[k], self._leaders[k], shape, gone)
            return template(doc, slots)
        keys = [key for key in _DETECTION_KEYS if key not in gone]
        m = marks(2 + len(keys))
        doc = {"timestamp": {"sec": m[0], "nsec": m[1]}, "robot": self._names[k]}
        doc.update(target=self._leaders[k], **dict(zip(keys, m[2:], strict=True)))
        return template(doc, len(m))

    def _dict_bytes(self, slot: int, k: int, sec: int, nsec: int, source: Any) -> bytes:
        payload: dict[str, Any] = {"timestamp": {"sec": sec, "nsec": nsec}}
        name, leader = self._names[k], self._leaders[k]
        if slot == 0:
            payload.update(detection_msg(name, leader, source))
        elif slot == 1:
            payload.update(measurement_msg(name, source, self._dt))
        else:
            payload.update(controller_msg(name, leader, *source))
        return encode_payload(payload)

    def encode(
        self,
        t_ns: int,
        detections: Mapping[int, Detection],
        measurements: Mapping[int, Measurement],
        debug: Mapping[int, tuple[FollowerDebug, Twist, Twist]],
    ) -> dict[int, tuple[bytes | None, bytes | None, bytes | None]]:
        """{robot index: (detection, measurement, controller) bytes, None where it has none}
        of the tick at t_ns (ns). debug: each follower's controller debug with its raw and
        saturated commands."""
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        values: list[Any] = []
        # (robot, its row of messages, slot, shape, value count (-1: no template), source)
        plan: list[tuple[int, list[bytes | None], int, Any, int, Any]] = []
        rows: dict[int, list[bytes | None]] = {}
        meas_enc = self._measurement
        for k in sorted({*detections, *measurements, *debug}):
            row = rows[k] = [None, None, None]
            det = detections.get(k)
            if det is not None:
                v = _detection_values(det)
                plan.append((k, row, 0, None, len(v), det))
                values += v
            meas = measurements.get(k)
            if meas is not None:
                got = meas_enc.values(meas)
                if got is None:
                    plan.append((k, row, 1, None, -1, meas))
                else:
                    shape, v = got
                    plan.append((k, row, 1, shape, len(v), meas))
                    values += v
            fd = debug.get(k)
            if fd is not None:
                shape, v = _controller_values(*fd)
                plan.append((k, row, 2, shape, len(v), fd))
                values += v
        text = texts(values)
        head = (b"%d" % sec, b"%d" % nsec)
        templates = self._templates
        at = 0
        for k, row, slot, shape, count, source in plan:
            if count < 0:
                row[slot] = self._dict_bytes(slot, k, sec, nsec, source)
                continue
            part = text[at : at + count]
            at += count
            # Most messages write no null: their key needs no mask (1 where a value is null).
            mask = bytes(map(_NULL.__eq__, part)) if _NULL in part else None
            key = (slot, k, shape) if mask is None else (slot, k, shape, mask)
            tmpl = templates.get(key, b"")
            if tmpl == b"":
                tmpl = templates[key] = self._template(slot, k, shape, mask or bytes(count))
            if tmpl is None:
                row[slot] = self._dict_bytes(slot, k, sec, nsec, source)
                continue
            if mask is not None:
                part = [t for t in part if t != _NULL]
            row[slot] = tmpl % (*head, *part)
        return {k: tuple(row) for k, row in rows.items()}  # type: ignore[misc]


class SonarEncoder:
    """The snakeform.Sonar bytes of robots ``names``' pings (frames ``robot_K/base_link``):
    mounts and limits as :func:`snakeform.log.messages.sonar_msg` takes them, fixed for the run."""

    def __init__(
        self,
        names: Sequence[str],
        mounts: Sequence[tuple[float, float, float]],
        limits: tuple[float, float, float],
    ) -> None:
        ping = SimpleNamespace(stamp_s=0.0, ranges=np.zeros(0), hit=np.zeros(0, dtype=bool))
        m = marks(4)
        self._templates = []
        for name in names:
            doc = sonar_msg(name, f"{name}/base_link", ping, mounts, limits)
            # The arrays' brackets are the template's: each ping fills in their items.
            doc.update(timestamp={"sec": m[0], "nsec": m[1]}, ranges=[m[2]], hit=[m[3]])
            self._templates.append(template(doc, 4))

    def encode(self, k: int, reading) -> bytes:
        """Robot k's ping (a SonarReading, stamped with its own time), ranges rounded to 1 mm."""
        return self.encode_many([(k, reading)])[0]

    def encode_many(self, pings: Sequence[tuple[int, Any]]) -> list[bytes]:
        """The bytes of each (robot index, SonarReading) ping; the rings' arrays of one length
        in one numpy pass and one orjson call each."""
        if not pings:
            return []
        readings = [r for _, r in pings]
        dumps, opt = orjson.dumps, ORJSON_OPTIONS
        try:  # arrays, as SonarReading types them (np.shape takes anything, ten times slower)
            shapes = {r.ranges.shape for r in readings} | {r.hit.shape for r in readings}
        except AttributeError:
            shapes = {np.shape(r.ranges) for r in readings} | {np.shape(r.hit) for r in readings}
        if len(shapes) == 1 and len(next(iter(shapes))) == 1:
            ranges = np.round(np.array([r.ranges for r in readings]), 3)
            hits = np.array([r.hit for r in readings])
            if ranges.shape[1]:
                range_texts = dumps(_doubles(ranges), option=opt)[2:-2].split(b"],[")
                hit_texts = dumps(hits, option=opt)[2:-2].split(b"],[")
            else:
                range_texts = hit_texts = [b""] * len(readings)
        else:
            range_texts = [
                dumps(_doubles(np.round(r.ranges, 3)), option=opt)[1:-1] for r in readings
            ]
            hit_texts = [dumps(np.ascontiguousarray(r.hit), option=opt)[1:-1] for r in readings]
        out = []
        for (k, reading), rt, ht in zip(pings, range_texts, hit_texts, strict=True):
            sec, nsec = divmod(round(reading.stamp_s * 1e9), 1_000_000_000)
            out.append(self._templates[k] % (b"%d" % sec, b"%d" % nsec, rt, ht))
        return out


def _doubles(a: np.ndarray) -> np.ndarray:
    """a as doubles: the texts tolist's floats write, not float32's shorter ones."""
    return a if a.dtype == np.float64 else a.astype(np.float64)
