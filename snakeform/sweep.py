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

The runs are the Cartesian product of the grid's values (in the file's order, the last axis
varying fastest), each with every seed (fastest of all). Overrides are applied with
:func:`snakeform.config.set_dotted` semantics; when ``formation.followers`` is set (by the grid
or the overrides) and ``formation.edges`` is not, the edges are cleared so the chain length
applies; and unless the sweep sets ``sensors.lidar.num_threads``, every run casts its lidar
rays on one thread, since the runs already fill the cores (the scans are the same on any
number of threads, and the run ids do not include this). Every combination's scenario is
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
run on either backend, so both give the same rows for the same seeds (except ``wall_s``).

Seeds are ``seed_base .. seed_base + seeds - 1`` for every combination, set as the scenario's
``seed``. A run's id depends on its seed, not on the number of seeds, so raising ``seeds``
later (or adding a value to an axis) runs only the new runs.

Columns of the results, one row per run: ``run_id``, ``seed``, one column per axis (named by
its dotted path), the metrics of :func:`snakeform.analysis.run_metrics` (``collisions``,
``loss_events``, ``max_cascade_depth``, ``mean_reacquire_s`` (s), ``survived``, ``gave_up``,
then its extra scalars sorted by name), ``wall_s`` (s, the whole run: loading, simulating,
writing the log and computing the metrics), ``status`` (``ok`` or ``failed``) and ``error``
(one line, or empty). A failed run has empty metrics.

Outputs in the out directory: ``results.jsonl`` (the journal: one line per finished run,
appended as runs finish, so an interrupted sweep loses only the runs in flight), and, written
from the journal at the end and at most every :data:`TABLE_PERIOD_S` seconds, ``results.csv``
and ``results.parquet`` (one row per run of this sweep, in grid order), ``summary.md`` and the
summary plots. Re-running a sweep skips the runs whose latest journal line has status ``ok``
and retries the failed ones; deleting a run's line from the journal runs it again.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import itertools
import math
import multiprocessing
import os
import re
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import orjson
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from snakeform.config import load_yaml, parse_yaml, scenario_from_mapping
from snakeform.errors import InputError, SnakeformError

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
ROW_TAIL = ("wall_s", "status", "error")
JOURNAL = "results.jsonl"
TABLE_PERIOD_S = 30.0  # the csv/parquet tables are rewritten at most this often during a sweep
POLICY_AXES = ("recovery", "follower.recovery")
DROPOUT_AXIS = "sensors.camera.dropout_rate"
FOLLOWERS_AXIS = "formation.followers"
# The runs fill the cores, so each simulation casts its lidar rays on one thread (the scans do
# not depend on the thread count); a sweep's overrides or grid may set it otherwise.
LIDAR_THREADS = "sensors.lidar.num_threads"
Backend = Literal["local", "ray"]


class SweepError(SnakeformError):
    """A sweep cannot proceed (e.g. another sweep holds the out directory)."""


# --- the sweep file ---------------------------------------------------------------------------


class _SweepFile(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")

    name: str | None = None
    base: str
    duration_s: Annotated[float, Field(gt=0)] | None = None
    seeds: Annotated[int, Field(ge=1)]
    seed_base: Annotated[int, Field(ge=0)] = 0
    window_s: Annotated[float, Field(gt=0)] = 5.0
    overrides: dict[str, Any] = {}
    grid: dict[str, list[Any]]


@dataclass(frozen=True, slots=True)
class Sweep:
    """A validated sweep file.

    path: the sweep file; base: the base scenario (absolute); base_text: its text, read once
    (every run uses this text, so editing the file during a sweep changes nothing);
    base_sha: the SHA-256 of that text; duration_s (s): the duration override or None; seeds:
    the seeds of every combination; window_s (s): the cascade window; overrides: fixed dotted
    overrides, in file order; axes: (dotted path, values) in file order.
    """

    path: Path
    name: str
    base: Path
    base_text: str
    base_sha: str
    duration_s: float | None
    seeds: tuple[int, ...]
    window_s: float
    overrides: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(a for a, _ in self.axes)

    @property
    def combinations(self) -> int:
        return math.prod(len(v) for _, v in self.axes)

    @property
    def size(self) -> int:
        return self.combinations * len(self.seeds)


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a sweep (picklable; crosses process and node boundaries).

    scenario: the base scenario's path (it names the scenario in errors; the world file is found
    relative to it); scenario_text: the base scenario's YAML text, as read when the sweep was
    loaded; overrides: every dotted override of this run (fixed
    ones, the axis values, the seed and the duration), in application order; axes: the axis
    values, for the row; seed; duration_s (s) or None for the scenario's; window_s (s): the
    cascade window; log_path: where to write the MCAP log (None: a temporary file);
    keep_log: keep the log after computing the metrics (otherwise it is deleted).
    """

    run_id: str
    scenario: str
    scenario_text: str
    overrides: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, Any], ...]
    seed: int
    duration_s: float | None
    window_s: float = 5.0
    log_path: str | None = None
    keep_log: bool = False


def _pydantic_error(path: Path, e: ValidationError) -> InputError:
    err = e.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    msg = err["msg"].lower()
    if err["type"] == "extra_forbidden":
        allowed = ", ".join(_SweepFile.model_fields)
        msg = f"unknown key (allowed: {allowed})"
    elif err["type"] == "missing":
        msg = "is required"
    return InputError(path, loc, msg)


def _json(value: Any) -> bytes:
    try:
        return orjson.dumps(value, option=orjson.OPT_SORT_KEYS | orjson.OPT_NON_STR_KEYS)
    except TypeError as e:
        raise ValueError(f"not a plain YAML value: {e}") from None


def _overlap(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def load_sweep(path: str | Path, check: bool = True) -> Sweep:
    """Read and validate a sweep file; with ``check``, also load every combination's scenario.

    Raises InputError(sweep file, field, reason) for a missing or unknown key, seeds < 1, an
    empty grid or axis, a duplicate value, an overlapping or reserved axis, a missing base, or a
    combination that makes the scenario invalid (an unknown dotted path included).
    """
    path = Path(path)
    data = load_yaml(path)
    try:
        f = _SweepFile.model_validate(data)
    except ValidationError as e:
        raise _pydantic_error(path, e) from None
    base = (path.parent / f.base).resolve()
    try:
        base_text = base.read_text()
    except OSError:
        raise InputError(path, "base", f"{f.base}: scenario file not found ({base})") from None
    if not f.grid:
        raise InputError(path, "grid", "is empty: give at least one dotted path with values")
    axes: list[tuple[str, tuple[Any, ...]]] = []
    for axis, values in f.grid.items():
        where = f"grid.{axis}"
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", axis):
            raise InputError(path, where, "must be a dotted path such as sensors.camera.noise")
        if axis == "seed":
            raise InputError(path, where, "the seeds come from `seeds` (and `seed_base`)")
        if axis == "duration_s" and f.duration_s is not None:
            raise InputError(path, where, "duration_s is set by the sweep's `duration_s`")
        if not values:
            raise InputError(path, where, "has no values")
        try:
            keys = [_json(v) for v in values]
        except ValueError as e:
            raise InputError(path, where, str(e)) from None
        dup = [v for v, k in zip(values, keys, strict=True) if keys.count(k) > 1]
        if dup:
            raise InputError(path, where, f"duplicate value {dup[0]!r}")
        for other, _ in axes:
            if _overlap(axis, other):
                raise InputError(path, where, f"overlaps grid.{other}")
        for fixed in f.overrides:
            if _overlap(axis, fixed):
                raise InputError(path, where, f"overlaps overrides.{fixed}")
        axes.append((axis, tuple(values)))
    for fixed, value in f.overrides.items():
        if fixed == "seed":
            raise InputError(path, f"overrides.{fixed}", "the seeds come from `seeds`")
        try:
            _json(value)
        except ValueError as e:
            raise InputError(path, f"overrides.{fixed}", str(e)) from None
    sweep = Sweep(
        path=path,
        name=f.name or path.stem,
        base=base,
        base_text=base_text,
        base_sha=hashlib.sha256(base_text.encode()).hexdigest(),
        duration_s=f.duration_s,
        seeds=tuple(range(f.seed_base, f.seed_base + f.seeds)),
        window_s=f.window_s,
        overrides=tuple(f.overrides.items()),
        axes=tuple(axes),
    )
    if check:
        check_sweep(sweep)
    return sweep


def _combos(sweep: Sweep) -> Iterator[tuple[tuple[str, Any], ...]]:
    names = sweep.axis_names
    for values in itertools.product(*(v for _, v in sweep.axes)):
        yield tuple(zip(names, values, strict=True))


def _overrides(sweep: Sweep, combo: Sequence[tuple[str, Any]], seed: int):
    out = list(sweep.overrides) + list(combo)
    keys = {k for k, _ in out}
    if FOLLOWERS_AXIS in keys and "formation.edges" not in keys:
        out.append(("formation.edges", None))
    if not any(_overlap(k, LIDAR_THREADS) for k in keys):
        out.append((LIDAR_THREADS, 1))
    if sweep.duration_s is not None:
        out.append(("duration_s", sweep.duration_s))
    out.append(("seed", seed))
    return tuple(out)


def _scenario(path: str, text: str, overrides: Sequence[tuple[str, Any]]):
    """The scenario from its YAML text, as if read from path, with the overrides applied."""
    return scenario_from_mapping(parse_yaml(text, path), Path(path), dict(overrides))


def check_sweep(sweep: Sweep) -> None:
    """Load every combination's scenario (with the first seed) and turn any InputError into one
    naming the sweep file and the axis at fault (or the whole combination)."""
    for combo in _combos(sweep):
        try:
            _scenario(str(sweep.base), sweep.base_text, _overrides(sweep, combo, sweep.seeds[0]))
        except InputError as e:
            for axis, value in combo:
                if _overlap(axis, e.field) or e.field.startswith(axis + "["):
                    unknown = e.reason.startswith("unknown key")
                    reason = f"not in the scenario: {e.reason}" if unknown else e.reason
                    reason = reason if unknown else f"{value!r}: {reason}"
                    raise InputError(sweep.path, f"grid.{axis}", reason) from None
            for fixed, value in sweep.overrides:
                if _overlap(fixed, e.field) or e.field.startswith(fixed + "["):
                    raise InputError(
                        sweep.path, f"overrides.{fixed}", f"{value!r}: {e.reason}"
                    ) from None
            desc = ", ".join(f"{a}={v!r}" for a, v in combo)
            raise InputError(
                sweep.path, "grid", f"the combination {desc} makes an invalid scenario: {e}"
            ) from None


def _short(value: Any) -> str:
    if isinstance(value, bool | int | float | str) or value is None:
        text = str(value)
    else:
        text = hashlib.sha1(_json(value)).hexdigest()[:6]
    text = re.sub(r"[^A-Za-z0-9.+-]+", "-", text).strip("-")
    return text[:24] or "x"


def run_id_for(sweep: Sweep, combo: Sequence[tuple[str, Any]], seed: int) -> str:
    """A stable id: readable axis values and seed, then a hash of everything defining the run."""
    key = {
        "base": sweep.base.name,
        "base_sha": sweep.base_sha,
        "duration_s": sweep.duration_s,
        "overrides": [[k, v] for k, v in sweep.overrides],
        "axes": [[k, v] for k, v in combo],
        "seed": seed,
    }
    digest = hashlib.sha1(_json(key)).hexdigest()[:10]
    readable = "_".join(f"{a.rsplit('.', 1)[-1]}={_short(v)}" for a, v in combo)
    return f"{readable}_seed={seed}_{digest}"


def expand(sweep: Sweep) -> list[RunSpec]:
    """Every run of the sweep, in grid order (last axis fastest, then seeds fastest of all)."""
    out = []
    for combo in _combos(sweep):
        for seed in sweep.seeds:
            out.append(
                RunSpec(
                    run_id=run_id_for(sweep, combo, seed),
                    scenario=str(sweep.base),
                    scenario_text=sweep.base_text,
                    overrides=_overrides(sweep, combo, seed),
                    axes=combo,
                    seed=seed,
                    duration_s=sweep.duration_s,
                    window_s=sweep.window_s,
                )
            )
    return out


# --- one run ----------------------------------------------------------------------------------


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or "(no message)"
    return f"{type(e).__name__}: {text}"


def _plain_scalar(value: Any) -> Any:
    if value is None or isinstance(value, bool | int | float | str):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        return value
    if hasattr(value, "item"):  # numpy scalars
        return _plain_scalar(value.item())
    return orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def _metric_values(m: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, kind in METRICS:
        if name not in m:
            raise KeyError(f"run_metrics returned no {name!r}")
        v = _plain_scalar(m[name])
        out[name] = None if v is None else kind(v)
    for name in sorted(m):
        if name not in out and name not in ROW_HEAD + ROW_TAIL and "." not in name:
            out[name] = _plain_scalar(m[name])
    return out


def _base_row(spec: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": spec.run_id, "seed": spec.seed}
    row.update({axis: value for axis, value in spec.axes})
    return row


def failed_row(spec: RunSpec, error: str, wall_s: float | None = None) -> dict[str, Any]:
    """The row of a run that did not produce metrics."""
    row = _base_row(spec)
    row.update({name: None for name in METRIC_NAMES})
    row.update({"wall_s": wall_s, "status": "failed", "error": error})
    return row


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run one sweep run: load the scenario with the run's overrides, simulate it writing its
    MCAP log, compute :func:`snakeform.analysis.run_metrics` from the log, delete the log unless
    ``spec.keep_log``, and return the row. Any exception is caught and reported in the row
    (``status`` ``failed``, ``error`` one line); ``wall_s`` (s) covers the whole run, metrics
    included."""
    from snakeform.analysis import run_metrics
    from snakeform.sim import RunOptions, run

    t0 = time.perf_counter()
    if spec.log_path is not None:
        log = Path(spec.log_path)
    else:
        fd, name = tempfile.mkstemp(prefix="snakeform-sweep-", suffix=".mcap")
        os.close(fd)
        log = Path(name)
    try:
        scenario = _scenario(spec.scenario, spec.scenario_text, spec.overrides)
        log.parent.mkdir(parents=True, exist_ok=True)
        run(scenario, RunOptions(out=log))
        metrics = _metric_values(run_metrics(log, window_s=spec.window_s))
    except Exception as e:
        return failed_row(spec, _one_line(e), time.perf_counter() - t0)
    finally:
        if not spec.keep_log:
            log.unlink(missing_ok=True)
    row = _base_row(spec)
    row.update(metrics)
    row.update({"wall_s": time.perf_counter() - t0, "status": "ok", "error": None})
    return row


def run_one_returning_log(spec: RunSpec) -> tuple[dict[str, Any], bytes | None]:
    """:func:`run_one` on a Ray worker with ``--keep-logs``: the log is written to a temporary
    file on the worker and its bytes returned to the driver with the row."""
    fd, name = tempfile.mkstemp(prefix="snakeform-sweep-", suffix=".mcap")
    os.close(fd)
    try:
        row = run_one(dataclasses.replace(spec, log_path=name, keep_log=True))
        data = Path(name).read_bytes() if Path(name).stat().st_size else None
        return row, data
    finally:
        Path(name).unlink(missing_ok=True)


# --- backends ---------------------------------------------------------------------------------

Outcome = tuple[dict[str, Any], bytes | None]


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: the driver handles it and records what finished;
    # a worker just ends (its run is retried next time).
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _stop_workers(ex: ProcessPoolExecutor) -> None:
    # ProcessPoolExecutor has no public way to stop running workers before Python 3.14
    # (terminate_workers); without this an interrupted sweep would wait for the runs in flight.
    for proc in list(getattr(ex, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


def local_backend(specs: Sequence[RunSpec], workers: int) -> Iterator[Outcome]:
    """Run specs on a process pool of ``workers`` 'spawn' processes (PyBullet clients are never
    forked); yield (row, None) as runs finish, in completion order.

    At most ``workers`` runs are in flight, so when a worker process dies (a crash, a kill) the
    runs recorded as failed are only those that were running; the pool is then replaced and the
    sweep goes on. Closing the generator early (an interrupt) stops the workers.
    """
    queue = list(specs)
    ctx = multiprocessing.get_context("spawn")
    while queue:
        ex = ProcessPoolExecutor(
            max_workers=min(workers, len(queue)), mp_context=ctx, initializer=_worker_init
        )
        clean = False
        finished = 0
        try:
            pending: dict[Future, RunSpec] = {}
            broken = False
            while (queue and not broken) or pending:
                while queue and not broken and len(pending) < workers:
                    spec = queue.pop(0)
                    try:
                        pending[ex.submit(run_one, spec)] = spec
                    except BrokenProcessPool:
                        queue.insert(0, spec)
                        broken = True
                if not pending:
                    break
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    spec = pending.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool as e:
                        broken = True
                        row = failed_row(
                            spec,
                            "worker process died while running this run or one beside it: "
                            + _one_line(e),
                        )
                    except Exception as e:
                        row = failed_row(spec, f"worker failed: {_one_line(e)}")
                    finished += 1
                    yield row, None
            if broken and finished == 0:  # the pool cannot even start: fail the rest, stop
                for spec in queue:
                    yield failed_row(spec, "no worker process could start"), None
                queue = []
            clean = not broken
        finally:
            if not clean and not broken:
                _stop_workers(ex)
            ex.shutdown(wait=clean, cancel_futures=True)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise SweepError(
            "the ray backend needs Ray: pip install 'snakeform[ray]' (or use --backend local)"
        ) from None
    return ray


def ray_backend(
    specs: Sequence[RunSpec],
    workers: int | None,
    address: str | None,
    return_logs: bool = False,
) -> Iterator[Outcome]:
    """Run specs as Ray tasks (one CPU each); yield (row, log bytes or None) as they finish.

    With ``address``, connect to that cluster (``ray.init(address=...)``); otherwise start a
    local instance with ``workers`` CPUs (default: all cores), no dashboard and no usage
    statistics, addressed on the loopback interface. At most ``workers`` tasks are in flight
    (default with an address: the cluster's CPU count). Ray is shut down at the end if this call
    started or connected it.
    """
    ray = _import_ray()
    owned = not ray.is_initialized()
    if owned:
        common = {"log_to_driver": False, "logging_level": "ERROR"}
        if address:
            try:
                ray.init(address=address, **common)
            except Exception as e:  # Ray raises ConnectionError, ValueError, RuntimeError, ...
                raise SweepError(f"--address {address}: cannot connect: {_one_line(e)}") from None
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(
                num_cpus=workers or os.cpu_count() or 1,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                **common,
            )
    try:
        if not specs:
            return
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        fn = run_one_returning_log if return_logs else run_one
        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        queue = list(specs)
        refs: dict[Any, RunSpec] = {}
        while queue or refs:
            while queue and len(refs) < limit:
                spec = queue.pop(0)
                refs[task.remote(spec)] = spec
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                spec = refs.pop(ref)
                try:
                    out = ray.get(ref)
                except Exception as e:  # the task or its worker died
                    yield failed_row(spec, f"ray task failed: {_one_line(e)}"), None
                    continue
                yield (out if return_logs else (out, None))
    finally:
        if owned:
            ray.shutdown()


# --- results ----------------------------------------------------------------------------------


def read_journal(path: str | Path) -> dict[str, dict[str, Any]]:
    """The latest journal line of each run_id; unreadable lines (a cut last line) are skipped."""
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
    status and error."""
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

    types = {"run_id": pa.string(), "seed": pa.int64(), "wall_s": pa.float64()}
    types.update({"status": pa.string(), "error": pa.string()})
    types.update(
        {n: {int: pa.int64(), float: pa.float64(), bool: pa.bool_()}[k] for n, k in METRICS}
    )
    arrays = []
    for i, c in enumerate(cols):
        values = [line[i] for line in cells]
        try:
            arrays.append(pa.array(values, type=types.get(c)))
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError, OverflowError):
            arrays.append(pa.array([None if v is None else str(v) for v in values], pa.string()))
    table = pa.Table.from_arrays(arrays, names=cols)
    _atomic_write(out_dir / "results.csv", write_csv)
    _atomic_write(out_dir / "results.parquet", lambda p: pq.write_table(table, p))


# --- summary: plots and a table ---------------------------------------------------------------


def _policy_axis(axes: Sequence[str]) -> str | None:
    return next((a for a in POLICY_AXES if a in axes), None)


def _is_numeric(values: Iterable[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def _mean_se(xs: Sequence[float]) -> tuple[float, float]:
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, 0.0
    var = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, math.sqrt(var / n)


def _plot(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[tuple[str, Sequence[Any]]],
    x_axis: str,
    metric: str,
    ylabel: str,
    panel_axis: str | None,
    path: Path,
    title: str,
    ylim: tuple[float | None, float | None],
) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    values = dict(axes)
    policy = _policy_axis([a for a, _ in axes])
    groups = list(values[policy]) if policy else [None]
    panels = list(values[panel_axis]) if panel_axis else [None]
    xs = list(values[x_axis])
    numeric = _is_numeric(xs)
    if numeric:
        xs = sorted(xs)
    fig = Figure(figsize=(3.6 * len(panels) + 0.6, 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    # lines of different policies are shifted a little sideways so that their error bars show
    span = (max(xs) - min(xs) if numeric and len(xs) > 1 else 1.0) * 0.015
    ax0 = None
    for j, pv in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), j + 1, sharey=ax0)
        ax0 = ax0 or ax
        for gi, g in enumerate(groups):
            shift = (gi - (len(groups) - 1) / 2) * span
            px, py, pe = [], [], []
            for i, xv in enumerate(xs):
                sel = [
                    r[metric]
                    for r in rows
                    if r.get(x_axis) == xv
                    and (g is None or r.get(policy) == g)
                    and (pv is None or r.get(panel_axis) == pv)
                    and r.get(metric) is not None
                ]
                if sel:
                    m, se = _mean_se([float(s) for s in sel])
                    px.append((xv if numeric else i) + shift)
                    py.append(m)
                    pe.append(se)
            if px:
                ax.errorbar(px, py, yerr=pe, marker="o", ms=4, capsize=3, label=g or "all runs")
        if not numeric:
            ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        elif len(xs) <= 8:
            ax.set_xticks(xs, [f"{x:g}" for x in xs])
        ax.set_xlabel(x_axis)
        if j == 0:
            ax.set_ylabel(ylabel)
        if pv is not None:
            ax.set_title(f"{panel_axis.rsplit('.', 1)[-1]} = {pv}", fontsize=9)
        ax.grid(alpha=0.3)
    ax0.set_ylim(*ylim)
    if policy:
        ax0.legend(fontsize=7, title=policy, title_fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=90)


def summary_plots(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[tuple[str, Sequence[Any]]],
    out_dir: Path,
) -> tuple[list[Path], list[str]]:
    """Plot the sweep's ok rows: the mean max cascade depth against the camera dropout rate and
    the survival rate against the chain length, one line per recovery policy (means over seeds
    and the other axes, with standard errors). Without those axes, the same metrics are plotted
    against the first numeric axis (or the first axis); the notes say so. Returns the plots
    written and the notes."""
    names = [a for a, _ in axes]
    ok = [r for r in rows if r.get("status") == "ok"]
    notes: list[str] = []
    plots: list[Path] = []
    if not ok:
        return plots, ["no successful runs: no plots"]
    policy = _policy_axis(names)
    if policy is None:
        notes.append("no recovery axis: one line for all runs")
    others = [a for a in names if a != policy]
    fallback = next((a for a in others if _is_numeric(dict(axes)[a])), None)
    fallback = fallback or (others[0] if others else policy)
    has_d, has_n = DROPOUT_AXIS in names, FOLLOWERS_AXIS in names
    depth_x = DROPOUT_AXIS if has_d else (FOLLOWERS_AXIS if has_n else fallback)
    surv_x = FOLLOWERS_AXIS if has_n else (DROPOUT_AXIS if has_d else fallback)
    if depth_x != DROPOUT_AXIS:
        notes.append(f"no {DROPOUT_AXIS} axis: cascade depth plotted against {depth_x}")
    if surv_x != FOLLOWERS_AXIS:
        notes.append(f"no {FOLLOWERS_AXIS} axis: survival plotted against {surv_x}")
    specs = [
        ("cascade_depth", depth_x, "max_cascade_depth", "mean max cascade depth", "Cascade depth"),
        ("survival", surv_x, "survived", "fraction survived", "Survival"),
    ]
    ylims = {"cascade_depth": (0.0, None), "survival": (-0.05, 1.05)}
    for stem, x_axis, metric, ylabel, title in specs:
        if x_axis is None:
            continue
        panel = next(
            (a for a in (FOLLOWERS_AXIS, DROPOUT_AXIS) if a in names and a != x_axis), None
        )
        label = x_axis.rsplit(".", 1)[-1]
        path = out_dir / f"{stem}_vs_{label}.png"
        title = f"{title} ({len(ok)} runs; mean and standard error)"
        _plot(ok, axes, x_axis, metric, ylabel, panel, path, title, ylims[stem])
        plots.append(path)
    return plots, notes


def summary_table(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> str:
    """A markdown table per recovery policy (or for all runs): runs, failures, survival, mean
    and largest max cascade depth, mean loss events, give-ups and collisions, mean reacquire
    time."""
    policy = _policy_axis(axes)
    keys = sorted({r.get(policy) for r in rows}, key=str) if policy else [None]
    lines = [
        f"| {policy or 'group'} | runs | failed | survived | mean max depth | largest depth | "
        "loss events/run | gave up/run | collisions/run | mean reacquire s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]

    def mean(xs: list) -> str:
        xs = [float(x) for x in xs if x is not None]
        return f"{sum(xs) / len(xs):.2f}" if xs else "-"

    for k in keys:
        sel = [r for r in rows if policy is None or r.get(policy) == k]
        ok = [r for r in sel if r.get("status") == "ok"]
        depth = [r["max_cascade_depth"] for r in ok]
        surv = f"{sum(bool(r['survived']) for r in ok) / len(ok):.0%}" if ok else "-"
        lines.append(
            f"| {k if k is not None else 'all'} | {len(sel)} | {len(sel) - len(ok)} | {surv} | "
            f"{mean(depth)} | {max(depth) if depth else '-'} | "
            f"{mean([r['loss_events'] for r in ok])} | {mean([r['gave_up'] for r in ok])} | "
            f"{mean([r['collisions'] for r in ok])} | "
            f"{mean([r['mean_reacquire_s'] for r in ok])} |"
        )
    return "\n".join(lines) + "\n"


# --- the driver -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SweepSummary:
    """What a sweep invocation did: total runs in the sweep, skipped (already done), executed
    now, failed (among all rows of the sweep), the out directory, the tables and the plots."""

    total: int
    skipped: int
    executed: int
    failed: int
    out_dir: Path
    results_csv: Path
    results_parquet: Path
    plots: tuple[Path, ...]
    notes: tuple[str, ...]
    wall_s: float


@contextlib.contextmanager
def _lock(out_dir: Path) -> Iterator[None]:
    import fcntl

    fh = (out_dir / ".lock").open("w")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise SweepError(f"{out_dir}: another sweep is writing to this directory") from None
        yield
    finally:
        fh.close()


def _sigterm_as_interrupt() -> Callable[[], None]:
    """Treat SIGTERM like Ctrl-C while the sweep runs (finished runs are kept, workers stopped);
    returns the function that restores the previous handler. Only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, previous)


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    backend: Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    keep_logs: bool = False,
    progress: bool = True,
) -> SweepSummary:
    """Run the sweep's runs that are not done yet, journal each as it finishes, then write the
    tables, the summary and the plots. See the module docstring for the outputs.

    workers: processes (local; default: the cores available) or tasks in flight (ray; default:
    the cores available locally, the cluster's CPUs with an address). keep_logs: keep every
    run's MCAP as out_dir/logs/<run_id>.mcap (on Ray the log bytes are sent back to the driver).
    """
    from tqdm import tqdm

    if backend not in ("local", "ray"):
        raise InputError("--backend", "", f"must be local or ray, got {backend!r}")
    if address and backend != "ray":
        raise InputError("--address", "", "is only used with --backend ray")
    if workers is not None and workers < 1:
        raise InputError("--workers", "", f"must be >= 1, got {workers}")
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    specs = expand(sweep)
    axis_names = sweep.axis_names
    with _lock(out):
        (out / "sweep.yaml").write_bytes(sweep.path.read_bytes())
        journal_path = out / JOURNAL
        done = read_journal(journal_path)
        pending = [s for s in specs if done.get(s.run_id, {}).get("status") != "ok"]
        logs_dir = out / "logs"
        tmp_dir = out / ".tmp"
        if pending and keep_logs:
            logs_dir.mkdir(exist_ok=True)
        if backend == "local":
            tmp_dir.mkdir(exist_ok=True)
            for stale in tmp_dir.glob("*.mcap"):  # left by runs killed mid-way
                stale.unlink()
            pending = [
                dataclasses.replace(
                    s,
                    log_path=str((logs_dir if keep_logs else tmp_dir) / f"{s.run_id}.mcap"),
                    keep_log=keep_logs,
                )
                for s in pending
            ]
            outcomes = local_backend(pending, workers or default_workers())
        else:
            outcomes = ray_backend(pending, workers, address, return_logs=keep_logs)

        def current_rows() -> list[dict[str, Any]]:
            return [done[s.run_id] for s in specs if s.run_id in done]

        journal = Journal(journal_path)
        restore = _sigterm_as_interrupt()
        bar = tqdm(
            total=len(pending),
            unit="run",
            desc=sweep.name,
            disable=not progress or not pending,
            dynamic_ncols=True,
        )
        executed = failed_now = 0
        last_tables = time.monotonic()
        try:
            for row, log_bytes in outcomes:
                if log_bytes is not None:
                    (logs_dir / f"{row['run_id']}.mcap").write_bytes(log_bytes)
                journal.append(row)
                done[row["run_id"]] = row
                executed += 1
                failed_now += row["status"] != "ok"
                bar.update(1)
                bar.set_postfix(failed=failed_now, refresh=False)
                if time.monotonic() - last_tables > TABLE_PERIOD_S:
                    write_tables(current_rows(), axis_names, out)
                    last_tables = time.monotonic()
        except BaseException:  # interrupted: the tables show what finished, then re-raise
            with contextlib.suppress(Exception):
                write_tables(current_rows(), axis_names, out)
            raise
        finally:
            outcomes.close()
            restore()
            bar.close()
            journal.close()
        rows = current_rows()
        write_tables(rows, axis_names, out)
        plots, notes = summary_plots(rows, sweep.axes, out)
        table = summary_table(rows, axis_names)
        text = f"# Sweep {sweep.name}\n\n{len(rows)} runs of {sweep.base.name}.\n\n{table}"
        if notes:
            text += "\n" + "".join(f"- {n}\n" for n in notes)
        (out / "summary.md").write_text(text)
        if tmp_dir.is_dir():
            with contextlib.suppress(OSError):
                tmp_dir.rmdir()
    return SweepSummary(
        total=len(specs),
        skipped=len(specs) - len(pending),
        executed=executed,
        failed=sum(r["status"] != "ok" for r in rows),
        out_dir=out,
        results_csv=out / "results.csv",
        results_parquet=out / "results.parquet",
        plots=tuple(plots),
        notes=tuple(notes),
        wall_s=time.perf_counter() - t0,
    )
