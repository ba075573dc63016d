"""``snakeform export | report | salvage`` through the real entry point, in subprocesses."""

from __future__ import annotations

import json
import subprocess
import sys

import pyarrow.parquet as pq
import pytest
from logfixtures import cut_copy, real_log

from snakeform.log.reader import read_summary_info
from snakeform.log.writer import Recorder

CLI = [sys.executable, "-m", "snakeform.cli"]


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return real_log(tmp_path_factory)


def _run_all(commands: dict[str, list[str]]) -> dict[str, subprocess.CompletedProcess]:
    """Run the CLI commands side by side (each is mostly interpreter start-up)."""
    procs = {
        k: subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for k, args in commands.items()
    }
    out = {}
    for k, p in procs.items():
        stdout, stderr = p.communicate(timeout=300)
        out[k] = subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)
    return out


def _own_lines(stderr: str) -> list[str]:
    # pybullet prints its build banner when a subcommand module imports it.
    return [line for line in stderr.splitlines() if not line.startswith("pybullet build time")]


def test_bad_input_is_one_clean_line_and_exit_2(log, tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("hello\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    foreign = tmp_path / "foreign.mcap"
    with Recorder(foreign) as rec:
        rec.register("/chatter", "foxglove.Log")
        rec.write("/chatter", 0, {"level": 2, "message": "x", "name": "n", "file": "", "line": 0})
    # A snakeform topic on another schema's channel: readers would take the wrong columns.
    mislabelled = tmp_path / "mislabelled.mcap"
    with Recorder(mislabelled) as rec:
        rec.register("/robot_0/truth", "snakeform.Command")
        still = {"v": 0.0, "omega": 0.0}
        rec.write("/robot_0/truth", 0, {"robot": "robot_0", "raw": still, "saturated": still})
    # A run's log cut inside its metadata, before any channel: it was "not a snakeform log"
    headless = tmp_path / "headless.mcap"
    headless.write_bytes(log.read_bytes()[:6000])
    assert read_summary_info(headless, scan_cut=False).channels == ()
    out = str(tmp_path / "out")
    cases = {
        "headless": (["report", str(headless), "--out", out], "cut before its channels"),
        "headless_export": (
            ["export", str(headless), "--format", "csv", "--out", out],
            f"{headless}: cut before its channels: nothing to read",
        ),
        "mislabelled": (
            ["report", str(mislabelled), "--out", out],
            "/robot_0/truth: has schema 'snakeform.Command', where a snakeform log has "
            "'snakeform.RobotTruth'",
        ),
        "mislabelled_replay": (
            ["replay", str(mislabelled), "--out", out],
            "/robot_0/truth: has schema 'snakeform.Command'",
        ),
        "not_mcap": (["export", str(text), "--format", "csv", "--out", out], "not an MCAP file"),
        "empty": (["report", str(empty), "--out", out], "empty file"),
        "missing": (["report", str(tmp_path / "nope.mcap"), "--out", out], "file not found"),
        "foreign": (["export", str(foreign), "--format", "npz", "--out", out], "not a snakeform"),
        "foreign_report": (["report", str(foreign), "--out", out], "not a snakeform log"),
        "topic": (
            ["export", str(log), "--format", "csv", "--out", out, "--topics", "/robot_5/odom"],
            "unknown topic '/robot_5/odom'",
        ),
        "format": (["export", str(log), "--format", "xls", "--out", out], "unknown format 'xls'"),
        "blip": (
            ["export", str(log), "--format", "csv", "--out", out, "--blip", "0.3"],
            "--blip: is only used with --losses",
        ),
        "salvage": (["salvage", str(text), str(tmp_path / "s.mcap")], "not an MCAP file"),
        "salvage_suffix": (["salvage", str(log), str(tmp_path / "s.txt")], "must end in .mcap"),
    }
    results = _run_all({k: args for k, (args, _) in cases.items()})
    for name, (args, reason) in cases.items():
        r = results[name]
        lines = _own_lines(r.stderr)
        assert r.returncode == 2, (name, r.stderr)
        assert "Traceback" not in r.stderr, name
        assert len(lines) == 1, (name, lines)
        assert lines[0].startswith(f"snakeform {args[0]}: error: ") and reason in lines[0], name
    assert not (tmp_path / "out").exists()


def test_export_report_and_salvage_of_a_cut_log(log, tmp_path):
    cut = cut_copy(log, tmp_path / "cut.mcap", 0.5)
    fixed = tmp_path / "fixed.mcap"
    first = _run_all(
        {
            "export": [
                "export",
                str(cut),
                "--format",
                "parquet",
                "--out",
                str(tmp_path / "e"),
                "--topics",
                "/robot_1/truth",
                "/events/typed",
                "--losses",  # a second pass over the file: its warning is not said again
            ],
            "report": [  # the plots of a cut log: test_report.py
                "report",
                str(cut),
                "--out",
                str(tmp_path / "r"),
                "--window",
                "5",
                "--no-plots",
            ],
            "salvage": ["salvage", str(cut), str(fixed)],
        }
    )
    for name in ("export", "report"):
        r = first[name]
        assert r.returncode == 0, r.stderr
        lines = _own_lines(r.stderr)
        assert len(lines) == 1 and lines[0].startswith(f"snakeform {name}: warning: ")
        assert "truncated" in lines[0]
    assert "robot_1.truth.parquet" in first["export"].stdout
    assert "cut log" in first["export"].stdout
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["run"]["complete"] is False
    assert summary["followers"]["robot_1"]["tail"]["window_s"] == 5.0
    assert "robot_2" in first["report"].stdout and "CUT" in first["report"].stdout
    s = first["salvage"]
    assert s.returncode == 0 and "recovered" in s.stdout and "stops at byte" in s.stdout
    # The salvaged file is complete: the same rows, no warning.
    again = _run_all(
        {
            "export": [
                "export",
                str(fixed),
                "--format",
                "parquet",
                "--out",
                str(tmp_path / "f"),
                "--topics",
                "/robot_1/truth",
            ]
        }
    )["export"]
    assert again.returncode == 0 and _own_lines(again.stderr) == []
    rows = pq.read_table(tmp_path / "f" / "robot_1.truth.parquet").num_rows
    assert rows == pq.read_table(tmp_path / "e" / "robot_1.truth.parquet").num_rows > 0


def test_salvage_of_a_log_with_nothing_after_its_header_is_refused(log, tmp_path, capsys):
    from snakeform.cli import main as cli

    data = log.read_bytes()
    header_end = 8 + 9 + int.from_bytes(data[9:17], "little")  # magic, then the Header record
    for n in (8, header_end):
        cut = tmp_path / f"cut{n}.mcap"
        cut.write_bytes(data[:n])
        out = tmp_path / f"fixed{n}.mcap"
        assert cli(["salvage", str(cut), str(out)]) == 2
        err = capsys.readouterr().err
        assert err == (
            f"snakeform salvage: error: {cut}: nothing to salvage: no complete record after "
            "its header\n"
        ), err
        assert list(tmp_path.glob("fixed*")) == []  # no file no reader takes, no partial one


def test_a_whole_log_with_bytes_after_its_closing_magic_reads_whole(log, tmp_path):
    """Bytes appended after the closing magic made a whole log read as cut: 'log CUT up to
    11.97 s; wall - s', its result record unread."""
    extra = tmp_path / "extra.mcap"
    extra.write_bytes(log.read_bytes() + bytes(70))
    head = read_summary_info(extra, scan_cut=False)
    assert head.complete and "result" in head.metadata
    assert head.metadata == read_summary_info(log).metadata
    done = _run_all(
        {
            "report": ["report", str(extra), "--out", str(tmp_path / "r"), "--no-plots"],
            "export": ["export", str(extra), "--format", "csv", "--out", str(tmp_path / "e")],
        }
    )
    for name, r in done.items():
        assert r.returncode == 0, r.stderr
        lines = _own_lines(r.stderr)
        assert len(lines) == 1, lines
        assert lines[0].startswith(f"snakeform {name}: warning: {extra}: 70 byte(s) after its ")
    assert "log complete up to 11.97 s; wall " in done["report"].stdout
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["run"]["complete"] and summary["run"]["wall_s"] is not None
