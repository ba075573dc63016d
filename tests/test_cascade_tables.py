"""tools/cascade_tables.py: docs/cascades.md's tables from a sweep's cells.csv and compare.csv."""

from __future__ import annotations

import csv

import pytest

from tools.cascade_tables import SHOWN, cell_tables, compare_table


def _write(path, header, rows):
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def test_tables_show_each_policys_interval_and_its_difference_to_the_reference(tmp_path):
    metrics = [m for m, _, _ in SHOWN]
    header = ["formation.followers", "policy", "runs", "failed"]
    header += [f"{m}_{k}" for m in metrics for k in ("n", "mean", "lo", "hi")]
    row = {"paper": [20, 0.5, 0.25, 0.75], "stop": [20, 2.0, "", ""]}
    _write(
        tmp_path / "cells.csv",
        header,
        [[5, p, 20, 0, *(v for _ in metrics for v in row[p])] for p in ("paper", "stop")],
    )
    compare = [["cell", "metric", "a", "b", "n", "paired", "diff", "lo", "hi", "p"]]
    # compare.csv holds a - b with a = paper: the table shows stop - paper, signs flipped
    compare += [
        ["followers=5, dropout_rate=0.15", m, "paper", "stop", 20, True, -1.5, -2.0, -1.0, 0.001]
        for m in metrics
    ]
    compare += [["all", m, "paper", "stop", 20, True, 9, 9, 9, 1.0] for m in metrics]
    _write(tmp_path / "compare.csv", compare[0], compare[1:])

    cells = cell_tables(tmp_path)
    assert "**5 followers** (20 runs per policy)" in cells
    assert "| paper | 0.50 [0.25, 0.75] | 0.50 [0.25, 0.75] | 0.5 [0.2, 0.8]" in cells
    assert "| stop | 2.00 | 2.00 | 2.0 |" in cells  # no interval: shown without brackets
    diff = compare_table(tmp_path, "paper")
    assert "| 5 | stop | 1.50 [1.00, 2.00], p 0.001 |" in diff
    assert "| 9" not in diff and "all" not in diff  # pooled rows are summary.md's, not these


def test_a_missing_file_or_column_is_one_line_and_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cell_tables(tmp_path)
    assert exc.value.code == 2
    assert "cells.csv: not found" in capsys.readouterr().err
    _write(tmp_path / "cells.csv", ["seed", "runs"], [[0, 1]])
    with pytest.raises(SystemExit) as exc:
        cell_tables(tmp_path)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "no column formation.followers, policy" in err
    assert len(err.strip().splitlines()) == 1
