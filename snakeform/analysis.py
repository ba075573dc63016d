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
topic, interleaved; the buffered rows of all topics are held under ``budget_bytes`` (32 MiB by
default; the largest buffer is emitted when they grow past it), so memory does not grow with
the log. :func:`export` writes those chunks as they come: CSV through Arrow's incremental CSV
writer, Parquet through ``ParquetWriter`` (a row group per chunk), NPZ through per-column
temporary files that are streamed into the archive at the end (see :class:`_NpzWriter`). A cut
file is read up to its last complete chunk, with a
:class:`~snakeform.recording.TruncatedMcapWarning`. The plots live in :mod:`snakeform.report`.

**Runs.** :class:`Run` opens a log: its metadata (scenario, run, formation, result), the
formation graph, its attachments, and its tables (read on demand, in one pass for several
topics). :func:`follower_series`, :func:`summarize` and :func:`cascade_metrics` compute what
``snakeform report`` writes; :func:`run_metrics` is the one row of a sweep's results.

Bad input (not an MCAP file, no snakeform topic, an unknown topic or format) raises
:class:`~snakeform.errors.InputError` naming the file.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import orjson

from snakeform.errors import InputError
from snakeform.recording import (
    MAGIC,
    iter_messages,
    read_summary_info,
)
from snakeform.schemas import MESSAGE_ENCODING, SCHEMA_NAMES, schema

ArrayMode = Literal["keep", "drop"]
FORMATS = ("csv", "parquet", "npz")
DEFAULT_CHUNK_ROWS = 8192
DEFAULT_BUDGET_BYTES = 32 << 20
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
        return (
            "int" if all(isinstance(v, int) and not isinstance(v, bool) for v in values) else "str"
        )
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
        return dataclasses.replace(self, columns={k: v[mask] for k, v in self.columns.items()})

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


_BLOCK_ROWS = 64


class _RowBlocks:
    """The rows of one array column, written into preallocated (64, width) float64 blocks.

    Converting each message's list straight into a block row avoids one small numpy array per
    row: thousands of 8 kB allocations freed in bulk fragment the heap, and the process would
    keep several times the buffered bytes."""

    def __init__(self, width: int | None):
        self.width = width
        self.blocks: list[np.ndarray] = []
        self.n = 0

    def __len__(self) -> int:
        return self.n

    def append(self, v: Any) -> int:
        """Add a row; returns its bytes. ValueError when its length is not the column's."""
        row = v if isinstance(v, list) else []
        if self.width is None:
            self.width = len(row)
        if len(row) != self.width:
            raise ValueError(f"{len(row)} values where earlier rows had {self.width}")
        i = self.n % _BLOCK_ROWS
        if i == 0:
            self.blocks.append(np.empty((_BLOCK_ROWS, self.width)))
        if self.width:
            self.blocks[-1][i] = row
        self.n += 1
        return 8 * self.width

    def take(self) -> np.ndarray:
        out = np.empty((self.n, self.width or 0))
        for k, block in enumerate(self.blocks):
            rows = min(_BLOCK_ROWS, self.n - k * _BLOCK_ROWS)
            out[k * _BLOCK_ROWS : k * _BLOCK_ROWS + rows] = block[:rows]
        return out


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
        self.values: list[Any] = [
            _RowBlocks(self.width.get(c.name)) if c.kind == "array" else [] for c in self.specs
        ]
        # (getter, output) by kind, so that adding a row branches once per kind.
        by_kind: dict[str, list[tuple[Callable[[Mapping[str, Any]], Any], list[Any]]]] = {}
        for spec, get, out in zip(self.specs, self.getters, self.values, strict=True):
            kind = spec.kind if spec.kind in ("array", "json", "yaw") else "plain"
            by_kind.setdefault(kind, []).append((get, out))
        self._plain = by_kind.get("plain", [])
        self._arrays = by_kind.get("array", [])
        self._array_names = [c.name for c in self.specs if c.kind == "array"]
        self._json = by_kind.get("json", [])
        self._yaw = by_kind.get("yaw", [])
        self.nbytes = 0

    def __len__(self) -> int:
        return len(self.t)

    def _robot_of(self, row: Mapping[str, Any]) -> str | None:
        if self.payload_robot:
            return row.get("robot")
        if self.topic_robot is not None:
            return self.topic_robot
        if self.exploded:
            m = _ROBOT_FRAME.match(str(row.get("child_frame_id", "")))
            return m.group(1) if m else None
        return None

    def add(self, t_ns: int, payload: Mapping[str, Any]) -> None:
        rows = payload.get(self.exploded) if self.exploded else (payload,)
        if not isinstance(rows, list | tuple):
            rows = ()
        for row in rows:
            if not isinstance(row, dict):
                continue
            self.t.append(t_ns)
            self.robot.append(self._robot_of(row))
            for get, out in self._plain:
                out.append(get(row))
            cost = self.scalar_cost
            for (get, out), name in zip(self._arrays, self._array_names, strict=True):
                try:
                    cost += out.append(get(row))
                except (ValueError, TypeError) as exc:
                    raise InputError(
                        self.source,
                        f"{self.topic}: {name}",
                        f"array lengths change between messages ({exc}); export without arrays",
                    ) from None
            for get, out in self._json:
                v = get(row)
                text = None if v is None else orjson.dumps(v).decode()
                cost += 0 if text is None else len(text)
                out.append(text)
            for get, out in self._yaw:
                out.append(quaternion_yaw(get(row)))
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
                out = values.take()
                self.width.setdefault(spec.name, out.shape[1])
                return out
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
                reason = (
                    f"topic {t!r} has schema {head.channels[name]!r}, "
                    "which snakeform cannot tabulate"
                )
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


# --- runs -------------------------------------------------------------------------------------


def _robot_index(name: str) -> int:
    m = re.fullmatch(r"robot_(\d+)", name)
    if m is None:
        raise ValueError(f"not a robot name: {name!r}")
    return int(m.group(1))


class Run:
    """One run's log, opened for analysis.

    Reading the head is cheap; tables are read on demand (:meth:`tables` reads several topics
    in one pass and caches them, without array columns). Works on a cut file: ``complete`` is
    False, ``result`` is None, and each pass over the messages warns TruncatedMcapWarning.
    InputError for a file that is not MCAP or has no snakeform topic.
    """

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        self.head = read_head(self.path)
        self.topics: dict[str, str] = snakeform_topics(self.head)
        self._tables: dict[str, Table] = {}
        self._cache: dict[str, Any] = {}

    # -- metadata --------------------------------------------------------------------------

    @property
    def complete(self) -> bool:
        return self.head.complete

    @property
    def metadata(self) -> Mapping[str, Mapping[str, str]]:
        return self.head.metadata

    @property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario (SI units, radians): each metadata value parsed from JSON."""
        if "scenario" not in self._cache:
            out = {}
            for k, v in self.metadata.get("scenario", {}).items():
                try:
                    out[k] = orjson.loads(v)
                except orjson.JSONDecodeError:
                    raise InputError(self.path, f"metadata.scenario.{k}", "is not JSON") from None
            self._cache["scenario"] = out
        return self._cache["scenario"]

    @property
    def run_info(self) -> Mapping[str, str]:
        """The ``run`` metadata: seed, versions, mode, robots, control_period_s (strings)."""
        return self.metadata.get("run", {})

    @property
    def result(self) -> dict[str, Any] | None:
        """wall_s and sim_s (s) and interrupted (signal number or None); None when the run did
        not finish its log (a cut file)."""
        r = self.metadata.get("result")
        if r is None:
            return None

        def num(key: str) -> float | None:
            try:
                return float(r[key])
            except (KeyError, ValueError):
                return None

        interrupted = r.get("interrupted", "")
        return {
            "wall_s": num("wall_s"),
            "sim_s": num("sim_s"),
            "interrupted": int(interrupted) if interrupted.strip().isdigit() else None,
        }

    @property
    def formation(self):
        """The formation (:class:`snakeform.formation.Formation`) from the ``formation``
        metadata; a chain over the robots found in the topics when the log has none."""
        if "formation" not in self._cache:
            from snakeform.formation import from_edges

            meta = self.metadata.get("formation")
            if meta is not None and meta.get("edges", "").strip():
                edges = []
                for part in meta["edges"].split(";"):
                    try:
                        a, b = (int(x) for x in part.split("->"))
                    except ValueError:
                        raise InputError(
                            self.path, "metadata.formation.edges", f"bad edge {part!r}"
                        ) from None
                    edges.append((a, b))
                f = from_edges(edges, f"{self.path}: metadata.formation")
            else:
                ks = sorted(
                    {_robot_index(m.group(1)) for t in self.topics if (m := _ROBOT_TOPIC.match(t))}
                )
                n = (max(ks) + 1) if ks else 1
                f = from_edges([(k, k + 1) for k in range(n - 1)], str(self.path))
            self._cache["formation"] = f
        return self._cache["formation"]

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(f"robot_{k}" for k in range(self.formation.size))

    @property
    def followers(self) -> tuple[str, ...]:
        return self.robots[1:]

    def predecessor(self, robot: str) -> str | None:
        p = self.formation.predecessor[_robot_index(robot)]
        return None if p is None else f"robot_{p}"

    def successors(self, robot: str) -> tuple[str, ...]:
        return tuple(f"robot_{k}" for k in self.formation.followers_of(_robot_index(robot)))

    @property
    def params(self):
        """The scenario's follower :class:`~snakeform.agents.params.FollowerParams` (the
        paper's values, with a warning, when the log has none). Followers may differ from it
        (siblings get their own alpha_d): see :meth:`params_of`."""
        if "params" not in self._cache:
            from snakeform.agents.params import FollowerParams

            p = _params_from(self.scenario.get("controller"))
            if p is None:
                warnings.warn(
                    f"{self.path}: no controller parameters in the metadata; using the paper's",
                    stacklevel=2,
                )
                p = FollowerParams.paper()
            self._cache["params"] = p
        return self._cache["params"]

    def params_of(self, robot: str):
        """The parameters follower ``robot`` ran with: its entry of the ``controllers``
        metadata, else :attr:`params`."""
        key = f"params:{robot}"
        if key not in self._cache:
            raw = self.metadata.get("controllers", {}).get(robot)
            p = None
            if raw is not None:
                try:
                    p = _params_from(orjson.loads(raw))
                except orjson.JSONDecodeError:
                    p = None
                if p is None:
                    raise InputError(
                        self.path, f"metadata.controllers.{robot}", "not a set of parameters"
                    )
            self._cache[key] = p if p is not None else self.params
        return self._cache[key]

    @property
    def control_period_s(self) -> float:
        """The control period (s): from the run metadata, else the scenario, else 0.03."""
        try:
            return float(self.run_info["control_period_s"])
        except (KeyError, ValueError):
            timing = self.scenario.get("timing") or {}
            value = timing.get("control_period_s") if isinstance(timing, Mapping) else None
            return float(value) if isinstance(value, int | float) else 0.03

    def attachment(self, name: str) -> bytes | None:
        return self.head.attachments.get(name)

    @property
    def world(self):
        """The world (:class:`snakeform.world.WorldSpec`) from the ``world.yaml`` attachment,
        so that a log is self-contained; else from the scenario's world path when that file
        exists; else None."""
        if "world" not in self._cache:
            import yaml

            from snakeform.world import load_world, world_from_mapping

            spec = None
            data = self.attachment("world.yaml")
            if data is not None:
                try:
                    mapping = yaml.safe_load(data.decode("utf-8"))
                except (yaml.YAMLError, UnicodeDecodeError) as exc:
                    raise InputError(
                        self.path, "attachments.world.yaml", f"bad YAML: {exc}"
                    ) from None
                spec = world_from_mapping(mapping, f"{self.path}: world.yaml")
            else:
                ref = self.scenario.get("world")
                if isinstance(ref, str) and Path(ref).is_file():
                    spec = load_world(ref)
            self._cache["world"] = spec
        return self._cache["world"]

    # -- tables ----------------------------------------------------------------------------

    def tables(self, topics: Iterable[str]) -> dict[str, Table]:
        """The whole tables of ``topics`` (arrays dropped), read in one pass for those not yet
        cached. A topic the log does not declare gives an empty table of its schema when the
        name tells the schema (``/robot_K/truth``, ...), else InputError."""
        want = list(dict.fromkeys(topics))
        missing = [t for t in want if t not in self._tables and t in self.topics]
        if missing:
            self._tables.update(read_tables(self.path, missing, arrays="drop", head=self.head))
        out = {}
        for t in want:
            if t not in self._tables:
                schema_name = _schema_by_name(t)
                if schema_name is None:
                    select_topics(self.head, [t])  # raises the unknown-topic error
                self._tables[t] = Table.empty(t, schema_name)
            out[t] = self._tables[t]
        return out

    def table(self, topic: str) -> Table:
        return self.tables([topic])[topic]

    def load(self) -> None:
        """Read every topic the report and the metrics need, in one pass."""
        need = [f"/{r}/truth" for r in self.robots]
        for r in self.followers:
            need += [f"/{r}/controller", f"/{r}/detection", f"/{r}/cmd"]
        need += ["/events/typed", "/robots"]
        self.tables(need)

    @property
    def events(self) -> Table:
        return self.table("/events/typed")

    @property
    def footprint(self) -> tuple[float, float]:
        """Robot (length, width), m: the box of robot_0 in the first ``/robots`` message, else
        :data:`DEFAULT_FOOTPRINT`."""
        if "footprint" not in self._cache:
            fp = DEFAULT_FOOTPRINT
            scene = self.table("/robots")
            if len(scene):
                for ent in orjson.loads(scene["entities"][0] or "[]"):
                    cubes = ent.get("cubes") or []
                    if ent.get("id") == "robot_0" and cubes:
                        size = cubes[0].get("size", {})
                        fp = (float(size.get("x", fp[0])), float(size.get("y", fp[1])))
                        break
            self._cache["footprint"] = fp
        return self._cache["footprint"]

    @property
    def end_time_s(self) -> float:
        """The last log time of the truth topics (s), 0 for an empty log."""
        ends = [
            float(t["time_s"][-1])
            for t in self.tables([f"/{r}/truth" for r in self.robots]).values()
            if len(t)
        ]
        return max(ends, default=0.0)


_SCHEMA_BY_SUFFIX = {
    "truth": "snakeform.RobotTruth",
    "odom": "foxglove.PoseInFrame",
    "scan": "foxglove.LaserScan",
    "cmd": "snakeform.Command",
    "detection": "snakeform.Detection",
    "controller": "snakeform.ControllerDebug",
}
_SCHEMA_BY_TOPIC = {
    "/tf": "foxglove.FrameTransforms",
    "/world": "foxglove.SceneUpdate",
    "/robots": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
    "/events/typed": "snakeform.Event",
}


def _params_from(data: Any):
    """FollowerParams from a mapping of its fields (SI, radians), or None when one is missing."""
    from snakeform.agents.params import FollowerParams

    names = [f.name for f in dataclasses.fields(FollowerParams)]
    if not isinstance(data, Mapping) or not all(
        isinstance(data.get(n), int | float) and not isinstance(data.get(n), bool) for n in names
    ):
        return None
    return FollowerParams(**{n: float(data[n]) for n in names})


def _schema_by_name(topic: str) -> str | None:
    if topic in _SCHEMA_BY_TOPIC:
        return _SCHEMA_BY_TOPIC[topic]
    m = re.fullmatch(r"/robot_\d+/(\w+)", topic)
    return _SCHEMA_BY_SUFFIX.get(m.group(1)) if m else None


def _as_run(run: Run | str | os.PathLike[str]) -> Run:
    return run if isinstance(run, Run) else Run(run)


# --- per-follower series ----------------------------------------------------------------------


@dataclass(frozen=True)
class FollowerSeries:
    """What the report plots for one follower; times in s, lengths in m, angles in rad.

    Truth (``t``): the follower's true pose and body twist at the ticks where its
    predecessor's truth is logged too, and the true rho and alpha of (2) recomputed from the
    two true poses (distance between the reference points; bearing of the predecessor in the
    follower's base_link). Controller (``ctrl_t``): state, region, the measured nearest
    obstacle (rho_o, alpha_o; NaN: none), the measured rho and alpha fed to law (9) (NaN when
    not tracking). Commands (``cmd_t``): the saturated command sent to the drive and the raw one.
    Camera (``det_t``): visible, reason and the measured rho, alpha (NaN when not visible).
    """

    robot: str
    predecessor: str
    t: np.ndarray
    t_ns: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    true_rho: np.ndarray
    true_alpha: np.ndarray
    ctrl_t: np.ndarray
    ctrl_t_ns: np.ndarray
    state: np.ndarray
    region: np.ndarray
    rho_o: np.ndarray
    alpha_o: np.ndarray
    rho: np.ndarray
    alpha: np.ndarray
    cmd_t: np.ndarray
    cmd_v: np.ndarray
    cmd_omega: np.ndarray
    cmd_raw_v: np.ndarray
    cmd_raw_omega: np.ndarray
    det_t: np.ndarray
    visible: np.ndarray
    reason: np.ndarray
    det_rho: np.ndarray
    det_alpha: np.ndarray


def true_rho_alpha(
    xf: np.ndarray, yf: np.ndarray, thf: np.ndarray, xl: np.ndarray, yl: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's (2) from true poses: rho (m) between the follower (xf, yf, heading thf) and
    its leader (xl, yl), and the leader's bearing alpha (rad) in the follower's base_link."""
    dx, dy = xl - xf, yl - yf
    c, s = np.cos(thf), np.sin(thf)
    return np.hypot(dx, dy), np.arctan2(-s * dx + c * dy, c * dx + s * dy)


def follower_series(run: Run, robot: str) -> FollowerSeries:
    """The time series of one follower (see :class:`FollowerSeries`)."""
    pred = run.predecessor(robot)
    if pred is None:
        raise ValueError(f"{robot} is the leader, not a follower")
    tabs = run.tables(
        [f"/{robot}/truth", f"/{pred}/truth", f"/{robot}/controller", f"/{robot}/detection"]
        + [f"/{robot}/cmd"]
    )
    me, lead = tabs[f"/{robot}/truth"], tabs[f"/{pred}/truth"]
    _, i, j = np.intersect1d(
        me["time_ns"], lead["time_ns"], assume_unique=False, return_indices=True
    )
    xf, yf, thf = me["pose_x"][i], me["pose_y"][i], me["pose_theta"][i]
    rho, alpha = true_rho_alpha(xf, yf, thf, lead["pose_x"][j], lead["pose_y"][j])
    ctrl, det, cmd = (
        tabs[f"/{robot}/controller"],
        tabs[f"/{robot}/detection"],
        tabs[f"/{robot}/cmd"],
    )
    return FollowerSeries(
        robot=robot,
        predecessor=pred,
        t=me["time_s"][i],
        t_ns=me["time_ns"][i],
        x=xf,
        y=yf,
        theta=thf,
        v=me["twist_v"][i],
        omega=me["twist_omega"][i],
        true_rho=rho,
        true_alpha=alpha,
        ctrl_t=ctrl["time_s"],
        ctrl_t_ns=ctrl["time_ns"],
        state=ctrl["state"],
        region=ctrl["region"],
        rho_o=ctrl["rho_o"],
        alpha_o=ctrl["alpha_o"],
        rho=ctrl["rho"],
        alpha=ctrl["alpha"],
        cmd_t=cmd["time_s"],
        cmd_v=cmd["saturated_v"],
        cmd_omega=cmd["saturated_omega"],
        cmd_raw_v=cmd["raw_v"],
        cmd_raw_omega=cmd["raw_omega"],
        det_t=det["time_s"],
        visible=det["visible"],
        reason=det["reason"],
        det_rho=det["rho"],
        det_alpha=det["alpha"],
    )


def hold_weights(t: np.ndarray, period_s: float) -> np.ndarray:
    """How long each sample holds (s): until the next sample, and ``period_s`` for the last.
    The time fractions of the summary weight the samples by these."""
    t = np.asarray(t, dtype=float)
    if not len(t):
        return np.zeros(0)
    return np.append(np.diff(t), period_s)


def segments(t: np.ndarray, values: np.ndarray, period_s: float) -> list[tuple[float, float, Any]]:
    """Runs of equal values as (start_s, end_s, value); a sample holds until the next one."""
    out: list[tuple[float, float, Any]] = []
    n = len(t)
    if not n:
        return out
    vals = list(values)
    start = 0
    for k in range(1, n + 1):
        if k == n or vals[k] != vals[start]:
            end = float(t[k]) if k < n else float(t[-1]) + period_s
            out.append((float(t[start]), end, vals[start]))
            start = k
    return out


def _finite_min(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.min()) if len(a) else None


def _finite_max(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.max()) if len(a) else None


def _abs_max(a: np.ndarray) -> float | None:
    return _finite_max(np.abs(np.asarray(a, dtype=float)))


def rectangle_distance(
    px: np.ndarray,
    py: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    yaw: np.ndarray,
    length: float,
    width: float,
) -> np.ndarray:
    """Distance (m) from points (px, py) to rectangles of ``length`` x ``width`` (m) centred at
    (cx, cy) with heading yaw (rad); 0 inside."""
    dx, dy = px - cx, py - cy
    c, s = np.cos(yaw), np.sin(yaw)
    lx, ly = np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)
    return np.hypot(np.maximum(lx - 0.5 * length, 0.0), np.maximum(ly - 0.5 * width, 0.0))


@dataclass(frozen=True)
class Clearance:
    """True clearance of one robot at its truth ticks ``t_ns``, m, from its centre (the truth
    pose's point, base_link's origin): ``static`` to the nearest surface of the world's walls
    and obstacles (WorldGeometry.clearance_many; NaN without a world), ``robots`` to the
    nearest point of any other robot's footprint rectangle (true poses at the same tick,
    predecessor included; inf when alone), ``total`` the smaller of the two. ``lidar_view``
    leaves the predecessor out, as the follower's obstacle returns do while it tracks: the
    true counterpart of the measured rho_o."""

    t_ns: np.ndarray
    static: np.ndarray
    robots: np.ndarray
    total: np.ndarray
    lidar_view: np.ndarray


def clearance(run: Run, robot: str) -> Clearance:
    """The true clearance of ``robot`` over its truth (see :class:`Clearance`)."""
    truths = run.tables([f"/{r}/truth" for r in run.robots])
    me = truths[f"/{robot}/truth"]
    xy = np.column_stack([me["pose_x"], me["pose_y"]])
    world = run.world
    static = world.geometry.clearance_many(xy) if world is not None else np.full(len(me), np.nan)
    length, width = run.footprint
    robots = np.full(len(me), np.inf)
    others = np.full(len(me), np.inf)
    pred = run.predecessor(robot)
    for other in run.robots:
        if other == robot:
            continue
        o = truths[f"/{other}/truth"]
        _, i, j = np.intersect1d(me["time_ns"], o["time_ns"], return_indices=True)
        d = rectangle_distance(
            me["pose_x"][i],
            me["pose_y"][i],
            o["pose_x"][j],
            o["pose_y"][j],
            o["pose_theta"][j],
            length,
            width,
        )
        robots[i] = np.minimum(robots[i], d)
        if other != pred:
            others[i] = np.minimum(others[i], d)
    return Clearance(
        me["time_ns"], static, robots, np.fmin(static, robots), np.fmin(static, others)
    )


# --- events and loss intervals -----------------------------------------------------------------


@dataclass(frozen=True)
class Event:
    """One snakeform.Event: time (s), kind, robot (None: run-wide), states, reason, details."""

    t: float
    kind: str
    robot: str | None
    from_state: str | None
    to_state: str | None
    reason: str
    details: Mapping[str, Any]


def events(run: Run) -> tuple[Event, ...]:
    tab = run.events
    out = []
    for k in range(len(tab)):
        details = tab["details"][k]
        out.append(
            Event(
                float(tab["time_s"][k]),
                str(tab["kind"][k]),
                tab["robot"][k],
                tab["from_state"][k],
                tab["to_state"][k],
                tab["reason"][k] or "",
                orjson.loads(details) if details else {},
            )
        )
    return tuple(out)


def collisions_of(evs: Iterable[Event], robot: str) -> list[Event]:
    """Collision events involving ``robot``: reported by it, or by another robot that touched
    it (``details.other``); a robot-robot contact is logged once, by the higher index."""
    return [
        e
        for e in evs
        if e.kind == "collision" and (e.robot == robot or e.details.get("other") == robot)
    ]


@dataclass(frozen=True)
class LossInterval:
    """One loss of the leader by a follower: from its leader_lost event (start_s) to its
    leader_reacquired event (end_s; None when the log ends first). cause: the reason of the
    last camera frame at or before the loss that did not see the leader ("" when none was
    logged). reasons: (reason, count) of every camera frame after the last frame that saw the
    leader before the loss, up to the end; states: the controller states visited during the
    loss, in order; gave_up: a gave_up event fell inside it."""

    robot: str
    start_s: float
    end_s: float | None
    cause: str
    reasons: tuple[tuple[str, int], ...]
    states: tuple[str, ...]
    gave_up: bool

    @property
    def duration_s(self) -> float | None:
        return None if self.end_s is None else self.end_s - self.start_s

    @property
    def recovered(self) -> bool:
        return self.end_s is not None

    def to_dict(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "duration_s": self.duration_s,
            "cause": self.cause,
            "reasons": dict(self.reasons),
            "states": list(self.states),
            "gave_up": self.gave_up,
        }


def loss_intervals(run: Run) -> dict[str, tuple[LossInterval, ...]]:
    """Every follower's loss intervals, from its leader_lost / leader_reacquired events, with
    their causes from its camera frames and controller states (see :class:`LossInterval`)."""
    evs = events(run)
    out: dict[str, tuple[LossInterval, ...]] = {}
    for robot in run.followers:
        tabs = run.tables([f"/{robot}/detection", f"/{robot}/controller"])
        det, ctrl = tabs[f"/{robot}/detection"], tabs[f"/{robot}/controller"]
        spans: list[list[Any]] = []  # [start, end, gave_up]
        for e in evs:
            if e.robot != robot:
                continue
            if e.kind == "leader_lost" and (not spans or spans[-1][1] is not None):
                spans.append([e.t, None, False])
            elif e.kind == "leader_reacquired" and spans and spans[-1][1] is None:
                spans[-1][1] = e.t
            elif e.kind == "gave_up" and spans and spans[-1][1] is None:
                spans[-1][2] = True
        dt, dvis, dreason = det["time_s"], det["visible"], det["reason"]
        ct, cstate = ctrl["time_s"], ctrl["state"]
        intervals = []
        for start, end, gave_up in spans:
            stop = math.inf if end is None else end
            seen = np.flatnonzero(dvis & (dt < start))
            after = dt[seen[-1]] if len(seen) else -math.inf
            missed = np.flatnonzero(~dvis & (dt <= start))
            cause = str(dreason[missed[-1]]) if len(missed) else ""
            inside = (dt > after) & (dt < stop)
            reasons: dict[str, int] = {}
            for r in dreason[inside]:
                reasons[str(r)] = reasons.get(str(r), 0) + 1
            in_ctrl = (ct >= start) & (ct < stop)
            states = tuple(dict.fromkeys(str(s) for s in cstate[in_ctrl]))
            intervals.append(
                LossInterval(
                    robot, start, end, cause, tuple(sorted(reasons.items())), states, gave_up
                )
            )
        out[robot] = tuple(intervals)
    return out


# --- the report's summary ---------------------------------------------------------------------


@dataclass(frozen=True)
class TailStats:
    """True rho (m) and alpha (rad) over the last ``window_s`` of a follower's truth
    (``t_start_s`` to ``t_end_s``), on the ticks with no measured obstacle within rho_o_sen
    (controller rho_o null or > rho_o_sen); ``samples`` of them (None values when 0)."""

    window_s: float
    t_start_s: float | None
    t_end_s: float | None
    samples: int
    rho_min: float | None
    rho_max: float | None
    alpha_min: float | None
    alpha_max: float | None


@dataclass(frozen=True)
class FollowerSummary:
    """The summary.json figures of one follower. Units: s, m, m/s, rad, rad/s.

    collisions: collision events involving it (see :func:`collisions_of`). min_rho_o: the
    least measured obstacle distance (controller rho_o; None if no obstacle was ever seen).
    min_clearance: the least TRUE clearance (see :class:`Clearance`: centre to the nearest
    surface of a wall, an obstacle or another robot's footprint), with its two parts
    min_clearance_static and min_clearance_robots. max_abs_v, max_abs_omega: of the saturated
    command sent to the drive (``/robot_K/cmd``); *_raw: before saturation; *_measured: of
    the true body twist. loss_events: leader_lost events; recovered: losses ended by a
    leader_reacquired; gave_up: gave_up events. reacquire_time_*: over the recovered losses
    (None without any). acquired_s: when it first saw its predecessor (the first controller
    sample out of state acquiring; None if it never did). tracking_fraction: time in state
    tracking / duration (controller
    samples weighted by :func:`hold_weights`); constraint_fraction: time with the true rho and
    alpha inside (4) / duration (truth samples, likewise). duration_s: of its truth.
    """

    robot: str
    predecessor: str
    collisions: int
    min_rho_o: float | None
    min_clearance: float | None
    min_clearance_static: float | None
    min_clearance_robots: float | None
    max_abs_v: float | None
    max_abs_omega: float | None
    max_abs_v_raw: float | None
    max_abs_omega_raw: float | None
    max_abs_v_measured: float | None
    max_abs_omega_measured: float | None
    loss_events: int
    recovered: int
    gave_up: int
    reacquire_time_mean_s: float | None
    reacquire_time_max_s: float | None
    acquired_s: float | None
    tracking_fraction: float | None
    constraint_fraction: float | None
    duration_s: float
    tail: TailStats


def tail_stats(s: FollowerSeries, params, window_s: float = 20.0) -> TailStats:
    """See :class:`TailStats`."""
    if not window_s > 0:
        raise ValueError(f"window_s must be > 0, got {window_s}")
    if not len(s.t):
        return TailStats(window_s, None, None, 0, None, None, None, None)
    t_end = float(s.t[-1])
    t_start = max(float(s.t[0]), t_end - window_s)
    in_window = s.t >= t_end - window_s
    k = np.searchsorted(s.ctrl_t_ns, s.t_ns)
    has_ctrl = k < len(s.ctrl_t_ns)
    has_ctrl[has_ctrl] = s.ctrl_t_ns[k[has_ctrl]] == s.t_ns[has_ctrl]
    rho_o = np.full(len(s.t), np.nan)
    rho_o[has_ctrl] = s.rho_o[k[has_ctrl]]
    clear = has_ctrl & ~(rho_o <= params.rho_o_sen)  # NaN (no obstacle) counts as clear
    sel = in_window & clear
    n = int(sel.sum())
    if not n:
        return TailStats(window_s, t_start, t_end, 0, None, None, None, None)
    r, a = s.true_rho[sel], s.true_alpha[sel]
    return TailStats(
        window_s, t_start, t_end, n, float(r.min()), float(r.max()), float(a.min()), float(a.max())
    )


def follower_summary(
    run: Run, robot: str, window_s: float = 20.0, intervals: Sequence[LossInterval] | None = None
) -> FollowerSummary:
    """The summary.json figures of one follower (see :class:`FollowerSummary`)."""
    from snakeform.agents.params import within_constraints

    p = run.params_of(robot)
    s = follower_series(run, robot)
    evs = events(run)
    if intervals is None:
        intervals = loss_intervals(run)[robot]
    done = [iv.duration_s for iv in intervals if iv.duration_s is not None]
    period = run.control_period_s
    w_ctrl = hold_weights(s.ctrl_t, period)
    w_truth = hold_weights(s.t, period)
    inside = np.array(
        [within_constraints(r, a, p) for r, a in zip(s.true_rho, s.true_alpha, strict=True)],
        dtype=bool,
    )
    cl = clearance(run, robot)
    acquired = np.flatnonzero(s.state != "acquiring")
    return FollowerSummary(
        robot=robot,
        predecessor=s.predecessor,
        collisions=len(collisions_of(evs, robot)),
        min_rho_o=_finite_min(s.rho_o),
        min_clearance=_finite_min(cl.total),
        min_clearance_static=_finite_min(cl.static),
        min_clearance_robots=_finite_min(cl.robots),
        max_abs_v=_abs_max(s.cmd_v),
        max_abs_omega=_abs_max(s.cmd_omega),
        max_abs_v_raw=_abs_max(s.cmd_raw_v),
        max_abs_omega_raw=_abs_max(s.cmd_raw_omega),
        max_abs_v_measured=_abs_max(s.v),
        max_abs_omega_measured=_abs_max(s.omega),
        loss_events=len(intervals),
        recovered=len(done),
        gave_up=sum(1 for e in evs if e.kind == "gave_up" and e.robot == robot),
        reacquire_time_mean_s=float(np.mean(done)) if done else None,
        reacquire_time_max_s=float(np.max(done)) if done else None,
        acquired_s=float(s.ctrl_t[acquired[0]]) if len(acquired) else None,
        tracking_fraction=float(w_ctrl[s.state == "tracking"].sum() / w_ctrl.sum())
        if len(w_ctrl)
        else None,
        constraint_fraction=float(w_truth[inside].sum() / w_truth.sum()) if len(w_truth) else None,
        duration_s=float(w_truth.sum()),
        tail=tail_stats(s, p, window_s),
    )


# --- cascades ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cascade:
    """A cascade of leader losses. It starts with the loss ``root`` (of follower root.robot)
    and takes in every loss of a follower whose predecessor's loss, already in the cascade,
    was still on or had ended at most W seconds before it began. robots: the followers
    reached, in the order their losses began; depth: how many (the cascade depth); levels:
    the longest line of successive followers in it (equal to depth in a chain)."""

    root: LossInterval
    intervals: tuple[LossInterval, ...]
    robots: tuple[str, ...]
    depth: int
    levels: int

    @property
    def start_s(self) -> float:
        return self.root.start_s

    def to_dict(self) -> dict[str, Any]:
        return {
            "root": self.root.robot,
            "start_s": self.start_s,
            "robots": list(self.robots),
            "depth": self.depth,
            "levels": self.levels,
        }


def find_cascades(
    intervals: Mapping[str, Sequence[LossInterval]],
    predecessor: Callable[[str], str | None],
    window_s: float = 5.0,
) -> tuple[Cascade, ...]:
    """Group loss intervals into cascades (see :class:`Cascade`).

    A loss B of follower j joins the loss A of its predecessor k when
    ``A.start <= B.start <= A.end + window_s`` (A.end = inf while A is on); with several such
    losses of k, the latest-starting one. A loss that joins none starts a cascade. Cascades are
    returned by start time.
    """
    if not window_s >= 0:
        raise ValueError(f"window_s must be >= 0, got {window_s}")
    parent: dict[int, int] = {}
    flat = [iv for ivs in intervals.values() for iv in ivs]
    index = {id(iv): n for n, iv in enumerate(flat)}
    for n, b in enumerate(flat):
        k = predecessor(b.robot)
        best = None
        for a in intervals.get(k, ()) if k is not None else ():
            end = math.inf if a.end_s is None else a.end_s
            if a.start_s <= b.start_s <= end + window_s and (
                best is None or a.start_s > best.start_s
            ):
                best = a
        if best is not None:
            parent[n] = index[id(best)]
    children: dict[int, list[int]] = {}
    for c, p in parent.items():
        children.setdefault(p, []).append(c)
    out = []
    for n, iv in enumerate(flat):
        if n in parent:
            continue
        members, levels, stack = [], 0, [(n, 1)]
        while stack:
            m, level = stack.pop()
            members.append(flat[m])
            levels = max(levels, level)
            stack += [(c, level + 1) for c in children.get(m, ())]
        members.sort(key=lambda x: (x.start_s, x.robot))
        robots = tuple(dict.fromkeys(x.robot for x in members))
        out.append(Cascade(iv, tuple(members), robots, len(robots), levels))
    out.sort(key=lambda c: (c.start_s, c.root.robot))
    return tuple(out)


@dataclass(frozen=True)
class CascadeMetrics:
    """Per-run leader-loss figures (issue 7). window_s: W, s. cascades and depth_counts (depth
    -> number of cascades); max_depth: 0 without losses. all_tracking_after_s: from the start
    of the last loss until every follower is tracking again (no loss on); 0.0 without losses,
    None when the log ends first. survived: every follower is tracking at the end of the log
    (its last controller state; a follower without any is not) and no collision happened.
    collisions: every collision event of the run; gave_up: gave_up events; loss_events;
    recovered; mean_reacquire_s / max_reacquire_s: over recovered losses (None without any).
    end_states: each follower's last controller state."""

    window_s: float
    intervals: Mapping[str, tuple[LossInterval, ...]]
    cascades: tuple[Cascade, ...]
    max_depth: int
    depth_counts: Mapping[int, int]
    all_tracking_after_s: float | None
    survived: bool
    collisions: int
    gave_up: int
    loss_events: int
    recovered: int
    mean_reacquire_s: float | None
    max_reacquire_s: float | None
    end_states: Mapping[str, str | None]

    def to_dict(self) -> dict[str, Any]:
        return {
            "window_s": self.window_s,
            "max_depth": self.max_depth,
            "depth_counts": {str(k): v for k, v in sorted(self.depth_counts.items())},
            "all_tracking_after_s": self.all_tracking_after_s,
            "survived": self.survived,
            "collisions": self.collisions,
            "gave_up": self.gave_up,
            "loss_events": self.loss_events,
            "recovered": self.recovered,
            "mean_reacquire_s": self.mean_reacquire_s,
            "max_reacquire_s": self.max_reacquire_s,
            "end_states": dict(self.end_states),
            "cascades": [c.to_dict() for c in self.cascades],
        }


def cascade_metrics(
    run: Run | str | os.PathLike[str],
    window_s: float = 5.0,
    intervals: Mapping[str, Sequence[LossInterval]] | None = None,
) -> CascadeMetrics:
    """The cascade figures of a run (see :class:`CascadeMetrics`)."""
    run = _as_run(run)
    if intervals is None:
        intervals = loss_intervals(run)
    intervals = {k: tuple(v) for k, v in intervals.items()}
    cascades = find_cascades(intervals, run.predecessor, window_s)
    depth_counts: dict[int, int] = {}
    for c in cascades:
        depth_counts[c.depth] = depth_counts.get(c.depth, 0) + 1
    flat = [iv for ivs in intervals.values() for iv in ivs]
    if not flat:
        after: float | None = 0.0
    elif any(iv.end_s is None for iv in flat):
        after = None
    else:
        last = max(iv.start_s for iv in flat)
        after = max(iv.end_s for iv in flat) - last  # type: ignore[type-var]
    end_states: dict[str, str | None] = {}
    for r in run.followers:
        ctrl = run.table(f"/{r}/controller")
        end_states[r] = str(ctrl["state"][-1]) if len(ctrl) else None
    evs = events(run)
    n_coll = sum(1 for e in evs if e.kind == "collision")
    tracking_at_end = all(st == "tracking" for st in end_states.values())
    done = [iv.duration_s for iv in flat if iv.duration_s is not None]
    return CascadeMetrics(
        window_s=window_s,
        intervals=intervals,
        cascades=cascades,
        max_depth=max((c.depth for c in cascades), default=0),
        depth_counts=depth_counts,
        all_tracking_after_s=after,
        survived=bool(tracking_at_end and n_coll == 0),
        collisions=n_coll,
        gave_up=sum(1 for e in evs if e.kind == "gave_up"),
        loss_events=len(flat),
        recovered=len(done),
        mean_reacquire_s=float(np.mean(done)) if done else None,
        max_reacquire_s=float(np.max(done)) if done else None,
        end_states=end_states,
    )


METRIC_COLUMNS = (
    "collisions",
    "loss_events",
    "max_cascade_depth",
    "mean_reacquire_s",
    "survived",
    "gave_up",
)


def run_metrics(path: str | os.PathLike[str], window_s: float = 5.0) -> dict[str, Any]:
    """One row of a sweep's results, computed from a run's log.

    The sweep's metric columns (:data:`METRIC_COLUMNS`): collisions (int, every collision
    event), loss_events (int), max_cascade_depth (int, with cascade window W = ``window_s``,
    s), mean_reacquire_s (float s or None), survived (bool), gave_up (int). Extras, all scalars:
    followers (int), recovered (int), max_reacquire_s (float or None), cascades (int),
    cascade_depth_counts (JSON text, depth -> count), all_tracking_after_s (float or None),
    sim_s (float, s: the last log time of the topics read, i.e. the last control tick),
    log_complete (bool: the log has its footer).
    """
    run = Run(path)
    run.tables(
        ["/events/typed"]
        + [f"/{r}/{kind}" for r in run.followers for kind in ("controller", "detection")]
    )
    m = cascade_metrics(run, window_s)
    row = {
        "collisions": m.collisions,
        "loss_events": m.loss_events,
        "max_cascade_depth": m.max_depth,
        "mean_reacquire_s": m.mean_reacquire_s,
        "survived": m.survived,
        "gave_up": m.gave_up,
        "followers": len(run.followers),
        "recovered": m.recovered,
        "max_reacquire_s": m.max_reacquire_s,
        "cascades": len(m.cascades),
        "cascade_depth_counts": orjson.dumps(
            {str(k): v for k, v in sorted(m.depth_counts.items())}
        ).decode(),
        "all_tracking_after_s": m.all_tracking_after_s,
        "sim_s": _last_time(run),
        "log_complete": run.complete,
    }
    return row


def _last_time(run: Run) -> float:
    ends = [float(t["time_s"][-1]) for t in run._tables.values() if len(t)]
    return max(ends, default=0.0)


# --- the whole summary ------------------------------------------------------------------------


def _jsonable(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


@dataclass(frozen=True)
class RunSummary:
    """What summary.json holds: ``run`` (the log and the run's metadata), ``wall_s``,
    ``bounds`` (robot -> the constraints, ultimate bounds and input bounds it ran with, as
    drawn on the plots),
    ``followers`` (robot -> :class:`FollowerSummary`), ``cascades`` (:class:`CascadeMetrics`)
    and ``loss_intervals`` (robot -> list)."""

    run: Mapping[str, Any]
    wall_s: float | None
    bounds: Mapping[str, Mapping[str, float]]
    followers: Mapping[str, FollowerSummary]
    cascades: CascadeMetrics

    def to_dict(self) -> dict[str, Any]:
        return {
            "run": _jsonable(self.run),
            "wall_s": _jsonable(self.wall_s),
            "bounds": _jsonable(self.bounds),
            "followers": {k: _jsonable(v) for k, v in self.followers.items()},
            "cascades": _jsonable(self.cascades.to_dict()),
            "loss_intervals": {
                r: [iv.to_dict() for iv in ivs] for r, ivs in self.cascades.intervals.items()
            },
        }


def bounds(params) -> dict[str, float]:
    """The lines the report draws: constraints (4), ultimate bounds (Theorem 1), the obstacle
    distances and the input bounds (6). m, rad, m/s, rad/s."""
    from snakeform.agents.params import ultimate_bounds

    rho_lo, rho_hi, alpha_lo, alpha_hi = ultimate_bounds(params)
    return {
        "rho_min": params.rho_min,
        "rho_max": params.rho_max,
        "alpha_min": params.alpha_min,
        "alpha_max": params.alpha_max,
        "rho_d": params.rho_d,
        "alpha_d": params.alpha_d,
        "rho_ultimate_lo": rho_lo,
        "rho_ultimate_hi": rho_hi,
        "alpha_ultimate_lo": alpha_lo,
        "alpha_ultimate_hi": alpha_hi,
        "rho_o_safe": params.rho_o_safe,
        "rho_o_sen": params.rho_o_sen,
        "alpha_od": params.alpha_od,
        "v_max": params.v_max,
        "omega_max": params.omega_max,
    }


def run_info(run: Run) -> dict[str, Any]:
    """The run's metadata as the summary reports it."""
    sc = run.scenario
    info = dict(run.run_info)
    result = run.result or {}
    return {
        "log": str(run.path),
        "complete": run.complete,
        "scenario": sc.get("name"),
        "world": sc.get("world"),
        "seed": int(info["seed"]) if str(info.get("seed", "")).isdigit() else sc.get("seed"),
        "mode": info.get("mode", sc.get("mode")),
        "recovery": sc.get("recovery"),
        "duration_s": sc.get("duration_s"),
        "robots": len(run.robots),
        "formation": dict(run.metadata.get("formation", {})),
        "control_period_s": run.control_period_s,
        "versions": {
            k: info[k]
            for k in ("snakeform_version", "pybullet_version", "python_version")
            if k in info
        },
        "sim_s": result.get("sim_s"),
        "wall_s": result.get("wall_s"),
        "interrupted": result.get("interrupted"),
        "log_end_s": run.end_time_s,
    }


def summarize(
    run: Run | str | os.PathLike[str], window_s: float = 20.0, cascade_window_s: float = 5.0
) -> RunSummary:
    """Everything summary.json reports, for every follower (see :class:`RunSummary`)."""
    run = _as_run(run)
    run.load()
    intervals = loss_intervals(run)
    followers = {r: follower_summary(run, r, window_s, intervals[r]) for r in run.followers}
    info = run_info(run)
    return RunSummary(
        run=info,
        wall_s=info["wall_s"],
        bounds={r: bounds(run.params_of(r)) for r in run.followers},
        followers=followers,
        cascades=cascade_metrics(run, cascade_window_s, intervals),
    )
