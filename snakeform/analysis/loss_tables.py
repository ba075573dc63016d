"""The run's losses and blips as two flat tables (``snakeform export --losses``): one row per
loss (a declared loss interval that is not a blip) and one per blip, for every follower.

losses: robot, start_s (the leader_lost event), end_s (leader_reacquired; null while open),
miss_start_s (the first missed frame), miss_s (from it to end_s), duration_s (start_s to
end_s), cause, recovered, gave_up, states (the controller states visited, joined by ``|``).
blips: robot, start_s, end_s, duration_s, frames, cause. Times in s. The definitions are
:mod:`snakeform.analysis.events`'s.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from snakeform.analysis.events import BLIP_S, blips, loss_intervals, split_losses
from snakeform.analysis.run import Run, as_run

LOSS_COLUMNS: tuple[tuple[str, str], ...] = (
    ("robot", "str"),
    ("start_s", "float"),
    ("end_s", "float"),
    ("miss_start_s", "float"),
    ("miss_s", "float"),
    ("duration_s", "float"),
    ("cause", "str"),
    ("recovered", "bool"),
    ("gave_up", "bool"),
    ("states", "str"),
)
BLIP_COLUMNS: tuple[tuple[str, str], ...] = (
    ("robot", "str"),
    ("start_s", "float"),
    ("end_s", "float"),
    ("duration_s", "float"),
    ("frames", "int"),
    ("cause", "str"),
)


def loss_rows(
    run: Run | str | os.PathLike[str], blip_s: float = BLIP_S
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(losses, blips) of a run as rows of :data:`LOSS_COLUMNS` and :data:`BLIP_COLUMNS`, by
    robot, then time."""
    run = as_run(run)
    declared = loss_intervals(run)
    losses = []
    for robot in run.followers:
        for iv in split_losses(declared[robot], blip_s)[0]:
            losses.append(
                {
                    "robot": robot,
                    "start_s": iv.start_s,
                    "end_s": iv.end_s,
                    "miss_start_s": iv.miss_start_s,
                    "miss_s": iv.miss_s,
                    "duration_s": iv.duration_s,
                    "cause": iv.cause,
                    "recovered": iv.recovered,
                    "gave_up": iv.gave_up,
                    "states": "|".join(iv.states),
                }
            )
    found = blips(run, declared, blip_s)
    return losses, [b.to_dict() for robot in run.followers for b in found[robot]]


def write_loss_table(
    rows: list[dict[str, Any]], columns: tuple[tuple[str, str], ...], path: Path, fmt: str
) -> Path:
    """Write rows as ``path`` in fmt (csv, parquet or npz: one array per column; a missing
    float is NaN there)."""
    if fmt == "npz":
        kinds = {"float": float, "int": np.int64, "bool": bool, "str": str}
        arrays = {}
        for name, kind in columns:
            values = [r[name] for r in rows]
            if kind == "float":
                values = [np.nan if v is None else v for v in values]
            arrays[name] = np.asarray(values, dtype=kinds[kind])
        np.savez(path, **arrays)
        return path
    import pyarrow as pa

    types = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "str": pa.string()}
    schema = pa.schema([(name, types[kind]) for name, kind in columns])
    table = pa.Table.from_pylist(rows, schema=schema)
    if fmt == "csv":
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, str(path))
    else:
        import pyarrow.parquet as pq

        pq.write_table(table, str(path), compression="zstd")
    return path
