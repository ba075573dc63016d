"""A chunked, indexed MCAP writer whose open chunk can be finished at any time.

:class:`snakeform.log.writer.Recorder` writes runs through it, and
:func:`snakeform.log.salvage.salvage` rewrites cut files through it.
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import BinaryIO

import lz4.frame
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from snakeform.log.format import (
    DEFAULT_LEVEL,
    LANES,
    MAGIC,
    Compression,
    check_chunking,
    zstd_compressor,
)


def _record_bytes(record: McapRecord) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, 2 times
# A message index: opcode, record length, channel, byte length of its (log time, offset) pairs.
_INDEX_HEAD = struct.Struct("<BQHI")
_SWAP = sys.byteorder != "little"


class McapWriter:
    """A chunked, indexed MCAP writer whose open chunk can be finished at any time.

    mcap's own Writer (before 1.6) cannot finish a chunk on demand nor set zstd's parameters,
    and both matter here: the first bounds what a crash loses, the second the cost and size of
    the scans. level: zstd's or lz4's level, or None for its
    :data:`~snakeform.log.format.DEFAULT_LEVEL` (zstd 1, lz4 0).
    Each channel writes to one of :data:`LANES` lanes (:meth:`register_channel`), and each lane
    fills a chunk of its own: the scans' packed doubles and the JSON messages compress better,
    and cheaper, apart, and a reader that wants no scans skips their chunks undecompressed.
    Chunks of different lanes overlap in time; a finish writes every lane's open chunk in lane
    order, each followed by its message indexes (readers merge them by log time).
    A chunk may be finished in the background (:meth:`finish_chunk` with ``background``): a
    worker thread compresses it (zstandard and lz4 release the GIL), writes it and calls
    ``then``, while the caller goes on filling the next chunk. One finish at a time is in
    flight: the next finish, and every other write, waits for it first. A lane whose chunk
    reaches ``chunk_size`` bytes of records finishes every lane's chunk, in the background.
    Records are serialised by mcap's record classes. Schema and Channel records go to the data
    section outside chunks, at once, so that they precede every chunk that uses them; the
    summary repeats them, with statistics, chunk, attachment and metadata indexes.
    """

    def __init__(
        self, out: BinaryIO, *, compression: Compression, level: int | None, chunk_size: int
    ) -> None:
        check_chunking(compression, chunk_size)
        self._out = out
        self._compression = compression
        self._level = DEFAULT_LEVEL[compression] if level is None else int(level)
        self._zstd = (
            [zstd_compressor(level, lane) for lane in range(LANES)]
            if compression == "zstd"
            else None
        )
        self._chunk_size = chunk_size
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._lane_of = [0]  # channel id -> lane (ids start at 1)
        self._sequences = [0]  # channel id -> its next message's sequence
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0
        # Each lane's open chunk: its records, joined when it is finished (on the worker, in
        # the background), their length so far, and its first and last log times.
        self._chunks: list[list[bytes]] = [[] for _ in range(LANES)]
        self._lengths = [0] * LANES
        self._starts = [0] * LANES
        self._ends = [0] * LANES
        self._chunk_index: dict[int, array[int]] = {}  # channel -> log time, offset, ...
        self._offset = 0
        self._pool: ThreadPoolExecutor | None = None
        self._pending: Future | None = None

    @property
    def offset(self) -> int:
        """Bytes written to ``out`` so far (after the chunk in flight, if any)."""
        self.wait()
        return self._offset

    def wait(self) -> None:
        """Block until the chunk finished in the background (if any) is written; re-raise what
        went wrong there."""
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def _write(self, data: bytes) -> None:
        self.wait()
        self._out.write(data)
        self._offset += len(data)

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC + _record_bytes(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write(_record_bytes(schema))
        return schema.id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: dict[str, str],
        lane: int = 0,
    ) -> int:
        """Write a Channel record and return its id; its messages go to ``lane``'s chunks."""
        if not 0 <= lane < LANES:
            raise ValueError(f"lane must be in [0, {LANES}), not {lane!r}")
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            schema_id=schema_id,
            message_encoding=message_encoding,
            metadata=metadata,
        )
        self._channels.append(channel)
        self._lane_of.append(lane)
        self._sequences.append(0)
        self._write(_record_bytes(channel))
        return channel.id

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int
    ) -> None:
        """Add one message with its own publish time and sequence (salvage keeps them); the
        channel's next message from :meth:`add_messages` is numbered sequence + 1."""
        self._sequences[channel_id] = sequence & 0xFFFFFFFF
        self._add(log_time, ((channel_id, data),), publish_time)

    def add_messages(self, log_time: int, messages: Sequence[tuple[int, bytes]]) -> None:
        """Add (channel id, data) messages, all at log_time = publish_time (ns), each numbered
        by its channel's sequence (0, 1, ... modulo 2^32)."""
        self._add(log_time, messages, log_time)

    def _add(self, log_time: int, messages: Sequence[tuple[int, bytes]], publish_time: int) -> None:
        if not messages:
            return
        if self._message_count == 0:
            self._start_time = self._end_time = log_time
        else:
            self._start_time = min(self._start_time, log_time)
            self._end_time = max(self._end_time, log_time)
        chunks, lengths, index = self._chunks, self._lengths, self._chunk_index
        before = lengths.copy()
        lane_of, sequences = self._lane_of, self._sequences
        pack, opcode, get = _MESSAGE_HEAD.pack, int(Opcode.MESSAGE), index.get
        head = _MESSAGE_HEAD.size
        for channel_id, data in messages:
            lane = lane_of[channel_id]
            at = lengths[lane]
            entries = get(channel_id)
            if entries is None:
                entries = index[channel_id] = array("Q")
            entries.append(log_time)
            entries.append(at)
            sequence = sequences[channel_id]
            sequences[channel_id] = (sequence + 1) & 0xFFFFFFFF
            n = len(data)
            parts = chunks[lane]
            parts.append(pack(opcode, 22 + n, channel_id, sequence, log_time, publish_time))
            parts.append(data)
            lengths[lane] = at + head + n
        full = False
        for lane, at in enumerate(lengths):
            if at == before[lane]:
                continue
            if before[lane] == 0:
                self._starts[lane] = self._ends[lane] = log_time
            else:
                self._starts[lane] = min(self._starts[lane], log_time)
                self._ends[lane] = max(self._ends[lane], log_time)
            full = full or at >= self._chunk_size
        self._message_count += len(messages)
        if full:
            # In the background too: at N = 101 the scans fill a chunk every 9 ticks, and
            # compressing it here cost the simulation's thread 7 ms a tick.
            self.finish_chunk(background=True)

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        record = _record_bytes(Metadata(name=name, metadata=metadata))
        self._metadata_indexes.append(
            MetadataIndex(offset=self.offset, length=len(record), name=name)
        )
        self._write(record)

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        record = _record_bytes(
            Attachment(
                create_time=create_time,
                log_time=log_time,
                name=name,
                media_type=media_type,
                data=data,
            )
        )
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=self.offset,
                length=len(record),
                log_time=log_time,
                create_time=create_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._write(record)

    def finish_chunk(self, background: bool = False, then: Callable[[], None] | None = None):
        """Write each lane's open chunk (if it holds a message), in lane order, each with its
        message indexes, then call ``then`` (e.g. flush the file). background: compress and
        write them on the worker thread and return at once (the chunks finished before are
        written first)."""
        if not any(self._chunks):
            if then is not None:
                self.wait()
                then()
            return
        counts, lane_of = self._channel_counts, self._lane_of
        indexes: list[dict[int, array[int]]] = [{} for _ in range(LANES)]
        for channel_id, entries in self._chunk_index.items():
            counts[channel_id] = counts.get(channel_id, 0) + len(entries) // 2
            indexes[lane_of[channel_id]][channel_id] = entries
        # The records go to the worker, which joins them into the chunks (one copy, there).
        jobs = [
            (lane, records, self._starts[lane], self._ends[lane], indexes[lane])
            for lane, records in enumerate(self._chunks)
            if records
        ]
        self._chunks = [[] for _ in range(LANES)]
        self._lengths = [0] * LANES
        self._chunk_index = {}
        self.wait()
        if not background:
            self._write_chunks(jobs, then)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="mcap-chunk")
        self._pending = self._pool.submit(self._write_chunks, jobs, then)

    def _write_chunks(self, jobs: list, then: Callable[[], None] | None) -> None:
        for job in jobs:
            self._write_chunk(*job)
        if then is not None:
            then()

    def _write_chunk(
        self,
        lane: int,
        records: list[bytes],
        start: int,
        end: int,
        chunk_index: dict[int, array[int]],
    ) -> None:
        raw = b"".join(records)
        # A zstd frame's own checksum covers the records, so its chunk's CRC-32 is 0 ("not
        # computed", as MCAP allows): XXH64 costs a third of CRC-32 (0.016 against 0.053 ms a
        # tick at N = 10), and a damaged chunk still fails to decompress, in any reader.
        crc = 0
        if self._zstd is not None:
            compressed, name = self._zstd[lane].compress(raw), "zstd"
        elif self._compression == "lz4":
            compressed, name = lz4.frame.compress(raw, compression_level=self._level), "lz4"
            crc = zlib.crc32(raw)
        else:
            compressed, name, crc = bytes(raw), "", zlib.crc32(raw)
        chunk = Chunk(
            compression=name,
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=crc,
            uncompressed_size=len(raw),
        )
        chunk_offset = self._offset
        chunk_record = _record_bytes(chunk)
        out = [chunk_record]
        index_offsets: dict[int, int] = {}
        at = chunk_offset + len(chunk_record)
        for channel_id, entries in chunk_index.items():
            index_offsets[channel_id] = at
            if _SWAP:
                entries.byteswap()
            body = entries.tobytes()
            n = len(body)
            out += (_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + n, channel_id, n), body)
            at += _INDEX_HEAD.size + n
        indexes_length = at - chunk_offset - len(chunk_record)
        data = b"".join(out)
        self._out.write(data)
        self._offset += len(data)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_offset,
                chunk_length=len(chunk_record),
                message_index_offsets=index_offsets,
                message_index_length=indexes_length,
                compression=name,
                compressed_size=len(compressed),
                uncompressed_size=len(raw),
            )
        )

    def finish(self) -> None:
        """Write the last chunk, the data end, the summary, the footer and the closing magic."""
        self.finish_chunk()
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        self._write(_record_bytes(DataEnd(data_section_crc=0)))
        summary_start = self.offset
        builder = RecordBuilder()
        groups: list[SummaryOffset] = []
        statistics = Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time,
            message_end_time=self._end_time,
            channel_message_counts=dict(self._channel_counts),
        )
        for opcode, records in (
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ):
            if records:
                start = builder.count
                for record in records:
                    record.write(builder)
                groups.append(
                    SummaryOffset(
                        group_opcode=opcode,
                        group_start=summary_start + start,
                        group_length=builder.count - start,
                    )
                )
        summary_offset_start = summary_start + builder.count
        for group in groups:
            group.write(builder)
        summary = builder.end()
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(summary + footer_head + struct.pack("<I", crc) + MAGIC)
