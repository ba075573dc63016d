"""tools/chain_tables.py: docs/chains.md's run-matrix tables from a sweep's results.csv."""

from __future__ import annotations

import csv

import pytest

from snakeform.sweep.results import METRIC_NAMES
from tools.chain_tables import main, table

HEAD = ["run_id", "seed", "mode", "controller.tracking", *METRIC_NAMES, "loss_causes", "wall_s",
        "status"]  # fmt: skip


def _row(seed, mode, law, collisions=0, losses=0, depth=0, survived=True, gave_up=0, ok=True,
         causes="{}"):  # fmt: skip
    metrics = {
        "collisions": collisions,
        "loss_events": losses,
        "max_cascade_depth": depth,
        "mean_reacquire_s": 1.0,
        "survived": survived,
        "gave_up": gave_up,
    }
    return [f"r{seed}{mode}{law}", seed, mode, law, *(metrics[m] for m in METRIC_NAMES), causes,
            9.0, "ok" if ok else "failed"]  # fmt: skip


def _write(folder, rows):
    folder.mkdir()
    with (folder / "results.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEAD)
        w.writerows(rows)
    return folder


def test_a_cell_counts_its_runs_and_names_the_seeds_that_did_not_survive(tmp_path):
    folder = _write(
        tmp_path / "chains_x",
        [
            _row(1, "kinematic", "paper", losses=2, depth=1, causes='{"light": 2}'),
            _row(
                2,
                "kinematic",
                "paper",
                collisions=1,
                losses=7,
                depth=3,
                survived=False,
                gave_up=2,
                causes='{"out_of_fov": 4, "light": 3}',
            ),  # fmt: skip
            _row(3, "kinematic", "paper", losses=4, causes='{"occluded": 4}'),
            _row(1, "kinematic", "trail"),
            _row(2, "kinematic", "trail", ok=False),
        ],
    )
    text = table(folder)
    # The causes are summed over the cell's runs, the most frequent first (ties by name).
    row = "| kinematic | paper | 3 | 1 (1) | 2 of 3 | 2 (1) | 4 (2-7) | 3 | light 5, "
    assert row + "occluded 4, out_of_fov 4 | 2 |" in text
    # A failed run is counted apart and never as a survivor.
    row = "| kinematic | trail | 2 (1 failed) | 0 (0) | 1 of 2 | 0 (0) | 0 | 0 | none | - |"
    assert row in text
    across = table(folder, by="controller.tracking")
    assert "| mode | paper | trail |" in across
    assert "| kinematic | 1 / 2 of 3 / 2 | 0 / 1 of 2 / 0, 1 failed |" in across


def test_a_missing_file_column_or_axis_is_one_line_and_status_2(tmp_path, capsys, monkeypatch):
    folder = _write(tmp_path / "ok", [_row(1, "dynamic", "paper")])
    for argv, reason in (
        ([str(tmp_path / "nowhere")], "not found"),
        ([str(folder), "--by", "policy"], "no grid axis policy"),
    ):
        monkeypatch.setattr("sys.argv", ["chain_tables.py", *argv])
        with pytest.raises(SystemExit) as e:
            main()
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert reason in err and err.count("\n") == 1
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "results.csv").write_text("run_id,seed\nx,1\n")
    monkeypatch.setattr("sys.argv", ["chain_tables.py", str(bad)])
    with pytest.raises(SystemExit) as e:
        main()
    assert e.value.code == 2 and "no column status" in capsys.readouterr().err
