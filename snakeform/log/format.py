"""What snakeform's MCAP files share on disk: the magic, the library tag, the chunk
compressions and the JSON encoding of a payload.

Messages are JSON (message encoding ``json``) against the JSON schemas of
:mod:`snakeform.log.schemas` (schema encoding ``jsonschema``), but for the scans: protobuf
``foxglove.LaserScan`` (:mod:`snakeform.log.schemas.laser`). Log time, publish time and a
message's ``timestamp`` are all simulated time in integer nanoseconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

import orjson
import zstandard

from snakeform import __version__

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = f"snakeform/{__version__}"
Compression = Literal["zstd", "lz4", "none"]
COMPRESSIONS = ("zstd", "lz4", "none")
# Chunks end at each flush (a third of a simulated second); this splits a longer span (at
# N = 101 the scans reach it every 9 ticks).
DEFAULT_CHUNK_SIZE = 16 * 1024 * 1024
# Each channel writes to one lane, and each lane fills chunks of its own: the scans (protobuf
# doubles, snakeform.log.schemas.laser) in LANE_SCANS, every other message in LANE_RECORDS.
LANES = 2
LANE_RECORDS, LANE_SCANS = 0, 1
# Apart, the lanes compress best for their cost at zstd's level 1 (the scans' lane with a
# smaller hash table, SCAN_LANE_ZSTD): on a 30 s kinematic run at N = 10, 21.7 MB for 0.39 s
# of CPU at level 1, against 23.6 MB for 0.58 s with the scans and the JSON in the same chunks
# at the dfast setting that was the cheapest within the 5 MB budget there
# (benchmarks/bench_logging.py). The chunks are compressed on the recorder's worker thread.
DEFAULT_LEVEL = {"zstd": 1, "lz4": 0, "none": 0}
FOOTER_RECORD_SIZE = 1 + 8 + 20
ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def encode_payload(payload: Mapping[str, Any]) -> bytes:
    """The JSON bytes of a payload as the recorder writes them (numpy arrays allowed)."""
    return orjson.dumps(payload, option=ORJSON_OPTIONS)


# The scans' lane at the default level: level 1's fast strategy with a 1 MiB window, a
# 2^10-entry hash table and 7-byte matches. On the scans of six shipped scenarios this is
# 3-9 % smaller than level 1 (whose table is 2^13 entries) for 1.5-4 % less CPU: with a small
# table the matches come from the last few beams, whose doubles share their high bytes
# (docs/logs.md). No setting cheaper within the size budget was found (docs/performance.md).
SCAN_LANE_ZSTD = {"window_log": 20, "hash_log": 10, "min_match": 7}


def zstd_compressor(level: int | None = None, lane: int = LANE_RECORDS) -> zstandard.ZstdCompressor:
    """The chunk compressor of a lane: zstd at ``level``, or with None the default, level 1
    (:data:`DEFAULT_LEVEL`) and :data:`SCAN_LANE_ZSTD` for the scans' lane. Its frames carry
    zstd's content checksum (XXH64), which every zstd decoder checks: it stands in for the
    chunk's CRC-32 (see :class:`~snakeform.log.mcap_writer.McapWriter`)."""
    if level is None and lane == LANE_SCANS:
        params = zstandard.ZstdCompressionParameters(
            strategy=zstandard.STRATEGY_FAST, write_checksum=1, **SCAN_LANE_ZSTD
        )
        return zstandard.ZstdCompressor(compression_params=params)
    level = DEFAULT_LEVEL["zstd"] if level is None else int(level)
    return zstandard.ZstdCompressor(level=level, write_checksum=True)


def check_chunking(compression: str, chunk_size: int) -> None:
    """ValueError unless ``compression`` is one of :data:`COMPRESSIONS` and ``chunk_size``
    (bytes) is positive."""
    if compression not in COMPRESSIONS:
        raise ValueError(f"compression must be one of {COMPRESSIONS}, not {compression!r}")
    if chunk_size <= 0:
        raise ValueError(f"chunk_size must be positive, not {chunk_size!r}")
