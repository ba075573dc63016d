"""Reading snakeform's MCAP logs: flat tables per topic (:mod:`.tables`, :mod:`.columns`), their
export (:mod:`.export`), a run opened as typed objects (:mod:`.run`), per-follower series
(:mod:`.series`), events and loss intervals (:mod:`.events`), the report's metrics
(:mod:`.metrics`), the leader-loss cascades (:mod:`.cascades`) and the summary and sweep row
(:mod:`.summary`).

Bad input (not an MCAP file, no snakeform topic, an unknown topic or format) raises
:class:`~snakeform.errors.InputError` naming the file. The plots live in :mod:`snakeform.report`.
"""

from snakeform.analysis.cascades import Cascade, CascadeMetrics, cascade_metrics, find_cascades
from snakeform.analysis.columns import ArrayMode, ColumnSpec, columns_for, quaternion_yaw
from snakeform.analysis.events import (
    BLIP_S,
    GEOMETRIC_CAUSES,
    Blip,
    Event,
    LossInterval,
    blips,
    collisions_of,
    events,
    loss_intervals,
    split_losses,
)
from snakeform.analysis.export import FORMATS, ExportedFile, ExportResult, export, topic_filename
from snakeform.analysis.metrics import (
    FollowerSummary,
    TailStats,
    bounds,
    follower_summary,
    tail_stats,
)
from snakeform.analysis.run import DEFAULT_FOOTPRINT, Run, as_run
from snakeform.analysis.series import (
    Clearance,
    FollowerSeries,
    clearance,
    follower_series,
    hold_weights,
    rectangle_distance,
    segments,
    true_rho_alpha,
)
from snakeform.analysis.summary import (
    METRIC_COLUMNS,
    RunSummary,
    run_info,
    run_metrics,
    summarize,
)
from snakeform.analysis.tables import (
    DEFAULT_BUDGET_BYTES,
    DEFAULT_CHUNK_ROWS,
    Table,
    iter_table_chunks,
    read_tables,
    select_topics,
    snakeform_topics,
)

__all__ = [
    "BLIP_S",
    "GEOMETRIC_CAUSES",
    "Blip",
    "blips",
    "split_losses",
    "DEFAULT_BUDGET_BYTES",
    "DEFAULT_CHUNK_ROWS",
    "DEFAULT_FOOTPRINT",
    "FORMATS",
    "METRIC_COLUMNS",
    "ArrayMode",
    "Cascade",
    "CascadeMetrics",
    "Clearance",
    "ColumnSpec",
    "Event",
    "ExportResult",
    "ExportedFile",
    "FollowerSeries",
    "FollowerSummary",
    "LossInterval",
    "Run",
    "RunSummary",
    "Table",
    "TailStats",
    "as_run",
    "bounds",
    "cascade_metrics",
    "clearance",
    "collisions_of",
    "columns_for",
    "events",
    "export",
    "find_cascades",
    "follower_series",
    "follower_summary",
    "hold_weights",
    "iter_table_chunks",
    "loss_intervals",
    "quaternion_yaw",
    "read_tables",
    "rectangle_distance",
    "run_info",
    "run_metrics",
    "segments",
    "select_topics",
    "snakeform_topics",
    "summarize",
    "tail_stats",
    "topic_filename",
    "true_rho_alpha",
]
