"""Reading snakeform's MCAP files: the streaming reader :func:`iter_messages`, the file's head
:func:`read_summary_info`, the one decoder of payloads and the damage warnings.

Both read through the record scanner of :mod:`snakeform.log.scanner`, which works on complete
and cut files alike.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import orjson
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, AttachmentIndex, Channel, Header, Message, Metadata, Schema

from snakeform.errors import InputError
from snakeform.log.salvage import LostSpan, spans_of
from snakeform.log.scanner import (
    ScanStatus,
    attachment_intact,
    has_footer,
    open_mcap,
    outer_records,
    require_footer,
    scan_records,
)
from snakeform.log.schemas.catalogue import MESSAGE_ENCODING, PROTOBUF
from snakeform.log.schemas.laser import decode_laser_scan
from snakeform.log.shapes import Checker, shape_checker

# The protobuf schemas snakeform decodes, by name: the scans (older logs' scans are JSON).
_PROTOBUF_DECODERS: dict[str, Callable[[bytes, bytes | None], dict[str, Any]]] = {
    "foxglove.LaserScan": decode_laser_scan
}


class DamagedMcapWarning(UserWarning):
    """An MCAP file had records that could not be read (a corrupt chunk, or a cut). damage:
    the file and what is wrong with it, which every pass over it finds alike (the text adds
    how many messages that pass read), so that a command reading it twice says it once."""

    def __init__(self, text: str, damage: str | None = None):
        super().__init__(text)
        self.damage = text if damage is None else damage


class TruncatedMcapWarning(DamagedMcapWarning):
    """An MCAP file ends before its footer: a crash or a kill cut it."""


def report_damage(
    path: Path, status: ScanStatus, allow_truncated: bool, messages: int, stacklevel: int = 3
) -> None:
    problems = list(status.damaged_chunks)
    if status.trailing:
        problems.append(f"{status.trailing} byte(s) after its closing magic, not read")
    if not status.complete:
        problems.append(f"truncated at byte {status.stopped_at} ({status.reason})")
    if not problems:
        return
    damage = f"{path}: " + "; ".join(problems)
    if not allow_truncated:
        raise InputError(path, "", "; ".join(problems))
    category = DamagedMcapWarning if status.complete else TruncatedMcapWarning
    warning = category(f"{damage}; {messages} message(s) read", damage)
    warnings.warn(warning, stacklevel=stacklevel)


def damaged_chunks(path: str | os.PathLike[str], skip_topic: Callable[[str], bool]) -> list[str]:
    """The damaged chunks of an MCAP (one line each, as :class:`ScanStatus` gives them) among
    those holding a topic that ``skip_topic`` does not skip (a chunk of only skipped topics is
    not even decompressed): one pass over the file."""
    status, skip = ScanStatus(), set()
    for record in scan_records(Path(path), status, skip):
        if isinstance(record, Channel) and skip_topic(record.topic):
            skip.add(record.id)
    return list(status.damaged_chunks)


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
    lost: list[LostSpan] | None = None,
) -> Iterator[LoggedMessage]:
    """Stream the messages of an MCAP in file order (log-time order for snakeform's files).

    Works on complete and cut files alike, reading a chunk or two at a time. A cut file yields the
    messages of its complete chunks, then warns TruncatedMcapWarning; a corrupt chunk is skipped
    with DamagedMcapWarning. With ``allow_truncated=False`` a file without footer raises
    InputError before anything is yielded (and a corrupt chunk raises when met).
    InputError also for a missing, empty or non-MCAP file, and for a message of snakeform's
    schemas that is not of its schema's shape (:mod:`snakeform.log.shapes`): its payload is
    handed on checked, nulls dropped in an older log's. ``lost``: a list the spans of the
    damaged chunks the pass skipped are added to, once it has read the whole file.
    """
    p = Path(path)
    wanted = {topics} if isinstance(topics, str) else None if topics is None else set(topics)
    if not allow_truncated:
        require_footer(p, "truncated: no footer (salvage it first)")
    status = ScanStatus()
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, str, str, bytes | None, Checker | None]] = {}
    # The channels of the topics not wanted: their messages are not even copied out of chunks
    # (a log's scans are most of its bytes, and most reads want other topics).
    unwanted: set[int] = set()
    latest: dict[int, int] = {}  # channel id -> its last message's log time (ns)
    count = 0
    for record in scan_records(p, status, unwanted):
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None or (wanted is not None and channel[0] not in wanted):
                continue
            count += 1
            topic, schema_name, encoding, schema_data, check = channel
            if record.log_time > MAX_LOG_TIME_NS:  # MCAP allows uint64; numpy and we do not
                raise InputError(
                    p, topic, f"a message's log time {record.log_time} ns is past 2^63 - 1"
                )
            # a run writes each topic in time order, and the readers' tables and replay's
            # ticks take it so (a reversed log read as complete up to its first tick)
            before = latest.get(record.channel_id, 0)
            if record.log_time < before:
                raise InputError(
                    p,
                    topic,
                    f"its message at {record.log_time / 1e9:.3f} s comes after one at "
                    f"{before / 1e9:.3f} s: its messages are out of time order",
                )
            latest[record.channel_id] = record.log_time
            try:
                payload = decode_payload(encoding, schema_name, schema_data, record.data)
            except ValueError as exc:  # orjson's JSONDecodeError is a ValueError
                what = "JSON" if encoding == MESSAGE_ENCODING else f"a {schema_name} message"
                raise InputError(
                    p, topic, f"message at {record.log_time / 1e9:.3f} s is not {what} ({exc})"
                ) from None
            if check is not None:
                payload = check(payload, record.log_time)
            yield LoggedMessage(topic, schema_name, record.log_time, payload)
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            known = channels.get(record.id)
            if known is not None and known[0] != record.topic:  # its messages: whose?
                raise InputError(
                    p, record.topic, f"its channel id {record.id} is {known[0]}'s too: damaged"
                )
            if wanted is not None and record.topic not in wanted:
                unwanted.add(record.id)
            schema = schemas.get(record.schema_id)
            name = "" if schema is None else schema.name
            data = None if schema is None else bytes(schema.data)
            check = shape_checker(p, record.topic, name, data)
            channels[record.id] = (record.topic, name, record.message_encoding, data, check)
    if lost is not None:
        lost += spans_of(status.lost, {cid: channel[0] for cid, channel in channels.items()})
    report_damage(p, status, allow_truncated, count)


MAX_LOG_TIME_NS = 2**63 - 1  # int64: a run's log times are ns from its start, far below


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
    warning (see :class:`McapInfo`). A summary that does not parse (a damaged byte) is
    scanned past too. InputError for a missing, empty or non-MCAP file, and for a damaged one
    whose records stop before any channel.
    """
    p = Path(path)
    open_mcap(p).close()
    damaged = False
    if has_footer(p):
        try:
            info = _summary_info(p)
        except (
            UnicodeDecodeError,
            KeyError,
            ValueError,
            struct.error,
            EOFError,
            McapError,
            OSError,
        ):
            # its summary, or a record it points to, does not parse (a damaged byte; a
            # summary offset past the end, or into a chunk): the file is scanned instead
            info, damaged = None, True
        if info is not None:
            return info
    # a damaged summary in a file with its footer: the whole file is read, or its end (the
    # result record, whether it is complete) would be unknown, and the log taken for a cut one
    return _scan_info(p, scan_cut or damaged, damaged)


class _Outer:
    """A file's metadata (name -> record), attachments ((name, media type, size) in file order)
    and attachment data (name -> bytes), from its records in file order."""

    def __init__(self) -> None:
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: list[tuple[str, str, int]] = []
        self.data: dict[str, bytes] = {}

    def take(self, record) -> None:
        """Keep the record if it is a Metadata or an Attachment one."""
        if isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            self.attachments.append((record.name, record.media_type, len(record.data)))
            self.data[record.name] = bytes(record.data)


def _outer_records(p: Path) -> tuple[ScanStatus, _Outer]:
    """Where a file without a summary ends, and what its records outside chunks hold, from a
    walk that passes over the chunks (a file whose bytes go on past its closing magic is whole,
    and its result record follows its messages)."""
    status, outer = ScanStatus(), _Outer()
    for record in outer_records(p, status):
        outer.take(record)
    return status, outer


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
        data = _attachments(p, f, summary.attachment_indexes)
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


def _attachments(p: Path, f: BinaryIO, indexes: Sequence[AttachmentIndex]) -> dict[str, bytes]:
    """name -> data of the attachments the summary indexes, each checked against its CRC;
    InputError naming the attachment for one whose bytes do not match it (a damaged byte: the
    world a report draws came from it unchecked). ValueError where the index points at no
    attachment (a damaged summary: the caller scans the file instead)."""
    data = {}
    for index in indexes:
        f.seek(index.offset)
        raw = f.read(index.length)
        if raw[:1] != bytes((Opcode.ATTACHMENT,)) or len(raw) != index.length or len(raw) < 13:
            raise ValueError("no ATTACHMENT record where the summary indexes it")
        if not attachment_intact(raw[9:]):
            reason = "its bytes do not match its CRC: the file is damaged"
            raise InputError(p, f"attachment {index.name}", reason)
        record = Attachment.read(ReadDataStream(io.BytesIO(raw[9:])))
        data[record.name] = bytes(record.data)
    return data


_SUMMARIES_WARNED: set[tuple[Path, int, int]] = set()  # (file, size, mtime) told of


def _warn_summary_once(p: Path) -> None:
    """Warn that the summary of a file with its footer does not parse, once a process for each
    state of the file (a command reads its head more than once)."""
    st = p.stat()
    key = (p.resolve(), st.st_size, st.st_mtime_ns)
    if key not in _SUMMARIES_WARNED:
        _SUMMARIES_WARNED.add(key)
        text = f"{p}: its summary section does not parse: read from its records instead"
        warnings.warn(DamagedMcapWarning(text), stacklevel=4)


def _scan_info(p: Path, whole: bool, damaged: bool = False) -> McapInfo:
    """The info of a file without a usable summary, from its records in file order: all of them
    (``whole``, warning of the damage) or those before its first message. ``damaged``: its
    summary did not parse; InputError when the scan then stops before any channel."""
    status = ScanStatus()
    profile = ""
    schema_names: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    outer = _Outer()
    start = end = None
    for record in scan_records(p, status):
        if isinstance(record, Message):
            if not whole:
                status, outer = _outer_records(p)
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
        else:
            outer.take(record)
    if damaged and not channels and not status.complete:
        raise InputError(
            p,
            "",
            f"damaged: its summary does not parse, and its records stop at byte "
            f"{status.stopped_at} ({status.reason})",
        )
    if damaged and status.complete:
        _warn_summary_once(p)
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
    n, attached = (sum(counts.values()) if whole else None), tuple(outer.attachments)
    return McapInfo(
        p, status.complete, profile, infos, n, start, end, outer.metadata, attached, outer.data
    )
