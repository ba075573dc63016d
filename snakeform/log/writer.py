"""The MCAP writer of a run: :class:`Recorder`, its ordering, crash-safety and strict-JSON rules.

Messages are JSON (message encoding ``json``) against the JSON schemas of
:mod:`snakeform.log.schemas` (schema encoding ``jsonschema``), named as Foxglove names its own
(``foxglove.SceneUpdate``, ...) or ``snakeform.*``; the scans are protobuf
``foxglove.LaserScan`` (:mod:`snakeform.log.schemas.laser`), each schema's encodings given by
:func:`snakeform.log.schemas.catalogue.encodings`. Log time, publish time and the message's
``timestamp`` are all simulated time in integer nanoseconds.

**Order.** A :class:`Recorder` writes messages in log-time order and refuses (ValueError) a log
time earlier than the last one written; equal times are fine. The loop logs a tick after
computing it, so this costs nothing and keeps chunks, indexes and readers simple.

**Crash safety.** Chunks are compressed in memory and reach the file only when finished. The
recorder finishes the open chunk every third of ``flush_period_s`` of simulated time (1 s by
default); a worker thread compresses it, writes it and flushes the file to the OS while the
run goes on, and the next finish waits for it. So after ``kill -9`` at most two thirds of the
period plus two ticks are lost (within the period while messages come at least every sixth of
it: the loop's control period is 0.03 s), and :func:`~snakeform.log.salvage.salvage` turns
the cut file into a valid indexed one. Call :meth:`Recorder.maybe_flush` at the end of each
tick; ``write`` also finishes a chunk by itself when a message's log time is a third of a
period past the last one. :meth:`Recorder.flush` writes at once. ``fsync=True`` also
survives power loss.

**Strict JSON.** orjson never writes NaN or Infinity: it writes ``null`` instead, which is
right only where the schema allows null. Encode "absent" as None yourself (no obstacle: rho_o
None; see :func:`snakeform.log.schemas.payloads.finite_or_none`); ``Recorder(validate=True)``,
:func:`~snakeform.log.validate.validate_payload` and
:func:`~snakeform.log.validate.validate_log` catch a non-finite number in a numeric field.

**Signals.** The recorder installs no signal handler. The loop uses
:func:`snakeform.log.signals.graceful_signals`::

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
that hangs); the file may then be cut, and salvage recovers it.
"""

from __future__ import annotations

import contextlib
import math
import operator
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from snakeform.errors import InputError
from snakeform.log.format import (
    DEFAULT_CHUNK_SIZE,
    LIBRARY,
    ORJSON_OPTIONS,
    Compression,
    check_chunking,
    encode_payload,
)
from snakeform.log.mcap_writer import McapWriter
from snakeform.log.reader import decode_payload
from snakeform.log.schemas.catalogue import (
    PROTOBUF,
    chunk_lane,
    encodings,
    has_top_level_timestamp,
    payload_encoder,
    schema_bytes,
)
from snakeform.log.schemas.payloads import stamp
from snakeform.log.validate import InvalidMessageError, short_error, validator_for

__all__ = ["Recorder", "encode_payload"]

FLUSHES_PER_PERIOD = 3
_first = operator.itemgetter(0)


@dataclass(slots=True)
class _Channel:
    id: int
    topic: str
    schema_name: str
    stamped: bool
    validate: Callable[[Any], None] | None = None
    # A protobuf schema's payload-mapping encoder (None: JSON through orjson).
    encode: Callable[[Mapping[str, Any]], bytes] | None = None


def _decoded(
    schema_name: str, schema_data: bytes, validate: Callable[[Any], None]
) -> Callable[[bytes], None]:
    """A validator of a protobuf message's bytes: decoded as readers decode it, then checked
    against the schema's JSON form."""

    def check(data: bytes) -> None:
        validate(decode_payload(PROTOBUF, schema_name, schema_data, data))

    return check


class Recorder:
    """Writes one MCAP file. A context manager; :meth:`close` finishes the file.

    path: the output file; its directory is created. An existing file is refused unless
    ``overwrite``. profile: the MCAP header profile. metadata: name -> {key: value} records
    written first. attachments: (name, media_type, data) written first, at log time 0.
    flush_period_s: the crash-loss bound, simulated s (a chunk ends every third of it).
    compression, compression_level: chunk compression (by default zstd at its level of
    :data:`~snakeform.log.format.DEFAULT_LEVEL`, 1; a level picks zstd's level).
    The scans' messages and the others fill chunks of their own (the lanes of
    :class:`~snakeform.log.mcap_writer.McapWriter`). chunk_size: bytes of uncompressed records
    after which a chunk is finished early (in the background). fsync:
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
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        fsync: bool = False,
        validate: bool = False,
        overwrite: bool = False,
    ) -> None:
        if not (math.isfinite(flush_period_s) and flush_period_s > 0):
            raise ValueError(f"flush_period_s must be a positive number, not {flush_period_s!r}")
        check_chunking(compression, chunk_size)
        self._path = Path(path)
        # Chunks are written in the background, one in flight: finishing one every third of
        # the period keeps what a crash can lose within the period (see the module's notes).
        self._flush_period_ns = round(flush_period_s * 1e9 / FLUSHES_PER_PERIOD)
        self._fsync = fsync
        self._validate = validate
        self._channels: dict[str, _Channel] = {}
        self._by_id: list[_Channel | None] = [None]  # channel ids start at 1
        self._schema_ids: dict[str, int] = {}
        self._metadata_names: set[str] = set()
        self._last_t: int = 0
        self._last_flush_t: int | None = None
        self._saved_t: int | None = None
        self._messages = 0
        self._closed = False
        self._busy = False
        self._broken = False
        self._path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._file = open(self._path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise InputError(self._path, "", "already exists; not overwriting it") from None
        try:
            self._writer = McapWriter(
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
            with contextlib.suppress(OSError):  # a full disk: the header's bytes are lost too
                self._file.close()
            # this file held nothing yet: none is left (a link's target, not the link)
            Path(os.path.realpath(self._path)).unlink(missing_ok=True)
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
    def saved_s(self) -> float | None:
        """The log time (s) up to which every message is in whole chunks handed to the OS (a
        flush finished): what ``salvage`` recovers of the file if the writing stops now; None
        before the first flush of a message."""
        return None if self._saved_t is None else self._saved_t / 1e9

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
        message_encoding, schema_encoding = encodings(schema_name)
        schema_id = self._schema_ids.get(schema_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(schema_name, schema_encoding, data)
            self._schema_ids[schema_name] = schema_id
        channel_id = self._writer.register_channel(
            topic, message_encoding, schema_id, dict(metadata or {}), chunk_lane(schema_name)
        )
        encode = payload_encoder(schema_name)
        check = None
        if self._validate:
            validate = validator_for(schema_name).validate
            check = validate if encode is None else _decoded(schema_name, data, validate)
        stamped = has_top_level_timestamp(schema_name)
        channel = _Channel(channel_id, topic, schema_name, stamped, check, encode)
        self._channels[topic] = channel
        self._by_id.append(channel)
        return channel_id

    # writing

    def write(self, topic: str, t_ns: int, payload: Mapping[str, Any] | bytes) -> None:
        """Write one message on a registered topic at simulated time ``t_ns`` (int, ns).

        log_time = publish_time = t_ns. For a schema with a top-level ``timestamp``, a payload
        without one gets ``stamp(t_ns)``; a payload that has one keeps it. A payload may also
        be its encoded bytes already (JSON, or protobuf for a protobuf schema, e.g. from
        :class:`~snakeform.log.schemas.laser.LaserScanEncoder`), written as they are; a
        mapping on a protobuf schema's channel is encoded by the schema's encoder. Raises
        ValueError for an unregistered topic or a log time earlier than the last one written,
        TypeError for a payload orjson cannot encode.
        """
        self.write_many(t_ns, ((topic, payload),))

    def write_many(
        self, t_ns: int, messages: Iterable[tuple[str, Mapping[str, Any] | bytes]]
    ) -> None:
        """Write several (topic, payload) messages at the same simulated time, in order (as
        :meth:`write` each). All are encoded and checked before any is written."""
        self._check_open()
        t = self._check_time(t_ns)
        encoded: list[tuple[int, bytes]] = []
        for topic, payload in messages:
            channel = self._channel(topic)
            encoded.append((channel.id, self._encoded(channel, t, payload)))
        self._write_encoded(t, encoded)

    def encode(self, topic: str, t_ns: int, payload: Mapping[str, Any] | bytes) -> bytes:
        """The bytes :meth:`write` would write for payload on a registered topic at t_ns (ns)
        (stamped, encoded and checked the same way), for :meth:`write_encoded`."""
        return self._encoded(self._channel(topic), int(t_ns), payload)

    def write_encoded(self, t_ns: int, messages: Sequence[tuple[int, bytes]]) -> None:
        """Write (channel id, bytes) messages at simulated time t_ns (ns), in order: ids from
        :meth:`register`, bytes as :meth:`encode` makes them (or the schema's encoder). The
        per-tick path of a run's log, which encodes its messages itself. With ``validate``,
        each is checked against its schema first. ValueError for an unknown channel id."""
        self._check_open()
        t = self._check_time(t_ns)
        if not messages:
            return
        by_id = self._by_id
        ids = list(map(_first, messages))
        if self._validate or not (0 < min(ids) and max(ids) < len(by_id)):
            for cid, data in messages:
                channel = by_id[cid] if 0 < cid < len(by_id) else None
                if channel is None:
                    raise ValueError(f"channel id {cid!r} is not registered")
                self._check(channel, data)
        self._write_encoded(t, messages)

    def _channel(self, topic: str) -> _Channel:
        channel = self._channels.get(topic)
        if channel is None:
            raise ValueError(f"topic {topic!r} is not registered")
        return channel

    def _encoded(self, channel: _Channel, t: int, payload: Mapping[str, Any] | bytes) -> bytes:
        topic = channel.topic
        if isinstance(payload, bytes):
            data = payload
        else:
            if channel.stamped and "timestamp" not in payload:
                payload = {"timestamp": stamp(t), **payload}
            try:
                if channel.encode is not None:
                    data = channel.encode(payload)
                else:
                    data = orjson.dumps(payload, option=ORJSON_OPTIONS)
            except orjson.JSONEncodeError as exc:
                raise TypeError(f"{topic}: cannot encode payload as JSON: {exc}") from None
            except (KeyError, TypeError, ValueError) as exc:
                raise TypeError(f"{topic}: cannot encode payload: {exc!r}") from None
        self._check(channel, data)
        return data

    @staticmethod
    def _check(channel: _Channel, data: bytes) -> None:
        if channel.validate is not None:
            try:
                channel.validate(data if channel.encode is not None else orjson.loads(data))
            except Exception as exc:
                raise InvalidMessageError(f"{channel.topic}: {short_error(exc)}") from None

    def _write_encoded(self, t: int, messages: Sequence[tuple[int, bytes]]) -> None:
        if not messages:
            return
        with self._writing():
            if self._last_flush_t is None:
                self._last_flush_t = t
            elif t - self._last_flush_t >= self._flush_period_ns:
                self._flush(t)
            self._writer.add_messages(t, messages)
        self._last_t = t
        self._messages += len(messages)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (string keys and values). A repeated name raises ValueError."""
        self._check_open()
        if name in self._metadata_names:
            raise ValueError(f"metadata {name!r} already written")
        bad = [k for k, v in data.items() if not (isinstance(k, str) and isinstance(v, str))]
        if bad:
            raise TypeError(f"metadata {name!r}: keys and values must be str (bad: {bad})")
        with self._writing():
            self._writer.add_metadata(name, dict(data))
        self._metadata_names.add(name)

    def add_attachment(self, name: str, media_type: str, data: bytes, t_ns: int = 0) -> None:
        """Write an Attachment record (e.g. the scenario YAML) with log and create time t_ns."""
        self._check_open()
        t = int(t_ns)
        with self._writing():
            self._writer.add_attachment(t, t, name, media_type, bytes(data))

    # durability

    def maybe_flush(self, t_ns: int) -> bool:
        """Call at the end of each tick: flushes when ``flush_period_s`` of simulated time has
        passed since the last flush (and on the first call). Returns whether it flushed."""
        self._check_open()
        t = int(t_ns)
        if self._last_flush_t is not None and t - self._last_flush_t < self._flush_period_ns:
            return False
        with self._writing():
            self._flush(t)
        return True

    def flush(self) -> None:
        """Finish the open chunk and hand everything to the OS now (fsync if asked)."""
        self._check_open()
        with self._writing():
            self._flush(self._last_t, background=False)

    def _flush(self, t: int, background: bool = True) -> None:
        end = self._last_t if self._messages else None
        self._writer.finish_chunk(background=background, then=lambda: self._synced(end))
        self._last_flush_t = t

    def _synced(self, end: int | None) -> None:
        """Hand the chunks to the OS; then every message up to log time end (ns) is safe."""
        self._sync()
        if end is not None:
            self._saved_t = end

    def _sync(self) -> None:
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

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
        if self._broken:
            self.abandon()
            return
        self._closed = True
        try:
            with self._writing():
                self._writer.finish()
                self._file.flush()
                if self._fsync:
                    os.fsync(self._file.fileno())
        except BaseException:
            self.abandon()
            raise
        self._file.close()

    @property
    def broken(self) -> bool:
        """Whether a write failed or was interrupted part-way (the file then ends mid-record)."""
        return self._broken

    def abandon(self) -> None:
        """Close the file as it stands, without a footer (``salvage`` recovers its complete
        chunks): for a write that failed (a full disk) or was cut by a second signal."""
        if self._closed and self._file.closed:
            return
        self._closed = self._broken = True
        try:
            self._file.close()
        except OSError:
            pass  # the buffered tail is lost; the chunks before it are on disk

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """Mark a write in progress; an exception part-way (OSError, a signal's Interrupted)
        leaves the recorder broken, so close() will not write a footer after a torn record."""
        self._busy = True
        try:
            yield
        except BaseException:
            self._broken = True
            raise
        finally:
            self._busy = False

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
