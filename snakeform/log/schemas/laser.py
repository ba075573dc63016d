"""The scans' encoding: ``foxglove.LaserScan`` in protobuf, ranges on a binary grid.

A scan is Foxglove's own protobuf ``foxglove.LaserScan`` (message and schema encoding
``protobuf``; the schema is the FileDescriptorSet foxglove-sdk ships), which Foxglove's 3D panel
draws natively. Ranges are packed doubles rounded to whole multiples of :data:`RANGE_QUANTUM_M`
(2^-8 m, 3.9 mm, against the lidar's 10 mm noise: its rounding error, 1.1 mm RMS, adds 0.6 %
to the noise in quadrature). A power of two: below 32 m a range needs 13 significant bits, so
each double's low five bytes are zero and zstd's matches take them, where JSON's noisy
millimetre digits stayed literals. Intensities are 1.0 for a hit and 0.0 for a miss; a miss
keeps range_max.

:class:`LaserScanEncoder` writes the bytes of many scans in one numpy pass; they equal the
protobuf library's serialisation of the same message (the test suite checks it).
:func:`encode_laser_scan` encodes a payload mapping (the recorder's path for a dict), and
:func:`decode_laser_scan` turns the bytes back into the JSON form older logs hold, through the
protobuf library and the schema stored in the file.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Any

import numpy as np

from snakeform.log.schemas.payloads import RANGE_QUANTUM_M, pose_msg
from snakeform.types import LidarScan

_ZERO = b"\0" * 8
_F64 = struct.Struct("<d")


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        low, n = n & 0x7F, n >> 7
        if n:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def _prefix(number: int, length: int) -> bytes:
    """The tag and length of a length-delimited field (a string, a sub-message, an array)."""
    return _varint(number << 3 | 2) + _varint(length)


def _field_bytes(number: int, data: bytes) -> bytes:
    return _prefix(number, len(data)) + data


def _doubles(values: Sequence[float], first: int = 1) -> bytes:
    """The scalar double fields ``first``, ``first`` + 1, ... (proto3 leaves zeros out)."""
    out = b""
    for k, v in enumerate(values):
        packed = _F64.pack(float(v))
        if packed != _ZERO:
            out += _varint((first + k) << 3 | 1) + packed
    return out


def _timestamp(t: Mapping[str, Any]) -> bytes:
    """google.protobuf.Timestamp field 1 of a ``{sec, nsec}`` time."""
    sec, nsec = int(t["sec"]), int(t["nsec"])
    body = (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nsec) if nsec else b"")
    return b"\x0a" + _varint(len(body)) + body


def _head(frame_id: str, pose: Mapping[str, Any], start: float, end: float) -> bytes:
    """The fields between the timestamp and the ranges: frame_id, pose, start and end angles."""
    p, q = pose["position"], pose["orientation"]
    body = _field_bytes(1, _doubles((p["x"], p["y"], p["z"]))) + _field_bytes(
        2, _doubles((q["x"], q["y"], q["z"], q["w"]))
    )
    text = frame_id.encode()
    return (
        (_field_bytes(2, text) if text else b"") + _field_bytes(3, body) + _doubles((start, end), 4)
    )


def _array(number: int, values: np.ndarray) -> bytes:
    data = np.ascontiguousarray(values, dtype="<f8").tobytes()
    return _field_bytes(number, data) if data else b""


def encode_laser_scan(payload: Mapping[str, Any]) -> bytes:
    """The protobuf bytes of a foxglove.LaserScan payload in its JSON form (``timestamp``
    ``{sec, nsec}``, frame_id, pose, start_angle, end_angle, ranges, intensities), its values
    written as they are."""
    return b"".join(
        (
            _timestamp(payload["timestamp"]),
            _head(
                payload["frame_id"], payload["pose"], payload["start_angle"], payload["end_angle"]
            ),
            _array(6, np.asarray(payload["ranges"], dtype=np.float64)),
            _array(7, np.asarray(payload["intensities"], dtype=np.float64)),
        )
    )


def quantise(ranges: np.ndarray, quantum_m: float = RANGE_QUANTUM_M) -> np.ndarray:
    """Ranges (m) rounded to whole multiples of quantum_m (exact for a power of two)."""
    return np.round(np.asarray(ranges, dtype=np.float64) / quantum_m) * quantum_m


class LaserScanEncoder:
    """Encodes the scans of frames ``robot_K/base_link`` with one lidar mount.

    mount: the lidar's (x, y, z) in the frame, m. The ranges are quantised to
    :data:`RANGE_QUANTUM_M`.
    """

    def __init__(self, mount: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.mount = mount
        self._pose = pose_msg(mount[0], mount[1], 0.0, mount[2])
        self._heads: dict[tuple, bytes] = {}

    def encode(self, scan: LidarScan, frame_id: str, t_ns: int) -> bytes:
        """The message's protobuf bytes, stamped t_ns (ns)."""
        return self.encode_many((scan,), (frame_id,), t_ns)[0]

    def encode_many(
        self, scans: Sequence[LidarScan], frame_ids: Sequence[str], t_ns: int
    ) -> list[bytes]:
        """The bytes of each scan's message (in frame_ids[k]) at t_ns (ns)."""
        if not scans:
            return []
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        stamp = _timestamp({"sec": sec, "nsec": nsec})
        try:  # arrays, as LidarScan types them (np.shape takes anything, ten times slower)
            shapes = {(s.ranges.shape, s.hit.shape) for s in scans}
        except AttributeError:
            shapes = {(np.shape(s.ranges), np.shape(s.hit)) for s in scans}
        if len(shapes) == 1 and len(next(iter(shapes))[0]) == 1:
            # Scans of one length: every range and hit array in one numpy pass.
            n = len(scans[0].ranges)
            # An empty packed array is left out, as proto3 leaves it.
            fields = [_prefix(number, 8 * n) if n else b"" for number in (6, 7)]
            ranges = np.array([s.ranges for s in scans], dtype="<f8")
            np.divide(ranges, RANGE_QUANTUM_M, out=ranges)  # quantise's steps, in place
            np.round(ranges, out=ranges)
            np.multiply(ranges, RANGE_QUANTUM_M, out=ranges)
            hits = np.asarray([s.hit for s in scans], dtype="<f8")
            # Slices of memoryviews: join copies each scan's arrays once.
            size = 8 * n
            rows = memoryview(ranges.reshape(-1)).cast("B") if n else b""
            hit_rows = memoryview(hits.reshape(-1)).cast("B") if n else b""
            return [
                b"".join(
                    (
                        stamp,
                        self._head(scan, frame_id, n),
                        fields[0],
                        rows[k * size : (k + 1) * size],
                        fields[1],
                        hit_rows[k * size : (k + 1) * size],
                    )
                )
                for k, (scan, frame_id) in enumerate(zip(scans, frame_ids, strict=True))
            ]
        out = []
        for scan, frame_id in zip(scans, frame_ids, strict=True):
            ranges = np.asarray(scan.ranges, dtype=np.float64)
            head = self._head(scan, frame_id, ranges.shape[0])
            hits = np.asarray(scan.hit, dtype=np.float64)
            out.append(stamp + head + _array(6, quantise(ranges)) + _array(7, hits))
        return out

    def _head(self, scan: LidarScan, frame_id: str, n: int) -> bytes:
        """The message's fields between its timestamp and its ranges (cached)."""
        key = (frame_id, scan.angle_min, scan.angle_increment, n)
        head = self._heads.get(key)
        if head is None:
            end = scan.angle_min + (n - 1) * scan.angle_increment
            head = self._heads[key] = _head(frame_id, self._pose, scan.angle_min, end)
        return head


@cache
def file_descriptor_set() -> bytes:
    """foxglove.LaserScan's schema: the FileDescriptorSet foxglove-sdk ships."""
    from foxglove.messages import LaserScan

    return bytes(LaserScan.get_schema().data)


@cache
def _message_class(schema_data: bytes) -> Any:
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(schema_data).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.LaserScan"))


def decode_laser_scan(data: bytes, schema_data: bytes | None = None) -> dict[str, Any]:
    """A foxglove.LaserScan's protobuf bytes as its JSON form (ranges and intensities lists),
    parsed against ``schema_data`` (a FileDescriptorSet; None: foxglove-sdk's). ValueError for
    bytes that do not parse, and for a schema whose fields are not foxglove.LaserScan's."""
    from google.protobuf.message import DecodeError

    try:
        msg = _message_class(schema_data or file_descriptor_set())()
    except (DecodeError, KeyError, TypeError) as exc:  # a damaged schema record
        raise ValueError(f"its schema does not parse as a FileDescriptorSet: {exc}") from None
    try:
        msg.ParseFromString(data)
    except DecodeError as exc:
        raise ValueError(f"not a foxglove.LaserScan: {exc}") from None
    try:
        p, q = msg.pose.position, msg.pose.orientation
        return {
            "timestamp": {"sec": msg.timestamp.seconds, "nsec": msg.timestamp.nanos},
            "frame_id": msg.frame_id,
            "pose": {
                "position": {"x": p.x, "y": p.y, "z": p.z},
                "orientation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w},
            },
            "start_angle": msg.start_angle,
            "end_angle": msg.end_angle,
            "ranges": np.array(msg.ranges, dtype=np.float64).tolist(),
            "intensities": np.array(msg.intensities, dtype=np.float64).tolist(),
        }
    except (AttributeError, TypeError, ValueError) as exc:  # a schema of other fields
        raise ValueError(f"its schema's fields are not foxglove.LaserScan's: {exc}") from None
