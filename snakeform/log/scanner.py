"""The record scanner of snakeform's MCAP files, under the reader, salvage and validation.

:func:`scan_records` reads a file in file order and works on complete and cut files alike: it
stops at the footer or at the first incomplete record, and skips a corrupt chunk.
"""

from __future__ import annotations

import heapq
import io
import itertools
import operator
import os
import struct
import zlib
from collections.abc import Callable, Container, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
)

from snakeform.errors import InputError
from snakeform.inputs import regular_file
from snakeform.log.format import FOOTER_RECORD_SIZE, MAGIC


@dataclass(frozen=True, slots=True)
class LostChunk:
    """A damaged chunk's span of log times (ns) and the input channel ids its message indexes
    name (empty: not known, the indexes were lost too)."""

    start_ns: int
    end_ns: int
    channels: frozenset[int]


@dataclass
class ScanStatus:
    """How a scan went: whether it met the footer, where and why it stopped before, and what it
    skipped (damaged_chunks: a line each; lost: the damaged chunks' spans and channels)."""

    complete: bool = False
    stopped_at: int | None = None
    reason: str = ""
    damaged_chunks: list[str] = field(default_factory=list)
    lost: list[LostChunk] = field(default_factory=list)

    def stop(self, offset: int, reason: str) -> None:
        self.stopped_at = offset
        self.reason = reason


_CONTENT = frozenset(
    (
        Opcode.HEADER,
        Opcode.SCHEMA,
        Opcode.CHANNEL,
        Opcode.MESSAGE,
        Opcode.CHUNK,
        Opcode.METADATA,
        Opcode.ATTACHMENT,
    )
)


_KNOWN = frozenset(int(o) for o in Opcode)
PRIVATE_OPCODES = 0x80  # MCAP leaves 0x80-0xff to private records, which a reader skips
MAX_UNKNOWN = 8  # unknown records in the data section past which the rest is taken as damage


def open_mcap(path: Path) -> io.BufferedReader:
    """Open an MCAP for reading, past its magic; InputError if it is missing, empty or not MCAP."""
    # a FIFO would block the open
    regular_file(path, "MCAP file", missing="file not found", article="an")
    try:
        f = open(path, "rb", buffering=1 << 20)
    except FileNotFoundError:
        raise InputError(path, "", "file not found") from None
    except IsADirectoryError:
        raise InputError(path, "", "is a directory, not an MCAP file") from None
    except OSError as exc:
        raise InputError(path, "", f"cannot read: {exc.strerror or exc}") from None
    magic = f.read(len(MAGIC))
    if magic != MAGIC:
        f.close()
        reason = "empty file, not an MCAP file" if not magic else "not an MCAP file (bad magic)"
        raise InputError(path, "", reason)
    return f


def _read_body(opcode: int, body: bytes) -> McapRecord:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    readers: dict[int, Callable[[ReadDataStream], McapRecord]] = {
        Opcode.SCHEMA: Schema.read,
        Opcode.CHANNEL: Channel.read,
        Opcode.HEADER: Header.read,
        Opcode.METADATA: Metadata.read,
        Opcode.ATTACHMENT: Attachment.read,
        Opcode.CHUNK: Chunk.read,
        Opcode.FOOTER: Footer.read,
    }
    return readers[opcode](stream)


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size
        )
    elif chunk.compression == "lz4":
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError("uncompressed size mismatch")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("CRC mismatch")
    return data


def _chunk_records(data: bytes, skip: Container[int] = ()) -> Iterator[McapRecord]:
    """The records inside a decompressed chunk, messages parsed in place for speed; the
    messages of the channel ids in skip are left out, their bytes never copied."""
    view = memoryview(data)
    offset, end = 0, len(data)
    while offset < end:
        if offset + 9 > end:
            raise ValueError("chunk ends inside a record header")
        opcode, length = struct.unpack_from("<BQ", data, offset)
        offset += 9
        if offset + length > end:
            raise ValueError("chunk ends inside a record")
        if opcode == Opcode.MESSAGE:
            channel_id, sequence, log_time, publish_time = struct.unpack_from("<HIQQ", data, offset)
            if channel_id in skip:
                offset += length
                continue
            yield Message(
                channel_id,
                log_time,
                bytes(view[offset + 22 : offset + length]),
                publish_time,
                sequence,
            )
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            yield _read_body(opcode, bytes(view[offset : offset + length]))
        offset += length


def _top_records(
    f: io.BufferedReader, status: ScanStatus
) -> Iterator[tuple[int, McapRecord | int]]:
    """(byte offset, record) of the content records of the data section in file order, chunks
    still compressed, until the footer or the first incomplete record (noted in status). A
    message index of the data section comes as the channel id it indexes (an int)."""
    size = os.fstat(f.fileno()).st_size
    offset = len(MAGIC)
    in_summary = False
    unknown = 0
    while True:
        head = f.read(9)
        if len(head) < 9:
            status.stop(offset, "cut inside a record header" if head else "no footer")
            return
        opcode, length = struct.unpack("<BQ", head)
        if opcode == 0 and not in_summary:  # no record has opcode 0: a zero-filled tail
            status.stop(offset, "zero bytes where a record should start")
            return
        if length > size - offset - 9:
            status.stop(offset, f"cut inside a {_opcode_name(opcode)} record")
            return
        record_offset, offset = offset, offset + 9 + length
        if opcode == Opcode.FOOTER:
            f.read(length)
            if f.read(len(MAGIC)) == MAGIC:
                status.complete = True
            else:
                status.stop(offset, "cut inside the closing magic")
            return
        if opcode == Opcode.DATA_END:
            in_summary = True
        if opcode == Opcode.MESSAGE_INDEX and not in_summary and length >= 2:
            (channel_id,) = struct.unpack("<H", f.read(2))
            f.seek(length - 2, io.SEEK_CUR)
            yield record_offset, channel_id
            continue
        if in_summary or opcode not in _CONTENT:
            f.seek(length, io.SEEK_CUR)  # the summary, an unknown or private record
            if not in_summary and opcode < PRIVATE_OPCODES and opcode not in _KNOWN:
                # no MCAP writer makes one: a damaged opcode, whose record (a chunk, often)
                # is lost; reported, where it was skipped silently
                unknown += 1
                if unknown > MAX_UNKNOWN:
                    status.stop(record_offset, f"more than {MAX_UNKNOWN} unknown records")
                    return
                status.damaged_chunks.append(
                    f"record at byte {record_offset}: unknown opcode {opcode:#x}, skipped"
                )
            continue
        try:
            record = _read_body(opcode, f.read(length))
        except Exception:  # a complete record that does not parse: stop as at a cut
            status.stop(record_offset, f"unreadable {_opcode_name(opcode)} record")
            return
        yield record_offset, record


# The most chunks merged in one run: a file whose every chunk overlaps the one before reads a
# run at a time, in bounded memory, each run merged.
_MAX_RUN = 16


@dataclass
class _Pending:
    """A chunk read but not yet opened: its offset, its record, and the channels its message
    indexes name (empty: not known); then its decompression, unless every channel is skipped."""

    offset: int
    chunk: Chunk
    channels: set[int] = field(default_factory=set)
    data: Future | None = None
    span: tuple[int, int] = field(init=False)  # its log times (ns), kept once chunk is dropped

    def __post_init__(self) -> None:
        self.span = (self.chunk.message_start_time, self.chunk.message_end_time)


def _opened(pending: _Pending, skip: Container[int], status: ScanStatus) -> list[McapRecord]:
    """The records of a chunk whose decompression was started; none for a damaged chunk
    (noted in status: its framing held, so the scan goes on)."""
    if pending.data is None:
        return []
    try:
        return list(_chunk_records(pending.data.result(), skip))
    except Exception as exc:
        start, end = pending.span
        status.damaged_chunks.append(
            f"chunk at byte {pending.offset} ({start / 1e9:.3f}-{end / 1e9:.3f} s): {exc}"
        )
        status.lost.append(LostChunk(start, end, frozenset(pending.channels)))
        return []


def _run_records(run: list[_Pending], skip: Container[int], status: ScanStatus):
    """The records of a run of chunks that overlap in time: first every Schema and Channel in
    file order, then the messages merged by log time (a chunk's own order kept, and at equal
    times the earlier chunk's first). Merged with the messages, a later chunk's Channel could
    come before an earlier chunk's Schema it names (mcap's own writer puts them mid-chunk)."""
    parts = [records for records in (_opened(p, skip, status) for p in run) if records]
    if len(parts) <= 1:
        return parts[0] if parts else []
    defs = [r for part in parts for r in part if not isinstance(r, Message)]
    messages = [[r for r in part if isinstance(r, Message)] for part in parts]
    return itertools.chain(defs, heapq.merge(*messages, key=_log_time))


_log_time = operator.attrgetter("log_time")


def scan_records(path: Path, status: ScanStatus, skip: Container[int] = ()) -> Iterator[McapRecord]:
    """Stream the content records of an MCAP in file order, chunks opened, until its footer or
    the first incomplete record. Yields Header, Schema, Channel, Message, Metadata and
    Attachment records; the summary section is skipped. skip: channel ids whose messages inside
    chunks are left out (the caller may add to it as it reads their Channel records: a chunk is
    parsed when it is reached). A chunk whose message indexes name only channels in skip is
    not even decompressed.

    Chunks that follow one another and overlap in time (the lanes of
    :class:`~snakeform.log.mcap_writer.McapWriter`: the scans' chunk beside the others' of the
    same span) are opened together, up to 16, and their messages merged by log time, so that a
    file whose messages were written in log-time order reads in that order.

    The chunks are decompressed on a worker thread while the caller takes the records before
    them (zstandard, lz4 and zlib release the GIL): a read takes the longer of the two, not
    their sum. Memory: two runs of chunks, the one read and the next.
    """
    f = open_mcap(path)
    pool = ThreadPoolExecutor(1, thread_name_prefix="mcap-read")

    def start(run: list[_Pending], last_indexed: bool) -> list[_Pending]:
        for k, pending in enumerate(run):
            known = pending.channels and (last_indexed or k < len(run) - 1)
            if not (known and all(c in skip for c in pending.channels)):
                pending.data = pool.submit(_decompress, pending.chunk)
            pending.chunk = None  # type: ignore[assignment]  # its bytes are in the future
        return run

    try:
        with f:
            run: list[_Pending] = []  # the chunks read, their message indexes still coming
            run_end = 0
            ahead: list[_Pending] | None = None  # the run being decompressed
            held: list[McapRecord] = []  # the records after it, in file order
            for offset, record in _top_records(f, status):
                if isinstance(record, int):
                    if run:
                        run[-1].channels.add(record)
                    continue
                if (
                    isinstance(record, Chunk)
                    and 0 < len(run) < _MAX_RUN
                    and record.message_start_time <= run_end
                ):
                    run.append(_Pending(offset, record))
                    run_end = max(run_end, record.message_end_time)
                    continue
                if run:  # the run is complete, with the message indexes of its last chunk
                    previous, ahead = ahead, start(run, True)
                    run = []
                    if previous is not None:
                        yield from _run_records(previous, skip, status)
                        yield from held
                        held = []
                if isinstance(record, Chunk):
                    run, run_end = [_Pending(offset, record)], record.message_end_time
                elif ahead is None:
                    yield record
                else:
                    held.append(record)
            if run:  # a cut may have left the last chunk's message indexes incomplete
                previous, ahead = ahead, start(run, status.complete)
                if previous is not None:
                    yield from _run_records(previous, skip, status)
                    yield from held
                    held = []
            if ahead is not None:
                yield from _run_records(ahead, skip, status)
                yield from held
    finally:
        pool.shutdown(cancel_futures=True)


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode {opcode:#x}"


def has_footer(path: Path) -> bool:
    """Cheap check that a file ends with a footer record and the closing magic."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * len(MAGIC) + FOOTER_RECORD_SIZE:
            return False
        f.seek(size - len(MAGIC) - FOOTER_RECORD_SIZE)
        tail = f.read()
    opcode, length = struct.unpack_from("<BQ", tail)
    return opcode == Opcode.FOOTER and length == 20 and tail.endswith(MAGIC)


def require_footer(path: Path, reason: str) -> None:
    """InputError(reason) unless ``path`` is an MCAP file with its footer (InputError too for a
    missing, empty or non-MCAP file)."""
    open_mcap(path).close()
    if not has_footer(path):
        raise InputError(path, "", reason)
