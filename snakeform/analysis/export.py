"""Export of a log's tables: one CSV, Parquet or NPZ file per topic, streamed.

:func:`export` writes the chunks of :func:`snakeform.analysis.tables.iter_table_chunks` as they
come: CSV through Arrow's incremental CSV writer, Parquet through ``ParquetWriter`` (a row group
per chunk), NPZ through per-column temporary files that are streamed into the archive at the
end (see :class:`_NpzWriter`). A cut file is exported up to its last complete chunk, with a
:class:`~snakeform.log.reader.TruncatedMcapWarning`.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snakeform.analysis.columns import ArrayMode, ColumnSpec
from snakeform.analysis.events import BLIP_S
from snakeform.analysis.loss_tables import BLIP_COLUMNS, LOSS_COLUMNS, loss_rows, write_loss_table
from snakeform.analysis.tables import (
    DEFAULT_BUDGET_BYTES,
    DEFAULT_CHUNK_ROWS,
    Table,
    iter_table_chunks,
    select_topics,
)
from snakeform.errors import InputError
from snakeform.log.reader import read_summary_info
from snakeform.outputs import output_dir

FORMATS = ("csv", "parquet", "npz")


def topic_filename(topic: str, fmt: str) -> str:
    """The export file of a topic: ``/robot_1/truth`` -> ``robot_1.truth.<fmt>``,
    ``/events/typed`` -> ``events.typed.<fmt>``, ``/tf`` -> ``tf.<fmt>``."""
    stem = topic.strip("/").replace("/", ".") or "root"
    return f"{stem}.{fmt}"


@dataclass(frozen=True, slots=True)
class ExportedFile:
    """One written file: the topic, its path and its number of rows."""

    topic: str
    path: Path
    rows: int


@dataclass(frozen=True, slots=True)
class ExportResult:
    """What :func:`export` wrote. complete: the log had its footer (else only its complete
    chunks were read)."""

    log: Path
    out_dir: Path
    format: str
    files: tuple[ExportedFile, ...]
    complete: bool


def _arrow_type(kind: str, width: int) -> Any:
    import pyarrow as pa

    if kind in ("float", "yaw"):
        return pa.float64()
    if kind == "int":
        return pa.int64()
    if kind == "bool":
        return pa.bool_()
    if kind == "array":
        # Arrow has no fixed-size list of width 0 (a topic without messages).
        return pa.list_(pa.float64(), width) if width else pa.list_(pa.float64())
    return pa.string()


def _arrow_fields(table_specs: Sequence[ColumnSpec], widths: Mapping[str, int], expand: bool):
    import pyarrow as pa

    fields = [
        pa.field("time_s", pa.float64(), nullable=False),
        pa.field("time_ns", pa.int64(), nullable=False),
        pa.field("robot", pa.string()),
    ]
    for c in table_specs:
        if c.kind == "array" and expand:
            fields += [pa.field(f"{c.name}_{i}", pa.float64()) for i in range(widths[c.name])]
        else:
            fields.append(pa.field(c.name, _arrow_type(c.kind, widths.get(c.name, 0))))
    return pa.schema(fields)


def _arrow_table(t: Table, arrow_schema: Any, expand: bool) -> Any:
    import pyarrow as pa

    arrays = []
    kinds = {c.name: c.kind for c in t.specs}
    for name, col in t.columns.items():
        kind = kinds.get(name, "int" if name == "time_ns" else "float")
        if name == "robot":
            kind = "str"
        if kind == "array":
            width = col.shape[1]
            if expand:
                arrays += [pa.array(col[:, i], type=pa.float64()) for i in range(width)]
            elif width == 0:
                arrays.append(pa.array([[]] * len(col), type=pa.list_(pa.float64())))
            else:
                flat = pa.array(np.ascontiguousarray(col).reshape(-1), type=pa.float64())
                arrays.append(pa.FixedSizeListArray.from_arrays(flat, width))
        elif kind in ("str", "json"):
            arrays.append(pa.array(col.tolist(), type=pa.string()))
        elif kind in ("float", "yaw"):
            arrays.append(pa.array(col, type=pa.float64(), from_pandas=True))  # NaN -> null
        else:
            arrays.append(pa.array(col, type=_arrow_type(kind, 0)))
    return pa.Table.from_arrays(arrays, schema=arrow_schema)


class _ArrowWriter:
    """CSV (arrays expanded to ``name_0 .. name_{n-1}`` columns) or Parquet (arrays as
    fixed-size lists; a row group per chunk), written chunk by chunk."""

    def __init__(self, path: Path, fmt: str):
        self.path, self.fmt, self.rows = path, fmt, 0
        self._writer: Any = None
        self._schema: Any = None

    def _open(self, t: Table) -> None:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        widths = {c.name: t.columns[c.name].shape[1] for c in t.specs if c.kind == "array"}
        self._schema = _arrow_fields(t.specs, widths, self.fmt == "csv")
        if self.fmt == "csv":
            self._writer = pacsv.CSVWriter(str(self.path), self._schema)
        else:
            self._writer = pq.ParquetWriter(str(self.path), self._schema, compression="zstd")

    def write(self, t: Table) -> None:
        if self._writer is None:
            self._open(t)
        self._writer.write_table(_arrow_table(t, self._schema, self.fmt == "csv"))
        self.rows += len(t)

    def close(self, empty: Table) -> None:
        if self._writer is None:
            self._open(empty)
            self._writer.write_table(_arrow_table(empty, self._schema, self.fmt == "csv"))
        self._writer.close()

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.close()
        self.path.unlink(missing_ok=True)


class _NpzWriter:
    """One ``.npz`` per topic, an array per column, written without holding the topic.

    Each chunk's column data is appended, raw, to a temporary file per column beside the
    output; at the end every column becomes one ``.npy`` member of the (uncompressed, zip64)
    archive, streamed chunk by chunk. Strings become fixed-width unicode (``<U{longest}``, ""
    for null), so ``np.load`` needs no pickle; arrays are 2D (rows, width); nulls in float
    columns are NaN.
    """

    def __init__(self, path: Path):
        self.path, self.rows = path, 0
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
        self._parts: dict[str, list[tuple[int, str, tuple[int, ...]]]] = {}
        self._files: dict[str, Any] = {}
        self._names: list[str] = []

    def write(self, t: Table) -> None:
        kinds = {c.name: c.kind for c in t.specs}
        for name, col in t.columns.items():
            kind = "str" if name == "robot" else kinds.get(name, "")
            if kind in ("str", "json"):
                col = np.asarray(["" if v is None else v for v in col.tolist()], dtype=np.str_)
                if col.dtype.itemsize == 0:
                    col = col.astype("<U1")
            col = np.ascontiguousarray(col)
            if name not in self._files:
                self._names.append(name)
                self._files[name] = open(self._tmp / f"{len(self._names)}.raw", "wb")
                self._parts[name] = []
            self._files[name].write(col.tobytes())
            self._parts[name].append((col.nbytes, col.dtype.str, col.shape))
        self.rows += len(t)

    def close(self, empty: Table) -> None:
        if not self._names:
            self.write(empty)
        try:
            for f in self._files.values():
                f.close()
            with zipfile.ZipFile(self.path, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
                for i, name in enumerate(self._names, start=1):
                    self._member(zf, name, self._tmp / f"{i}.raw")
        finally:
            for f in self._tmp.iterdir():
                f.unlink()
            self._tmp.rmdir()

    def _member(self, zf: zipfile.ZipFile, name: str, raw: Path) -> None:
        parts = self._parts[name]
        dtypes = [np.dtype(d) for _, d, _ in parts]
        if dtypes[0].kind == "U":
            final = np.dtype(f"<U{max(1, max(d.itemsize // 4 for d in dtypes))}")
        else:
            final = dtypes[0]
        rows = sum(shp[0] for _, _, shp in parts)
        filled = [shp for _, _, shp in parts if shp[0]] or [parts[0][2]]
        shape = (rows, *filled[0][1:])
        with zf.open(f"{name}.npy", "w", force_zip64=True) as out, open(raw, "rb") as src:
            np.lib.format.write_array_header_2_0(
                out,
                {
                    "descr": np.lib.format.dtype_to_descr(final),
                    "fortran_order": False,
                    "shape": shape,
                },
            )
            for (nbytes, _, shp), dt in zip(parts, dtypes, strict=True):
                block = np.frombuffer(src.read(nbytes), dtype=dt).reshape(shp)
                if shp[0]:
                    out.write(block.astype(final, copy=False).tobytes())

    def abort(self) -> None:
        for f in self._files.values():
            f.close()
        for f in self._tmp.iterdir():
            f.unlink()
        self._tmp.rmdir()


def export(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    fmt: str,
    topics: Iterable[str] | None = None,
    *,
    arrays: ArrayMode = "keep",
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    budget_bytes: int = DEFAULT_BUDGET_BYTES,
    losses: bool = False,
    blip_s: float = BLIP_S,
) -> ExportResult:
    """Write one file per topic of the log into ``out_dir``, named by :func:`topic_filename`.

    fmt: ``csv`` (arrays as one column per element), ``parquet`` (arrays as fixed-size lists,
    nulls as nulls, a row group per chunk, zstd) or ``npz`` (see :class:`_NpzWriter`). topics:
    the topics to write (default: every snakeform topic the log declares; a topic without
    messages gives an empty file, a log without any message an InputError). Streams: memory
    is bounded by ``budget_bytes`` of buffered rows plus one chunk per format writer, whatever
    the log's size. InputError for an unknown format or topic, or a bad log; a cut log is
    exported up to its last complete chunk, with a TruncatedMcapWarning. losses: also write
    ``losses.<fmt>`` and ``blips.<fmt>``, the run's losses and blips
    (:mod:`snakeform.analysis.loss_tables`, blip threshold ``blip_s``, s), listed with the
    topics ``losses`` and ``blips``.
    """
    if fmt not in FORMATS:
        raise InputError("--format", "", f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")
    p = Path(path)
    head = read_summary_info(p, scan_cut=False)
    wanted = select_topics(head, topics)
    out = Path(out_dir)
    writers: dict[str, _ArrowWriter | _NpzWriter] = {}

    def writer(topic: str) -> _ArrowWriter | _NpzWriter:
        w = writers.get(topic)
        if w is None:
            target = out / topic_filename(topic, fmt)
            w = writers[topic] = _NpzWriter(target) if fmt == "npz" else _ArrowWriter(target, fmt)
        return w

    with output_dir(out):  # a folder made here goes again, empty, if the export stops
        try:
            for chunk in iter_table_chunks(
                p,
                list(wanted) if topics is not None else None,
                arrays=arrays,
                chunk_rows=chunk_rows,
                budget_bytes=budget_bytes,
                head=head,
            ):
                wanted.setdefault(chunk.topic, chunk.schema_name)
                writer(chunk.topic).write(chunk)
            if not writers and (topics is None or head.message_count == 0):
                raise InputError(p, "", "no messages: the log records no tick, nothing to export")
            for topic in wanted:
                writer(topic)
        except BaseException:
            for w in writers.values():
                w.abort()
            raise
    files = []
    for topic, w in writers.items():
        w.close(Table.empty(topic, wanted[topic], arrays))
        files.append(ExportedFile(topic, w.path, w.rows))
    if losses:
        loss_list, blip_list = loss_rows(p, blip_s)
        for name, rows, columns in (
            ("losses", loss_list, LOSS_COLUMNS),
            ("blips", blip_list, BLIP_COLUMNS),
        ):
            target = write_loss_table(rows, columns, out / f"{name}.{fmt}", fmt)
            files.append(ExportedFile(name, target, len(rows)))
    return ExportResult(p, out, fmt, tuple(sorted(files, key=lambda f: f.topic)), head.complete)
