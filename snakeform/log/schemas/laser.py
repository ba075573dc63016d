"""The JSON bytes of a foxglove.LaserScan message, built without a dict per beam.

:class:`LaserScanEncoder` writes exactly the bytes that
``encode_payload({"timestamp": stamp(t_ns), **laser_scan_msg(scan, frame_id, mount)})`` writes
(the test suite checks it), several times faster: the ranges, rounded to whole multiples of the
resolution, index a table of their JSON texts, and the table rows are joined with numpy. Scans
the table cannot hold (no rounding, a range beyond it, a non-boolean hit array) take the
general path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import orjson

from snakeform.log.format import encode_payload
from snakeform.log.schemas.payloads import laser_scan_msg, pose_msg, stamp
from snakeform.types import LidarScan

# A table of 2 million texts (2 km at 1 mm) is ~32 MB; beyond that the general path is used.
MAX_TABLE_ROWS = 2_000_001
_COMMA = ord(",")
_ZERO = ord("0")
_TAIL = b'],"intensities":[]}'


class LaserScanEncoder:
    """Encodes the scans of frames ``robot_K/base_link`` with one mount, at one resolution.

    mount: the lidar's (x, y, z) in the frame, m; resolution_m: the rounding of the ranges
    (:func:`~snakeform.log.schemas.payloads.laser_scan_msg`'s).
    """

    def __init__(
        self, mount: tuple[float, float, float] = (0.0, 0.0, 0.0), resolution_m: float = 0.001
    ) -> None:
        self.mount = mount
        self.resolution_m = resolution_m
        self._pose = pose_msg(mount[0], mount[1], 0.0, mount[2])
        self._table: np.ndarray | None = None
        self._lengths: np.ndarray | None = None  # each table row's text length, comma included
        self._heads: dict[tuple, bytes] = {}

    def encode(self, scan: LidarScan, frame_id: str, t_ns: int) -> bytes:
        """The message's JSON bytes, ``timestamp`` (t_ns, ns) first."""
        return self.encode_many((scan,), (frame_id,), t_ns)[0]

    def encode_many(
        self, scans: Sequence[LidarScan], frame_ids: Sequence[str], t_ns: int
    ) -> list[bytes]:
        """The JSON bytes of each scan's message (in frame_ids[k]) at t_ns (ns), the scans of
        equal length in one numpy pass."""
        if not scans:
            return []
        index = None
        if len({(np.shape(s.ranges), np.shape(s.hit)) for s in scans}) == 1:
            ranges = np.asarray([s.ranges for s in scans], dtype=np.float64)
            hit = np.asarray([s.hit for s in scans])
            if ranges.ndim == 2 and hit.shape == ranges.shape and hit.dtype == np.bool_:
                index = self._indexes(ranges, max(s.range_max for s in scans))
        if index is None:
            return [self._general(s, f, t_ns) for s, f in zip(scans, frame_ids, strict=True)]
        assert self._table is not None and self._lengths is not None
        # Rows are gathered as 8-byte words and their NUL padding deleted: texts hold no NUL.
        words = self._table.view(np.uint64)
        texts = words.take(index, axis=0).tobytes().translate(None, b"\0")
        ends = np.cumsum(self._lengths.take(index).sum(axis=1)).tolist()
        n = ranges.shape[1]
        flags = np.empty((len(scans), n, 2), dtype=np.uint8)
        np.add(hit, _ZERO, out=flags[:, :, 0], dtype=np.uint8, casting="unsafe")
        flags[:, :, 1] = _COMMA
        flag_bytes = flags.tobytes()
        stamp_head = b'{"timestamp":' + encode_payload(stamp(t_ns)) + b","
        out = []
        start = 0
        for k, (scan, frame_id) in enumerate(zip(scans, frame_ids, strict=True)):
            key = (frame_id, scan.angle_min, scan.angle_increment, n)
            rest = self._heads.get(key)
            if rest is None:
                # The message's JSON after its timestamp, up to the ranges' opening bracket.
                rest = self._heads[key] = encode_payload(
                    {
                        "frame_id": frame_id,
                        "pose": self._pose,
                        "start_angle": float(scan.angle_min),
                        "end_angle": float(scan.angle_min + (n - 1) * scan.angle_increment),
                        "ranges": [],
                        "intensities": [],
                    }
                )[1 : -len(_TAIL)]
            out.append(
                b"".join(
                    (
                        stamp_head,
                        rest,
                        texts[start : ends[k] - 1],
                        b'],"intensities":[',
                        flag_bytes[2 * n * k : 2 * n * (k + 1) - 1],
                        b"]}",
                    )
                )
            )
            start = ends[k]
        return out

    def _general(self, scan: LidarScan, frame_id: str, t_ns: int) -> bytes:
        msg = laser_scan_msg(scan, frame_id, self.mount, resolution_m=self.resolution_m)
        return encode_payload({"timestamp": stamp(t_ns), **msg})

    def _indexes(self, ranges: np.ndarray, range_max: float) -> np.ndarray | None:
        """Each range's row in the table (made to hold range_max, m, and grown if a range is
        beyond it), or None for the general path."""
        res = self.resolution_m
        if res <= 0 or ranges.size == 0:
            return None
        # Ranges > 0 keep -0.0 (its own text) and NaN out; the top keeps infinities out.
        if not float(ranges.min()) > 0:
            return None
        steps = np.round(ranges / res)
        top = float(steps.max())
        if not top < MAX_TABLE_ROWS:
            return None
        if self._table is None or top >= self._table.shape[0]:
            full = round(range_max / res) if math.isfinite(range_max) else 0
            self._table = _texts(res, min(max(int(top), full) + 1, MAX_TABLE_ROWS))
            self._lengths = (self._table != 0).sum(axis=1)
        return steps.astype(np.intp)

    @property
    def table_rows(self) -> int:
        return 0 if self._table is None else self._table.shape[0]


def _texts(res: float, rows: int) -> np.ndarray:
    """(rows, width) uint8: row k is the JSON text of range k * res as laser_scan_msg rounds
    it, then a comma, NUL-padded to a width that is a multiple of 8 bytes."""
    decimals = max(0, -math.floor(math.log10(res)))
    values = np.round(np.arange(rows, dtype=np.float64) * res, decimals)
    texts = orjson.dumps(values, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",")
    width = -(-(max(map(len, texts)) + 1) // 8) * 8
    padded = b"".join((t + b",").ljust(width, b"\0") for t in texts)
    return np.frombuffer(padded, dtype=np.uint8).reshape(rows, width).copy()
