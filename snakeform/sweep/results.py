"""A sweep's results: one row per run, the append-only journal and the csv/parquet tables.

Columns of a row: ``run_id``, ``seed``, one column per axis, the metrics of
:func:`snakeform.analysis.run_metrics` (:data:`METRICS`, then its extra scalars sorted by name),
``wall_s`` (s, the run's wall time), ``cpu_s`` (s, the CPU time its worker process spent on
it), ``status`` (``ok`` or ``failed``) and ``error`` (one line, or empty).

Two metrics are derived from a row's own columns (:func:`derived_metrics`), so that rows
journaled before they existed get them too when a sweep resumes or re-summarises; and a third
is mended there, ``all_tracking_after_s``, which older rows gave as 0.0 for a run without losses.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import orjson

from snakeform.analysis.events import GEOMETRIC_CAUSES
from snakeform.sweep.spec import RunSpec

METRICS: tuple[tuple[str, type], ...] = (
    ("collisions", int),
    ("loss_events", int),
    ("max_cascade_depth", int),
    ("mean_reacquire_s", float),
    ("survived", bool),
    ("gave_up", int),
)
METRIC_NAMES = tuple(name for name, _ in METRICS)
ROW_HEAD = ("run_id", "seed")
ROW_TAIL = ("wall_s", "cpu_s", "status", "error")
JOURNAL = "results.jsonl"


def one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or "(no message)"
    return f"{type(e).__name__}: {text}"


def plain_scalar(value: Any) -> Any:
    """A value as a table cell holds it: a scalar as it is (a non-finite float as None), any
    other value (a list axis's, as formation.edges) as its compact JSON text."""
    if value is None or isinstance(value, bool | int | float | str):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        return value
    if hasattr(value, "item"):  # numpy scalars
        return plain_scalar(value.item())
    return orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def metric_values(m: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, kind in METRICS:
        if name not in m:
            raise KeyError(f"run_metrics returned no {name!r}")
        v = plain_scalar(m[name])
        out[name] = None if v is None else kind(v)
    for name in sorted(m):
        if name not in out and name not in ROW_HEAD + ROW_TAIL and "." not in name:
            out[name] = plain_scalar(m[name])
    out.update(derived_metrics(out))
    return out


def derived_metrics(row: Mapping[str, Any]) -> dict[str, int | None]:
    """``geometric_losses``: the losses whose cause is geometric (out of view, out of range,
    occluded: the ones a predecessor's own reaction can cause); ``open_losses``: the losses no
    reacquisition ended before the run's end (``loss_events - recovered``: followers given up
    for good or still looking at the end). None for a row without the columns they need. And
    ``all_tracking_after_s`` None for a run without losses: journals written before it was
    None there hold 0.0, which would pull a resumed sweep's means down."""
    causes = row.get("loss_causes")
    if isinstance(causes, str):
        causes = orjson.loads(causes)
    geometric = (
        sum(int(n) for c, n in causes.items() if c in GEOMETRIC_CAUSES)
        if isinstance(causes, Mapping)
        else None
    )
    losses, recovered = row.get("loss_events"), row.get("recovered")
    is_open = None if losses is None or recovered is None else int(losses) - int(recovered)
    out: dict[str, int | None] = {"geometric_losses": geometric, "open_losses": is_open}
    if losses is not None and int(losses) == 0:
        out["all_tracking_after_s"] = None
    return out


def base_row(spec: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": spec.run_id, "seed": spec.seed}
    row.update({axis: value for axis, value in spec.axes})
    return row


def failed_row(
    spec: RunSpec, error: str, wall_s: float | None = None, cpu_s: float | None = None
) -> dict[str, Any]:
    """The row of a run that did not produce metrics."""
    row = base_row(spec)
    row.update({name: None for name in METRIC_NAMES})
    row.update({"wall_s": wall_s, "cpu_s": cpu_s, "status": "failed", "error": error})
    return row


def read_journal(path: str | Path) -> dict[str, dict[str, Any]]:
    """The latest journal line of each run_id; unreadable lines (a cut last line, or a
    finished run's metrics that do not parse) are skipped, so a resume runs them again."""
    out: dict[str, dict[str, Any]] = {}
    p = Path(path)
    if not p.is_file():
        return out
    with p.open("rb") as fh:
        for line in fh:
            try:
                row = orjson.loads(line)
            except orjson.JSONDecodeError:
                continue
            if isinstance(row, dict) and isinstance(row.get("run_id"), str):
                if row.get("status") == "ok":
                    try:
                        row.update(derived_metrics(row))
                    except (TypeError, ValueError):  # orjson's decode error is a ValueError
                        continue
                out[row["run_id"]] = row
    return out


class Journal:
    """The append-only results.jsonl of a sweep; each finished run is one line, flushed."""

    def __init__(self, path: Path):
        self.path = path
        needs_newline = path.is_file() and path.stat().st_size > 0
        if needs_newline:
            with path.open("rb") as fh:
                fh.seek(-1, os.SEEK_END)
                needs_newline = fh.read(1) != b"\n"
        self._fh = path.open("ab")
        if needs_newline:  # a cut last line stays unreadable, on its own
            self._fh.write(b"\n")

    def append(self, row: Mapping[str, Any]) -> None:
        self._fh.write(orjson.dumps(dict(row)) + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def columns_of(rows: Iterable[Mapping[str, Any]], axes: Sequence[str]) -> list[str]:
    """run_id, seed, the axes, the contract metrics, any extra metrics (sorted), then wall_s,
    cpu_s, status and error."""
    fixed = set(ROW_HEAD) | set(axes) | set(METRIC_NAMES) | set(ROW_TAIL)
    extra = sorted({k for r in rows for k in r if k not in fixed})
    return [*ROW_HEAD, *axes, *METRIC_NAMES, *extra, *ROW_TAIL]


def _cell(value: Any) -> Any:
    if isinstance(value, list | dict | tuple):
        return orjson.dumps(value).decode()
    return value


def _atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def write_tables(rows: Sequence[Mapping[str, Any]], axes: Sequence[str], out_dir: Path) -> None:
    """Write results.csv and results.parquet (atomically) with one row per run."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = columns_of(rows, axes)
    cells = [[_cell(r.get(c)) for c in cols] for r in rows]

    def write_csv(p: Path) -> None:
        with p.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for line in cells:
                w.writerow(["" if v is None else v for v in line])

    types = {"run_id": pa.string(), "seed": pa.int64()}
    types.update({"wall_s": pa.float64(), "cpu_s": pa.float64()})
    types.update({"status": pa.string(), "error": pa.string()})
    types.update(
        {n: {int: pa.int64(), float: pa.float64(), bool: pa.bool_()}[k] for n, k in METRICS}
    )
    arrays = []
    for i, c in enumerate(cols):
        values = [line[i] for line in cells]
        kind = types.get(c)
        if kind is None and all(v is None for v in values):
            # An extra metric empty in every run (no loss: no recovery time) is a float column
            # of nulls, not arrow's null type, so that two sweeps' tables concatenate.
            kind = pa.float64()
        try:
            arrays.append(pa.array(values, type=kind))
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError, OverflowError):
            arrays.append(pa.array([None if v is None else str(v) for v in values], pa.string()))
    table = pa.Table.from_arrays(arrays, names=cols)
    _atomic_write(out_dir / "results.csv", write_csv)
    _atomic_write(out_dir / "results.parquet", lambda p: pq.write_table(table, p))
