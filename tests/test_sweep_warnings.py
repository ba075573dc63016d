"""A sweep's warnings: raised in its workers, printed once by the driver."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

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
