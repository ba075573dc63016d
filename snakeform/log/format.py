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
DEFAULT_LEVEL = {"lz4": 0, "none": 0}
# Chunks end at each flush (one simulated second); this only splits a long second.
DEFAULT_CHUNK_SIZE = 16 * 1024 * 1024
# The scans are protobuf doubles on a 2^-8 m grid (snakeform.log.schemas.laser): their zero
# low bytes are matches any strategy finds, and the noisy ones stay literals at any level.
# zstd's dfast strategy with 6-byte matches writes 4.36 MB per robot-minute at N = 10 for
# 0.45 ms of CPU a tick, lazy2 4.14 MB for 1.49 ms, fast 5.00 MB for 0.37 ms
# (benchmarks/bench_logging.py): dfast is the cheapest within the 5 MB budget. The chunks are
# compressed on the recorder's worker thread, off the simulation's critical path.
_ZSTD_DEFAULT = zstandard.ZstdCompressionParameters(
    strategy=zstandard.STRATEGY_DFAST,
    min_match=6,
    hash_log=16,
    chain_log=16,
    window_log=20,
    write_checksum=1,
)
FOOTER_RECORD_SIZE = 1 + 8 + 20
ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def encode_payload(payload: Mapping[str, Any]) -> bytes:
    """The JSON bytes of a payload as the recorder writes them (numpy arrays allowed)."""
    return orjson.dumps(payload, option=ORJSON_OPTIONS)


def zstd_compressor(level: int | None = None) -> zstandard.ZstdCompressor:
    """The chunk compressor: zstd at ``level``, or with snakeform's default parameters (None).
    Its frames carry zstd's content checksum (XXH64), which every zstd decoder checks: it
    stands in for the chunk's CRC-32 (see :class:`~snakeform.log.mcap_writer.McapWriter`)."""
    if level is None:
        return zstandard.ZstdCompressor(compression_params=_ZSTD_DEFAULT)
    return zstandard.ZstdCompressor(level=int(level), write_checksum=True)


def check_chunking(compression: str, chunk_size: int) -> None:
    """ValueError unless ``compression`` is one of :data:`COMPRESSIONS` and ``chunk_size``
    (bytes) is positive."""
    if compression not in COMPRESSIONS:
        raise ValueError(f"compression must be one of {COMPRESSIONS}, not {compression!r}")
    if chunk_size <= 0:
        raise ValueError(f"chunk_size must be positive, not {chunk_size!r}")
