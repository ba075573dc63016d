"""MCAP recording: the writer, crash safety, salvage of cut files and a streaming reader.

Messages are JSON (message encoding ``json``) against the JSON schemas of
:mod:`snakeform.schemas` (schema encoding ``jsonschema``), named as Foxglove names its own
(``foxglove.LaserScan``, ...) or ``snakeform.*``. Log time, publish time and the message's
``timestamp`` are all simulated time in integer nanoseconds.

**Order.** A :class:`Recorder` writes messages in log-time order and refuses (ValueError) a log
time earlier than the last one written; equal times are fine. The loop logs a tick after
computing it, so this costs nothing and keeps chunks, indexes and readers simple.

**Crash safety.** Chunks are compressed in memory and reach the file only when finished. The
recorder finishes the open chunk and flushes the file to the OS at least once per
``flush_period_s`` of simulated time (1 s by default), so after ``kill -9`` at most the last
period is lost, and :func:`salvage` turns the cut file into a valid indexed one. Call
:meth:`Recorder.maybe_flush` at the end of each tick; ``write`` also flushes by itself when a
message's log time is a period past the last flush. ``fsync=True`` also survives power loss.

**Strict JSON.** orjson never writes NaN or Infinity: it writes ``null`` instead, which is
right only where the schema allows null. Encode "absent" as None yourself (no obstacle: rho_o
None; see :func:`snakeform.schemas.finite_or_none`); ``Recorder(validate=True)``,
:func:`validate_payload` and :func:`validate_log` catch a non-finite number in a numeric field.

**Signals.** The recorder installs no signal handler. The loop uses :func:`graceful_signals`::

    try:
        with graceful_signals() as stop, Recorder(path, metadata=...) as rec:
            rec.register("/robot_1/truth", "snakeform.RobotTruth")
            for tick in range(n_ticks):
                stop.check()            # raises Interrupted(signum) here, at a safe point
                ...                     # step, sense, decide
                rec.write("/robot_1/truth", t_ns, payload)
                rec.maybe_flush(t_ns)
    except Interrupted as exc:          # the file is already finished: the with-block closed it
        return exc.exit_code            # 130 for SIGINT, 143 for SIGTERM

A second signal before the loop reaches ``stop.check()`` raises at once (the way out of a loop
that hangs); the file may then be cut, and :func:`salvage` recovers it.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import signal
import struct
import warnings
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Literal, NamedTuple

import lz4.frame
import numpy as np
import orjson
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from snakeform import __version__
from snakeform.errors import InputError
from snakeform.schemas import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    SCHEMA_NAMES,
    has_top_level_timestamp,
    schema_bytes,
    stamp,
)

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = f"snakeform/{__version__}"
Compression = Literal["zstd", "lz4", "none"]
_COMPRESSIONS = ("zstd", "lz4", "none")
# zstd level 9 compresses the JSON scans ~15 % better than the usual 3, at ~40 MB/s.
_DEFAULT_LEVEL = {"zstd": 9, "lz4": 0, "none": 0}
_ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY
_FOOTER_RECORD_SIZE = 1 + 8 + 20


def encode_payload(payload: Mapping[str, Any]) -> bytes:
    """The JSON bytes of a payload as the recorder writes them (numpy arrays allowed)."""
    return orjson.dumps(payload, option=_ORJSON_OPTIONS)


# --- low-level MCAP writer --------------------------------------------------------------------


def _record_bytes(record: McapRecord) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, 2 times


class _McapWriter:
    """A chunked, indexed MCAP writer whose open chunk can be finished at any time.

    mcap's own Writer (before 1.6) cannot finish a chunk on demand nor set the zstd level, and
    both matter here: the first bounds what a crash loses, the second the size of the scans.
    Records are serialised by mcap's record classes. Schema and Channel records go to the data
    section outside chunks, at once, so that they precede every chunk that uses them; the
    summary repeats them, with statistics, chunk, attachment and metadata indexes.
    """

    def __init__(
        self, out: BinaryIO, *, compression: Compression, level: int | None, chunk_size: int
    ) -> None:
        if compression not in _COMPRESSIONS:
            raise ValueError(f"compression must be one of {_COMPRESSIONS}, not {compression!r}")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, not {chunk_size!r}")
        self._out = out
        self._compression = compression
        self._level = _DEFAULT_LEVEL[compression] if level is None else int(level)
        self._zstd = zstandard.ZstdCompressor(level=self._level) if compression == "zstd" else None
        self._chunk_size = chunk_size
        self.offset = 0
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = 0
        self._chunk_end = 0

    def _write(self, data: bytes) -> None:
        self._out.write(data)
        self.offset += len(data)

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC + _record_bytes(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write(_record_bytes(schema))
        return schema.id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            schema_id=schema_id,
            message_encoding=message_encoding,
            metadata=metadata,
        )
        self._channels.append(channel)
        self._write(_record_bytes(channel))
        return channel.id

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int
    ) -> None:
        if not self._chunk:
            self._chunk_start = self._chunk_end = log_time
        else:
            self._chunk_start = min(self._chunk_start, log_time)
            self._chunk_end = max(self._chunk_end, log_time)
        if self._message_count == 0:
            self._start_time = self._end_time = log_time
        else:
            self._start_time = min(self._start_time, log_time)
            self._end_time = max(self._end_time, log_time)
        self._chunk_index.setdefault(channel_id, []).append((log_time, len(self._chunk)))
        self._chunk += _MESSAGE_HEAD.pack(
            Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time
        )
        self._chunk += data
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        self._message_count += 1
        if len(self._chunk) >= self._chunk_size:
            self.finish_chunk()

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

    def finish_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes."""
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        if self._zstd is not None:
            compressed, name = self._zstd.compress(raw), "zstd"
        elif self._compression == "lz4":
            compressed, name = lz4.frame.compress(raw, compression_level=self._level), "lz4"
        else:
            compressed, name = raw, ""
        chunk = Chunk(
            compression=name,
            data=compressed,
            message_start_time=self._chunk_start,
            message_end_time=self._chunk_end,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_offset = self.offset
        chunk_record = _record_bytes(chunk)
        self._write(chunk_record)
        index_offsets: dict[int, int] = {}
        builder = RecordBuilder()
        for channel_id, entries in self._chunk_index.items():
            index_offsets[channel_id] = self.offset + builder.count
            MessageIndex(channel_id=channel_id, records=entries).write(builder)
        indexes = builder.end()
        self._write(indexes)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start,
                message_end_time=self._chunk_end,
                chunk_start_offset=chunk_offset,
                chunk_length=len(chunk_record),
                message_index_offsets=index_offsets,
                message_index_length=len(indexes),
                compression=name,
                compressed_size=len(compressed),
                uncompressed_size=len(raw),
            )
        )
        self._chunk = bytearray()
        self._chunk_index = {}

    def finish(self) -> None:
        """Write the last chunk, the data end, the summary, the footer and the closing magic."""
        self.finish_chunk()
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


# --- writer -----------------------------------------------------------------------------------


@dataclass(slots=True)
class _Channel:
    id: int
    schema_name: str
    stamped: bool
    sequence: int = 0
    validate: Callable[[Any], None] | None = None


class Recorder:
    """Writes one MCAP file. A context manager; :meth:`close` finishes the file.

    path: the output file; its directory is created. An existing file is refused unless
    ``overwrite``. profile: the MCAP header profile. metadata: name -> {key: value} records
    written first. attachments: (name, media_type, data) written first, at log time 0.
    flush_period_s: simulated seconds between forced chunk ends (the crash-loss bound).
    compression, compression_level: chunk compression (zstd level 9 by default).
    chunk_size: bytes of uncompressed records after which a chunk is finished early. fsync:
    also fsync at each flush. validate: check every message against its schema with jsonschema
    (slow: tests and debugging only). overwrite: replace an existing file.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        profile: str = "snakeform",
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        attachments: Sequence[tuple[str, str, bytes]] = (),
        flush_period_s: float = 1.0,
        compression: Compression = "zstd",
        compression_level: int | None = None,
        chunk_size: int = 4 * 1024 * 1024,
        fsync: bool = False,
        validate: bool = False,
        overwrite: bool = False,
    ) -> None:
        if not (math.isfinite(flush_period_s) and flush_period_s > 0):
            raise ValueError(f"flush_period_s must be a positive number, not {flush_period_s!r}")
        if compression not in _COMPRESSIONS:
            raise ValueError(f"compression must be one of {_COMPRESSIONS}, not {compression!r}")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, not {chunk_size!r}")
        self._path = Path(path)
        self._flush_period_ns = round(flush_period_s * 1e9)
        self._fsync = fsync
        self._validate = validate
        self._channels: dict[str, _Channel] = {}
        self._schema_ids: dict[str, int] = {}
        self._metadata_names: set[str] = set()
        self._last_t: int = 0
        self._last_flush_t: int | None = None
        self._messages = 0
        self._closed = False
        self._busy = False
        self._path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._file = open(self._path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise InputError(self._path, "", "already exists; not overwriting it") from None
        try:
            self._writer = _McapWriter(
                self._file, compression=compression, level=compression_level, chunk_size=chunk_size
            )
            self._writer.start(profile=profile, library=LIBRARY)
            for name, data in (metadata or {}).items():
                self.add_metadata(name, data)
            for name, media_type, data in attachments:
                self.add_attachment(name, media_type, data, 0)
            self._file.flush()
        except BaseException:
            self._closed = True
            self._file.close()
            raise

    # properties

    @property
    def path(self) -> Path:
        return self._path

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the file so far (the chunk being filled is not counted)."""
        return self._writer.offset

    @property
    def messages_written(self) -> int:
        return self._messages

    @property
    def last_log_time_ns(self) -> int:
        return self._last_t

    @property
    def closed(self) -> bool:
        return self._closed

    # registration

    def register(
        self, topic: str, schema_name: str, *, metadata: Mapping[str, str] | None = None
    ) -> int:
        """Register ``topic`` with the schema ``schema_name`` and return its channel id.

        The schema is written once however many topics use it. Registering a topic again with
        the same schema returns the same id; with another schema, or an unknown schema name,
        raises ValueError.
        """
        self._check_open()
        existing = self._channels.get(topic)
        if existing is not None:
            if existing.schema_name != schema_name:
                raise ValueError(
                    f"topic {topic!r} is registered with {existing.schema_name!r}, "
                    f"not {schema_name!r}"
                )
            return existing.id
        data = schema_bytes(schema_name)  # ValueError for an unknown name
        schema_id = self._schema_ids.get(schema_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(schema_name, SCHEMA_ENCODING, data)
            self._schema_ids[schema_name] = schema_id
        channel_id = self._writer.register_channel(
            topic, MESSAGE_ENCODING, schema_id, dict(metadata or {})
        )
        self._channels[topic] = _Channel(
            channel_id,
            schema_name,
            has_top_level_timestamp(schema_name),
            validate=_validator_for(schema_name).validate if self._validate else None,
        )
        return channel_id

    # writing

    def write(self, topic: str, t_ns: int, payload: Mapping[str, Any]) -> None:
        """Write one message on a registered topic at simulated time ``t_ns`` (int, ns).

        log_time = publish_time = t_ns. For a schema with a top-level ``timestamp``, a payload
        without one gets ``stamp(t_ns)``; a payload that has one keeps it. Raises ValueError
        for an unregistered topic or a log time earlier than the last one written, TypeError
        for a payload orjson cannot encode.
        """
        self._check_open()
        channel = self._channels.get(topic)
        if channel is None:
            raise ValueError(f"topic {topic!r} is not registered")
        t = self._check_time(t_ns)
        if channel.stamped and "timestamp" not in payload:
            payload = {"timestamp": stamp(t), **payload}
        try:
            data = orjson.dumps(payload, option=_ORJSON_OPTIONS)
        except orjson.JSONEncodeError as exc:
            raise TypeError(f"{topic}: cannot encode payload as JSON: {exc}") from None
        if channel.validate is not None:
            try:
                channel.validate(orjson.loads(data))
            except Exception as exc:
                raise InvalidMessageError(f"{topic}: {_short(exc)}") from None
        self._busy = True
        try:
            if self._last_flush_t is None:
                self._last_flush_t = t
            elif t - self._last_flush_t >= self._flush_period_ns:
                self._flush(t)
            self._writer.add_message(channel.id, t, data, t, channel.sequence)
        finally:
            self._busy = False
        channel.sequence = (channel.sequence + 1) & 0xFFFFFFFF
        self._last_t = t
        self._messages += 1

    def write_many(self, t_ns: int, messages: Iterable[tuple[str, Mapping[str, Any]]]) -> None:
        """Write several (topic, payload) messages at the same simulated time."""
        for topic, payload in messages:
            self.write(topic, t_ns, payload)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (string keys and values). A repeated name raises ValueError."""
        self._check_open()
        if name in self._metadata_names:
            raise ValueError(f"metadata {name!r} already written")
        bad = [k for k, v in data.items() if not (isinstance(k, str) and isinstance(v, str))]
        if bad:
            raise TypeError(f"metadata {name!r}: keys and values must be str (bad: {bad})")
        self._writer.add_metadata(name, dict(data))
        self._metadata_names.add(name)

    def add_attachment(self, name: str, media_type: str, data: bytes, t_ns: int = 0) -> None:
        """Write an Attachment record (e.g. the scenario YAML) with log and create time t_ns."""
        self._check_open()
        t = int(t_ns)
        self._writer.add_attachment(t, t, name, media_type, bytes(data))

    # durability

    def maybe_flush(self, t_ns: int) -> bool:
        """Call at the end of each tick: flushes when ``flush_period_s`` of simulated time has
        passed since the last flush (and on the first call). Returns whether it flushed."""
        self._check_open()
        t = int(t_ns)
        if self._last_flush_t is not None and t - self._last_flush_t < self._flush_period_ns:
            return False
        self._busy = True
        try:
            self._flush(t)
        finally:
            self._busy = False
        return True

    def flush(self) -> None:
        """Finish the open chunk and hand everything to the OS now (fsync if asked)."""
        self._check_open()
        self._busy = True
        try:
            self._flush(self._last_t)
        finally:
            self._busy = False

    def _flush(self, t: int) -> None:
        self._writer.finish_chunk()
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._last_flush_t = t

    def close(self) -> None:
        """Finish the file (last chunk, summary, footer) and close it. Idempotent.

        Call it from the normal shutdown path (the with-block does), not from inside a signal
        handler: interrupting a write to finish the file would corrupt it, so that raises
        RuntimeError.
        """
        if self._closed:
            return
        if self._busy:
            raise RuntimeError("Recorder.close() interrupted a write; use graceful_signals()")
        self._closed = True
        try:
            self._writer.finish()
            self._file.flush()
            if self._fsync:
                os.fsync(self._file.fileno())
        finally:
            self._file.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"{self._path}: recorder is closed")

    def _check_time(self, t_ns: int) -> int:
        if not isinstance(t_ns, int | np.integer) or isinstance(t_ns, bool):
            raise TypeError(f"t_ns must be an integer number of ns, not {t_ns!r}")
        t = int(t_ns)
        if t < 0:
            raise ValueError(f"negative log time {t} ns")
        if t < self._last_t:
            raise ValueError(
                f"log time {t} ns is earlier than the last one written ({self._last_t} ns): "
                "messages must be written in log-time order"
            )
        return t


# --- signals ----------------------------------------------------------------------------------


class Interrupted(BaseException):
    """Raised by :meth:`StopRequest.check` after SIGINT or SIGTERM. Like KeyboardInterrupt it is
    not an Exception, so ``except Exception`` does not swallow it. exit_code is 128 + signum."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.exit_code = 128 + signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


@dataclass
class StopRequest:
    """Set by the handlers of :func:`graceful_signals`; polled by the loop."""

    signum: int | None = None

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self) -> None:
        """Raise Interrupted if a signal arrived. Call it where stopping is safe."""
        if self.signum is not None:
            raise Interrupted(self.signum)


@contextlib.contextmanager
def graceful_signals(
    signums: Sequence[int] = (signal.SIGINT, signal.SIGTERM),
) -> Iterator[StopRequest]:
    """Turn the given signals into a :class:`StopRequest` for the duration of the block.

    The first signal only sets the request; the loop raises it at its next ``check()``. A
    further signal while the request is pending raises Interrupted immediately. The previous
    handlers are restored on exit. Must be entered in the main thread (a Python rule).
    """
    stop = StopRequest()

    def handler(signum: int, frame: object) -> None:
        if stop.signum is not None:
            raise Interrupted(signum)
        stop.signum = signum

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# --- streaming reader -------------------------------------------------------------------------


class DamagedMcapWarning(UserWarning):
    """An MCAP file had records that could not be read (a corrupt chunk, or a cut)."""


class TruncatedMcapWarning(DamagedMcapWarning):
    """An MCAP file ends before its footer: a crash or a kill cut it."""


class InvalidMessageError(ValueError):
    """A message does not match its schema."""


class InvalidLogError(ValueError):
    """A log breaks snakeform's conventions; ``problems`` lists what (at most 20)."""

    def __init__(self, path: str | os.PathLike[str], problems: Sequence[str], total: int):
        self.path = str(path)
        self.problems = list(problems)
        self.total = total
        super().__init__(f"{path}: {total} problem(s): " + "; ".join(self.problems))


@dataclass
class _ScanStatus:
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


def _open_mcap(path: Path) -> io.BufferedReader:
    """Open an MCAP for reading, past its magic; InputError if it is missing, empty or not MCAP."""
    try:
        f = open(path, "rb", buffering=1 << 20)
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except IsADirectoryError:
        raise InputError(path, "", "is a directory, not an MCAP file") from None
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


def _chunk_records(data: bytes) -> Iterator[McapRecord]:
    """The records inside a decompressed chunk, messages parsed in place for speed."""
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


def _scan(path: Path, status: _ScanStatus) -> Iterator[McapRecord]:
    """Stream the content records of an MCAP in file order, chunks opened, until its footer or
    the first incomplete record. Yields Header, Schema, Channel, Message, Metadata and
    Attachment records; the summary section is skipped. Memory: one record at a time."""
    f = _open_mcap(path)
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
                    inner = list(_chunk_records(data))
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


def _has_footer(path: Path) -> bool:
    """Cheap check that a file ends with a footer record and the closing magic."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * len(MAGIC) + _FOOTER_RECORD_SIZE:
            return False
        f.seek(size - len(MAGIC) - _FOOTER_RECORD_SIZE)
        tail = f.read()
    opcode, length = struct.unpack_from("<BQ", tail)
    return opcode == Opcode.FOOTER and length == 20 and tail.endswith(MAGIC)


def _report_damage(
    path: Path, status: _ScanStatus, allow_truncated: bool, messages: int, stacklevel: int = 3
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


class LoggedMessage(NamedTuple):
    """One decoded message: its topic, schema name, log time (ns) and JSON payload."""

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
        _open_mcap(p).close()
        if not _has_footer(p):
            raise InputError(p, "", "truncated: no footer (salvage it first)")
    status = _ScanStatus()
    schema_names: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    count = 0
    for record in _scan(p, status):
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None or (wanted is not None and channel[0] not in wanted):
                continue
            count += 1
            yield LoggedMessage(channel[0], channel[1], record.log_time, orjson.loads(record.data))
        elif isinstance(record, Schema):
            schema_names[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, schema_names.get(record.schema_id, ""))
    _report_damage(p, status, allow_truncated, count)


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    topic: str
    schema_name: str
    message_encoding: str
    message_count: int


@dataclass(frozen=True, slots=True)
class McapInfo:
    """What an MCAP holds, without its messages. complete: the file has its footer."""

    path: Path
    complete: bool
    profile: str
    channels: tuple[ChannelInfo, ...]
    message_count: int
    start_time_ns: int | None
    end_time_ns: int | None
    metadata: Mapping[str, Mapping[str, str]]
    attachments: tuple[tuple[str, str, int], ...]  # (name, media_type, size in bytes)


def read_summary_info(path: str | os.PathLike[str]) -> McapInfo:
    """Channels, message counts, time range, metadata and attachments of an MCAP.

    Cheap for a finished file (reads the summary section and seeks to the metadata). A cut
    file is scanned from the start instead (decompressing every chunk), with a warning.
    """
    p = Path(path)
    _open_mcap(p).close()
    if _has_footer(p):
        with open(p, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None:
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
                )
    return _scan_info(p)


def _scan_info(p: Path) -> McapInfo:
    status = _ScanStatus()
    profile = ""
    schema_names: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: list[tuple[str, str, int]] = []
    start = end = None
    for record in _scan(p, status):
        if isinstance(record, Message):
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
    _report_damage(p, status, True, sum(counts.values()))
    infos = tuple(
        ChannelInfo(
            c.topic, schema_names.get(c.schema_id, ""), c.message_encoding, counts.get(c.id, 0)
        )
        for c in channels.values()
    )
    return McapInfo(
        p,
        status.complete,
        profile,
        infos,
        sum(counts.values()),
        start,
        end,
        metadata,
        tuple(attachments),
    )


# --- salvage ----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SalvageReport:
    """What :func:`salvage` recovered. Times are log times in ns (None without messages).

    was_complete: the input already had its footer. stopped_at_byte / reason: where and why
    reading stopped early (None / "" for a complete input). damaged_chunks: corrupt chunks
    skipped. orphan_messages: messages whose channel record was lost, dropped.
    """

    input_path: Path
    output_path: Path
    was_complete: bool
    messages_recovered: int
    schemas_recovered: int
    channels_recovered: int
    metadata_recovered: int
    attachments_recovered: int
    first_log_time_ns: int | None
    last_log_time_ns: int | None
    stopped_at_byte: int | None
    reason: str
    damaged_chunks: tuple[str, ...]
    orphan_messages: int


def salvage(
    cut_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    *,
    compression: Compression = "zstd",
    compression_level: int | None = None,
    chunk_size: int = 4 * 1024 * 1024,
) -> SalvageReport:
    """Rewrite a cut or damaged MCAP as a valid, indexed one, keeping every complete record.

    Schemas, channels, messages of complete chunks (and unchunked messages), metadata and
    attachments are copied in file order, with their times; corrupt chunks are skipped. The
    output is written beside ``out_path`` and renamed into place when finished. An already
    complete input is rewritten too (report.was_complete tells). Raises InputError for a
    missing, empty or non-MCAP input, or when ``out_path`` is the input.
    """
    src, dst = Path(cut_path), Path(out_path)
    _open_mcap(src).close()
    if dst.exists() and dst.resolve() == src.resolve():
        raise InputError(dst, "", "salvage output must differ from its input")
    status = _ScanStatus()
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    n_messages = n_metadata = n_attachments = orphans = 0
    first = last = None
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + ".salvage-partial")
    try:
        with open(tmp, "wb") as f:
            writer = _McapWriter(
                f, compression=compression, level=compression_level, chunk_size=chunk_size
            )
            started = False
            for record in _scan(src, status):
                if not started:
                    profile = record.profile if isinstance(record, Header) else ""
                    writer.start(profile=profile, library=LIBRARY)
                    started = True
                    if isinstance(record, Header):
                        continue
                if isinstance(record, Message):
                    channel_id = channel_map.get(record.channel_id)
                    if channel_id is None:
                        orphans += 1
                        continue
                    writer.add_message(
                        channel_id,
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    n_messages += 1
                    first = record.log_time if first is None else first
                    last = record.log_time
                elif isinstance(record, Schema) and record.id not in schema_map:
                    schema_map[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
                elif isinstance(record, Channel) and record.id not in channel_map:
                    channel_map[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schema_map.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                    n_metadata += 1
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        record.create_time,
                        record.log_time,
                        record.name,
                        record.media_type,
                        record.data,
                    )
                    n_attachments += 1
            if not started:
                writer.start(profile="", library=LIBRARY)
            writer.finish()
        os.replace(tmp, dst)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return SalvageReport(
        input_path=src,
        output_path=dst,
        was_complete=status.complete,
        messages_recovered=n_messages,
        schemas_recovered=len(schema_map),
        channels_recovered=len(channel_map),
        metadata_recovered=n_metadata,
        attachments_recovered=n_attachments,
        first_log_time_ns=first,
        last_log_time_ns=last,
        stopped_at_byte=status.stopped_at,
        reason=status.reason,
        damaged_chunks=tuple(status.damaged_chunks),
        orphan_messages=orphans,
    )


# --- validation -------------------------------------------------------------------------------


def _short(exc: BaseException) -> str:
    message = getattr(exc, "message", None) or str(exc)
    path = getattr(exc, "absolute_path", None)
    where = "/".join(str(p) for p in path) if path else ""
    return f"{where}: {message}" if where else message


_NUMBER_TYPES = {int, float}


def _is_number(x: object) -> bool:
    return (isinstance(x, int | float)) and not isinstance(x, bool)


@functools.lru_cache(maxsize=128)
def _compile(schema_data: bytes) -> Any:
    """A validator of the JSON schema ``schema_data``, checked against its metaschema once."""
    import jsonschema  # a development dependency, needed only to validate

    schema = orjson.loads(schema_data)

    base = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
    base.check_schema(schema)
    general_items = base.VALIDATORS["items"]

    def items(validator: Any, item_schema: Any, instance: Any, parent: Any) -> Iterator[Any]:
        # A scan holds thousands of numbers; checking them one by one through jsonschema is
        # 100x slower than this loop, which gives the same verdict for {"type": "number"}.
        if item_schema == {"type": "number"} and isinstance(instance, list):
            if set(map(type, instance)) <= _NUMBER_TYPES:
                return
            for index, x in enumerate(instance):
                if not _is_number(x):
                    yield jsonschema.ValidationError(f"{x!r} is not of type 'number'", path=[index])
            return
        yield from general_items(validator, item_schema, instance, parent)

    cls = jsonschema.validators.extend(base, {"items": items})
    return cls(schema)


def _validator_for(schema_name: str) -> Any:
    return _compile(schema_bytes(schema_name))


def validate_payload(schema_name: str, payload: Mapping[str, Any]) -> None:
    """Encode ``payload`` as the recorder would and validate it against ``schema_name``.

    Catches what orjson hides: NaN or Infinity in a numeric-only field becomes null and fails
    here. Raises InvalidMessageError. Needs jsonschema (a development dependency).
    """
    document = orjson.loads(encode_payload(payload))
    try:
        _validator_for(schema_name).validate(document)
    except Exception as exc:
        raise InvalidMessageError(f"{schema_name}: {_short(exc)}") from None


def validate_log(
    path: str | os.PathLike[str],
    *,
    allow_truncated: bool = False,
    every: int = 1,
    max_problems: int = 20,
) -> int:
    """Check a whole log against snakeform's conventions and return its message count.

    Every channel is JSON with a known ``jsonschema`` schema (a name of SCHEMA_NAMES); every
    message is strict JSON that validates against the schema stored in the file for its
    channel; log_time == publish_time; log times never decrease; a top-level timestamp is not
    later than the log time. ``every``: check the schema of one message in ``every`` per channel
    (the first included; the other checks cover all messages), since jsonschema takes ~0.2 ms a
    message. Raises InvalidLogError listing the problems; InputError for a file that is not
    MCAP, or cut (unless ``allow_truncated``). Needs jsonschema.
    """
    if every < 1:
        raise ValueError(f"every must be >= 1, not {every}")
    p = Path(path)
    if not allow_truncated:
        _open_mcap(p).close()
        if not _has_footer(p):
            raise InputError(p, "", "truncated: no footer")
    status = _ScanStatus()
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, Any]] = {}
    seen: dict[int, int] = {}
    problems: list[str] = []
    total = 0

    def problem(text: str) -> None:
        nonlocal total
        total += 1
        if len(problems) < max_problems:
            problems.append(text)

    count = 0
    last_t = -1
    for record in _scan(p, status):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            validator = None
            schema_record = schemas.get(record.schema_id)
            if record.message_encoding != MESSAGE_ENCODING:
                problem(f"{record.topic}: message encoding {record.message_encoding!r}")
            if schema_record is None:
                problem(f"{record.topic}: no schema")
            elif schema_record.encoding != SCHEMA_ENCODING:
                problem(f"{record.topic}: schema encoding {schema_record.encoding!r}")
            elif schema_record.name not in SCHEMA_NAMES:
                problem(f"{record.topic}: unknown schema name {schema_record.name!r}")
            else:
                try:
                    validator = _compile(bytes(schema_record.data))
                except Exception as exc:
                    problem(f"{record.topic}: bad schema {schema_record.name}: {_short(exc)}")
            channels[record.id] = (record.topic, validator)
        elif isinstance(record, Message):
            count += 1
            topic, validator = channels.get(record.channel_id, (f"#{record.channel_id}", None))
            at = f"{topic} @ {record.log_time} ns"
            if record.channel_id not in channels:
                problem(f"{at}: message on an unknown channel")
            if record.publish_time != record.log_time:
                problem(f"{at}: publish_time {record.publish_time} != log_time")
            if record.log_time < last_t:
                problem(f"{at}: log time goes back (previous {last_t} ns)")
            last_t = max(last_t, record.log_time)
            try:
                document = orjson.loads(record.data)
            except orjson.JSONDecodeError as exc:
                problem(f"{at}: not strict JSON: {exc}")
                continue
            n_seen = seen.get(record.channel_id, 0)
            seen[record.channel_id] = n_seen + 1
            if validator is not None and n_seen % every == 0:
                errors = sorted(validator.iter_errors(document), key=lambda e: list(e.path))
                if errors:
                    problem(f"{at}: {_short(errors[0])}")
            ts = document.get("timestamp") if isinstance(document, dict) else None
            if isinstance(ts, dict) and isinstance(ts.get("sec"), int):
                t_msg = ts["sec"] * 1_000_000_000 + int(ts.get("nsec", 0))
                if t_msg > record.log_time:
                    problem(f"{at}: timestamp {t_msg} ns is later than the log time")
    _report_damage(p, status, allow_truncated, count)
    if total:
        raise InvalidLogError(p, problems, total)
    return count
