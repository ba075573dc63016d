"""Reading snakeform's MCAP logs: flat tables per topic, per-follower series, the report's
metrics and the leader-loss cascade metrics.

**Tables.** A topic's table has one row per message (``/tf``: one row per transform) and the
columns, in order:

- ``time_s`` (float64, s): the message's log time, which is simulated time (the message
  ``timestamp`` equals it by the log's convention, so the timestamps are not repeated);
- ``time_ns`` (int64, ns): the same log time, exact, for joining topics tick by tick;
- ``robot`` (str or None): the payload's ``robot`` field when its schema has one, else
  ``robot_K`` from the topic name ``/robot_K/...``, else (``/tf``) the prefix of the child frame
  ``robot_K/...``; None for run-wide messages;
- the payload's fields, flattened: nested objects join their keys with ``_`` (``pose.x`` ->
  ``pose_x``, ``saturated.omega`` -> ``saturated_omega``, ``path.l_dot`` -> ``path_l_dot``);
  every quaternion also gets a derived ``..._yaw`` column (rad), e.g. ``pose_yaw`` beside
  ``pose_orientation_{x,y,z,w}`` (``yaw`` for a transform's ``rotation``).

The columns come from the JSON schema of the channel (by name, from
:mod:`snakeform.schemas`), never from the data, so every chunk of a topic has the same columns
whatever its messages hold. Types: numbers -> float64, with NaN for null (no obstacle, leader
not visible, no path); integers -> int64; booleans -> bool; strings and enums -> str (None for
null); free-form objects and arrays of objects (``details`` of an event, the entities of a
``foxglove.SceneUpdate``) -> compact JSON text. **Arrays of numbers** (a scan's ``ranges`` and
``intensities``) are kept as fixed-width 2D float64 columns (one row per message) with
``arrays="keep"`` (the default), or left out with ``arrays="drop"``; a topic whose arrays change
length from message to message cannot be kept (InputError: drop them).

**Streaming.** :func:`iter_table_chunks` reads a log once, in file order, through
:func:`snakeform.recording.iter_messages`, and yields tables of at most ``chunk_rows`` rows per
topic, interleaved; the buffered rows of all topics are held under ``budget_bytes`` (the largest
buffer is emitted when they grow past it), so memory does not grow with the log. :func:`export`
writes those chunks as they come (see :mod:`snakeform.report` for the plots). A cut file is read
up to its last complete chunk, with a :class:`~snakeform.recording.TruncatedMcapWarning`.

**Runs.** :class:`Run` opens a log: its metadata (scenario, run, formation, result), the
formation graph, its attachments, and its tables (read on demand, in one pass for several
topics). :func:`follower_series`, :func:`summarize` and :func:`cascade_metrics` compute what
``snakeform report`` writes; :func:`run_metrics` is the one row of a sweep's results.

Bad input (not an MCAP file, no snakeform topic, an unknown topic or format) raises
:class:`~snakeform.errors.InputError` naming the file.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import re
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import orjson

from snakeform.errors import InputError
from snakeform.recording import (
    MAGIC,
    DamagedMcapWarning,
    iter_messages,
    read_summary_info,
)
from snakeform.schemas import MESSAGE_ENCODING, SCHEMA_NAMES, schema

ArrayMode = Literal["keep", "drop"]
FORMATS = ("csv", "parquet", "npz")
DEFAULT_CHUNK_ROWS = 8192
DEFAULT_BUDGET_BYTES = 48 << 20
_ROBOT_TOPIC = re.compile(r"^/(robot_\d+)/")
_ROBOT_FRAME = re.compile(r"^(robot_\d+)/")
# Schemas whose rows are the items of one array field: (field, item schema).
_EXPLODED = {"foxglove.FrameTransforms": ("transforms", "foxglove.FrameTransform")}
# The Pioneer 3-AT's footprint (length, width, m) when a log has no /robots message to read it
# from; the simulator measures it from the URDF (snakeform.robots.pioneer3at.RobotGeometry).
DEFAULT_FOOTPRINT = (0.508, 0.491)


# --- columns from schemas ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ColumnSpec:
    """One flat column: its name, the key path into the payload and its kind.

    kind: ``float`` (float64, NaN for null), ``int`` (int64), ``bool``, ``str`` (None for
    null), ``json`` (compact JSON text of the value), ``array`` (numbers; a 2D float64 column)
    or ``yaw`` (the yaw, rad, of the quaternion at ``path``).
    """

    name: str
    path: tuple[str, ...]
    kind: str


def _types(sub: Mapping[str, Any]) -> set[str]:
    t = sub.get("type")
    if t is None:
        return set()
    return {t} if isinstance(t, str) else set(t)


def _is_time(sub: Mapping[str, Any]) -> bool:
    return sub.get("title") in ("time", "duration") and set(sub.get("properties", {})) == {
        "sec",
        "nsec",
    }


def _kind(sub: Mapping[str, Any]) -> str | Mapping[str, Any]:
    """The column kind of a leaf schema, or the object schema to flatten."""
    if "oneOf" in sub:
        options = sub["oneOf"]
        if all("const" in o for o in options):
            values = [o["const"] for o in options]
            return "int" if all(isinstance(v, int) for v in values) else "str"
        objects = [o for o in options if _types(o) == {"object"} and "properties" in o]
        if len(objects) == 1 and all(o is objects[0] or _types(o) == {"null"} for o in options):
            return objects[0]
        return "json"
    if "enum" in sub:
        values = sub["enum"]
        return "int" if all(isinstance(v, int) and not isinstance(v, bool) for v in values) else "str"
    if "const" in sub:
        return "str" if isinstance(sub["const"], str) else "json"
    types = _types(sub) - {"null"}
    nullable = "null" in _types(sub)
    if types == {"number"}:
        return "float"
    if types == {"integer"}:
        return "float" if nullable else "int"
    if types == {"boolean"}:
        return "bool"
    if types == {"string"}:
        return "str"
    if types == {"object"}:
        return sub if sub.get("properties") else "json"
    if types == {"array"}:
        items = sub.get("items", {})
        return "array" if _types(items) - {"null"} in ({"number"}, {"integer"}) else "json"
    return "json"


def _flatten(obj_schema: Mapping[str, Any], prefix: tuple[str, ...]) -> list[ColumnSpec]:
    out: list[ColumnSpec] = []
    props = obj_schema.get("properties", {})
    for key, sub in props.items():
        path = (*prefix, key)
        if _is_time(sub):
            continue  # timestamps equal the log time (time_s); lifetimes are in JSON columns
        kind = _kind(sub)
        if isinstance(kind, Mapping):
            out += _flatten(kind, path)
            if set(kind.get("properties", {})) == {"x", "y", "z", "w"}:
                name = "_".join((*path[:-1], "yaw")) if len(path) > 1 else "yaw"
                out.append(ColumnSpec(name, path, "yaw"))
        else:
            out.append(ColumnSpec("_".join(path), path, kind))
    return out


def columns_for(schema_name: str, arrays: ArrayMode = "keep") -> tuple[ColumnSpec, ...]:
    """The flat field columns of a snakeform schema (without time_s, time_ns and robot).

    For ``foxglove.FrameTransforms`` these are the columns of one transform (a row per
    transform). Raises ValueError for a schema name snakeform does not write.
    """
    if arrays not in ("keep", "drop"):
        raise ValueError(f"arrays must be 'keep' or 'drop', not {arrays!r}")
    item = _EXPLODED.get(schema_name)
    sch = schema(item[1] if item else schema_name)
    cols = [c for c in _flatten(sch, ()) if c.path != ("robot",)]
    if arrays == "drop":
        cols = [c for c in cols if c.kind != "array"]
    return tuple(cols)


def _getter(path: tuple[str, ...]) -> Callable[[Mapping[str, Any]], Any]:
    if len(path) == 1:
        (a,) = path
        return lambda d: d.get(a)
    if len(path) == 2:
        a, b = path

        def get2(d: Mapping[str, Any]) -> Any:
            x = d.get(a)
            return x.get(b) if isinstance(x, dict) else None

        return get2

    def get(d: Mapping[str, Any]) -> Any:
        x: Any = d
        for k in path:
            if not isinstance(x, dict):
                return None
            x = x.get(k)
        return x

    return get


def quaternion_yaw(q: Mapping[str, float] | None) -> float:
    """Yaw (rad, about z) of a quaternion {x, y, z, w}; NaN for None."""
    if not q:
        return math.nan
    x, y, z, w = q.get("x", 0.0), q.get("y", 0.0), q.get("z", 0.0), q.get("w", 1.0)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def topic_filename(topic: str, fmt: str) -> str:
    """The export file of a topic: ``/robot_1/truth`` -> ``robot_1.truth.<fmt>``,
    ``/events/typed`` -> ``events.typed.<fmt>``, ``/tf`` -> ``tf.<fmt>``."""
    stem = topic.strip("/").replace("/", ".") or "root"
    return f"{stem}.{fmt}"


# --- tables -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Table:
    """The rows of one topic (or a chunk of them): column name -> numpy array, all of one
    length. ``specs`` describes the field columns (after time_s, time_ns and robot)."""

    topic: str
    schema_name: str
    columns: Mapping[str, np.ndarray]
    specs: tuple[ColumnSpec, ...] = ()

    def __len__(self) -> int:
        return len(self.columns["time_ns"])

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(
                f"{self.topic}: no column {name!r} (columns: {', '.join(self.columns)})"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.columns)

    def where(self, mask: np.ndarray) -> Table:
        """The rows where ``mask`` (bool, one per row) is true."""
        return dataclasses.replace(
            self, columns={k: v[mask] for k, v in self.columns.items()}
        )

    @staticmethod
    def empty(topic: str, schema_name: str, arrays: ArrayMode = "drop") -> Table:
        specs = columns_for(schema_name, arrays)
        cols: dict[str, np.ndarray] = {
            "time_s": np.zeros(0),
            "time_ns": np.zeros(0, dtype=np.int64),
            "robot": np.zeros(0, dtype=object),
        }
        for c in specs:
            cols[c.name] = _empty_column(c.kind)
        return Table(topic, schema_name, cols, specs)

    @staticmethod
    def concat(parts: Sequence[Table]) -> Table:
        """One table from chunks of the same topic, in order."""
        if not parts:
            raise ValueError("nothing to concatenate")
        if len(parts) == 1:
            return parts[0]
        first = parts[0]
        cols = {}
        for name in first.columns:
            arrs = [p.columns[name] for p in parts]
            if arrs[0].ndim == 2:
                widths = {a.shape[1] for a in arrs if len(a)}
                if len(widths) > 1:
                    raise InputError(
                        first.topic, name, f"array lengths change between rows: {sorted(widths)}"
                    )
                arrs = [a for a in arrs if len(a)] or arrs[:1]
            cols[name] = np.concatenate(arrs)
        return Table(first.topic, first.schema_name, cols, first.specs)


def _empty_column(kind: str) -> np.ndarray:
    if kind in ("float", "yaw"):
        return np.zeros(0)
    if kind == "int":
        return np.zeros(0, dtype=np.int64)
    if kind == "bool":
        return np.zeros(0, dtype=bool)
    if kind == "array":
        return np.zeros((0, 0))
    return np.zeros(0, dtype=object)


class _TopicBuffer:
    """Rows of one topic accumulated column by column until taken as a :class:`Table`."""

    def __init__(self, source: Path, topic: str, schema_name: str, arrays: ArrayMode):
        self.source = source
        self.topic = topic
        self.schema_name = schema_name
        self.specs = columns_for(schema_name, arrays)
        self.exploded = _EXPLODED.get(schema_name, (None,))[0]
        self.payload_robot = "robot" in schema(
            _EXPLODED[schema_name][1] if self.exploded else schema_name
        ).get("properties", {})
        m = _ROBOT_TOPIC.match(topic)
        self.topic_robot = m.group(1) if m else None
        self.getters = [_getter(c.path) for c in self.specs]
        self.scalar_cost = 40 * (3 + len(self.specs))
        self.width: dict[str, int] = {}
        self._reset()

    def _reset(self) -> None:
        self.t: list[int] = []
        self.robot: list[str | None] = []
        self.values: list[list[Any]] = [[] for _ in self.specs]
        self.nbytes = 0

    def __len__(self) -> int:
        return len(self.t)

    def add(self, t_ns: int, payload: Mapping[str, Any]) -> None:
        rows = payload.get(self.exploded) if self.exploded else (payload,)
        if not isinstance(rows, list | tuple):
            rows = ()
        for row in rows:
            if not isinstance(row, dict):
                continue
            self.t.append(t_ns)
            if self.payload_robot:
                self.robot.append(row.get("robot"))
            elif self.topic_robot is not None:
                self.robot.append(self.topic_robot)
            elif self.exploded:
                m = _ROBOT_FRAME.match(str(row.get("child_frame_id", "")))
                self.robot.append(m.group(1) if m else None)
            else:
                self.robot.append(None)
            cost = self.scalar_cost
            for spec, get, out in zip(self.specs, self.getters, self.values, strict=True):
                v = get(row)
                kind = spec.kind
                if kind == "array":
                    v = v if isinstance(v, list) else ()
                    a = np.fromiter(v, dtype=np.float64, count=len(v))
                    cost += a.nbytes
                    out.append(a)
                elif kind == "json":
                    out.append(None if v is None else orjson.dumps(v).decode())
                elif kind == "yaw":
                    out.append(quaternion_yaw(v))
                else:
                    out.append(v)
            self.nbytes += cost

    def take(self) -> Table:
        cols: dict[str, np.ndarray] = {
            "time_s": np.asarray(self.t, dtype=np.int64) / 1e9,
            "time_ns": np.asarray(self.t, dtype=np.int64),
            "robot": np.asarray(self.robot, dtype=object),
        }
        for spec, values in zip(self.specs, self.values, strict=True):
            cols[spec.name] = self._column(spec, values)
        self._reset()
        return Table(self.topic, self.schema_name, cols, self.specs)

    def _column(self, spec: ColumnSpec, values: list[Any]) -> np.ndarray:
        kind = spec.kind
        try:
            if kind in ("float", "yaw"):
                return np.asarray(values, dtype=np.float64)  # None -> NaN
            if kind == "int":
                return np.asarray(values, dtype=np.int64)
            if kind == "bool":
                if any(not isinstance(v, bool) for v in values):
                    raise TypeError("not a boolean")
                return np.asarray(values, dtype=bool)
            if kind == "array":
                if not values:
                    return np.zeros((0, self.width.get(spec.name, 0)))
                widths = {len(v) for v in values}
                width = self.width.setdefault(spec.name, len(values[0]))
                if widths != {width}:
                    raise InputError(
                        self.source,
                        f"{self.topic}: {spec.name}",
                        f"array lengths change between messages ({sorted(widths | {width})}); "
                        "export without arrays",
                    )
                return np.stack(values) if width else np.zeros((len(values), 0))
            return np.asarray(values, dtype=object)
        except (TypeError, ValueError) as exc:
            raise InputError(
                self.source, f"{self.topic}: {spec.name}", f"bad value for a {kind} column: {exc}"
            ) from None


# --- the log's head: channels, metadata, attachments -------------------------------------------


@dataclass(frozen=True)
class LogHead:
    """What a log holds besides its messages. complete: the file has its footer (a cut file's
    head is read from its first records: the channels, metadata and attachments written before
    the first chunk). channels: topic -> schema name (JSON channels only)."""

    path: Path
    complete: bool
    profile: str
    channels: Mapping[str, str]
    message_counts: Mapping[str, int] | None
    start_ns: int | None
    end_ns: int | None
    metadata: Mapping[str, Mapping[str, str]]
    attachments: Mapping[str, bytes]


def _ends_with_magic(p: Path) -> bool:
    with open(p, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * len(MAGIC):
            return False
        f.seek(size - len(MAGIC))
        return f.read() == MAGIC


def _check_magic(p: Path) -> None:
    try:
        with open(p, "rb") as f:
            magic = f.read(len(MAGIC))
    except FileNotFoundError:
        raise InputError(p, "", "no such file") from None
    except IsADirectoryError:
        raise InputError(p, "", "is a directory, not an MCAP file") from None
    except OSError as exc:
        raise InputError(p, "", f"cannot read: {exc.strerror or exc}") from None
    if magic != MAGIC:
        raise InputError(
            p, "", "empty file, not an MCAP file" if not magic else "not an MCAP file (bad magic)"
        )


def read_head(path: str | os.PathLike[str]) -> LogHead:
    """The channels, metadata and attachments of a log, without reading its messages.

    InputError for a missing, empty or non-MCAP file."""
    from mcap.reader import make_reader
    from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message
    from mcap.records import Metadata as MetadataRecord
    from mcap.records import Schema as SchemaRecord
    from mcap.stream_reader import StreamReader

    p = Path(path)
    _check_magic(p)
    if _ends_with_magic(p):
        info = read_summary_info(p)  # InputError for a bad file
        if info.complete:
            attachments: dict[str, bytes] = {}
            try:
                with open(p, "rb") as f:
                    for a in make_reader(f).iter_attachments():
                        attachments[a.name] = bytes(a.data)
            except Exception as exc:
                raise InputError(p, "", f"unreadable MCAP attachments: {exc}") from None
            return LogHead(
                p,
                True,
                info.profile,
                {
                    c.topic: c.schema_name
                    for c in info.channels
                    if c.message_encoding == MESSAGE_ENCODING
                },
                {c.topic: c.message_count for c in info.channels},
                info.start_time_ns,
                info.end_time_ns,
                {k: dict(v) for k, v in info.metadata.items()},
                attachments,
            )
    _check_magic(p)
    profile = ""
    schemas: dict[int, str] = {}
    channels: dict[str, str] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments = {}
    with open(p, "rb") as f:
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk | Message | DataEnd | Footer):
                    break
                if isinstance(rec, Header):
                    profile = rec.profile
                elif isinstance(rec, SchemaRecord):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    if rec.message_encoding == MESSAGE_ENCODING:
                        channels[rec.topic] = schemas.get(rec.schema_id, "")
                elif isinstance(rec, MetadataRecord):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    attachments[rec.name] = bytes(rec.data)
        except Exception:  # the cut fell inside the head: keep what was read
            pass
    return LogHead(p, False, profile, channels, None, None, None, metadata, attachments)


def snakeform_topics(head: LogHead) -> dict[str, str]:
    """Topic -> schema of the channels snakeform can tabulate; InputError when the log has no
    snakeform topic (no channel with a ``snakeform.*`` schema)."""
    topics = {t: s for t, s in head.channels.items() if s in SCHEMA_NAMES}
    if not any(s.startswith("snakeform.") for s in topics.values()):
        found = ", ".join(sorted(head.channels)) or "no channels"
        raise InputError(
            head.path, "", f"not a snakeform log: no snakeform.* topic (found: {found})"
        )
    return topics


def select_topics(head: LogHead, topics: Iterable[str] | None) -> dict[str, str]:
    """The requested topics (all tabulable ones for None) with their schemas.

    A name may omit the leading slash. InputError for a topic the log does not have."""
    known = snakeform_topics(head)
    if topics is None:
        return known
    out: dict[str, str] = {}
    for t in topics:
        name = t if t.startswith("/") else "/" + t
        if name not in known:
            if name in head.channels:
                reason = f"topic {t!r} has schema {head.channels[name]!r}, which snakeform cannot tabulate"
            else:
                listed = ", ".join(sorted(known))
                reason = f"unknown topic {t!r} (the log has: {listed})"
            raise InputError(head.path, "topics", reason)
        out[name] = known[name]
    return out


# --- streaming ----------------------------------------------------------------------------------


def iter_table_chunks(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    arrays: ArrayMode = "keep",
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    budget_bytes: int = DEFAULT_BUDGET_BYTES,
    head: LogHead | None = None,
) -> Iterator[Table]:
    """Stream the tables of a log as chunks, in one pass over the file.

    Each yielded :class:`Table` holds consecutive rows of one topic; the chunks of different
    topics interleave, and concatenating one topic's chunks in order gives its whole table. A
    topic's chunk is emitted when it reaches ``chunk_rows`` rows; when the rows buffered over all
    topics pass ``budget_bytes`` (an estimate), the largest buffer is emitted early. Topics the
    log declares but never uses give no chunk. A cut file warns TruncatedMcapWarning at the end.
    """
    if chunk_rows < 1 or budget_bytes < 1:
        raise ValueError("chunk_rows and budget_bytes must be >= 1")
    p = Path(path)
    head = head if head is not None else read_head(p)
    wanted = select_topics(head, topics)
    buffers: dict[str, _TopicBuffer] = {}
    total = 0
    # With every topic wanted, channels a cut file's head missed are taken too.
    for msg in iter_messages(p, list(wanted) if topics is not None else None):
        buf = buffers.get(msg.topic)
        if buf is None:
            if msg.schema_name not in SCHEMA_NAMES:
                continue
            buf = buffers[msg.topic] = _TopicBuffer(p, msg.topic, msg.schema_name, arrays)
        before = buf.nbytes
        buf.add(msg.log_time_ns, msg.data)
        total += buf.nbytes - before
        if len(buf) >= chunk_rows:
            total -= buf.nbytes
            yield buf.take()
        elif total > budget_bytes:
            largest = max(buffers.values(), key=lambda b: b.nbytes)
            total -= largest.nbytes
            yield largest.take()
    for buf in buffers.values():
        if len(buf):
            yield buf.take()


def read_tables(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    arrays: ArrayMode = "drop",
    head: LogHead | None = None,
) -> dict[str, Table]:
    """Whole tables of the given topics (all by default), read in one pass. Every requested
    topic gets a table, empty when it has no message. Holds everything in memory: for big logs
    with scans, stream with :func:`iter_table_chunks` instead."""
    p = Path(path)
    head = head if head is not None else read_head(p)
    wanted = select_topics(head, topics)
    parts: dict[str, list[Table]] = {t: [] for t in wanted}
    for chunk in iter_table_chunks(
        p, list(wanted), arrays=arrays, head=head, budget_bytes=1 << 62, chunk_rows=1 << 16
    ):
        parts.setdefault(chunk.topic, []).append(chunk)
    return {
        t: Table.concat(ps) if ps else Table.empty(t, wanted[t], arrays) for t, ps in parts.items()
    }


# --- export -----------------------------------------------------------------------------------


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
        return pa.list_(pa.float64(), width)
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
) -> ExportResult:
    """Write one file per topic of the log into ``out_dir``, named by :func:`topic_filename`.

    fmt: ``csv`` (arrays as one column per element), ``parquet`` (arrays as fixed-size lists,
    nulls as nulls, a row group per chunk, zstd) or ``npz`` (see :class:`_NpzWriter`). topics:
    the topics to write (default: every snakeform topic the log declares; a topic without
    messages gives an empty file). Streams: memory is bounded by ``budget_bytes`` of buffered
    rows plus one chunk per format writer, whatever the log's size. InputError for an unknown
    format or topic, or a bad log; a cut log is exported up to its last complete chunk, with
    a TruncatedMcapWarning.
    """
    if fmt not in FORMATS:
        raise InputError("--format", "", f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")
    p = Path(path)
    head = read_head(p)
    wanted = select_topics(head, topics)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    writers: dict[str, _ArrowWriter | _NpzWriter] = {}

    def writer(topic: str) -> _ArrowWriter | _NpzWriter:
        w = writers.get(topic)
        if w is None:
            target = out / topic_filename(topic, fmt)
            w = writers[topic] = _NpzWriter(target) if fmt == "npz" else _ArrowWriter(target, fmt)
        return w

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
    return ExportResult(p, out, fmt, tuple(sorted(files, key=lambda f: f.topic)), head.complete)
