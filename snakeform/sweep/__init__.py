"""Sweeps: many seeded runs of one scenario over a grid of settings, on a process pool or Ray.

A sweep file names a base scenario, the axes to vary and the number of seeds::

    name: cascades               # optional; default: the file's stem
    base: ../paper_two_rooms.yaml   # relative to the sweep file
    duration_s: 60               # optional: overrides the scenario's duration (s)
    seeds: 20                    # seeds seed_base, seed_base + 1, ..., seed_base + seeds - 1
    seed_base: 0                 # optional (default 0)
    window_s: 5.0                # optional: the cascade window W (s) given to run_metrics
    overrides:                   # optional: dotted paths set in every run
      mode: kinematic
    grid:                        # dotted paths into the scenario, each with a list of values
      formation.followers: [2, 4, 8]
      sensors.camera.dropout_rate: [0.0, 0.05, 0.2]
      recovery: [paper, align_and_sweep, extrapolate, stop]

An axis may instead be *named* and map variant names to dotted overrides, so that one axis
sets several paths (its column holds the variant's name)::

    grid:
      policy:
        paper: {recovery: paper}
        trail: {recovery: paper, controller.tracking: trail}

``mode`` is an axis like any other (``mode: [kinematic, dynamic]``), or a fixed override.

The runs are the Cartesian product of the grid's values (in the file's order, the last axis
varying fastest), each with every seed (fastest of all): the tables keep this order. The runs
execute seed by seed (every cell's first seed, then every cell's second, ...), so a sweep
stopped early has the same seeds in every cell. Overrides are applied with
:func:`snakeform.config.set_dotted` semantics; when ``formation.followers`` is set (by the grid
or the overrides) and ``formation.edges`` is not, the edges are cleared so the chain length
applies (a base whose edges give a tree is refused then); and unless the sweep sets
``sensors.lidar.num_threads``, every run casts its lidar rays on one thread, since the runs
already fill the cores (the scans are the same on any number of threads, and the run ids do
not include this). Every combination's scenario is
loaded and validated when the sweep is loaded, before any run starts, so that an unknown
dotted path or a value that makes a scenario invalid is an
:class:`~snakeform.errors.InputError` naming the sweep file and the axis.

The base scenario's text is read once, when the sweep is loaded, and travels with every run:
editing the file during a sweep changes none of its runs, and a Ray worker needs only the
world file. (Each run builds its scenario with
:func:`snakeform.config.scenario_from_mapping`, which is what
:func:`~snakeform.config.load_scenario` does after reading the file.)

Each run has a stable ``run_id``: a readable part (``followers=4_dropout_rate=0.05_..._seed=3``)
and a hash of everything that defines it (the base scenario's file name and content, the fixed
overrides, the duration, the axis values and the seed). One function, :func:`run_one`, executes a
run on either backend, so both give the same rows for the same seeds (except ``wall_s`` and
``cpu_s``).

Seeds are ``seed_base .. seed_base + seeds - 1`` for every combination, set as the scenario's
``seed`` (each run's seed is in its row); the scenario seeds every random stream of the run, so
the K seeds of a cell are K independent runs, and the same seed in two cells shares its random
streams (a paired design). A run's id depends on its seed, not on the number of seeds, so
raising ``seeds`` later (or adding a value to an axis) runs only the new runs.

Columns of the results, one row per run: ``run_id``, ``seed``, one column per axis (named by
its dotted path), the metrics of :func:`snakeform.analysis.run_metrics` (``collisions``,
``loss_events``, ``max_cascade_depth``, ``mean_reacquire_s`` (s), ``survived``, ``gave_up``,
then its extra scalars sorted by name), ``wall_s`` (s, the whole run: loading, simulating,
writing the log and computing the metrics), ``cpu_s`` (s, the CPU time of the worker process
over the same span), ``status`` (``ok`` or ``failed``) and ``error``
(one line, or empty). A failed run has empty metrics.

Outputs in the out directory: ``results.jsonl`` (the journal: one line per finished run,
appended as runs finish, so an interrupted sweep loses only the runs in flight), and, written
from the journal at the end (or when a signal stops the sweep), ``results.csv`` and
``results.parquet`` (one row per run of this sweep, in grid order; these two also at most every
:data:`TABLE_PERIOD_S` seconds while it runs), ``summary.md``,
``cells.csv`` (each cell's means with 95 % bootstrap intervals), ``compare.csv`` (each policy
pair on each metric, pooled and per cell; see :mod:`snakeform.sweep.stats` for the method) and
the summary plots (with interval error bars); ``timing.jsonl`` gets one line per invocation
(its wall time and CPU time), and summary.md shows them all. The CLI resumes in a folder that
holds this sweep's outputs; a folder with other files, or another sweep's results, needs
``--force``. Re-running a sweep skips the runs whose latest journal line has status ``ok``
and retries the failed ones; deleting a run's line from the journal runs it again.
"""

from snakeform.errors import SweepError
from snakeform.sweep.backends import (
    Outcome,
    local_backend,
    ray_backend,
    ray_session,
    run_one,
    run_one_returning_log,
)
from snakeform.sweep.driver import TABLE_PERIOD_S, Backend, SweepSummary, default_workers, run_sweep
from snakeform.sweep.results import (
    JOURNAL,
    METRIC_NAMES,
    METRICS,
    ROW_HEAD,
    ROW_TAIL,
    Journal,
    columns_of,
    derived_metrics,
    failed_row,
    read_journal,
    write_tables,
)
from snakeform.sweep.spec import (
    FOLLOWERS_AXIS,
    LIDAR_THREADS,
    RunSpec,
    Sweep,
    check_sweep,
    expand,
    load_sweep,
    run_id_for,
)
from snakeform.sweep.summary import DROPOUT_AXIS, POLICY_AXES, summary_plots, summary_table

__all__ = [
    "Backend",
    "DROPOUT_AXIS",
    "FOLLOWERS_AXIS",
    "JOURNAL",
    "Journal",
    "LIDAR_THREADS",
    "METRICS",
    "METRIC_NAMES",
    "Outcome",
    "POLICY_AXES",
    "ROW_HEAD",
    "ROW_TAIL",
    "RunSpec",
    "Sweep",
    "SweepError",
    "SweepSummary",
    "TABLE_PERIOD_S",
    "check_sweep",
    "columns_of",
    "default_workers",
    "expand",
    "failed_row",
    "load_sweep",
    "local_backend",
    "ray_backend",
    "ray_session",
    "derived_metrics",
    "read_journal",
    "run_id_for",
    "run_one",
    "run_one_returning_log",
    "run_sweep",
    "summary_plots",
    "summary_table",
    "write_tables",
]
