"""A log's topics as flat tables: one row per message (``/tf``: one row per transform).

The columns, in order: ``time_s`` (float64, s: the message's log time, which is simulated
time; the message ``timestamp`` equals it by the log's convention, so timestamps are not
repeated), ``time_ns`` (int64, ns: the same log time, exact, for joining topics tick by tick),
``robot`` (str or None: the payload's ``robot`` field when its schema has one, else ``robot_K``
from the topic name ``/robot_K/...``, else (``/tf``) the prefix of the child frame
``robot_K/...``; None for run-wide messages), then the payload's fields as
:mod:`snakeform.analysis.columns` flattens them. The columns come from the JSON schema of the
channel, never from the data, so every chunk of a topic has the same columns whatever its
messages hold. A topic whose number arrays change length from message to message cannot keep
its arrays (InputError: drop them).

**Streaming.** :func:`iter_table_chunks` reads a log once, in file order, through
:func:`snakeform.log.reader.iter_messages`, and yields tables of at most ``chunk_rows`` rows per
topic, interleaved; the buffered rows of all topics are held under ``budget_bytes`` (32 MiB by
default; the largest buffer is emitted when they grow past it), so memory does not grow with
the log. A cut file is read up to its last complete chunk, with a
:class:`~snakeform.log.reader.TruncatedMcapWarning`.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from snakeform.analysis.columns import (
    EXPLODED,
    ArrayMode,
    ColumnSpec,
    columns_for,
    getter,
    quaternion_yaw,
)
from snakeform.errors import InputError
from snakeform.log import metadata as md
from snakeform.log.reader import McapInfo, iter_messages, read_summary_info
from snakeform.log.salvage import LostSpan
from snakeform.log.schemas.catalogue import SCHEMA_NAMES, schema
from snakeform.log.topics import robot_of_topic

DEFAULT_CHUNK_ROWS = 8192
DEFAULT_BUDGET_BYTES = 32 << 20
_ROBOT_FRAME = re.compile(r"^(robot_\d+)/")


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
        self.exploded = EXPLODED.get(schema_name, (None,))[0]
        self.payload_robot = "robot" in schema(
            EXPLODED[schema_name][1] if self.exploded else schema_name
        ).get("properties", {})
        self.topic_robot = robot_of_topic(topic)
        self.getters = [getter(c.path) for c in self.specs]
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


def snakeform_topics(head: McapInfo) -> dict[str, str]:
    """Topic -> schema of the channels snakeform can tabulate; InputError when the log has no
    snakeform topic (no channel with a ``snakeform.*`` schema)."""
    channels = head.decodable_topics()
    topics = {t: s for t, s in channels.items() if s in SCHEMA_NAMES}
    if not any(s.startswith("snakeform.") for s in topics.values()):
        # every channel, those it cannot decode too (a foreign log's cdr ones said "none")
        found = (
            ", ".join(
                sorted(
                    f"{c.topic} ({c.message_encoding} {c.schema_name})".replace(" )", ")")
                    for c in head.channels
                )
            )
            or "no channels"
        )
        if not head.channels and not head.complete:  # a run's log, cut before its channels
            raise InputError(head.path, "", "cut before its channels: nothing to read")
        raise InputError(
            head.path, "", f"not a snakeform log: no snakeform.* topic (found: {found})"
        )
    return topics


def _robot_in(robot: str | None, topics: Iterable[str]) -> bool:
    """Whether robot (a name, or None for no robot) has a topic among topics."""
    return robot is not None and any(robot_of_topic(t) == robot for t in topics)


def select_topics(head: McapInfo, topics: Iterable[str] | None) -> dict[str, str]:
    """The requested topics (all tabulable ones for None) with their schemas.

    A name may omit the leading slash. InputError for a topic the log does not have."""
    known = snakeform_topics(head)
    if topics is None:
        return known
    channels = head.decodable_topics()
    out: dict[str, str] = {}
    for t in topics:
        name = t if t.startswith("/") else "/" + t
        if name not in known:
            if name in channels:
                reason = (
                    f"topic {t!r} has schema {channels[name]!r}, which snakeform cannot tabulate"
                )
            elif name.endswith("/scan") and _robot_in(robot_of_topic(name), known):
                rate = head.metadata.get(md.RUN, {}).get("scan_rate_hz")
                why = "its run logged no scans (--scan-rate 0)" if rate == "0.0" else "no scans"
                reason = f"topic {t!r} is not in this log: {why}"
            else:
                listed = ", ".join(sorted(known))
                reason = f"unknown topic {t!r} (the log has: {listed})"
            raise InputError(head.path, "topics", reason)
        out[name] = known[name]
    return out


def iter_table_chunks(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    arrays: ArrayMode = "keep",
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    budget_bytes: int = DEFAULT_BUDGET_BYTES,
    head: McapInfo | None = None,
    lost: list[LostSpan] | None = None,
) -> Iterator[Table]:
    """Stream the tables of a log as chunks, in one pass over the file.

    Each yielded :class:`Table` holds consecutive rows of one topic; the chunks of different
    topics interleave, and concatenating one topic's chunks in order gives its whole table. A
    topic's chunk is emitted when it reaches ``chunk_rows`` rows; when the rows buffered over all
    topics pass ``budget_bytes`` (an estimate), the largest buffer is emitted early. Topics the
    log declares but never uses give no chunk. A cut file warns TruncatedMcapWarning at the end.
    ``lost``: a list the spans of the damaged chunks skipped are added to (``iter_messages``).
    """
    if chunk_rows < 1 or budget_bytes < 1:
        raise ValueError("chunk_rows and budget_bytes must be >= 1")
    p = Path(path)
    head = head if head is not None else read_summary_info(p, scan_cut=False)
    wanted = select_topics(head, topics)
    buffers: dict[str, _TopicBuffer] = {}
    total = 0
    # With every topic wanted, channels a cut file's head missed are taken too.
    for msg in iter_messages(p, list(wanted) if topics is not None else None, lost=lost):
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
    head: McapInfo | None = None,
    lost: list[LostSpan] | None = None,
) -> dict[str, Table]:
    """Whole tables of the given topics (all by default), read in one pass. Every requested
    topic gets a table, empty when it has no message. Holds everything in memory: for big logs
    with scans, stream with :func:`iter_table_chunks` instead. ``lost``: as there."""
    p = Path(path)
    head = head if head is not None else read_summary_info(p, scan_cut=False)
    wanted = select_topics(head, topics)
    parts: dict[str, list[Table]] = {t: [] for t in wanted}
    for chunk in iter_table_chunks(
        p,
        list(wanted),
        arrays=arrays,
        head=head,
        budget_bytes=1 << 62,
        chunk_rows=1 << 16,
        lost=lost,
    ):
        parts.setdefault(chunk.topic, []).append(chunk)
    return {
        t: Table.concat(ps) if ps else Table.empty(t, wanted[t], arrays) for t, ps in parts.items()
    }
