"""Running a sweep's runs: :func:`run_one` (the same on either backend), a local process pool
and Ray tasks. Each backend yields (row, log bytes or None) as runs finish; a row whose run
warned carries its warnings under :data:`WARNINGS`, for the driver to print each once."""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import signal
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from snakeform.errors import SweepError, first_line, warning_printer
from snakeform.inputs import is_decimal
from snakeform.sweep.results import base_row, failed_row, metric_values, one_line
from snakeform.sweep.spec import RunSpec, scenario_of

Outcome = tuple[dict[str, Any], bytes | None]
# A row's key for its run's warnings, (message's first line, category name, file, line) each:
# the driver takes it out before the row is recorded. Printed by each worker, a warning came
# once per worker process (twice with two), and under Ray after a prefix naming the process.
WARNINGS = "_warnings"


def _temp_prefix(spec: RunSpec) -> str:
    """The start of a run's temporary log's name, which names the run (its id's hash)."""
    return f"snakeform-sweep-{spec.run_id.rsplit('_', 1)[-1]}-"


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run one sweep run: load the scenario with the run's overrides, simulate it writing its
    MCAP log (only the topics the metrics read, in lz4 chunks, unless ``spec.keep_log``; then
    every topic, the scans at ``spec.scan_rate_hz``, and zstd chunks), compute
    :func:`snakeform.analysis.run_metrics` from the log, delete the log unless
    ``spec.keep_log``, and return the row. Any exception is caught and reported in the row
    (``status`` ``failed``, ``error`` one line); ``wall_s`` (s) covers the whole run, metrics
    included, and ``cpu_s`` (s) is the CPU time this process spent on it."""
    from snakeform.analysis import run_metrics
    from snakeform.sim import RunOptions, run

    t0, c0 = time.perf_counter(), time.process_time()
    if spec.log_path is not None:
        log = Path(spec.log_path)
    else:
        fd, name = tempfile.mkstemp(prefix=_temp_prefix(spec), suffix=".mcap")
        os.close(fd)
        log = Path(name)
    try:
        scenario = scenario_of(spec.scenario, spec.scenario_text, spec.overrides)
        log.parent.mkdir(parents=True, exist_ok=True)
        # A log only read for its metrics holds only the topics they read, and is compressed
        # with lz4: it costs a third of the instructions of a full log without the scans,
        # and its writer thread less again (docs/performance.md, "The sweep's lean log").
        # overwrite: the temporary file just made, or the sweep's own log of a run it reruns.
        if spec.keep_log:
            options = RunOptions(out=log, scan_rate_hz=spec.scan_rate_hz, overwrite=True)
        else:
            options = RunOptions(
                out=log, log_content="metrics", log_compression="lz4", overwrite=True
            )
        run(scenario, options)
        metrics = metric_values(run_metrics(log, window_s=spec.window_s))
    except Exception as e:
        return failed_row(spec, one_line(e), time.perf_counter() - t0, time.process_time() - c0)
    finally:
        if not spec.keep_log:
            log.unlink(missing_ok=True)
    row = base_row(spec)
    row.update(metrics)
    row.update({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0})
    row.update({"status": "ok", "error": None})
    return row


def run_one_returning_log(spec: RunSpec) -> tuple[dict[str, Any], bytes | None]:
    """:func:`run_one` on a Ray worker with ``--keep-logs``: the log is written to a temporary
    file on the worker and its bytes returned to the driver with the row."""
    fd, name = tempfile.mkstemp(prefix=_temp_prefix(spec), suffix=".mcap")
    os.close(fd)
    try:
        row = run_one(dataclasses.replace(spec, log_path=name, keep_log=True))
        data = Path(name).read_bytes() if Path(name).stat().st_size else None
        return row, data
    finally:
        Path(name).unlink(missing_ok=True)


def _recorded(spec: RunSpec, return_log: bool = False) -> tuple[Any, list[tuple]]:
    """A worker's run (:func:`run_one`, or :func:`run_one_returning_log`) and the warnings it
    raised, as :data:`WARNINGS` holds them."""
    with warnings.catch_warnings(record=True) as caught:
        out = run_one_returning_log(spec) if return_log else run_one(spec)
    return out, [
        (first_line(w.message), w.category.__name__, str(w.filename), w.lineno) for w in caught
    ]


def _with_warnings(row: dict[str, Any], caught: list[tuple]) -> dict[str, Any]:
    if caught:
        row[WARNINGS] = caught
    return row


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: the driver handles it and records what finished;
    # a worker just ends (its run is retried next time).
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    _one_line_warnings()


def _one_line_warnings() -> None:
    """A worker's own warnings in one line each, as the CLI prints the driver's."""
    if not getattr(warnings.showwarning, "snakeform", False):
        warnings.showwarning = warning_printer("sweep", warnings.showwarning)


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
                        pending[ex.submit(_recorded, spec)] = spec
                    except BrokenProcessPool:
                        queue.insert(0, spec)
                        broken = True
                if not pending:
                    break
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    spec = pending.pop(fut)
                    try:
                        row = _with_warnings(*fut.result())
                    except BrokenProcessPool as e:
                        broken = True
                        row = failed_row(
                            spec,
                            "worker process died while running this run or one beside it: "
                            + one_line(e),
                        )
                    except Exception as e:
                        row = failed_row(spec, f"worker failed: {one_line(e)}")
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


RAY_CONNECT_TIMEOUT_S = 10.0  # a host:port that answers no TCP connect in this time is refused
RAY_CANCEL_WAIT_S = 10.0  # how long cancelled tasks get to remove their temporary logs


def _check_reachable(address: str) -> None:
    """SweepError for a ``host:port`` address that takes no TCP connection (Ray would wait
    for it for good), ``auto`` included: the address Ray finds for it is checked; other forms
    (``ray://...``) are left to Ray."""
    import socket

    flag = address
    if address == "auto":
        found = _auto_address()
        if found is None:  # Ray finds no cluster, and says so itself at once
            return
        flag = f"auto (Ray finds {found}: RAY_ADDRESS, or its record of a cluster, maybe stale)"
        address = found
    host, sep, port = address.rpartition(":")
    if sep and not host.strip("[]") and "/" not in address:  # Ray's own traceback followed
        raise SweepError(f"--address {address}: no host: give HOST:PORT, auto or ray://HOST:PORT")
    if not sep or not is_decimal(port) or "/" in address:
        return
    try:
        with socket.create_connection((host.strip("[]"), int(port)), RAY_CONNECT_TIMEOUT_S):
            pass
    except (OSError, ValueError, OverflowError) as e:
        reason = "no answer" if isinstance(e, TimeoutError) else one_line(e)
        raise SweepError(
            f"--address {flag}: cannot connect: {reason} "
            f"(within {RAY_CONNECT_TIMEOUT_S:g} s; is the head node up: ray start --head?)"
        ) from None


def _auto_address() -> str | None:
    """The host:port Ray's ``auto`` stands for: RAY_ADDRESS, else the cluster Ray recorded in
    its temporary folder (``ray start`` writes it; a cluster gone without ``ray stop`` leaves
    it behind), else a GCS process running here. None when Ray finds none."""
    try:
        from ray._private.services import canonicalize_bootstrap_address

        return canonicalize_bootstrap_address("auto")
    except Exception:  # none found (ConnectionError), or Ray's internals moved
        return None


@contextlib.contextmanager
def ray_session(workers: int | None, address: str | None) -> Iterator[int]:
    """Ray, connected for the length of the block; yields how many tasks may be in flight
    (``workers``; default: the cluster's CPUs).

    With ``address``, connect to that cluster (``ray.init(address=...)``, after a TCP check of
    a ``host:port``); otherwise start a new local instance (even beside a running cluster) with
    ``workers`` CPUs (default: all cores), no dashboard and no usage statistics, addressed on
    the loopback interface. Ray is shut down at the end if this call started or connected it.
    SweepError when Ray cannot start or connect."""
    ray = _import_ray()
    owned = not ray.is_initialized()
    main = threading.current_thread() is threading.main_thread()
    sigterm = signal.getsignal(signal.SIGTERM) if main else None
    if owned:
        common = {"log_to_driver": False, "logging_level": "ERROR"}
        try:  # Ray raises ConnectionError, ValueError, RuntimeError, ...
            if address:
                _check_reachable(address)
                ray.init(address=address, **common)
            else:
                os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
                ray.init(
                    address="local",
                    num_cpus=workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    _node_ip_address="127.0.0.1",
                    **common,
                )
        except SweepError:
            raise
        except Exception as e:
            what = f"--address {address}: cannot connect" if address else "cannot start Ray"
            raise SweepError(f"{what}: {one_line(e)}") from None
        finally:
            if main:  # ray.init's own SIGTERM handler exits with status 15 at once
                signal.signal(signal.SIGTERM, sigterm)
    try:
        yield workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    finally:
        if owned:
            # Ray's process reaper may SIGTERM the whole process group as Ray stops: the
            # driver, which has recorded what finished, is not to be killed by it.
            if main:
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
            try:
                ray.shutdown()
            finally:
                if main:
                    signal.signal(signal.SIGTERM, sigterm)


def _ray_task(spec: RunSpec, return_log: bool) -> Any:
    """A run as a Ray task. Ray cancels a running task with SIGINT; a worker that inherited
    it ignored (a sweep started in a script's background) would not stop, nor remove its
    temporary log, so the task takes SIGINT as KeyboardInterrupt again."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        with contextlib.suppress(ValueError):  # not the main thread: leave it
            signal.signal(signal.SIGINT, signal.default_int_handler)
    _one_line_warnings()
    return _recorded(spec, return_log)


def ray_backend(
    specs: Sequence[RunSpec], limit: int, return_logs: bool = False
) -> Iterator[Outcome]:
    """Run specs as Ray tasks (one CPU each) on the Ray of :func:`ray_session`, at most
    ``limit`` in flight; yield (row, log bytes or None) as they finish. Closed early (an
    interrupt), it cancels the tasks in flight, which remove their temporary logs as they stop,
    and removes those left on this machine."""
    import ray

    task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    queue = list(specs)
    refs: dict[Any, RunSpec] = {}
    try:
        while queue or refs:
            while queue and len(refs) < limit:
                spec = queue.pop(0)
                refs[task.remote(spec, return_logs)] = spec
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                spec = refs.pop(ref)
                try:
                    out, caught = ray.get(ref)
                except Exception as e:  # the task or its worker died
                    yield failed_row(spec, f"ray task failed: {one_line(e)}"), None
                    continue
                row, log = out if return_logs else (out, None)
                yield _with_warnings(row, caught), log
    finally:
        if refs:  # a KeyboardInterrupt in each task: its finally deletes its temporary log
            for ref in refs:
                with contextlib.suppress(Exception):
                    ray.cancel(ref)
            with contextlib.suppress(Exception):
                ray.wait(list(refs), num_returns=len(refs), timeout=RAY_CANCEL_WAIT_S)
            # A cancelled task's ref is ready before its worker has run its finally, and
            # Ray's shutdown may kill it first: the driver's own machine (a local instance, or
            # the head node's workers) is swept here too.
            temp = Path(tempfile.gettempdir())
            for spec in refs.values():
                for stale in temp.glob(_temp_prefix(spec) + "*.mcap"):
                    stale.unlink(missing_ok=True)
