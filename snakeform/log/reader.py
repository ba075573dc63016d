"""Reading snakeform's MCAP files: the record scanner, the streaming reader
:func:`iter_messages`, the file's head :func:`read_summary_info` and the damage warnings.

The scanner reads a file in file order, one record at a time, and works on complete and cut
files alike: it stops at the footer or at the first incomplete record, and skips a corrupt
chunk. Salvage and validation are built on it.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
import zlib
from collections.abc import Callable, Container, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import lz4.frame
import orjson
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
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
from snakeform.log.schemas.catalogue import MESSAGE_ENCODING, PROTOBUF
from snakeform.log.schemas.laser import decode_laser_scan

# The protobuf schemas snakeform decodes, by name: the scans (older logs' scans are JSON).
_PROTOBUF_DECODERS: dict[str, Callable[[bytes, bytes | None], dict[str, Any]]] = {
    "foxglove.LaserScan": decode_laser_scan
}


class DamagedMcapWarning(UserWarning):
    """An MCAP file had records that could not be read (a corrupt chunk, or a cut)."""


class TruncatedMcapWarning(DamagedMcapWarning):
    """An MCAP file ends before its footer: a crash or a kill cut it."""


@dataclass
class ScanStatus:
    complete: bool = False
    stopped_at: int | None = None
    reason: str = ""
    damaged_chunks: list[str] = field(default_factory=list)

    def stop(self, offset: int, reason: str) -> None:
        self.stopped_at = offset
        self.reason = reason


_SKIPPED = {
    Opcode.MESSAGE_INDEX,
    Opcode.CHUNK_INDEX,
    Opcode.ATTACHMENT_INDEX,
    Opcode.METADATA_INDEX,
    Opcode.STATISTICS,
    Opcode.SUMMARY_OFFSET,
}


def open_mcap(path: Path) -> io.BufferedReader:
    """Open an MCAP for reading, past its magic; InputError if it is missing, empty or not MCAP."""
    regular_file(path, "MCAP file", missing="no such file")  # a FIFO would block the open
    try:
        f = open(path, "rb", buffering=1 << 20)
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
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


def scan_records(path: Path, status: ScanStatus, skip: Container[int] = ()) -> Iterator[McapRecord]:
    """Stream the content records of an MCAP in file order, chunks opened, until its footer or
    the first incomplete record. Yields Header, Schema, Channel, Message, Metadata and
    Attachment records; the summary section is skipped. Memory: one record at a time.
    skip: channel ids whose messages inside chunks are left out (the caller may add to it as
    it reads their Channel records: a chunk is parsed when it is reached)."""
    f = open_mcap(path)
    with f:
        size = os.fstat(f.fileno()).st_size
        offset = len(MAGIC)
        in_summary = False
        while True:
            head = f.read(9)
            if len(head) < 9:
                status.stop(offset, "cut inside a record header" if head else "no footer")
                return
            opcode, length = struct.unpack("<BQ", head)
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
            if in_summary or opcode in _SKIPPED or opcode == Opcode.DATA_END:
                f.seek(length, io.SEEK_CUR)
                continue
            if opcode not in (
                Opcode.HEADER,
                Opcode.SCHEMA,
                Opcode.CHANNEL,
                Opcode.MESSAGE,
                Opcode.CHUNK,
                Opcode.METADATA,
                Opcode.ATTACHMENT,
            ):
                f.seek(length, io.SEEK_CUR)  # unknown or private record
                continue
            try:
                record = _read_body(opcode, f.read(length))
            except Exception:  # a complete record that does not parse: stop as at a cut
                status.stop(record_offset, f"unreadable {_opcode_name(opcode)} record")
                return
            if isinstance(record, Chunk):
                try:
                    data = _decompress(record)
                    inner = list(_chunk_records(data, skip))
                except Exception as exc:  # a damaged chunk is skipped; its framing held
                    status.damaged_chunks.append(f"chunk at byte {record_offset}: {exc}")
                    continue
                yield from inner
            else:
                yield record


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


def report_damage(
    path: Path, status: ScanStatus, allow_truncated: bool, messages: int, stacklevel: int = 3
) -> None:
    problems = list(status.damaged_chunks)
    if not status.complete:
        problems.append(f"truncated at byte {status.stopped_at} ({status.reason})")
    if not problems:
        return
    text = f"{path}: " + "; ".join(problems) + f"; {messages} message(s) read"
    if not allow_truncated:
        raise InputError(path, "", "; ".join(problems))
    category = DamagedMcapWarning if status.complete else TruncatedMcapWarning
    warnings.warn(text, category, stacklevel=stacklevel)


def decodable(message_encoding: str, schema_name: str) -> bool:
    """Whether :func:`decode_payload` reads messages of this encoding and schema."""
    return message_encoding == MESSAGE_ENCODING or (
        message_encoding == PROTOBUF and schema_name in _PROTOBUF_DECODERS
    )


def decode_payload(
    message_encoding: str, schema_name: str, schema_data: bytes | None, data: bytes
) -> dict[str, Any]:
    """A message's payload in its JSON form: JSON parsed, or a protobuf scan decoded against the
    schema record's data (``schema_data``). ValueError for a message that does not decode or an
    encoding snakeform does not read. The one place where snakeform decodes messages."""
    if message_encoding == MESSAGE_ENCODING:
        return orjson.loads(data)
    decode = _PROTOBUF_DECODERS.get(schema_name) if message_encoding == PROTOBUF else None
    if decode is None:
        raise ValueError(f"cannot decode {message_encoding!r} messages of schema {schema_name!r}")
    return decode(data, schema_data)


class LoggedMessage(NamedTuple):
    """One decoded message: its topic, schema name, log time (ns) and payload in its JSON form
    (:func:`decode_payload`)."""

    topic: str
    schema_name: str
    log_time_ns: int
    data: dict[str, Any]


def iter_messages(
    path: str | os.PathLike[str],
    topics: Iterable[str] | str | None = None,
    *,
    allow_truncated: bool = True,
) -> Iterator[LoggedMessage]:
    """Stream the messages of an MCAP in file order (log-time order for snakeform's files).

    Works on complete and cut files alike, reading one record at a time. A cut file yields the
    messages of its complete chunks, then warns TruncatedMcapWarning; a corrupt chunk is skipped
    with DamagedMcapWarning. With ``allow_truncated=False`` a file without footer raises
    InputError before anything is yielded (and a corrupt chunk raises when met).
    InputError also for a missing, empty or non-MCAP file.
    """
    p = Path(path)
    wanted = {topics} if isinstance(topics, str) else None if topics is None else set(topics)
    if not allow_truncated:
        require_footer(p, "truncated: no footer (salvage it first)")
    status = ScanStatus()
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, str, str, bytes | None]] = {}
    # The channels of the topics not wanted: their messages are not even copied out of chunks
    # (a log's scans are most of its bytes, and most reads want other topics).
    unwanted: set[int] = set()
    count = 0
    for record in scan_records(p, status, unwanted):
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None or (wanted is not None and channel[0] not in wanted):
                continue
            count += 1
            topic, schema_name, encoding, schema_data = channel
            try:
                payload = decode_payload(encoding, schema_name, schema_data, record.data)
            except ValueError as exc:  # orjson's JSONDecodeError is a ValueError
                what = "JSON" if encoding == MESSAGE_ENCODING else f"a {schema_name} message"
                raise InputError(
                    p, topic, f"message at {record.log_time / 1e9:.3f} s is not {what} ({exc})"
                ) from None
            yield LoggedMessage(topic, schema_name, record.log_time, payload)
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            if wanted is not None and record.topic not in wanted:
                unwanted.add(record.id)
            schema = schemas.get(record.schema_id)
            channels[record.id] = (
                record.topic,
                "" if schema is None else schema.name,
                record.message_encoding,
                None if schema is None else bytes(schema.data),
            )
    report_damage(p, status, allow_truncated, count)


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    """One channel: its topic, schema name, message encoding and number of messages (None when
    not counted: a cut file read by its head only)."""

    topic: str
    schema_name: str
    message_encoding: str
    message_count: int | None


@dataclass(frozen=True, slots=True)
class McapInfo:
    """What an MCAP holds, without its messages. complete: the file has its footer.

    Times are log times in ns (None without messages, or not read). attachments: (name,
    media_type, size in bytes) in file order; attachment_data: name -> bytes. A cut file read
    with ``scan_cut=False`` holds what precedes its first message (the header, schemas, channels,
    metadata and attachments a Recorder writes first) and no counts or times (None).
    """

    path: Path
    complete: bool
    profile: str
    channels: tuple[ChannelInfo, ...]
    message_count: int | None
    start_time_ns: int | None
    end_time_ns: int | None
    metadata: Mapping[str, Mapping[str, str]]
    attachments: tuple[tuple[str, str, int], ...]
    attachment_data: Mapping[str, bytes]

    def json_topics(self) -> dict[str, str]:
        """Topic -> schema name of the channels whose messages are JSON."""
        return {
            c.topic: c.schema_name for c in self.channels if c.message_encoding == MESSAGE_ENCODING
        }

    def decodable_topics(self) -> dict[str, str]:
        """Topic -> schema name of the channels :func:`iter_messages` decodes: the JSON ones and
        the protobuf scans."""
        return {
            c.topic: c.schema_name
            for c in self.channels
            if decodable(c.message_encoding, c.schema_name)
        }


def read_summary_info(path: str | os.PathLike[str], *, scan_cut: bool = True) -> McapInfo:
    """Channels, message counts, time range, metadata and attachments of an MCAP.

    Cheap for a finished file (reads the summary section and seeks to the metadata and the
    attachments). A cut file is scanned from the start instead (decompressing every chunk),
    with a warning; with ``scan_cut=False`` only its head is read, without counts, times or
    warning (see :class:`McapInfo`). InputError for a missing, empty or non-MCAP file.
    """
    p = Path(path)
    open_mcap(p).close()
    if has_footer(p):
        info = _summary_info(p)
        if info is not None:
            return info
    return _scan_info(p, scan_cut)


def _summary_info(p: Path) -> McapInfo | None:
    with open(p, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return None
        stats = summary.statistics
        channels = tuple(
            ChannelInfo(
                c.topic,
                summary.schemas[c.schema_id].name if c.schema_id else "",
                c.message_encoding,
                stats.channel_message_counts.get(c.id, 0),
            )
            for c in summary.channels.values()
        )
        try:
            data = {a.name: bytes(a.data) for a in reader.iter_attachments()}
        except Exception as exc:
            raise InputError(p, "", f"unreadable MCAP attachments: {exc}") from None
        return McapInfo(
            path=p,
            complete=True,
            profile=reader.get_header().profile,
            channels=channels,
            message_count=stats.message_count,
            start_time_ns=stats.message_start_time if stats.message_count else None,
            end_time_ns=stats.message_end_time if stats.message_count else None,
            metadata={m.name: dict(m.metadata) for m in reader.iter_metadata()},
            attachments=tuple(
                (a.name, a.media_type, a.data_size) for a in summary.attachment_indexes
            ),
            attachment_data=data,
        )


def _scan_info(p: Path, whole: bool) -> McapInfo:
    """The info of a file without a usable summary, from its records in file order: all of them
    (``whole``, warning of the damage) or those before its first message."""
    status = ScanStatus()
    profile = ""
    schema_names: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: list[tuple[str, str, int]] = []
    data: dict[str, bytes] = {}
    start = end = None
    for record in scan_records(p, status):
        if isinstance(record, Message):
            if not whole:
                break
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            start = record.log_time if start is None else min(start, record.log_time)
            end = record.log_time if end is None else max(end, record.log_time)
        elif isinstance(record, Header):
            profile = record.profile
        elif isinstance(record, Schema):
            schema_names[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            attachments.append((record.name, record.media_type, len(record.data)))
            data[record.name] = bytes(record.data)
    if whole:
        report_damage(p, status, True, sum(counts.values()))
    infos = tuple(
        ChannelInfo(
            c.topic,
            schema_names.get(c.schema_id, ""),
            c.message_encoding,
            counts.get(c.id, 0) if whole else None,
        )
        for c in channels.values()
    )
    n, attached = (sum(counts.values()) if whole else None), tuple(attachments)
    return McapInfo(p, status.complete, profile, infos, n, start, end, metadata, attached, data)
