"""Salvage: rewrite a cut or damaged MCAP as a valid, indexed one."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema

from snakeform.errors import InputError
from snakeform.log.format import DEFAULT_CHUNK_SIZE, LIBRARY, Compression
from snakeform.log.mcap_writer import McapWriter
from snakeform.log.scanner import LostChunk, ScanStatus, open_mcap, scan_records
from snakeform.log.schemas.catalogue import chunk_lane

# The metadata record a salvaged file gets when damaged chunks were skipped: what is missing
# inside it (a cut is seen without it: no footer, or no ``result`` record).
SALVAGE = "salvage"
_MAX_LOG_TIME_S = 2**64 / 1e9  # an MCAP log time is an unsigned 64-bit count of ns


@dataclass(frozen=True, slots=True)
class LostSpan:
    """Log times (s) whose messages a damaged chunk took (a salvage could not keep them, or a
    read skipped them), in the topics named (None: not known, so possibly every topic)."""

    start_s: float
    end_s: float
    topics: tuple[str, ...] | None

    def text(self) -> str:
        return f"{self.start_s:.3f}-{self.end_s:.3f} s"

    def holds(self, topics: Iterable[str]) -> bool:
        """Whether the span may have lost messages of any of ``topics``."""
        return self.topics is None or not set(self.topics).isdisjoint(topics)


def spans_of(lost: Iterable[LostChunk], topics: Mapping[int, str]) -> list[LostSpan]:
    """The spans of damaged chunks (a :class:`ScanStatus`'s ``lost``), their channel ids named
    by ``topics`` (id -> topic); a chunk whose ids are not all known names no topic (None)."""
    return [
        LostSpan(
            x.start_ns / 1e9,
            x.end_ns / 1e9,
            tuple(sorted({topics[c] for c in x.channels}))
            if x.channels and x.channels <= topics.keys()
            else None,
        )
        for x in lost
    ]


def lost_spans(metadata: Mapping[str, Mapping[str, str]]) -> tuple[LostSpan, ...]:
    """The spans a salvage lost, from a file's metadata (none: not salvaged with damage).
    ValueError for a ``salvage`` record that is not of that shape."""
    record = metadata.get(SALVAGE)
    if record is None:
        return ()
    try:
        spans = orjson.loads(record["lost"])
        out = tuple(
            LostSpan(
                float(x["start_s"]),
                float(x["end_s"]),
                None if x["topics"] is None else tuple(str(t) for t in x["topics"]),
            )
            for x in spans
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"metadata {SALVAGE!r}: not a list of lost spans ({exc})") from None
    for x in out:  # nan fails every comparison
        if not 0.0 <= x.start_s <= x.end_s <= _MAX_LOG_TIME_S:
            raise ValueError(
                f"metadata {SALVAGE!r}: a lost span of {x.start_s!r}-{x.end_s!r} s is not one of "
                f"log times (0 <= start <= end <= {_MAX_LOG_TIME_S:.4g} s)"
            )
    return out


def _salvage_record(source: Path, spans: list[LostSpan]) -> dict[str, str]:
    lost: list[dict[str, Any]] = [
        {
            "start_s": x.start_s,
            "end_s": x.end_s,
            "topics": None if x.topics is None else list(x.topics),
        }
        for x in spans
    ]
    return {"input": source.name, "lost": orjson.dumps(lost).decode()}


@dataclass(frozen=True, slots=True)
class SalvageReport:
    """What :func:`salvage` recovered. Times are log times in ns (None without messages).

    was_complete: the input already had its footer. stopped_at_byte / reason: where and why
    reading stopped early (None / "" for a complete input). damaged_chunks: corrupt chunks
    skipped. orphan_messages: messages whose channel record was lost, dropped. lost: the
    spans the damaged chunks held (also in the output's ``salvage`` metadata record).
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
    lost: tuple[LostSpan, ...] = ()


def salvage(
    cut_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    *,
    compression: Compression = "zstd",
    compression_level: int | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> SalvageReport:
    """Rewrite a cut or damaged MCAP as a valid, indexed one, keeping every complete record.

    Schemas, channels, messages of complete chunks (and unchunked messages), metadata and
    attachments are copied in file order, with their times; corrupt chunks are skipped. The
    output is written beside ``out_path`` and renamed into place when finished. An already
    complete input is rewritten too (report.was_complete tells). The spans of the damaged
    chunks go into a ``salvage`` metadata record (:func:`lost_spans` reads it; an earlier
    salvage's are kept), so that the readers know what is missing inside the file. Raises
    InputError for a missing, empty or non-MCAP input, one with no complete record after its
    header or no message (nothing is written then), or when ``out_path`` is the input.
    """
    src, dst = Path(cut_path), Path(out_path)
    open_mcap(src).close()
    if dst.exists() and dst.resolve() == src.resolve():
        raise InputError(dst, "", "salvage output must differ from its input")
    dst = Path(os.path.realpath(dst))  # a link is written through, as run writes a log
    status = ScanStatus()
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    n_messages = n_metadata = n_attachments = orphans = 0
    first = last = None
    topics: dict[int, str] = {}  # the input's channel ids
    earlier: list[LostSpan] = []  # what an earlier salvage of this file had lost
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + ".salvage-partial")
    try:
        with open(tmp, "wb") as f:
            writer = McapWriter(
                f, compression=compression, level=compression_level, chunk_size=chunk_size
            )
            started = False
            for record in scan_records(src, status):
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
                    schema_names[record.id] = record.name
                elif isinstance(record, Channel) and record.id not in channel_map:
                    topics[record.id] = record.topic
                    channel_map[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schema_map.get(record.schema_id, 0),
                        dict(record.metadata),
                        chunk_lane(schema_names.get(record.schema_id, "")),
                    )
                elif isinstance(record, Metadata) and record.name == SALVAGE:
                    with contextlib.suppress(ValueError):  # not snakeform's: not kept
                        earlier += lost_spans({SALVAGE: record.metadata})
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
            spans = earlier + spans_of(status.lost, topics)
            if spans:
                writer.add_metadata(SALVAGE, _salvage_record(src, spans))
            writer.finish()
        if not (n_messages or n_metadata or n_attachments or channel_map):
            # A file no reader takes: better none, and the user told so.
            raise InputError(src, "", "nothing to salvage: no complete record after its header")
        if not n_messages:
            # Every command refuses a log without messages, and would say less well why.
            why = "the run's first chunk of messages was never written whole"
            if status.damage:  # not a cut: a record it could not read
                why = f"its records stop at byte {status.stopped_at}: {status.reason}"
            raise InputError(src, "", f"nothing to salvage: no message survives ({why})")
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
        lost=tuple(spans),
    )
