"""A sweep's warnings, printed once by the driver, and its signals in a background job."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from snakeform.errors import _PACKAGE
from snakeform.sweep import backends as B
from snakeform.sweep import driver, load_sweep, run_sweep
from snakeform.sweep.results import JOURNAL, failed_row
from snakeform.sweep.spec import expand

REPO = Path(__file__).resolve().parent.parent
OPEN = REPO / "scenarios" / "open_square.yaml"
OWN = ("the kernels' cache could not be written", "KernelCacheWarning", _PACKAGE + "k.py", 44)
FOREIGN = ("overflow in exp", "RuntimeWarning", "/lib/numpy/core.py", 7)


def _sweep(tmp_path: Path):
    path = tmp_path / "w.yaml"
    path.write_text(f"base: {OPEN}\nseeds: 3\nduration_s: 1\ngrid:\n  mode: [kinematic]\n")
    return load_sweep(path)


def test_a_workers_run_returns_the_warnings_it_raised(tmp_path, monkeypatch):
    def warns(spec):
        warnings.warn("first line\nsecond line", UserWarning, stacklevel=1)
        return failed_row(spec, "not run")

    monkeypatch.setattr(B, "run_one", warns)
    spec = expand(_sweep(tmp_path))[0]
    row, caught = B._recorded(spec)
    assert row["run_id"] == spec.run_id
    assert [(text, category) for text, category, _, _ in caught] == [("first line", "UserWarning")]
    assert caught[0][2] == __file__


def test_each_warning_is_printed_once_for_the_sweep_and_kept_out_of_its_rows(
    tmp_path, monkeypatch, capsys
):
    def backend(specs, workers):  # three runs on two workers: each worker warns once
        for k, spec in enumerate(specs):
            row = failed_row(spec, "not run")
            if k < 2:
                row[B.WARNINGS] = [OWN, FOREIGN]
            yield row, None

    monkeypatch.setattr(driver, "local_backend", backend)
    run_sweep(_sweep(tmp_path), tmp_path / "out", progress=False)
    err = capsys.readouterr().err.splitlines()
    own = "snakeform sweep: warning: the kernels' cache could not be written"
    assert err.count(own) == 1, err
    assert err.count("/lib/numpy/core.py:7: RuntimeWarning: overflow in exp") == 1, err
    with (tmp_path / "out" / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 and B.WARNINGS not in rows[0]
    journal = (tmp_path / "out" / JOURNAL).read_text()
    assert B.WARNINGS not in journal


def test_a_sweep_in_a_scripts_background_stops_on_sigint(tmp_path):
    """A background job of a script inherits SIGINT ignored; the sweep stops on it as run does."""
    sweep = tmp_path / "long.yaml"
    sweep.write_text(
        f"base: {OPEN}\nduration_s: 600\nseeds: 2\noverrides: {{mode: kinematic}}\n"
        "grid:\n  formation.followers: [1]\n"
    )
    scratch = tmp_path / "o" / ".tmp"  # where a local run writes its log
    argv = ["sweep", str(sweep), "--workers", "1", "--no-progress", "--out", str(tmp_path / "o")]
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakeform.cli", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    try:
        for _ in range(240):  # the first run's temporary log appears once its worker is up
            if list(scratch.glob("*.mcap")):
                break
            time.sleep(0.25)
        else:
            pytest.fail("the run's temporary log never appeared")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().endswith("snakeform sweep: interrupted by SIGINT"), err
