"""Salvage: rewrite a cut or damaged MCAP as a valid, indexed one."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema

from snakeform.errors import InputError
from snakeform.log.format import DEFAULT_CHUNK_SIZE, LIBRARY, Compression
from snakeform.log.mcap_writer import McapWriter
from snakeform.log.scanner import ScanStatus, open_mcap, scan_records
from snakeform.log.schemas.catalogue import chunk_lane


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
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> SalvageReport:
    """Rewrite a cut or damaged MCAP as a valid, indexed one, keeping every complete record.

    Schemas, channels, messages of complete chunks (and unchunked messages), metadata and
    attachments are copied in file order, with their times; corrupt chunks are skipped. The
    output is written beside ``out_path`` and renamed into place when finished. An already
    complete input is rewritten too (report.was_complete tells). Raises InputError for a
    missing, empty or non-MCAP input, one with no complete record after its header (nothing
    is written then), or when ``out_path`` is the input.
    """
    src, dst = Path(cut_path), Path(out_path)
    open_mcap(src).close()
    if dst.exists() and dst.resolve() == src.resolve():
        raise InputError(dst, "", "salvage output must differ from its input")
    status = ScanStatus()
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    n_messages = n_metadata = n_attachments = orphans = 0
    first = last = None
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
                    channel_map[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schema_map.get(record.schema_id, 0),
                        dict(record.metadata),
                        chunk_lane(schema_names.get(record.schema_id, "")),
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
        if not (n_messages or n_metadata or n_attachments or channel_map):
            # A file no reader takes: better none, and the user told so.
            raise InputError(src, "", "nothing to salvage: no complete record after its header")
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
