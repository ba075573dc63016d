"""snakeform export: csv, parquet and npz files equal the log's values; topics; bounded memory."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pyarrow.parquet as pq
import pytest
from logfixtures import cut_copy, real_log

from snakeform import analysis as A
from snakeform.errors import InputError
from snakeform.log.reader import TruncatedMcapWarning, read_summary_info
from snakeform.log.writer import Recorder

TOPICS = ["/robot_1/truth", "/robot_2/controller", "/robot_1/scan", "/events/typed", "/tf"]


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return real_log(tmp_path_factory)


@pytest.fixture(scope="module")
def tables(log):
    return A.read_tables(log, TOPICS, arrays="keep")


def _same(expected: np.ndarray, got, name: str) -> None:
    if expected.dtype == object:
        assert list(got) == list(expected), name
    else:
        np.testing.assert_array_equal(np.asarray(got, dtype=expected.dtype), expected, name)


def test_parquet_round_trip(log, tables, tmp_path):
    result = A.export(log, tmp_path, "parquet", TOPICS)
    assert sorted(f.path.name for f in result.files) == sorted(
        A.topic_filename(t, "parquet") for t in TOPICS
    )
    for f in result.files:
        tab = tables[f.topic]
        back = pq.read_table(f.path)
        assert back.column_names == list(tab.names) and f.rows == len(tab) == back.num_rows
        for name in tab.names:
            col = back.column(name)
            if tab[name].ndim == 2:
                got = np.asarray(col.combine_chunks().flatten()).reshape(tab[name].shape)
            elif tab[name].dtype.kind == "f":
                got = col.to_numpy(zero_copy_only=False)  # nulls come back as NaN
            else:
                got = col.to_pylist()
            _same(tab[name], got, f"{f.topic}:{name}")
    # Nulls are nulls in parquet, not NaN.
    ctrl = pq.read_table(tmp_path / "robot_2.controller.parquet")
    assert (
        ctrl.column("path_l").null_count
        == int(np.isnan(tables["/robot_2/controller"]["path_l"]).sum())
        > 0
    )


def test_csv_round_trip(log, tables, tmp_path):
    A.export(log, tmp_path, "csv", TOPICS)
    for topic in TOPICS:
        tab = tables[topic]
        with open(tmp_path / A.topic_filename(topic, "csv"), newline="") as fh:
            rows = list(csv.reader(fh))
        header, body = rows[0], rows[1:]
        assert len(body) == len(tab)
        cols = {name: [r[i] for r in body] for i, name in enumerate(header)}
        for spec in (
            A.ColumnSpec("time_s", (), "float"),
            A.ColumnSpec("time_ns", (), "int"),
            A.ColumnSpec("robot", (), "str"),
            *tab.specs,
        ):
            exp = tab[spec.name]
            if spec.kind == "array":
                width = exp.shape[1]
                assert header.count(f"{spec.name}_0") == 1 and f"{spec.name}_{width - 1}" in header
                got = np.array(
                    [[float(x) for x in cols[f"{spec.name}_{i}"]] for i in range(width)]
                ).T
                np.testing.assert_array_equal(got, exp)
            elif spec.kind in ("float", "yaw"):
                got = np.array([float(x) if x else math.nan for x in cols[spec.name]])
                np.testing.assert_array_equal(got, exp, spec.name)
            elif spec.kind == "int":
                assert [int(x) for x in cols[spec.name]] == exp.tolist(), spec.name
            elif spec.kind == "bool":
                assert [x == "true" for x in cols[spec.name]] == exp.tolist(), spec.name
            else:  # null and "" both read back as ""
                assert cols[spec.name] == ["" if v is None else v for v in exp], spec.name


def test_npz_round_trip(log, tables, tmp_path):
    A.export(log, tmp_path, "npz", TOPICS, chunk_rows=97)  # many chunks per topic
    for topic in TOPICS:
        tab = tables[topic]
        with np.load(tmp_path / A.topic_filename(topic, "npz")) as z:
            assert list(z.files) == list(tab.names)
            for name in tab.names:
                got = z[name]
                exp = tab[name]
                if exp.dtype == object:
                    assert got.dtype.kind == "U"
                    assert got.tolist() == ["" if v is None else v for v in exp], name
                else:
                    assert got.dtype == exp.dtype and got.shape == exp.shape, name
                    np.testing.assert_array_equal(got, exp, name)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries left


def test_topics_select_and_every_topic_by_default(log, tmp_path):
    one = A.export(log, tmp_path / "one", "csv", ["robot_2/cmd"], arrays="drop")
    assert [f.path.name for f in one.files] == ["robot_2.cmd.csv"]
    assert sorted(p.name for p in (tmp_path / "one").iterdir()) == ["robot_2.cmd.csv"]
    every = A.export(log, tmp_path / "all", "parquet", arrays="drop")
    head = read_summary_info(log)
    assert {f.topic for f in every.files} == set(A.snakeform_topics(head))
    # the sonar: /robot_K/sonar and /sonar; a follower: detection, controller, measurement,
    # trail (the run's default fixes keep corner_trail's sightings: its rows are the messages)
    assert len(every.files) == 3 * 5 + 2 * 4 + 6
    trails = {f.topic: f.rows for f in every.files if f.topic.endswith("/trail")}
    assert set(trails) == {"/robot_1/trail", "/robot_2/trail"} and min(trails.values()) > 0
    scan = pq.read_table(tmp_path / "all" / "robot_0.scan.parquet")
    assert "ranges" not in scan.column_names and "start_angle" in scan.column_names
    with pytest.raises(InputError, match="unknown topic '/robot_7/scan'") as err:
        A.export(log, tmp_path / "bad", "csv", ["/robot_1/truth", "/robot_7/scan"])
    assert str(log) in str(err.value)
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


def test_a_scan_of_a_log_without_scans_is_named_as_left_out(tmp_path):
    from snakeform.config import load_scenario
    from snakeform.sim import RunOptions, run

    sc = load_scenario("scenarios/paper_two_rooms.yaml", {"duration_s": 0.3, "mode": "kinematic"})
    path = tmp_path / "no-scans.mcap"
    run(sc, RunOptions(out=path, scan_rate_hz=0.0))
    with pytest.raises(InputError) as err:
        A.export(path, tmp_path / "out", "csv", ["/robot_1/scan"])
    assert err.value.reason == (
        "topic '/robot_1/scan' is not in this log: its run logged no scans (--scan-rate 0)"
    )
    for topic in ("/robot_7/scan", "/bogus/scan", "/scan"):  # no such robot
        with pytest.raises(InputError, match=f"unknown topic '{topic}'"):
            A.export(path, tmp_path / "out", "csv", [topic])


def test_a_declared_topic_without_messages_gives_an_empty_file(tmp_path):
    path = tmp_path / "sparse.mcap"
    with Recorder(path) as rec:
        rec.register("/robot_1/truth", "snakeform.RobotTruth")
        rec.register("/robot_1/scan", "foxglove.LaserScan")
        rec.register("/events/typed", "snakeform.Event")
        rec.write(
            "/events/typed",
            10,
            {
                "kind": "run_end",
                "robot": None,
                "from_state": None,
                "to_state": None,
                "reason": "",
                "details": {"n": 1},
            },
        )
    for fmt in A.FORMATS:
        result = A.export(path, tmp_path / fmt, fmt)
        rows = {f.topic: f.rows for f in result.files}
        assert rows == {"/robot_1/truth": 0, "/robot_1/scan": 0, "/events/typed": 1}
    assert pq.read_table(tmp_path / "parquet" / "robot_1.truth.parquet").num_rows == 0
    with np.load(tmp_path / "npz" / "events.typed.npz") as z:
        assert z["robot"].tolist() == [""] and z["details"].tolist() == ['{"n":1}']
        assert z["time_ns"].tolist() == [10]
    header = (tmp_path / "csv" / "robot_1.truth.csv").read_text().splitlines()
    assert header == [
        '"time_s","time_ns","robot","frame_id","pose_x","pose_y","pose_theta",'
        '"twist_v","twist_omega"'
    ]


def test_a_cut_log_exports_its_complete_chunks_with_a_warning(log, tables, tmp_path):
    cut = cut_copy(log, tmp_path / "cut.mcap", 0.4)
    with pytest.warns(TruncatedMcapWarning, match="truncated"):
        result = A.export(cut, tmp_path / "out", "parquet", ["/robot_1/truth"])
    assert not result.complete
    back = pq.read_table(result.files[0].path)
    full = tables["/robot_1/truth"]
    assert 0 < back.num_rows < len(full)
    np.testing.assert_array_equal(back.column("pose_x").to_numpy(), full["pose_x"][: back.num_rows])


def test_a_log_cut_before_its_first_chunk_is_refused_with_nothing_written(log, tmp_path, capsys):
    """A log cut inside its first chunk holds no message: export wrote a file of no rows for
    each topic and exited 0. It is now refused (exit 2), and the folder it made is gone; asked
    for one topic, it still writes that topic's empty file."""
    from mcap.reader import make_reader

    from snakeform.cli import main

    with open(log, "rb") as f:
        first = make_reader(f).get_summary().chunk_indexes[0]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: first.chunk_start_offset + first.chunk_length // 2])
    out = tmp_path / "out"
    assert main(["export", str(cut), "--format", "csv", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: {cut}: no messages: the log records no tick, nothing to export" in err
    assert not out.exists()
    with pytest.warns(TruncatedMcapWarning, match="0 message"):
        result = A.export(cut, out, "csv", ["/robot_1/truth"])
    assert [(f.topic, f.rows) for f in result.files] == [("/robot_1/truth", 0)]


# --- memory ------------------------------------------------------------------------------------

# The child's own peak RSS (kB), its high-water mark since exec. Not ru_maxrss: Linux folds the
# parent's resident size at the fork into the child's, so beside a big test process every
# export would read the same figure.
_PEAK = """
status = dict(line.split(":", 1) for line in open("/proc/self/status"))
print(int(status["VmHWM"].split()[0]))
"""
_EXPORT = (
    textwrap.dedent(
        """
        import sys
        from snakeform.analysis import export
        export(sys.argv[1], sys.argv[2], "parquet", budget_bytes=4 << 20)
        """
    )
    + _PEAK
)


def _scans_log(path, robots: int, ticks: int, beams: int = 1081) -> int:
    """A log of random full-rate scans (1 mm resolution, as the simulator rounds them) and
    truth for ``robots`` robots; returns the bytes of its scan columns once tabulated."""
    rng = np.random.default_rng(3)
    step = 30_000_000
    with Recorder(path, compression_level=1, overwrite=True) as rec:
        for k in range(robots):
            rec.register(f"/robot_{k}/scan", "foxglove.LaserScan")
            rec.register(f"/robot_{k}/truth", "snakeform.RobotTruth")
        pose = {
            "position": {"x": 0.19, "y": 0.0, "z": 0.33},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        }
        for i in range(ticks):
            ranges = rng.integers(100, 30_000, size=(robots, beams)) / 1000.0
            for k in range(robots):
                rec.write(
                    f"/robot_{k}/truth",
                    i * step,
                    {
                        "robot": f"robot_{k}",
                        "frame_id": "world",
                        "pose": {"x": 0.01 * i, "y": float(k), "theta": 0.0},
                        "twist": {"v": 0.3, "omega": 0.0},
                    },
                )
                rec.write(
                    f"/robot_{k}/scan",
                    i * step,
                    {
                        "frame_id": f"robot_{k}/base_link",
                        "pose": pose,
                        "start_angle": -2.35,
                        "end_angle": 2.35,
                        "ranges": ranges[k],
                        "intensities": (ranges[k] < 29.0).astype(np.uint8),
                    },
                )
    return robots * ticks * 2 * beams * 8


def _peak_rss_kb(log, out) -> int:
    proc = subprocess.run(
        [sys.executable, "-c", _EXPORT, str(log), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return int(proc.stdout.split()[-1])


def test_the_peak_rss_is_the_childs_own():
    held = np.ones(300_000_000 // 8)  # this process: 300 MB more resident than the child
    proc = subprocess.run(
        [sys.executable, "-c", 'data = b"x" * 50_000_000' + _PEAK],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    peak_mb = int(proc.stdout.split()[-1]) / 1024
    assert held.sum() > 0
    assert 50 < peak_mb < 120  # its 50 MB and the interpreter, not this process's 300 MB


def test_exporting_a_big_log_keeps_memory_bounded(tmp_path):
    small = tmp_path / "small.mcap"
    big = tmp_path / "big.mcap"
    _scans_log(small, robots=4, ticks=20)
    table_bytes = _scans_log(big, robots=4, ticks=2000)
    assert big.stat().st_size > 20e6
    # Held in memory, the big log's scan columns alone would take this much:
    assert table_bytes > 130e6
    with warnings.catch_warnings():
        base = _peak_rss_kb(small, tmp_path / "o1")
        peak = _peak_rss_kb(big, tmp_path / "o2")
    # Streaming with a 4 MB row budget: the peak grows by a few budgets (the buffers, their
    # stacked copy, the Arrow chunk, one decompressed MCAP chunk), far below the tables' size.
    growth = (peak - base) * 1024
    assert growth < 50e6 < table_bytes / 2, (base, peak)
    assert pq.read_metadata(tmp_path / "o2" / "robot_3.scan.parquet").num_rows == 2000
