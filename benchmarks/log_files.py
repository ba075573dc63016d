"""The log's side of ``bench_logging.py``: the log written alone from recorded ticks, the
recompression table's zstd settings, the chunks read back, the bytes by topic group, a large
log made by replaying a small one, and export in a child process (its wall and CPU time, its
own peak memory)."""

from __future__ import annotations

import contextlib
import math
import struct
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

import snakeform.log.mcap_writer as mcap_writer_module
import snakeform.log.writer as writer_module
from snakeform.log.format import LANE_RECORDS, LANE_SCANS, LANES, zstd_compressor
from snakeform.log.reader import iter_messages, read_summary_info
from snakeform.log.runlog import RunLog
from snakeform.log.schemas.payloads import stamp
from snakeform.log.writer import Recorder
from snakeform.sim.loop import recorded

ROBOTS = 10
MB = 1e6


def _zstd(**params) -> Callable[[], zstandard.ZstdCompressor]:
    """A maker of zstd compressors with the given parameters, a 1 MiB window."""
    return lambda: zstandard.ZstdCompressor(
        compression_params=zstandard.ZstdCompressionParameters(window_log=20, **params)
    )


BEFORE_THE_LANES = "dfast, 6-byte matches, hash 16 (the default before the lanes)"
DEFAULT_LANES = "the default (level 1; the scans' lane: fast, hash 10, 7-byte matches)"
ZSTD_OPTIONS = {
    "level 1 on both lanes (the default before 2026-12-18)": lambda: zstd_compressor(1),
    BEFORE_THE_LANES: _zstd(
        strategy=zstandard.STRATEGY_DFAST, min_match=6, hash_log=16, chain_log=16, write_checksum=1
    ),
    "lazy2, 7-byte matches, search 1, hash 18 (the default with JSON scans)": _zstd(
        strategy=zstandard.STRATEGY_LAZY2, min_match=7, hash_log=18, chain_log=16, search_log=1
    ),
    "fast, 7-byte matches": _zstd(strategy=zstandard.STRATEGY_FAST, min_match=7, hash_log=16),
    "level 3": lambda: zstd_compressor(3),
    "level 9": lambda: zstd_compressor(9),
}

# The child's peak RSS is its own high-water mark since exec (VmHWM), not ru_maxrss: Linux
# folds the parent's resident size at the fork into the child's, and this process holds
# hundreds of MB by then (the figure read 479-536 MB for both formats before).
_EXPORT = textwrap.dedent(
    """
    import sys, time, warnings
    warnings.simplefilter("ignore")
    from snakeform.analysis import export
    t0, c0 = time.perf_counter(), time.process_time()
    export(sys.argv[1], sys.argv[2], sys.argv[3])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    status = dict(line.split(":", 1) for line in open("/proc/self/status"))
    print(int(status["VmHWM"].split()[0]), wall, cpu)
    """
)


def raw_chunks(log: Path) -> list[tuple[int, bytes, int]]:
    """(lane, uncompressed records, compressed size) of each chunk of a log; a chunk's lane is
    its first message's channel's (LANE_SCANS for the scans)."""
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    scans = {c.id for c in summary.channels.values() if c.topic.endswith("/scan")}
    out = []
    with open(log, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                raw = (
                    zstandard.ZstdDecompressor().decompress(
                        record.data, max_output_size=record.uncompressed_size
                    )
                    if record.compression == "zstd"
                    else record.data
                )
                # A message record: opcode (1 byte), length (8), then its channel id (u16).
                lane = LANE_SCANS if struct.unpack_from("<H", raw, 9)[0] in scans else LANE_RECORDS
                out.append((lane, raw, len(record.data)))
    return out


def compression_rows(log: Path, ticks: int, minutes: float) -> list[list]:
    """[setting, MB per robot-minute of the chunks, CPU ms per tick] for the default (each
    lane's compressor) and each ZSTD_OPTIONS setting on every chunk, on the log's own chunks
    (best of 3)."""
    chunks = raw_chunks(log)
    overhead = log.stat().st_size - sum(size for _, _, size in chunks)
    makers = {DEFAULT_LANES: lambda lane: zstd_compressor(None, lane)}
    makers.update({name: lambda lane, make=make: make() for name, make in ZSTD_OPTIONS.items()})
    rows = []
    for name, make in makers.items():
        lanes = [make(lane) for lane in range(LANES)]
        best = math.inf
        for _ in range(3):
            c0 = time.process_time()
            size = sum(len(lanes[lane].compress(raw)) for lane, raw, _ in chunks)
            best = min(best, time.process_time() - c0)
        file_size = size + overhead
        rows.append([name, file_size / ROBOTS / minutes / MB, best / ticks * 1e3])
    return rows


def topic_group(topic: str) -> str:
    return topic.rsplit("/", 1)[-1] if topic.startswith("/robot_") else topic


def raw_bytes_by_group(log: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    with open(log, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            g = topic_group(channel.topic)
            out[g] = out.get(g, 0) + len(msg.data)
    return out


def replay(src: Path, dst: Path, target_bytes: float) -> tuple[int, float]:
    """Write ``dst`` by repeating ``src``'s messages with shifted log times until it holds
    ``target_bytes``; returns (repeats, seconds)."""
    head = read_summary_info(src)
    shift = (head.end_time_ns or 0) + 30_000_000
    meta = {k: v for k, v in head.metadata.items() if k != "result"}
    attachments = [(n, "application/yaml", d) for n, d in head.attachment_data.items()]
    t0 = time.perf_counter()
    reps = 0
    with Recorder(dst, metadata=meta, attachments=attachments, overwrite=True) as rec:
        for topic, schema_name in head.decodable_topics().items():
            rec.register(topic, schema_name)
        while rec.bytes_written < target_bytes:
            offset = reps * shift
            for m in iter_messages(src):
                t = m.log_time_ns + offset
                data = m.data
                if "timestamp" in data:
                    data["timestamp"] = stamp(t)
                rec.write(m.topic, t, data)
            reps += 1
        end = reps * shift
        rec.add_metadata("result", {"wall_s": "0", "interrupted": "", "sim_s": f"{end / 1e9}"})
    return reps, time.perf_counter() - t0


def export_in_subprocess(log: Path, out: Path, fmt: str) -> tuple[float, float, float]:
    """(peak RSS in MB, wall s, CPU s) of exporting ``log`` in a fresh process."""
    proc = subprocess.run(
        [sys.executable, "-c", _EXPORT, str(log), str(out), fmt],
        capture_output=True,
        text=True,
        check=True,
    )
    rss_kb, wall, cpu = proc.stdout.split()[-3:]
    return int(rss_kb) * 1024 / MB, float(wall), float(cpu)


ONE_LANE = "every scan, one lane (before the lanes)"
# A sweep's log that is read for its metrics and deleted (sweep.backends.run_one): since the
# tenth session a metrics log, before it every topic but the scans; both in lz4 chunks.
SWEEP_LOGS = {
    "none, lz4: a sweep's log before the metrics log": {"scan_rate_hz": 0.0, "compression": "lz4"},
    "none, a sweep's metrics log (lz4)": {"content": "metrics", "compression": "lz4"},
}


@contextlib.contextmanager
def _one_lane():
    """The writer as it was before the lanes, for an A/B in one process: every channel in one
    lane, zstd at the dfast setting that was its default (the lane lookup stays, ~0.01 ms a
    tick at N = 10)."""
    dfast = ZSTD_OPTIONS[BEFORE_THE_LANES]
    lane, compressor = writer_module.chunk_lane, mcap_writer_module.zstd_compressor
    writer_module.chunk_lane = lambda name: 0
    mcap_writer_module.zstd_compressor = lambda level, lane=0: dfast()
    try:
        yield
    finally:
        writer_module.chunk_lane, mcap_writer_module.zstd_compressor = lane, compressor


def log_alone(scenario, out: Path, options: dict[str, dict], rounds: int) -> list[list]:
    """The log's own CPU per tick: the ticks of one run without a log, recorded (TickRecords,
    :func:`snakeform.sim.loop.recorded`), then written through :class:`RunLog` alone, once per
    entry of options (name -> RunLog.open's keywords: a scan rate, a sweep's log) and once as
    ONE_LANE (every scan) per round, alternating. Rows: (name, round, ms per tick of all threads,
    of the main thread, file MB per robot-minute); the log's opening is excluded, its closing
    (last chunk, summary) included."""
    header, records = recorded(scenario)
    minutes = records[-1].t_ns / 1e9 / 60.0
    variants = [(name, kw, contextlib.nullcontext) for name, kw in options.items()]
    variants.append((ONE_LANE, {}, _one_lane))
    rows = []
    for round_ in range(rounds):
        for name, kw, layout in variants:
            with layout():
                log = RunLog.open(out, header, overwrite=True, **kw)
                c0, m0 = time.process_time(), time.thread_time()
                for record in records:
                    log.tick(record)
                log.close(wall_s=0.0, interrupted=None, sim_s=records[-1].t_ns / 1e9)
                cpu, main = time.process_time() - c0, time.thread_time() - m0
            n = len(records)
            size = out.stat().st_size / ROBOTS / minutes / MB
            rows.append([name, round_ + 1, 1e3 * cpu / n, 1e3 * main / n, size])
    out.unlink()
    return rows
