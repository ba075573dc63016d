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
    ChunkIndex,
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
    """How a scan went: whether it met the footer, where and why it stopped before (``damage``:
    at a record whose bytes are wrong, not where the file was cut), and what it skipped
    (damaged_chunks: a line each; lost: the damaged chunks' spans and channels; trailing: the
    bytes after the closing magic, which no MCAP holds)."""

    complete: bool = False
    trailing: int = 0
    stopped_at: int | None = None
    reason: str = ""
    damage: bool = False
    damaged_chunks: list[str] = field(default_factory=list)
    lost: list[LostChunk] = field(default_factory=list)

    def stop(self, offset: int, reason: str, damage: bool = False) -> None:
        self.stopped_at = offset
        self.reason = reason
        self.damage = damage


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
MAX_UNKNOWN = 8  # unknown records in the data section past which the rest is taken as damage


def open_mcap(path: Path, buffering: int = 1 << 20) -> io.BufferedReader:
    """Open an MCAP for reading, past its magic; InputError if it is missing, empty or not MCAP.
    buffering (bytes): the reads' buffer (a read after a seek fills it)."""
    # a FIFO would block the open
    regular_file(path, "MCAP file", missing="file not found", article="an")
    try:
        f = open(path, "rb", buffering=buffering)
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


def attachment_intact(body: bytes) -> bool:
    """Whether an Attachment record's body (after its opcode and length) matches its CRC, the
    CRC-32 of all that precedes it (0: none was written)."""
    (crc,) = struct.unpack_from("<I", body, len(body) - 4)
    return crc == 0 or zlib.crc32(memoryview(body)[:-4]) == crc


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


# The largest chunk a reader opens (bytes, uncompressed): snakeform writes chunks of 16 MB at
# most (a tick past the limit), and a damaged size field must not make a read allocate 2^60.
MAX_CHUNK_BYTES = 256 << 20


def _decompress(chunk: Chunk) -> bytes:
    """A chunk's records, uncompressed; ValueError for a damaged one. Memory is bounded by the
    chunk's own uncompressed size, whatever its compressed frame claims (a frame declaring
    2 GiB inside a chunk of 100 bytes was decompressed whole first)."""
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise ValueError(f"uncompressed size {size} past the reader's {MAX_CHUNK_BYTES} bytes")
    if chunk.compression == "zstd":
        if zstandard.frame_content_size(chunk.data) not in (size, -1):  # -1: not declared
            raise ValueError("uncompressed size mismatch")
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
    elif chunk.compression == "lz4":
        lz4_frame = lz4.frame.LZ4FrameDecompressor()
        data = lz4_frame.decompress(chunk.data, max_length=size)
        if not lz4_frame.eof:
            raise ValueError("uncompressed size mismatch")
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


class _Summary:
    """What a scan learns of the summary section: its chunk indexes, and whether its CRC (the
    footer's) holds, so that they can be trusted."""

    def __init__(self) -> None:
        self.crc = 0
        self.chunks: list[ChunkIndex] = []
        self.readable = True

    def add(self, opcode: int, head: bytes, body: bytes) -> None:
        self.crc = zlib.crc32(body, zlib.crc32(head, self.crc))
        if opcode == Opcode.CHUNK_INDEX and self.readable:
            try:
                self.chunks.append(ChunkIndex.read(ReadDataStream(io.BytesIO(body))))
            except Exception:
                self.readable = False

    def verified(self, footer_head: bytes, footer: bytes) -> bool:
        """Whether the footer's summary CRC is given and matches the summary read."""
        start, _, crc = struct.unpack("<QQI", footer)
        computed = zlib.crc32(footer[:16], zlib.crc32(footer_head, self.crc))
        return self.readable and start > 0 and crc != 0 and computed == crc


def _unread_chunks(
    summary: _Summary, read: set[int], unreadable: dict[int, str], status: ScanStatus
) -> None:
    """Note in status every chunk the verified summary indexes that the scan did not read: its
    record's opcode or framing damaged, so that it was skipped as an unknown record, taken for
    another, or did not parse. Nothing else says it is gone."""
    for index in summary.chunks:
        at = index.chunk_start_offset
        if at in read:
            continue
        start, end = index.message_start_time, index.message_end_time
        why = unreadable.pop(at, "not found where the summary indexes it")
        status.damaged_chunks.append(
            f"chunk at byte {at} ({start / 1e9:.3f}-{end / 1e9:.3f} s): {why}"
        )
        status.lost.append(LostChunk(start, end, frozenset(index.message_index_offsets)))


def _top_records(
    f: io.BufferedReader, status: ScanStatus, chunks: bool = True
) -> Iterator[tuple[int, McapRecord | int]]:
    """(byte offset, record) of the content records of the data section in file order, chunks
    still compressed (``chunks=False``: passed over unread), until the footer or the first
    incomplete record (noted in status). A message index of the data section comes as the
    channel id it indexes (an int).

    A whole record that cannot be read (an opcode no MCAP writer makes, private ones too, since
    snakeform writes none; or a chunk that does not parse) is noted as damage and skipped: its
    length holds, so the records after it are read. Any other record that does not parse stops
    the scan there, as a cut does: what it held (the scenario, a channel) is not to be guessed.
    When the footer's summary CRC holds, every chunk its index lists that the scan did not read
    is noted too, with its span of log times (a chunk whose opcode became another record's)."""
    size = os.fstat(f.fileno()).st_size
    offset = len(MAGIC)
    in_summary = False
    summary = _Summary()
    read: set[int] = set()
    unreadable: dict[int, str] = {}  # byte offset -> why, of the records skipped

    def skipped(at: int, why: str) -> bool:
        """Note a skipped record; False when there have been too many to go on."""
        unreadable[at] = why
        if len(unreadable) > MAX_UNKNOWN:
            status.stop(at, f"more than {MAX_UNKNOWN} unreadable records", damage=True)
            return False
        return True

    try:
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
                status.stop(offset, f"cut inside {_opcode_name(opcode, article=True)} record")
                return
            record_offset, offset = offset, offset + 9 + length
            if opcode == Opcode.FOOTER:
                footer = f.read(length)
                if f.read(len(MAGIC)) != MAGIC:
                    status.stop(offset, "cut inside the closing magic")
                    return
                status.complete = True
                status.trailing = size - offset - len(MAGIC)
                if chunks and length == 20 and summary.verified(head, footer):
                    _unread_chunks(summary, read, unreadable, status)
                return
            if in_summary:
                summary.add(opcode, head, f.read(length))
                continue
            if opcode == Opcode.DATA_END:
                in_summary = True
            if opcode == Opcode.MESSAGE_INDEX and length >= 2:
                (channel_id,) = struct.unpack("<H", f.read(2))
                f.seek(length - 2, io.SEEK_CUR)
                yield record_offset, channel_id
                continue
            if opcode not in _CONTENT:
                f.seek(length, io.SEEK_CUR)
                if opcode not in _KNOWN:  # a damaged opcode, whose record (a chunk, often) is lost
                    if not skipped(record_offset, f"unknown opcode {opcode:#x}, skipped"):
                        return
                continue
            if opcode == Opcode.CHUNK and not chunks:
                f.seek(length, io.SEEK_CUR)
                continue
            body = f.read(length)
            if opcode == Opcode.ATTACHMENT and length >= 4 and not attachment_intact(body):
                status.stop(
                    record_offset, "an ATTACHMENT record whose CRC does not match", damage=True
                )
                return
            try:
                record = _read_body(opcode, body)
            except Exception:  # a chunk is skipped; the rest holds what every reader needs
                if opcode != Opcode.CHUNK:
                    status.stop(
                        record_offset, f"unreadable {_opcode_name(opcode)} record", damage=True
                    )
                    return
                if not skipped(record_offset, "unreadable CHUNK record, skipped"):
                    return
                continue
            if isinstance(record, Chunk):
                read.add(record_offset)
            yield record_offset, record
    finally:
        status.damaged_chunks.extend(
            f"record at byte {at}: {why}" for at, why in sorted(unreadable.items())
        )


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


def outer_records(path: Path, status: ScanStatus) -> Iterator[McapRecord]:
    """The records of an MCAP outside its chunks in file order, each chunk passed over unread,
    until its footer or the first incomplete record (noted in status): a seek per chunk."""
    with open_mcap(path, buffering=4096) as f:
        for _, record in _top_records(f, status, chunks=False):
            if not isinstance(record, int):
                yield record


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


def _opcode_name(opcode: int, article: bool = False) -> str:
    """The record's name (``CHUNK``), with its article when asked (``a CHUNK``, ``an opcode
    0x22``)."""
    try:
        name = Opcode(opcode).name
    except ValueError:
        name = f"opcode {opcode:#x}"
    if not article:
        return name
    return ("an " if name[0] in "AEIOU" or name.startswith("opcode") else "a ") + name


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
