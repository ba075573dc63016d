"""Sweeps: grid expansion, outputs, resuming, failures, local against Ray, bad input.

The sweeps are tiny (2 short kinematic runs on the empty floor) so that the file stays fast; one
local sweep is shared by several tests, and Ray is started once.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import io
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import orjson
import pyarrow.parquet as pq
import pytest

from snakeform.analysis import GEOMETRIC_CAUSES, run_metrics
from snakeform.errors import InputError
from snakeform.sweep import (
    METRIC_NAMES,
    derived_metrics,
    expand,
    load_sweep,
    read_journal,
    run_sweep,
    summary_plots,
)

REPO = Path(__file__).resolve().parent.parent
OPEN = REPO / "scenarios" / "open_square.yaml"
AXES = ("formation.followers",)


def write_sweep(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def tiny_sweep(dir_: Path) -> Path:
    """Two runs (1 and 2 followers), 6 s, kinematic, with a lossy camera so that the chain
    loses its leaders and the metrics are not all zero."""
    return write_sweep(
        dir_ / "tiny.yaml",
        f"""
base: {OPEN}
duration_s: 6
seeds: 1
seed_base: 3
overrides:
  mode: kinematic
  sensors.camera.dropout_rate: 0.5
  sensors.camera.burst_length: 30
grid:
  formation.followers: [1, 2]
""",
    )


def rows_without_wall(path: Path) -> list[dict]:
    """The journal's rows without their wall and CPU times."""
    rows = [orjson.loads(line) for line in path.read_bytes().splitlines() if line.strip()]
    for r in rows:
        r.pop("wall_s")
        r.pop("cpu_s")
    return sorted(rows, key=lambda r: r["run_id"])


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The tiny sweep run once on the local backend with --keep-logs, through the CLI."""
    from snakeform.cli import main

    d = tmp_path_factory.mktemp("local")
    sweep = tiny_sweep(d)
    out = d / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(
            [
                "sweep",
                str(sweep),
                "--out",
                str(out),
                "--workers",
                "2",
                "--keep-logs",
                "--no-progress",
            ]
        )
    (d / "stdout.txt").write_text(printed.getvalue())  # beside the sweep's folder
    return sweep, out, code


def test_more_local_workers_than_cores_is_warned_in_one_line(
    local_run, tmp_path, monkeypatch, capsys
):
    from snakeform.cli import main
    from snakeform.sweep import driver

    sweep, done, _ = local_run
    out = tmp_path / "out"  # a copy: the shared folder's timing lines stay the first run's
    shutil.copytree(done, out)
    monkeypatch.setattr(driver, "default_workers", lambda: 2)
    argv = ["sweep", str(sweep), "--out", str(out), "--keep-logs", "--no-progress", "--workers"]
    assert main([*argv, "3"]) == 0  # every run done: nothing is run again
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "snakeform sweep: warning: --workers 3 runs up to 3 simulator processes at once on 2 cores"
    ]
    assert main([*argv, "2"]) == 0
    assert capsys.readouterr().err == ""
    # bad input is still its one line: the warning comes after every check
    assert main(["sweep", str(REPO / "scenarios" / "open_square.yaml"), "--workers", "3"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_grid_expansion_order_and_stable_run_ids(tmp_path):
    text = f"""
base: {OPEN}
seeds: 2
grid:
  formation.followers: [1, 2, 3]
  recovery: [paper, stop]
"""
    a = load_sweep(write_sweep(tmp_path / "a.yaml", text))
    specs = expand(a)
    assert a.size == len(specs) == 3 * 2 * 2
    assert [(dict(s.axes)["formation.followers"], dict(s.axes)["recovery"], s.seed) for s in specs][
        :5
    ] == [(1, "paper", 0), (1, "paper", 1), (1, "stop", 0), (1, "stop", 1), (2, "paper", 0)]
    ids = [s.run_id for s in specs]
    assert len(set(ids)) == len(ids)
    assert ids[0].startswith("followers=1_recovery=paper_seed=0_")
    # the chain length overrides any edges of the base; the seed comes last
    ov = dict(specs[0].overrides)
    assert ov["formation.edges"] is None and ov["seed"] == 0
    assert ov["sensors.lidar.num_threads"] == 1  # the runs fill the cores, not the lidar
    # the same file elsewhere gives the same ids; another duration gives other ids
    b = load_sweep(write_sweep(tmp_path / "b.yaml", text))
    assert [s.run_id for s in expand(b)] == ids
    c = load_sweep(write_sweep(tmp_path / "c.yaml", text + "duration_s: 7\n"))
    assert not set(s.run_id for s in expand(c)) & set(ids)
    # seed_base shifts the seeds
    d = load_sweep(write_sweep(tmp_path / "d.yaml", text + "seed_base: 10\n"))
    assert sorted({s.seed for s in expand(d)}) == [10, 11]


def test_a_named_axis_sets_several_paths_and_a_mode_axis_runs_dynamic(tmp_path):
    text = f"""
base: {OPEN}
duration_s: 2
seeds: 2
seed_base: 5
grid:
  mode: [kinematic, dynamic]
  policy:
    stop: {{recovery: stop}}
    trail: {{recovery: paper, controller.tracking: trail}}
"""
    sweep = load_sweep(write_sweep(tmp_path / "named.yaml", text))
    specs = expand(sweep)
    assert sweep.size == 8 and sweep.seeds == (5, 6)
    trail = next(s for s in specs if dict(s.axes)["policy"] == "trail")
    assert trail.axes == (("mode", "kinematic"), ("policy", "trail"))
    assert trail.run_id.startswith("mode=kinematic_policy=trail_seed=5_")
    ov = dict(trail.overrides)
    assert (ov["recovery"], ov["controller.tracking"], ov["mode"]) == (
        "paper",
        "trail",
        "kinematic",
    )
    # a variant's settings are part of the run id
    edited = load_sweep(
        write_sweep(tmp_path / "e.yaml", text.replace("paper, controller", "stop, controller"))
    )
    assert expand(edited)[1].run_id == specs[1].run_id  # mode=kinematic, policy=stop, seed 6
    assert not {s.run_id for s in expand(edited) if "trail" in s.run_id} & {s.run_id for s in specs}
    with pytest.raises(InputError, match=r"grid\.policy\.trail\.controller\.tracking: 'trial'"):
        load_sweep(
            write_sweep(tmp_path / "bad.yaml", text.replace("tracking: trail", "tracking: trial"))
        )
    with pytest.raises(InputError, match=r"grid\.recovery: overlaps grid\.policy"):
        load_sweep(write_sweep(tmp_path / "o.yaml", text + "  recovery: [stop]\n"))
    # one seed of the dynamic mode, both policies, really run: the mode reaches the log
    one = load_sweep(
        write_sweep(
            tmp_path / "dyn.yaml",
            text.replace("seeds: 2", "seeds: 1").replace("[kinematic, dynamic]", "[dynamic]"),
        )
    )
    s = run_sweep(one, tmp_path / "out", workers=2, keep_logs=True, progress=False)
    assert (s.executed, s.failed) == (2, 0)
    from snakeform.analysis import Run

    for run_id, row in read_journal(tmp_path / "out" / "results.jsonl").items():
        scenario = Run(tmp_path / "out" / "logs" / f"{run_id}.mcap").scenario
        assert scenario["mode"] == "dynamic"
        assert scenario["controller"]["tracking"] == (
            "trail" if row["policy"] == "trail" else "paper"
        )
    assert "| policy a | policy b |" in (tmp_path / "out" / "summary.md").read_text()


def test_out_folder_of_another_sweep_or_other_files_needs_force(local_run, tmp_path, capsys):
    from snakeform.cli import main

    sweep, src, _ = local_run
    other = write_sweep(tmp_path / "other.yaml", sweep.read_text() + "name: other\n")
    out = tmp_path / "out"
    shutil.copytree(src, out)
    assert main(["sweep", str(other), "--out", str(out), "--no-progress"]) == 2
    assert "holds the results of sweep 'tiny'; pass --force" in capsys.readouterr().err
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "notes.txt").write_text("x")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "junk"), "--no-progress"]) == 2
    assert "already holds files; pass --force" in capsys.readouterr().err
    assert not (tmp_path / "junk" / "results.jsonl").exists()  # refused before any work


def test_outputs_have_one_row_per_run_and_the_metrics_of_the_logs(local_run):
    sweep, out, code = local_run
    assert code == 0
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    table = pq.read_table(out / "results.parquet")
    assert len(rows) == table.num_rows == 2
    head = ["run_id", "seed", *AXES, *METRIC_NAMES]
    assert list(rows[0])[: len(head)] == head
    assert list(rows[0])[-4:] == ["wall_s", "cpu_s", "status", "error"]
    assert table.column_names == list(rows[0])
    assert table.schema.field("survived").type == "bool"
    assert table.schema.field("max_cascade_depth").type == "int64"
    # No run of the tiny sweep has every follower tracking again, or a chain cascade: those
    # columns are empty in every row, and typed as the numbers they are elsewhere (arrow's
    # null type made two sweeps' tables refuse to concatenate).
    for empty in ("all_tracking_after_s", "chain_recovery_mean_s"):
        assert table.column(empty).null_count == 2 and table.schema.field(empty).type == "double"
    assert [r["formation.followers"] for r in rows] == ["1", "2"]
    by_id = {r["run_id"]: r for r in table.to_pylist()}
    losses = 0
    for run_id, row in by_id.items():
        assert row["status"] == "ok" and row["error"] is None
        assert row["seed"] == 3 and row["wall_s"] > 0 and 0 < row["cpu_s"]
        log = out / "logs" / f"{run_id}.mcap"
        m = run_metrics(log, window_s=5.0)
        for name in METRIC_NAMES:
            assert row[name] == pytest.approx(m[name], rel=1e-12), name
        causes = orjson.loads(m["loss_causes"])
        geometric = sum(n for c, n in causes.items() if c in GEOMETRIC_CAUSES)
        assert row["geometric_losses"] == geometric
        assert row["open_losses"] == m["loss_events"] - m["recovered"]
        losses += row["loss_events"]
    assert losses > 0  # the lossy camera made the comparison non-trivial
    assert (out / "cascade_depth_vs_followers.png").stat().st_size > 1000
    assert (out / "survival_vs_followers.png").stat().st_size > 1000
    summary = (out / "summary.md").read_text()
    assert "| all | 2 | 0 |" in summary and "**Statistics.**" in summary
    # the invocation's cost: 2 runs executed, their CPU summed from the rows
    timing = [orjson.loads(x) for x in (out / "timing.jsonl").read_bytes().splitlines()]
    assert [(t["sweep"], t["executed"]) for t in timing] == [("tiny", 2)]
    cpu = sum(r["cpu_s"] for r in by_id.values())
    assert timing[0]["runs_cpu_s"] == pytest.approx(cpu, abs=1e-3)
    assert timing[0]["process_cpu_s"] >= timing[0]["runs_cpu_s"]  # pool workers + driver
    assert f"| local | 2 | 2 | {timing[0]['wall_s']:.1f} |" in summary
    # and the command printed the same figures
    printed = (out.parent / "stdout.txt").read_text()
    t = timing[0]
    assert f"2 run now in {t['wall_s']:.1f} s ({t['process_cpu_s']:.1f} CPU s)" in printed
    with (out / "cells.csv").open() as fh:
        cells = list(csv.DictReader(fh))
    assert [c["formation.followers"] for c in cells] == ["1", "2"]
    for c in cells:  # one seed per cell: a mean without an interval
        row = next(
            r for r in by_id.values() if str(r["formation.followers"]) == c["formation.followers"]
        )
        assert float(c["loss_events_mean"]) == row["loss_events"] and c["loss_events_lo"] == ""
        # the blips and the coincidence depth (issue 14's two counts) get their own columns
        assert float(c["blips_mean"]) == row["blips"]
        assert float(c["coincident_max_depth_mean"]) == row["coincident_max_depth"]
        # whether the leader stalled short of its route: a cell's fraction of such runs
        assert row["leader_stalled"] is False and float(c["leader_stalled_mean"]) == 0.0


def test_a_run_whose_log_is_not_kept_writes_a_metrics_log_in_lz4_with_the_same_metrics(
    tmp_path, monkeypatch
):
    """A sweep's log that is only read for its metrics is a metrics log (only the typed events,
    the followers' detection and controller topics and the leader's truth) in lz4 chunks; a
    kept log has every topic, the scans too, in zstd chunks, and both give the same row."""
    import dataclasses

    from mcap.reader import make_reader

    import snakeform.analysis
    from snakeform.log.reader import read_summary_info
    from snakeform.sweep.backends import run_one

    read = snakeform.analysis.run_metrics
    topics: list[set[str]] = []
    chunks: list[set[str]] = []

    def metrics_of(log, **kw):
        topics.append({c.topic for c in read_summary_info(log).channels})
        with open(log, "rb") as f:
            summary = make_reader(f).get_summary()
        chunks.append({c.compression for c in summary.chunk_indexes})
        return read(log, **kw)

    monkeypatch.setattr(snakeform.analysis, "run_metrics", metrics_of)
    spec = expand(load_sweep(tiny_sweep(tmp_path)))[1]  # the 2-follower run
    kept = dataclasses.replace(spec, log_path=str(tmp_path / "kept.mcap"), keep_log=True)
    rows = [run_one(spec), run_one(kept)]
    for r in rows:
        assert r.pop("status") == "ok" and r.pop("wall_s") > 0 and r.pop("cpu_s") > 0
    assert rows[0] == rows[1] and rows[0]["loss_events"] > 0
    lean = {"/events/typed", "/robot_0/truth"} | {
        f"/robot_{k}/{s}" for k in (1, 2) for s in ("detection", "controller")
    }
    assert topics[0] == lean
    assert {"/robot_0/scan", "/robot_1/scan", "/robot_2/scan", "/tf"} | lean <= topics[1]
    assert chunks == [{"lz4"}, {"zstd"}]


def test_derived_metrics_come_from_a_rows_own_columns_old_rows_included(tmp_path):
    row = {"loss_events": 6, "recovered": 4}
    causes = {"dropout": 3, "out_of_fov": 1, "occluded": 2, "light": 1}
    got = derived_metrics({**row, "loss_causes": orjson.dumps(causes).decode()})
    assert got == {"geometric_losses": 3, "open_losses": 2}  # 1 + 2 geometric; 6 - 4 open
    assert derived_metrics({**row, "loss_causes": causes}) == got
    assert derived_metrics({"loss_events": None, "recovered": None}) == {
        "geometric_losses": None,
        "open_losses": None,
    }
    # a row journaled before the two metrics existed gets them when the journal is read
    old = {"run_id": "a", "status": "ok", **row, "loss_causes": orjson.dumps(causes).decode()}
    failed = {"run_id": "b", "status": "failed", "loss_events": None, "recovered": None}
    (tmp_path / "results.jsonl").write_bytes(orjson.dumps(old) + b"\n" + orjson.dumps(failed))
    rows = read_journal(tmp_path / "results.jsonl")
    assert (rows["a"]["geometric_losses"], rows["a"]["open_losses"]) == (3, 2)
    assert "open_losses" not in rows["b"]
    # a finished run's line whose metrics do not parse is skipped like a cut one: run again
    garbled = [{**old, "run_id": "c", "loss_causes": "{"}, {**old, "run_id": "d", "recovered": "x"}]
    with (tmp_path / "results.jsonl").open("ab") as fh:
        fh.write(b"".join(b"\n" + orjson.dumps(r) for r in garbled))
    assert set(read_journal(tmp_path / "results.jsonl")) == {"a", "b"}


def test_resume_skips_done_runs_and_reruns_a_deleted_row(local_run, tmp_path):
    sweep_path, src, _ = local_run
    out = tmp_path / "out"
    shutil.copytree(src, out)
    sweep = load_sweep(sweep_path)
    again = run_sweep(sweep, out, workers=2, progress=False)
    assert (again.total, again.skipped, again.executed, again.failed) == (2, 2, 0, 0)
    journal = out / "results.jsonl"
    before = rows_without_wall(journal)
    lines = journal.read_bytes().splitlines(keepends=True)
    journal.write_bytes(lines[0])  # forget the second run
    third = run_sweep(sweep, out, workers=2, progress=False)
    assert (third.skipped, third.executed, third.failed) == (1, 1, 0)
    assert rows_without_wall(journal) == before  # the same row again: runs are deterministic
    assert len(list(csv.DictReader((out / "results.csv").open()))) == 2


def test_an_edited_world_file_gives_its_runs_new_ids_so_a_resume_runs_them_again(tmp_path):
    """A run's id hashed the base scenario's text but not the world it names: after an edit of
    the world, a resume kept the old results as done."""
    (tmp_path / "worlds").mkdir()
    shutil.copy(REPO / "worlds" / "open.yaml", tmp_path / "worlds" / "open.yaml")
    shutil.copy(REPO / "worlds" / "open.yaml", tmp_path / "worlds" / "other.yaml")
    base = tmp_path / "base.yaml"
    base.write_text(OPEN.read_text().replace("../worlds/open.yaml", "worlds/open.yaml"))
    sweep = write_sweep(
        tmp_path / "s.yaml",
        f"base: {base}\nseeds: 2\ngrid:\n  world: [worlds/open.yaml, worlds/other.yaml]\n",
    )

    def ids() -> list[str]:
        return [spec.run_id for spec in expand(load_sweep(sweep))]

    before = ids()
    assert len(set(before)) == 4 and ids() == before  # stable while nothing changes
    other = tmp_path / "worlds" / "other.yaml"
    other.write_text(other.read_text() + "\n# an edit of its text\n")
    after = ids()
    assert after[:2] == before[:2]  # the open world's runs keep theirs
    assert not set(after[2:]) & set(before)  # the edited world's runs are new runs


def test_a_tree_axis_takes_its_size_from_its_edges(tmp_path):
    """An edges axis over a base scenario with a chain's followers count was refused for the
    count; a followers axis clears the base's edges, and an edges axis now sets the count."""
    grid = "grid:\n  formation.edges: [[[0, 1], [0, 2]], [[0, 1], [1, 2], [1, 3]]]\n"
    sweep = load_sweep(write_sweep(tmp_path / "t.yaml", f"base: {OPEN}\nseeds: 1\n{grid}"))
    sizes = [dict(spec.overrides)["formation.followers"] for spec in expand(sweep)]
    assert sizes == [2, 3]


def test_keep_logs_on_a_resume_runs_again_the_done_runs_without_a_log(local_run, tmp_path):
    """--keep-logs added on a resume: the runs an earlier call did without it have no log, and
    the resume said '2 already done, 0 run now' and left logs/ without them."""
    sweep_path, src, _ = local_run
    out = tmp_path / "out"
    shutil.copytree(src, out)
    sweep = load_sweep(sweep_path)
    logs = sorted((out / "logs").glob("*.mcap"))
    assert len(logs) == 2
    logs[0].unlink()
    before = rows_without_wall(out / "results.jsonl")
    plain = run_sweep(sweep, out, workers=2, progress=False)  # no logs asked: nothing to do
    assert (plain.skipped, plain.executed) == (2, 0) and not logs[0].exists()
    kept = run_sweep(sweep, out, workers=2, keep_logs=True, progress=False)
    assert (kept.skipped, kept.executed, kept.failed) == (1, 1, 0)
    assert logs[0].is_file() and logs[1].is_file()
    latest = [
        {k: v for k, v in row.items() if k not in ("wall_s", "cpu_s")}
        for _, row in sorted(read_journal(out / "results.jsonl").items())
    ]
    assert latest == before  # deterministic: the same rows


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    # A 1.2 m wide lane: the chain can only stand in a line, so 5 followers do not fit.
    (tmp_path / "lane.yaml").write_text("name: lane\nfloor: {size: [8, 1.2]}\n")
    (tmp_path / "lane_scenario.yaml").write_text(
        """
name: lane
world: lane.yaml
duration_s: 4
mode: kinematic
leader:
  start: {x: 3.0, y: 0.0, yaw_deg: 0}
  route: [[3.5, 0.0]]
controller: {preset: paper}
"""
    )
    sweep = load_sweep(
        write_sweep(
            tmp_path / "lane_sweep.yaml",
            "base: lane_scenario.yaml\nseeds: 1\ngrid:\n  formation.followers: [1, 5]\n",
        )
    )
    out = tmp_path / "out"
    s = run_sweep(sweep, out, workers=2, progress=False)
    assert (s.executed, s.failed) == (2, 1)
    rows = {r["formation.followers"]: r for r in read_journal(out / "results.jsonl").values()}
    assert rows[1]["status"] == "ok" and rows[1]["error"] is None
    assert rows[5]["status"] == "failed"
    assert "no room to spawn robot_5" in rows[5]["error"]
    assert all(rows[5][m] is None for m in METRIC_NAMES)
    assert "\n" not in rows[5]["error"]
    # a re-run retries only the failed run, with the scenario as it was when the sweep was
    # loaded: editing the file meanwhile changes nothing
    (tmp_path / "lane_scenario.yaml").write_text("name: [not, valid]\n")
    s2 = run_sweep(sweep, out, workers=2, progress=False)
    assert (s2.skipped, s2.executed, s2.failed) == (1, 1, 1)
    assert (
        "no room to spawn robot_5"
        in read_journal(out / "results.jsonl")[rows[5]["run_id"]]["error"]
    )


def _scans_and_rate(log: Path) -> tuple[dict[str, int | None], float | None]:
    """Each /robot_K/scan channel's message count, and the scans' rate the run record names."""
    from snakeform.log import metadata as md
    from snakeform.log.reader import read_summary_info

    info = read_summary_info(log)
    counts = {c.topic: c.message_count for c in info.channels if c.topic.endswith("/scan")}
    return counts, md.run_from_metadata(info.metadata[md.RUN]).scan_rate_hz


def test_ray_gives_the_same_rows_as_local(local_run, tmp_path):
    sweep_path, local_out, _ = local_run
    out = tmp_path / "ray"
    s = run_sweep(
        load_sweep(sweep_path),
        out,
        backend="ray",
        workers=2,
        keep_logs=True,
        progress=False,
        scan_rate_hz=2.0,
    )
    assert (s.executed, s.failed) == (2, 0)
    assert rows_without_wall(out / "results.jsonl") == rows_without_wall(
        local_out / "results.jsonl"
    )
    # --keep-logs on Ray sends the logs back to the driver, with the scans at the rate asked
    for run_id, row in read_journal(out / "results.jsonl").items():
        log = out / "logs" / f"{run_id}.mcap"
        assert log.stat().st_size > 10_000
        robots = row["formation.followers"] + 1
        # 6 s at 2 Hz: the instants 0, 0.5, ..., 5.5 s (the last tick is at 5.97 s)
        assert _scans_and_rate(log) == ({f"/robot_{k}/scan": 12 for k in range(robots)}, 2.0)
        full, rate = _scans_and_rate(local_out / "logs" / f"{run_id}.mcap")
        assert rate is None and set(full.values()) == {200}


def test_scan_rate_applies_to_kept_logs_only(local_run, tmp_path, capsys):
    from snakeform.cli import main

    sweep, _, _ = local_run
    out = tmp_path / "none"
    argv = ["sweep", str(sweep), "--out", str(out), "--no-progress", "--scan-rate", "0"]
    assert main(argv) == 2
    assert "--scan-rate: is only used with --keep-logs" in capsys.readouterr().err
    assert not out.exists()  # refused before any work
    assert main([*argv, "--keep-logs", "--workers", "1"]) == 0
    for run_id in read_journal(out / "results.jsonl"):
        assert _scans_and_rate(out / "logs" / f"{run_id}.mcap") == ({}, 0.0)
    with pytest.raises(InputError, match="--scan-rate: is only used with --keep-logs"):
        run_sweep(load_sweep(sweep), tmp_path / "x", scan_rate_hz=1.0, progress=False)
    with pytest.raises(InputError, match="--scan-rate: scan_rate_hz must be a finite number"):
        run_sweep(load_sweep(sweep), tmp_path / "x", keep_logs=True, scan_rate_hz=-1.0)
    assert not (tmp_path / "x").exists()


def test_summary_plots_use_the_named_axes_or_say_what_they_plot(tmp_path, keep_figures):
    from matplotlib.figure import Figure

    axes = (
        ("formation.followers", (2, 4)),
        ("sensors.camera.dropout_rate", (0.0, 0.3)),
        ("recovery", ("paper", "stop")),
    )
    rows = []
    for n in (2, 4):
        for d in (0.0, 0.3):
            for p in ("paper", "stop"):
                depth = n // 2 + int(d > 0)
                ok = {"status": "ok", "max_cascade_depth": depth, "survived": p == "stop"}
                rows.append({"formation.followers": n, "sensors.camera.dropout_rate": d,
                             "recovery": p, **ok})  # fmt: skip
    drawn = keep_figures(Figure, "savefig")
    plots, notes = summary_plots(rows, axes, tmp_path)
    assert [p.name for p in plots] == [
        "cascade_depth_vs_dropout_rate.png",
        "survival_vs_followers.png",
    ]
    assert notes == []
    # Each plot draws its own metric: depth n // 2 (+1 with dropout) against the dropout rate,
    # a panel per chain length; survival (1 for stop, 0 for paper) against the chain length,
    # a panel per dropout rate; a line per policy.
    depth, survival = drawn
    expected = {
        (depth, "followers = 2"): {"paper": [1, 2], "stop": [1, 2]},
        (depth, "followers = 4"): {"paper": [2, 3], "stop": [2, 3]},
        (survival, "dropout_rate = 0.0"): {"paper": [0, 0], "stop": [1, 1]},
        (survival, "dropout_rate = 0.3"): {"paper": [0, 0], "stop": [1, 1]},
    }
    for fig in drawn:
        for ax in fig.axes:
            lines = {c.get_label(): list(c.lines[0].get_ydata()) for c in ax.containers}
            assert lines == expected[fig, ax.get_title()], ax.get_title()
    # one legend for the figure, whatever panel has runs: the first panel's legend was empty
    # when its runs had all failed (and matplotlib warned of it on stderr)
    assert [t.get_text() for t in depth.legends[0].get_texts()] == ["paper", "stop"]
    assert depth.get_suptitle().split("\n")[0] == "Cascade depth"  # the rest was cut off
    no_first = [r for r in rows if r["formation.followers"] == 4]
    drawn.clear()
    summary_plots(no_first, axes, tmp_path)
    assert [t.get_text() for t in drawn[0].legends[0].get_texts()] == ["paper", "stop"]
    only_policy = (("recovery", ("paper", "stop")),)
    plots, notes = summary_plots(rows, only_policy, tmp_path)
    assert [p.name for p in plots] == ["cascade_depth_vs_recovery.png", "survival_vs_recovery.png"]
    assert any("no sensors.camera.dropout_rate axis" in n for n in notes)
    assert all(p.stat().st_size > 1000 for p in plots)


BAD = {
    "unknown dotted path": (
        "seeds: 1\ngrid:\n  sensors.camera.dropout: [0.1]\n",
        "grid.sensors.camera.dropout: not in the scenario: unknown key",
    ),
    "empty grid": ("seeds: 1\ngrid: {}\n", "grid: is empty"),
    "seeds below one": (
        "seeds: 0\ngrid:\n  recovery: [paper]\n",
        "seeds: must be an integer in [1, 100000], got 0",
    ),
    "invalid value": (
        "seeds: 1\ngrid:\n  sensors.camera.dropout_rate: [0.1, 1.5]\n",
        "grid.sensors.camera.dropout_rate: must be a number in [0, 1], got 1.5",
    ),
    "blank name": ('name: " "\nseeds: 1\ngrid:\n  recovery: [paper]\n', "name: is blank: "),
    "empty name": ('name: ""\nseeds: 1\ngrid:\n  recovery: [paper]\n', "name: is blank: "),
    # each value is good alone, one pair is not: the first axis alone was blamed
    "invalid pair of values": (
        "seeds: 1\ngrid:\n  controller.rho_o_safe: [0.5, 0.85]\n"
        "  controller.rho_o_sen: [0.9, 0.8]\n",
        "grid: the combination controller.rho_o_safe=0.85, controller.rho_o_sen=0.8 is refused: "
        "controller: parameters the laws are undefined for: rho_o_safe_lt_rho_o_sen: ",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_files_exit_2_with_one_line(case, tmp_path):
    body, expected = BAD[case]
    sweep = write_sweep(tmp_path / "bad.yaml", f"base: {OPEN}\n{body}")
    proc = subprocess.run(
        [sys.executable, "-m", "snakeform.cli", "sweep", str(sweep), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    lines = [x for x in proc.stderr.splitlines() if not x.startswith("pybullet build time")]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"snakeform sweep: error: {sweep}: ")
    assert expected in lines[0]
    assert not (tmp_path / "results.jsonl").exists()  # nothing ran


def test_a_fault_of_the_base_scenario_is_the_bases_not_the_first_combinations(tmp_path, capsys):
    """A base without duration_s was 'the combination mode='kinematic' makes an invalid
    scenario'; the same grid with the sweep's own duration_s runs."""
    from snakeform.cli import main

    base = tmp_path / "base.yaml"
    base.write_text(
        "".join(
            x for x in OPEN.read_text().splitlines(True) if not x.startswith("duration_s")
        ).replace("../worlds/", f"{REPO}/worlds/")
    )
    sweep = write_sweep(
        tmp_path / "s.yaml", f"base: {base}\nseeds: 1\ngrid: {{mode: [kinematic]}}\n"
    )
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert (
        err
        == f"snakeform sweep: error: {sweep}: base: {base}: duration_s: required key is missing\n"
    )
    # a fault only an axis's value makes is still the axis's
    sweep.write_text(f"base: {base}\nseeds: 1\nduration_s: 1\ngrid: {{mode: [kinematic, fast]}}\n")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{sweep}: grid.mode: must be dynamic or kinematic, got 'fast'" in err


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_ray_that_cannot_connect_or_start_is_one_line_and_makes_no_folder(tmp_path, capsys):
    from snakeform.cli import main

    sweep = write_sweep(
        tmp_path / "s.yaml", f"base: {OPEN}\nseeds: 1\ngrid: {{recovery: [stop]}}\n"
    )
    out = tmp_path / "out"
    port = _free_port()  # nothing listens there: Ray alone would wait for it for good
    argv = ["sweep", str(sweep), "--backend", "ray", "--out", str(out), "--no-progress"]
    assert main([*argv, "--address", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"snakeform sweep: error: --address 127.0.0.1:{port}: cannot connect: ")
    assert "\n" not in err and "ray start --head" in err
    assert not out.exists()  # Ray is connected before the sweep's folder is made
    assert main([*argv, "--address", ":6379"]) == 2  # Ray's traceback came first
    err = capsys.readouterr().err
    reason = "no host: give HOST:PORT, auto or ray://HOST:PORT"
    assert err == f"snakeform sweep: error: --address :6379: {reason}\n"
    # a count Ray itself refuses with a traceback (at most 1e14 CPUs)
    with pytest.raises(SystemExit) as exit_:  # argparse's refusal
        main([*argv, "--workers", "9223372036854775807"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "snakeform sweep: error: argument --workers: must be a whole number in [1, 10000], "
        "got 9223372036854775807 (see snakeform sweep --help)"
    )
    assert not out.exists()


def test_another_version_of_a_sweep_is_refused_its_folder_without_force(
    local_run, tmp_path, capsys
):
    from snakeform.cli import main

    sweep_path, local_out, _ = local_run
    done = tmp_path / "done"
    shutil.copytree(local_out, done)
    before = {p.name: p.read_bytes() for p in done.iterdir() if p.is_file()}
    other = tmp_path / "v2"
    other.mkdir()
    text = sweep_path.read_text().replace("duration_s: 6", "duration_s: 7")
    edited = write_sweep(other / sweep_path.name, text)  # the same name, "tiny"
    assert main(["sweep", str(edited), "--out", str(done), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"snakeform sweep: error: --out: {done} holds the results of another version of sweep "
        f"'tiny' (its sweep.yaml differs from {edited}); pass --force to write this one there "
        "(the runs both share are not run again)"
    )
    assert {p.name: p.read_bytes() for p in done.iterdir() if p.is_file()} == before
    # the same file at another path resumes: nothing left to run
    (other / "same").mkdir()
    same = write_sweep(other / "same" / sweep_path.name, sweep_path.read_text())
    assert main(["sweep", str(same), "--out", str(done), "--no-progress"]) == 0
    assert "2 already done, 0 run now" in capsys.readouterr().out


def test_ray_auto_with_a_stale_record_of_a_cluster_is_one_line(tmp_path, capsys, monkeypatch):
    """A cluster gone without `ray stop` leaves its address in Ray's temporary folder, and
    `--address auto` waited on it for good; the address RAY_ADDRESS gives is checked too."""
    from snakeform.cli import main

    sweep = write_sweep(
        tmp_path / "s.yaml", f"base: {OPEN}\nseeds: 1\ngrid: {{recovery: [stop]}}\n"
    )
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--backend", "ray", "--out", str(out), "--no-progress"]
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))
    # no Ray process of this machine's (a test's instance still stopping) for `auto` to find
    import ray._private.services as services

    monkeypatch.setattr(services, "find_gcs_addresses", functools.lru_cache(lambda: []))
    (tmp_path / "ray").mkdir()
    port = _free_port()  # Ray names the loopback by this node's own address
    (tmp_path / "ray" / "ray_current_cluster").write_text(f"127.0.0.1:{port}")
    assert main([*argv, "--address", "auto"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("snakeform sweep: error: --address auto (Ray finds "), err
    assert f":{port}: RAY_ADDRESS, or its record of a cluster, maybe stale): cannot" in err
    assert err.count("\n") == 1 and "ray start --head" in err and not out.exists()
    port = _free_port()
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{port}")
    assert main([*argv, "--address", "auto"]) == 2
    assert f":{port}: RAY_ADDRESS, or its record " in capsys.readouterr().err
    # no record at all: Ray's own one line
    monkeypatch.delenv("RAY_ADDRESS")
    (tmp_path / "ray" / "ray_current_cluster").unlink()
    assert main([*argv, "--address", "auto"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("snakeform sweep: error: --address auto: cannot connect: ConnectionError")
    assert err.count("\n") == 1 and not out.exists()


def test_a_finished_sweep_resumed_on_ray_does_not_start_it(local_run, tmp_path, monkeypatch):
    from snakeform.sweep import driver

    sweep_path, local_out, _ = local_run
    done = tmp_path / "done"
    shutil.copytree(local_out, done)

    def no_ray(*args):
        raise AssertionError("Ray started for a sweep with nothing left to run")

    monkeypatch.setattr(driver, "ray_session", no_ray)
    s = run_sweep(load_sweep(sweep_path), done, backend="ray", progress=False)
    assert (s.total, s.skipped, s.executed, s.failed) == (2, 2, 0, 0)
    # its line in the cost table names no workers count it never had
    assert "| ray | - | 0 |" in (done / "summary.md").read_text()


def test_a_local_ray_instance_starts_beside_a_running_cluster(local_run, tmp_path):
    # ray.init() without an address attached to a running `ray start` cluster and then refused
    # the num_cpus it was given, with a traceback: the local instance is now always a new one.
    sweep_path, local_out, _ = local_run
    ray = REPO / ".venv" / "bin" / "ray"
    ray_cli = str(ray) if ray.exists() else shutil.which("ray")
    port = _free_port()
    head = subprocess.Popen(
        [ray_cli, "start", "--head", "--block", "--num-cpus", "1", "--port", str(port),
         "--include-dashboard=false", "--disable-usage-stats"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # fmt: skip
    try:
        for _ in range(120):  # its GCS answers within a few seconds
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1):
                break
            time.sleep(0.5)
        else:
            pytest.fail("ray start --head did not come up in 60 s")
        s = run_sweep(load_sweep(sweep_path), tmp_path / "o", backend="ray", progress=False)
        assert (s.executed, s.failed) == (2, 0)
        assert rows_without_wall(tmp_path / "o" / "results.jsonl") == rows_without_wall(
            local_out / "results.jsonl"
        )
        assert head.poll() is None  # the cluster was left alone
        with socket.create_connection(("127.0.0.1", port), 5):
            pass
    finally:
        head.terminate()  # --block: the head takes its processes down with it
        head.wait(timeout=60)


def test_an_interrupted_ray_sweep_leaves_no_temporary_log_behind(tmp_path):
    # Each Ray task writes its log to a temporary file; the interrupted driver cancels the
    # tasks, which remove theirs. Started with SIGINT ignored (a script's background job),
    # the workers would not see the cancel without _ray_task.
    sweep = write_sweep(
        tmp_path / "long.yaml",
        f"base: {OPEN}\nduration_s: 600\nseeds: 2\noverrides: {{mode: kinematic}}\n"
        "grid:\n  formation.followers: [4]\n",
    )
    temp = Path(tempfile.gettempdir())
    before = set(temp.glob("snakeform-sweep-*.mcap"))
    argv = ["sweep", str(sweep), "--backend", "ray", "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakeform.cli", *argv, "--out", str(tmp_path / "o")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
        start_new_session=True,  # Ray's reaper may SIGTERM its process group as Ray stops
    )
    try:
        for _ in range(240):  # the two runs' logs appear once Ray is up
            if len(set(temp.glob("snakeform-sweep-*.mcap")) - before) == 2:
                break
            time.sleep(0.25)
        else:
            pytest.fail("the runs' temporary logs never appeared")
        proc.send_signal(signal.SIGTERM)  # SIGINT is ignored here; SIGTERM is an interrupt too
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 143, err  # 128 + SIGTERM, as run exits
    assert err.strip().endswith("snakeform sweep: interrupted by SIGTERM"), err
    assert set(temp.glob("snakeform-sweep-*.mcap")) - before == set()


def test_force_never_writes_over_the_sweeps_own_inputs(tmp_path, capsys):
    from snakeform.cli import main

    # a base scenario named like the sweep's copy of its file, and a sweep file named like a
    # table, both in the folder the sweep writes to: --force replaced them
    folder = tmp_path / "f"
    folder.mkdir()
    base = folder / "sweep.yaml"
    base.write_text(OPEN.read_text().replace("world: ", f"world: {OPEN.parent}/"))
    first = write_sweep(
        tmp_path / "s.yaml", "base: f/sweep.yaml\nseeds: 1\ngrid: {recovery: [stop]}\n"
    )
    table = write_sweep(
        folder / "results.csv", f"name: t\nbase: {OPEN}\nseeds: 1\ngrid: {{recovery: [stop]}}\n"
    )
    kept = {p: p.read_bytes() for p in (base, table)}
    for sweep, given in ((first, base), (table, table)):
        argv = ["sweep", str(sweep), "--out", str(folder), "--force", "--no-progress"]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err == (
            f"snakeform sweep: error: --out: {folder} would overwrite the input {given} "
            f"({given.name}); write elsewhere"
        )
    assert {p: p.read_bytes() for p in kept} == kept
    # the base scenario hard-linked into the folder under a table's name is the base too
    linked = tmp_path / "g"
    linked.mkdir()
    os.link(base, linked / "summary.md")
    argv = ["sweep", str(first), "--out", str(linked), "--force", "--no-progress"]
    assert main(argv) == 2
    assert capsys.readouterr().err.strip() == (
        f"snakeform sweep: error: --out: {linked} would overwrite the input {base} "
        "(summary.md); write elsewhere"
    )
    assert {p: p.read_bytes() for p in kept} == kept


def test_a_large_grid_shows_its_check_on_a_bar_and_an_error_after_it(tmp_path, monkeypatch, capsys):
    from snakeform.cli import main
    from snakeform.sweep import spec

    monkeypatch.setattr(spec, "CHECK_BAR_FROM", 3)  # 200 combinations: a second of checks
    grid = "grid:\n  controller.k_rho: [0.006, 0.0065]\n  sensors.camera.dropout_rate: [0.0, 0.1]\n"
    good = write_sweep(tmp_path / "good.yaml", f"name: g\nbase: {OPEN}\nseeds: 1\n{grid}")
    load_sweep(good, progress=True)
    assert "g: checking the grid" in capsys.readouterr().err
    monkeypatch.setattr(spec, "CHECK_BAR_FROM", 5)  # 4 combinations: no bar
    load_sweep(good, progress=True)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(spec, "CHECK_BAR_FROM", 3)
    bad = write_sweep(
        tmp_path / "bad.yaml", f"name: b\nbase: {OPEN}\nseeds: 1\n{grid}".replace("0.1]", "1.5]")
    )
    assert main(["sweep", str(bad), "--out", str(tmp_path / "out"), "--progress"]) == 2
    err = capsys.readouterr().err
    assert "b: checking the grid" in err  # drawn, then cleared before the error's own line
    assert (
        err.rstrip()
        .rsplit("\n", 1)[-1]
        .endswith(
            f"snakeform sweep: error: {bad}: grid.sensors.camera.dropout_rate: "
            "must be a number in [0, 1], got 1.5"
        )
    )
    assert not (tmp_path / "out").exists()


def test_a_sweep_too_large_to_check_or_hold_is_refused_at_once(tmp_path, monkeypatch):
    """10^6 combinations were checked for an hour in silence; 10^8 runs filled the memory."""
    from snakeform.sweep import spec

    def no_check(*args):
        raise AssertionError("a combination was loaded")

    monkeypatch.setattr(spec, "check_sweep", no_check)  # refused before any is loaded
    axes = "".join(f"  overrides_{k}.x: [{', '.join(map(str, range(10)))}]\n" for k in range(5))
    big = write_sweep(tmp_path / "big.yaml", f"base: {OPEN}\nseeds: 1\ngrid:\n{axes}")
    with pytest.raises(InputError) as info:
        load_sweep(big)
    assert str(info.value) == (
        f"{big}: grid: has 100000 combinations (10 x 10 x 10 x 10 x 10); at most 10000 are "
        "supported"
    )
    many = write_sweep(
        tmp_path / "many.yaml",
        f"base: {OPEN}\nseeds: 100000\ngrid:\n  sensors.camera.noise: [0.1, 0.2]\n"
        "  sensors.camera.dropout_rate: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]\n",
    )
    with pytest.raises(InputError) as info:
        load_sweep(many)
    assert str(info.value) == (
        f"{many}: seeds: 100000 seeds x 12 combinations make 1200000 runs; at most 1000000 are "
        "supported"
    )


def test_a_missing_base_and_other_misuse_are_input_errors(tmp_path, capsys):
    from snakeform.cli import main

    sweep = write_sweep(tmp_path / "s.yaml", "base: nowhere.yaml\nseeds: 1\ngrid: {a: [1]}\n")
    with pytest.raises(InputError, match=r"s\.yaml: base: nowhere\.yaml: scenario file not found"):
        load_sweep(sweep)
    with pytest.raises(InputError, match="grid.seed: the seeds come from"):
        load_sweep(write_sweep(tmp_path / "t.yaml", f"base: {OPEN}\nseeds: 1\ngrid: {{seed: [1]}}"))
    tree = tmp_path / "tree.yaml"  # a tree: a followers axis would have swept chains
    tree.write_text(
        OPEN.read_text()
        .replace("world: ", f"world: {OPEN.parent}/")
        .replace("  followers: 2\n", "  edges: [[0, 1], [0, 2]]\n")
    )
    fan = f"base: {tree}\nseeds: 1\ngrid: {{formation.followers: [1, 2]}}\n"
    with pytest.raises(InputError, match="grid.formation.followers: sets a chain's length, and"):
        load_sweep(write_sweep(tmp_path / "f.yaml", fan))
    chains = fan + "overrides: {formation.edges: null}\n"
    assert load_sweep(write_sweep(tmp_path / "g.yaml", chains)).combinations == 2
    both = f"base: {OPEN}\nseeds: 1\nduration_s: 1\noverrides: {{duration_s: 5}}\ngrid: {{a: [1]}}"
    with pytest.raises(InputError, match="overrides.duration_s: duration_s is set by the sweep's"):
        load_sweep(write_sweep(tmp_path / "d.yaml", both))
    # a variant that sets duration_s: refused beside the sweep's own only, as a plain axis is
    # (it was refused always, "is set by the sweep", when the sweep set none)
    lengths = f"base: {OPEN}\nseeds: 1\ngrid: {{length: {{short: {{duration_s: 1}}}}}}\n"
    assert load_sweep(write_sweep(tmp_path / "l.yaml", lengths)).combinations == 1
    with pytest.raises(InputError, match="grid.length.short.duration_s: duration_s is set by the"):
        load_sweep(write_sweep(tmp_path / "m.yaml", lengths + "duration_s: 2\n"))
    with pytest.raises(InputError, match="grid.recovery: duplicate value 'stop'"):
        load_sweep(
            write_sweep(
                tmp_path / "u.yaml", f"base: {OPEN}\nseeds: 1\ngrid: {{recovery: [stop, stop]}}"
            )
        )
    # two texts, one value: two run ids, and every row counted in both cells once read back
    rate = "sensors.camera.dropout_rate"
    for values, same in (("[0, 0.0]", "0.0 (equal to 0)"), ("[1, true]", "True (equal to 1)")):
        text = f"base: {OPEN}\nseeds: 1\ngrid: {{{rate}: {values}}}"
        with pytest.raises(InputError, match=re.escape(f"grid.{rate}: duplicate value {same}")):
            load_sweep(write_sweep(tmp_path / "v.yaml", text))
    # a union's two failed branches in one reason, without pydantic's tags (list[any], ...)
    with pytest.raises(
        InputError, match=r"grid\.formation\.followers: must be a list or a mapping of keys, got 2$"
    ):
        load_sweep(
            write_sweep(
                tmp_path / "v.yaml", f"base: {OPEN}\nseeds: 1\ngrid: {{formation.followers: 2}}"
            )
        )
    assert main(["sweep", str(sweep), "--address", "10.0.0.5:6379"]) == 2
    assert "--address: is only used with --backend ray" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("base", "reason"),
    [
        ("loop.yaml", "loop.yaml: cannot read: too many levels of symbolic links ("),
        ('"a\\0b.yaml"', "'a\\x00b.yaml' holds a NUL byte: not a file path"),
        ("adir", "adir: is a directory, not a file ("),
        ("fifo.yaml", "fifo.yaml: is a FIFO, not a regular file ("),
    ],
)
def test_a_base_that_is_no_readable_file_is_one_line(base, reason, tmp_path):
    (tmp_path / "loop.yaml").symlink_to("loop.yaml")
    (tmp_path / "adir").mkdir()
    os.mkfifo(tmp_path / "fifo.yaml")  # read as before, it would block the loader
    sweep = write_sweep(tmp_path / "s.yaml", f"base: {base}\nseeds: 1\ngrid: {{a: [1]}}\n")
    with pytest.raises(InputError) as info:
        load_sweep(sweep)
    assert str(info.value).startswith(f"{sweep}: base: {reason}"), str(info.value)


def test_runs_execute_seed_by_seed_so_a_stopped_sweep_stays_balanced(tmp_path, monkeypatch):
    from snakeform.sweep import driver, failed_row

    order = []

    def fake_backend(specs, workers):
        for s in specs:
            order.append((dict(s.axes)["recovery"], s.seed))
            yield failed_row(s, "not run"), None

    monkeypatch.setattr(driver, "local_backend", fake_backend)
    text = f"base: {OPEN}\nseeds: 3\ngrid:\n  recovery: [paper, stop]\n"
    run_sweep(load_sweep(write_sweep(tmp_path / "o.yaml", text)), tmp_path / "out", progress=False)
    assert order == [(p, s) for s in (0, 1, 2) for p in ("paper", "stop")]
    # the tables keep the grid order
    with (tmp_path / "out" / "results.csv").open() as fh:
        rows = [(r["recovery"], int(r["seed"])) for r in csv.DictReader(fh)]
    assert rows == [(p, s) for p in ("paper", "stop") for s in (0, 1, 2)]
    # an interrupted invocation still records its time, marked as interrupted

    def interrupted_backend(specs, workers):
        yield failed_row(specs[0], "not run"), None
        raise KeyboardInterrupt

    monkeypatch.setattr(driver, "local_backend", interrupted_backend)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_sweep(tmp_path / "o.yaml"), tmp_path / "out", progress=False)
    timing = [orjson.loads(x) for x in (tmp_path / "out" / "timing.jsonl").read_bytes().split()]
    assert [(t["executed"], t["interrupted"]) for t in timing] == [(6, False), (1, True)]


def test_an_interrupted_sweep_writes_its_summary_of_what_finished(tmp_path, monkeypatch):
    """A stopped sweep rewrote only results.csv and .parquet: summary.md, cells.csv and the
    plots still showed the invocation before. The pooled table keeps the grid's order of the
    policies (it sorted them by name)."""
    from snakeform.sweep import driver, failed_row

    def interrupted_backend(specs, workers):
        yield failed_row(specs[0], "not run"), None
        yield failed_row(specs[1], "not run"), None
        raise KeyboardInterrupt

    monkeypatch.setattr(driver, "local_backend", interrupted_backend)
    text = f"base: {OPEN}\nseeds: 3\ngrid:\n  recovery: [stop, paper]\n"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(
            load_sweep(write_sweep(tmp_path / "o.yaml", text)), tmp_path / "out", progress=False
        )
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "2 of its 6 runs so far of open_square.yaml: 2 cells x 3 seeds" in summary
    assert 0 < summary.index("| stop | 1 | 1 |") < summary.index("| paper | 1 | 1 |")
    with (tmp_path / "out" / "cells.csv").open() as fh:
        cells = [(c["recovery"], c["runs"], c["failed"]) for c in csv.DictReader(fh)]
    assert cells == [("stop", "1", "1"), ("paper", "1", "1")]


SHIPPED_SWEEPS = sorted((REPO / "scenarios" / "sweeps").glob("*.yaml"))


def test_the_shipped_sweeps_are_found():
    # (the parametrisation below would run none if the folder moved)
    assert len(SHIPPED_SWEEPS) >= 20


@pytest.mark.parametrize("path", SHIPPED_SWEEPS, ids=lambda p: p.stem)
def test_every_shipped_sweep_file_loads_and_each_of_its_combinations_is_a_valid_scenario(path):
    # load_sweep checks every combination's scenario (check_sweep); the docs' commands write
    # to sweeps/<name>, so the name is the file's.
    sweep = load_sweep(path)
    assert sweep.name == path.stem
    assert sweep.size == sweep.combinations * len(sweep.seeds) > 0


def test_the_summary_modules_are_imported_on_a_thread_while_the_runs_go():
    # A fresh interpreter, where none of them is imported yet; a name that cannot be imported
    # is left for the import where it is used to report.
    code = (
        "import sys\n"
        "from snakeform.sweep.driver import SUMMARY_MODULES, _preload\n"
        "assert not any(m in sys.modules for m in SUMMARY_MODULES), sys.modules.keys()\n"
        "t = _preload(('snakeform_no_such_module',) + SUMMARY_MODULES)\n"
        "assert t.daemon\n"
        "t.join(60)\n"
        "print(sorted(m for m in SUMMARY_MODULES if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    from snakeform.sweep.driver import SUMMARY_MODULES

    assert out.stdout.strip() == str(sorted(SUMMARY_MODULES))


def test_an_old_journals_zero_recovery_time_without_losses_is_read_as_none(tmp_path):
    # Before, all_tracking_after_s was 0.0 for a run without losses: resumed, such rows would
    # pull a cell's mean down beside the new rows' None.
    journal = tmp_path / "results.jsonl"
    base = {"status": "ok", "loss_causes": "{}", "recovered": 0}
    rows = [
        {**base, "run_id": "none", "loss_events": 0, "all_tracking_after_s": 0.0},
        {**base, "run_id": "one", "loss_events": 1, "all_tracking_after_s": 0.0, "recovered": 1},
        {**base, "run_id": "open", "loss_events": 1, "all_tracking_after_s": None},
    ]
    journal.write_bytes(b"".join(orjson.dumps(r) + b"\n" for r in rows))
    read = read_journal(journal)
    assert [read[k]["all_tracking_after_s"] for k in ("none", "one", "open")] == [None, 0.0, None]


def test_a_workers_own_warning_is_one_line(monkeypatch, capsys):
    import warnings

    from snakeform.sensors import kernels
    from snakeform.sweep import backends

    theirs = []
    monkeypatch.setattr(warnings, "showwarning", lambda *a, **k: theirs.append(a[:4]))
    monkeypatch.setattr(backends.signal, "signal", lambda *a: None)  # pytest's SIGINT stays
    backends._worker_init()
    show = warnings.showwarning
    backends._worker_init()  # once installed, not wrapped again
    assert warnings.showwarning is show
    show("cache\nsecond line", kernels.KernelCacheWarning, kernels.__file__, 1)
    show("other", UserWarning, "/elsewhere/lib.py", 7)
    assert capsys.readouterr().err.splitlines() == ["snakeform sweep: warning: cache"]
    assert theirs == [("other", UserWarning, "/elsewhere/lib.py", 7)]  # another library: as was
