"""The sweep driver: :func:`run_sweep` runs what is not done yet under a lock on the out
directory, journals each run as it finishes and writes the tables, the summary and the plots."""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import os
import resource
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any, Literal

import orjson

from snakeform.errors import InputError, SweepError, is_own_warning, one_line, warning_line
from snakeform.log.metadata import check_scan_rate
from snakeform.log.signals import SignalInterrupt, graceful_signals
from snakeform.outputs import same_file
from snakeform.sweep.backends import WARNINGS, local_backend, ray_backend, ray_session
from snakeform.sweep.report import write_summary
from snakeform.sweep.results import JOURNAL, Journal, read_journal, write_tables
from snakeform.sweep.spec import RunSpec, Sweep, expand
from snakeform.sweep.summary import summary_plots

TIMING = "timing.jsonl"  # one line per invocation: its wall and CPU time
TABLE_PERIOD_S = 30.0  # the csv/parquet tables are rewritten at most this often during a sweep
Backend = Literal["local", "ray"]
# What the tables, the summary and the plots import, about 1.2 s of a fresh process (scipy.stats
# 0.8 s): imported on a thread while the runs go, where the driver only waits for them.
SUMMARY_MODULES = (
    "pyarrow.parquet",
    "scipy.stats",
    "matplotlib.backends.backend_agg",
    "matplotlib.figure",
)


@dataclass(frozen=True, slots=True)
class SweepSummary:
    """What a sweep invocation did: total runs in the sweep, skipped (already done), executed
    now, failed (among all rows of the sweep), the out directory, the tables and the plots;
    wall_s (s) and cpu_s (s: the CPU time of this process and its ended child processes): the
    invocation's record in timing.jsonl (``wall_s``, ``process_cpu_s``), which summary.md's
    cost table shows, up to the tables (the plots and summary.md after them are not in it);
    runs_cpu_s (s): the sum of the executed runs' own CPU time, wherever they ran."""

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
    cpu_s: float = 0.0
    runs_cpu_s: float = 0.0


def _preload(modules: tuple[str, ...] = SUMMARY_MODULES) -> threading.Thread:
    """Start importing ``modules`` on a daemon thread. Start it only once this thread imports
    nothing more until it joins it: two threads importing at once can deadlock on a circular
    import, which importlib then raises."""

    def load() -> None:
        for name in modules:
            with contextlib.suppress(Exception):  # the import where it is used reports it
                importlib.import_module(name)

    thread = threading.Thread(target=load, name="snakeform-sweep-preload", daemon=True)
    thread.start()
    return thread


def check_options(
    backend: str,
    workers: int | None,
    address: str | None,
    keep_logs: bool,
    scan_rate_hz: float | None,
) -> None:
    """InputError, named by its CLI option, for a combination of :func:`run_sweep`'s options
    that cannot run (the CLI checks them before it reads the sweep file)."""
    if backend not in ("local", "ray"):
        raise InputError("--backend", "", f"must be local or ray, got {backend!r}")
    if address and backend != "ray":
        raise InputError("--address", "", "is only used with --backend ray")
    if workers is not None and workers < 1:
        raise InputError("--workers", "", f"must be >= 1, got {workers}")
    if scan_rate_hz is not None and not keep_logs:
        raise InputError("--scan-rate", "", "is only used with --keep-logs")
    try:
        check_scan_rate(scan_rate_hz)
    except ValueError as e:
        raise InputError("--scan-rate", "", str(e)) from None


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


def _signals_as_interrupt() -> tuple[Callable[[], None], Callable[[], int | None]]:
    """Treat SIGTERM and SIGHUP like Ctrl-C while the sweep runs (finished runs are kept,
    workers stopped, exit 128 + signum, as for run; a hung-up terminal is muted first), as a
    KeyboardInterrupt that names its signal (SignalInterrupt), and SIGINT too when it
    came in ignored (a script's background job inherits it so; ``run`` stops on it there);
    returns the function that restores the previous handlers, and one that gives the signal
    that came (None: none did; Ray's wait raises a KeyboardInterrupt of its own in place of
    the one the handler raised). Only in the main thread.
    (KeyboardInterrupt itself, not log.signals.Interrupted: once, a Ray driver that
    Interrupted stopped inside ray.wait aborted on a failed internal check.)"""
    if threading.current_thread() is not threading.main_thread():
        return (lambda: None), (lambda: None)
    stack = contextlib.ExitStack()
    signums = (signal.SIGTERM, signal.SIGHUP)
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signums += (signal.SIGINT,)
    stop = stack.enter_context(graceful_signals(signums, False, SignalInterrupt))
    return stack.close, (lambda: stop.signum)


def _process_cpu_s() -> float:
    """CPU time (s) of this process and of its children that have ended (the local pool's
    workers, once it is shut down); a Ray cluster's workers are not counted here."""
    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def read_timings(path: Path) -> list[dict[str, Any]]:
    """The timing lines of every invocation of a sweep (unreadable lines skipped)."""
    if not path.is_file():
        return []
    out = []
    for line in path.read_bytes().splitlines():
        with contextlib.suppress(orjson.JSONDecodeError):
            out.append(orjson.loads(line))
    return [t for t in out if isinstance(t, dict)]


OUTPUT_NAMES = frozenset(
    ("sweep.yaml", JOURNAL, "results.csv", "results.parquet", "summary.md", "cells.csv",
     "compare.csv", TIMING, ".lock")
)  # fmt: skip
"""The files a sweep writes in its folder, besides its plots (``*.png``) and ``logs/``."""
OUTPUT_PATTERNS = (*sorted(OUTPUT_NAMES), "*.png")
"""Every file a sweep writes in its folder, as glob patterns (what ``--force`` may replace)."""


def check_inputs_kept(out_dir: Path, sweep: Sweep) -> None:
    """InputError (flag ``--out``) when the sweep would write over its own sweep file or base
    scenario, which --force must not overwrite: one of them is (or is a link to) a file in
    out_dir under the name of one of its outputs (the sweep file may be the folder's own
    sweep.yaml: it is copied onto itself)."""
    try:
        names = [n for n in os.listdir(out_dir) if any(fnmatchcase(n, p) for p in OUTPUT_PATTERNS)]
    except OSError:  # no folder yet, or not one: nothing in it to overwrite
        return
    for given in (sweep.path, sweep.base):
        for name in names:
            if not same_file(out_dir / name, given):
                continue
            if name == "sweep.yaml" and same_file(given, sweep.path):
                continue
            raise InputError(
                "--out",
                "",
                f"{out_dir} would overwrite the input {given} ({name}); write elsewhere",
            )


def _unfinished(specs: list[RunSpec], done: dict[str, dict[str, Any]]) -> list[RunSpec]:
    """The specs whose latest journal line (in done) is not an ``ok`` one."""
    return [s for s in specs if done.get(s.run_id, {}).get("status") != "ok"]


def folder_owner(out_dir: Path) -> str | None:
    """The name of the sweep whose outputs ``out_dir`` holds (from its last timing line), ""
    for a sweep's folder from before timing lines named the sweep (a journal, no name), and
    None when it holds no sweep's outputs."""
    timings = read_timings(out_dir / TIMING)
    if timings and isinstance(timings[-1].get("sweep"), str):
        return timings[-1]["sweep"]
    return "" if (out_dir / JOURNAL).is_file() or timings else None


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _show_warnings(caught, shown: set[str], bar) -> None:
    """Print each warning of a run's (backends.WARNINGS) that no run printed before: one line
    (snakeform's own as its errors are printed, another library's as Python's first line),
    above the progress bar."""
    for text, category, filename, lineno in caught:
        if is_own_warning(filename):
            line = warning_line("sweep", text, category)
        else:
            line = one_line(f"{filename}:{lineno}: {category}: {text}")
        if line not in shown:
            shown.add(line)
            bar.write(line, file=sys.stderr)


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    backend: Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    keep_logs: bool = False,
    progress: bool = True,
    scan_rate_hz: float | None = None,
) -> SweepSummary:
    """Run the sweep's runs that are not done yet, journal each as it finishes, then write the
    tables, the summary and the plots. See the module docstring for the outputs.

    workers: processes (local; default: the cores available) or tasks in flight (ray; default:
    the cores available locally, the cluster's CPUs with an address). keep_logs: keep every
    run's MCAP as out_dir/logs/<run_id>.mcap (on Ray the log bytes are sent back to the driver).
    scan_rate_hz: the scans' rate in the kept logs (Hz; None: every scan; 0: none), only with
    keep_logs (the logs that are not kept have no scans).
    """
    from tqdm import tqdm

    check_options(backend, workers, address, keep_logs, scan_rate_hz)
    t0, cpu0 = time.perf_counter(), _process_cpu_s()
    out = Path(out_dir)
    specs = expand(sweep)
    axis_names = sweep.axis_names
    ray_stack = contextlib.ExitStack()
    with ray_stack:
        limit, connected = workers, False
        # Ray first, before any file is made (a cluster that does not answer leaves nothing
        # behind), and only when a run is left to do (the journal is read again under the lock).
        if backend == "ray" and _unfinished(specs, read_journal(out / JOURNAL)):
            limit, connected = ray_stack.enter_context(ray_session(workers, address)), True
        out.mkdir(parents=True, exist_ok=True)
        with _lock(out):
            (out / "sweep.yaml").write_bytes(sweep.path.read_bytes())
            journal_path = out / JOURNAL
            done = read_journal(journal_path)
            pending = _unfinished(specs, done)
            logs_dir = out / "logs"
            if keep_logs:  # a run done without its log kept (an earlier call's choice) runs again
                ran_before = {s.run_id for s in pending}
                pending += [
                    s
                    for s in specs
                    if s.run_id not in ran_before and not (logs_dir / f"{s.run_id}.mcap").is_file()
                ]
            # seed by seed across the cells (stable: grid order within a seed), so that a sweep
            # stopped early has the same seeds in every cell: a balanced, paired design
            pending.sort(key=lambda s: sweep.seeds.index(s.seed))
            pending = [dataclasses.replace(s, scan_rate_hz=scan_rate_hz) for s in pending]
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
                if pending and not connected:  # the journal changed since it was first read
                    limit = ray_stack.enter_context(ray_session(workers, address))
                outcomes = ray_backend(pending, limit or 1, return_logs=keep_logs)

            def current_rows() -> list[dict[str, Any]]:
                return [done[s.run_id] for s in specs if s.run_id in done]

            journal = Journal(journal_path)
            ran = {s.run_id for s in pending}

            def record_timing(interrupted: bool) -> dict[str, Any]:
                rows = current_rows()
                timing = {
                    "sweep": sweep.name,
                    "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                    "backend": backend,
                    "workers": (limit if backend == "ray" else workers or default_workers()),
                    "executed": executed,
                    "interrupted": interrupted,
                    "wall_s": round(time.perf_counter() - t0, 3),
                    "runs_cpu_s": round(
                        sum(r.get("cpu_s") or 0.0 for r in rows if r["run_id"] in ran), 3
                    ),
                    "process_cpu_s": round(_process_cpu_s() - cpu0, 3),
                }
                with (out / TIMING).open("ab") as fh:
                    fh.write(orjson.dumps(timing) + b"\n")
                return timing

            def write_outputs(interrupted: bool):
                """Every output from the runs finished so far: (rows, timing, plots, notes)."""
                rows = current_rows()
                write_tables(rows, axis_names, out)
                timing = record_timing(interrupted)
                plots, notes = summary_plots(rows, sweep.axes, out, seed=sweep.seed_base)
                write_summary(sweep, rows, read_timings(out / TIMING), out, notes)
                return rows, timing, plots, notes

            restore, signalled = _signals_as_interrupt()
            bar = tqdm(
                total=len(pending),
                unit="run",
                desc=sweep.name,
                disable=not progress or not pending,
                dynamic_ncols=True,
            )
            executed = failed_now = 0
            shown: set[str] = set()
            last_tables = time.monotonic()
            preload: threading.Thread | None = None
            try:
                for row, log_bytes in outcomes:
                    _show_warnings(row.pop(WARNINGS, ()), shown, bar)
                    if log_bytes is not None:
                        (logs_dir / f"{row['run_id']}.mcap").write_bytes(log_bytes)
                    journal.append(row)
                    done[row["run_id"]] = row
                    executed += 1
                    failed_now += row["status"] != "ok"
                    bar.update(1)
                    bar.set_postfix(failed=failed_now, refresh=False)
                    if preload is None:  # the backend has set up (its imports, ray.init, ...)
                        preload = _preload()
                    if time.monotonic() - last_tables > TABLE_PERIOD_S:
                        preload.join()  # started at the first row, before any table
                        write_tables(current_rows(), axis_names, out)
                        last_tables = time.monotonic()
            except BaseException as exc:  # interrupted: every output shows what finished
                outcomes.close()  # stops and reaps the workers, so their CPU time is counted
                with contextlib.suppress(Exception):
                    if preload is not None:
                        preload.join()
                    write_outputs(interrupted=True)
                signum = signalled()
                if signum is not None and not isinstance(exc, SignalInterrupt):
                    raise SignalInterrupt(signum) from None
                raise
            finally:
                outcomes.close()
                restore()
                bar.close()
                journal.close()
            ray_stack.close()  # the runs are done: Ray is not needed for the summary
            if preload is not None:
                preload.join()
            rows, timing, plots, notes = write_outputs(interrupted=False)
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
        wall_s=timing["wall_s"],
        cpu_s=timing["process_cpu_s"],
        runs_cpu_s=timing["runs_cpu_s"],
    )
