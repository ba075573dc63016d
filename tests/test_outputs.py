"""Outputs and the terminal: every output path is checked before any work, nothing is
overwritten without --force, default names stay inside their folder, a full disk ends the run
in one line with a salvageable log, signals end every phase cleanly, and the progress bar only
draws on a terminal (or with --progress)."""

from __future__ import annotations

import errno
import importlib
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import orjson
import pytest
from hardening_cases import REPO, with_duration
from logfixtures import rewritten
from mcap.reader import make_reader

from snakeform.analysis import summarize
from snakeform.analysis.run import Run
from snakeform.cli import main as cli
from snakeform.log.reader import read_summary_info
from snakeform.log.writer import Recorder
from snakeform.outputs import safe_name
from snakeform.sensors.kernels import KERNEL_ENV, kernel_module


def _scenario(tmp_path: Path, body: str = "", duration: str = "0.5", name: str = "s") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(with_duration(body, duration=duration))
    return path


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("log")
    out = folder / "run.mcap"
    assert cli(["run", str(_scenario(folder)), "--out", str(out)]) == 0
    return out


def _refused(argv: list[str], capsys) -> str:
    assert cli(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def _output_cases(tmp: Path, log: Path) -> dict[str, tuple[list[str], str]]:
    a_file = tmp / "file.txt"
    a_file.write_text("x")
    full = tmp / "full"
    full.mkdir()
    (full / "summary.json").write_text("{}")
    existing = tmp / "old.mcap"
    existing.write_bytes(b"precious")
    s = str(_scenario(tmp))
    (tmp / "d.mcap").mkdir()
    (tmp / "link.mcap").symlink_to(tmp / "gone" / "x.mcap")
    out = {}
    for cmd, argv in (
        ("run", ["run", s, "--out"]),
        ("salvage", ["salvage", str(log)]),
    ):
        out |= {
            f"{cmd} into /proc": (argv + ["/proc/x.mcap"], "cannot write"),
            f"{cmd} onto a directory": (argv + [str(tmp / "d.mcap")], "is a directory"),
            f"{cmd} under a regular file": (argv + [str(a_file / "x.mcap")], "not a directory"),
            f"{cmd} over an existing file": (argv + [str(existing)], "pass --force"),
            f"{cmd} with a NUL byte": (argv + [str(tmp / "a\x00b.mcap")], "NUL byte"),
            f"{cmd} onto a dangling link": (argv + [str(tmp / "link.mcap")], "missing file"),
        }
    for cmd, argv in (
        ("report", ["report", str(log), "--out"]),
        ("export", ["export", str(log), "--format", "csv", "--out"]),
    ):
        out |= {
            f"{cmd} into /proc": (argv + ["/proc/x"], "cannot"),
            f"{cmd} onto a regular file": (argv + [str(a_file)], "is not a directory"),
            f"{cmd} under a regular file": (argv + [str(a_file / "x")], "not a directory"),
            f"{cmd} into a folder with files": (argv + [str(full)], "pass --force"),
            f"{cmd} with a NUL byte": (argv + [str(tmp / "a\x00b")], "NUL byte"),
        }
    out["run with a bad suffix"] = (["run", s, "--out", str(tmp / "x.txt")], "must end in .mcap")
    out["salvage onto its input"] = (["salvage", str(log), str(log)], "is the input")
    return out


CASES = (
    [
        f"{c} {w}"
        for c in ("run", "salvage")
        for w in (
            "into /proc",
            "onto a directory",
            "under a regular file",
            "over an existing file",
            "with a NUL byte",
            "onto a dangling link",
        )
    ]
    + [
        f"{c} {w}"
        for c in ("report", "export")
        for w in (
            "into /proc",
            "onto a regular file",
            "under a regular file",
            "into a folder with files",
            "with a NUL byte",
        )
    ]
    + ["run with a bad suffix", "salvage onto its input"]
)


@pytest.mark.parametrize("case", CASES)
def test_a_bad_output_path_is_one_line_exit_2_and_touches_nothing(case, log, tmp_path, capsys):
    argv, words = _output_cases(tmp_path, log)[case]
    msg = _refused(argv, capsys)
    assert words in msg, msg
    assert (tmp_path / "old.mcap").read_bytes() == b"precious"
    assert (tmp_path / "full" / "summary.json").read_text() == "{}"
    assert not (tmp_path / "gone").exists()


def test_a_log_that_cannot_be_made_is_one_line_without_a_salvage_hint(
    tmp_path, monkeypatch, capsys
):
    from snakeform.log import runlog

    def refused(path, **kw):  # what the checks cannot foresee: a folder that turns read-only
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    monkeypatch.setattr(runlog, "Recorder", refused)
    out = tmp_path / "x.mcap"
    msg = _refused(["run", str(_scenario(tmp_path)), "--out", str(out)], capsys)
    assert msg == f"snakeform run: error: {out}: cannot write: permission denied"
    assert not out.exists()


def test_a_dangling_link_under_force_is_written_through(tmp_path, capsys):
    link = tmp_path / "link.mcap"
    link.symlink_to(tmp_path / "gone" / "x.mcap")  # its target's folder is made, as --out's is
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(link), "--force"]) == 0
    assert link.is_symlink() and read_summary_info(tmp_path / "gone" / "x.mcap").message_count
    capsys.readouterr()
    bad = tmp_path / "bad.mcap"
    bad.symlink_to(tmp_path / "file.txt" / "x.mcap")
    (tmp_path / "file.txt").write_text("x")
    msg = _refused(["run", str(_scenario(tmp_path)), "--out", str(bad), "--force"], capsys)
    assert msg.startswith(f"snakeform run: error: --out: cannot write {bad}: "), msg
    assert msg.endswith("not a directory"), msg
    # salvage replaced the link with a file of its own, its target's folder never made
    again = tmp_path / "again.mcap"
    again.symlink_to(tmp_path / "gone2" / "y.mcap")
    assert cli(["salvage", str(tmp_path / "gone" / "x.mcap"), str(again), "--force"]) == 0
    assert again.is_symlink() and read_summary_info(tmp_path / "gone2" / "y.mcap").message_count
    capsys.readouterr()


def test_salvage_onto_a_hard_link_to_its_input_is_refused(log, tmp_path, capsys):
    """It wrote the salvaged file over the link, exit 0 (the input was kept, by the rename)."""
    source = tmp_path / "in.mcap"
    source.write_bytes(log.read_bytes())
    hard = tmp_path / "hard.mcap"
    os.link(source, hard)
    msg = _refused(["salvage", str(source), str(hard), "--force"], capsys)
    assert msg == f"snakeform salvage: error: OUT: {hard} is the input {source}; write elsewhere"
    assert hard.stat().st_ino == source.stat().st_ino


def test_run_checks_out_before_reading_the_scenario(tmp_path, capsys):
    missing = tmp_path / "nope.yaml"  # never read: --out is refused first
    assert "pass --force" in _refused(
        ["run", str(missing), "--out", str(log_path(tmp_path))], capsys
    )


def log_path(tmp_path: Path) -> Path:
    p = tmp_path / "exists.mcap"
    p.write_bytes(b"x")
    return p


def test_force_overwrites_and_every_command_succeeds_where_legitimate(log, tmp_path, capsys):
    out = log_path(tmp_path)
    assert cli(["run", str(_scenario(tmp_path, duration="0.2")), "--out", str(out), "--force"]) == 0
    assert read_summary_info(out).message_count > 0
    full = tmp_path / "rep"
    full.mkdir()
    (full / "summary.json").write_text("{}")
    assert cli(["report", str(log), "--out", str(full), "--no-plots", "--force"]) == 0
    assert (full / "summary.json").read_text() != "{}"
    assert cli(["export", str(log), "--format", "csv", "--out", str(tmp_path / "new")]) == 0
    assert cli(["salvage", str(log), str(out), "--force"]) == 0
    assert read_summary_info(out).message_count == read_summary_info(log).message_count
    capsys.readouterr()


def test_a_control_sequence_in_a_path_is_shown_not_obeyed(log, tmp_path, capsys):
    out = tmp_path / "red\x1b[31m\u202e.mcap"
    assert cli(["salvage", str(log), str(out)]) == 0
    printed = capsys.readouterr().out
    assert "\x1b" not in printed and "\u202e" not in printed, printed
    assert printed.endswith("wrote " + str(tmp_path) + "/red\\x1b[31m\\u202e.mcap\n"), printed
    assert out.is_file()  # the file has the name asked for


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["run", "{scenario}", "--out", "{out}.mcap"], "log: {shown}.mcap"),
        (["salvage", "{log}", "{out}.mcap"], "wrote {shown}.mcap"),
        (["report", "{log}", "--no-plots", "--out", "{out}"], "wrote summary.json to {shown}"),
        (["export", "{log}", "--format", "csv", "--out", "{out}"], " rows, to {shown}"),
        (["replay", "{log}", "--out", "{out}"], "replay.png in {shown}"),
    ],
)
def test_a_newline_in_a_path_is_shown_as_its_escape(argv, line, log, tmp_path, capsys):
    """Every other character that does not print was escaped on stdout, but a newline: the
    path broke its line in two."""
    out = tmp_path / "two\nlines"
    args = [a.format(scenario=_scenario(tmp_path), log=log, out=out) for a in argv]
    assert cli(args) == 0
    printed = capsys.readouterr().out
    shown = f"{tmp_path}/two\\nlines"
    assert any(line.format(shown=shown) in row for row in printed.splitlines()), printed
    assert "two\nlines" not in printed, printed


@pytest.mark.parametrize(
    ("name", "safe"),
    [
        ("../../evil", "evil"),
        ("x/y", "x_y"),
        ("a\x00b", "a_b"),
        ("..", "run"),
        ("ok-name_1.2", "ok-name_1.2"),
        ("é" * 300, "e" * 100),  # accents dropped, then cut to MAX_NAME
        ("ünïcode run", "unicode_run"),  # was n_code_run
        ("路径", "run"),
    ],
)
def test_names_are_sanitised_into_one_component(name, safe):
    assert safe_name(name) == safe


def test_an_empty_scenario_name_is_refused_and_a_default_log_named_as_such(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    path = _scenario(tmp_path, 'name: " "\n', duration="0.1")
    assert cli(["run", str(path)]) == 2
    err = capsys.readouterr().err
    reason = "name: is empty: give the scenario a name, or leave it out"
    assert err == f"snakeform run: error: {path}: {reason}\n"
    path = _scenario(tmp_path, duration="0.1")
    assert cli(["run", str(path)]) == 0
    capsys.readouterr()
    assert cli(["run", str(path)]) == 2  # no --out given: the refusal does not say it was
    err = capsys.readouterr().err
    assert err.startswith("snakeform run: error: the default --out: logs/s-0.mcap exists"), err


def test_a_run_of_one_tick_says_how_long_it_simulated(tmp_path, capsys):
    path = _scenario(tmp_path, "timing: {control_period_s: 0.03}\n", duration="0.03")
    assert cli(["run", str(path), "--out", str(tmp_path / "one.mcap")]) == 0
    assert "\nsimulated 0.03 s in " in capsys.readouterr().out  # it read 'simulated 0.0 s'


def test_a_run_that_writes_no_log_leaves_no_folder_it_made(tmp_path, capsys):
    """The log's folders are made before the spawn search; a search that finds no spot left
    them behind, empty. One that was there before stays."""
    corridor = REPO / "scenarios" / "corridor.yaml"
    out = tmp_path / "made" / "deeper" / "x.mcap"
    msg = _refused(["run", str(corridor), "--followers", "14", "--out", str(out)], capsys)
    assert "no spot for robot_14" in msg, msg
    assert not (tmp_path / "made").exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    _refused(["run", str(corridor), "--followers", "14", "--out", str(kept / "x.mcap")], capsys)
    assert kept.is_dir() and not any(kept.iterdir())


def test_a_scenario_name_cannot_escape_logs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = _scenario(tmp_path, 'name: "../../evil/x\\0y"\n', duration="0.1")
    assert cli(["run", str(path)]) == 0
    assert [p.name for p in (tmp_path / "logs").iterdir()] == ["evil_x_y-0.mcap"]
    assert "log: logs/evil_x_y-0.mcap" in capsys.readouterr().out


def test_report_and_replay_of_a_log_without_ticks_say_no_messages(tmp_path, capsys):
    from snakeform.config import load_scenario
    from snakeform.log.runlog import RunLog
    from snakeform.sim import RunOptions, Simulation

    sim = Simulation(load_scenario(_scenario(tmp_path)), RunOptions())
    log = RunLog.open(tmp_path / "empty.mcap", sim.header())
    log.close(wall_s=0.0, interrupted=None, sim_s=0.0)
    sim.close()
    msg = _refused(["report", str(tmp_path / "empty.mcap"), "--out", str(tmp_path / "r")], capsys)
    assert msg.endswith("no messages: the log records no tick, nothing to report")
    # replay, which once found all 0 ticks to agree
    msg = _refused(["replay", str(tmp_path / "empty.mcap"), "--out", str(tmp_path / "p")], capsys)
    assert msg.endswith("no messages: the log records no tick, nothing to replay")
    assert not (tmp_path / "r").exists() and not (tmp_path / "p").exists()


def test_a_leader_alone_runs_and_its_log_has_nothing_to_replay(tmp_path, capsys):
    out = tmp_path / "alone.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--followers", "0", "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith("s: 1 robot (1 leader, 0 followers), ")
    msg = _refused(["replay", str(out), "--out", str(tmp_path / "p")], capsys)
    assert msg.endswith(f"{out}: no follower: the run had only its leader, nothing to replay")
    assert not (tmp_path / "p").exists()


# --- a full disk ------------------------------------------------------------------------------


def _limit_file_size(limit: int = 200_000) -> None:  # in the child: writes past it fail, EFBIG
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def test_a_full_disk_is_one_line_exit_2_and_a_salvageable_log(tmp_path, capsys):
    kernel_module()  # the kernels' cache written here, where the child's limit cannot cut it
    out = tmp_path / "cut.mcap"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakeform.cli",
            "run",
            str(_scenario(tmp_path, duration="30")),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
        preexec_fn=_limit_file_size,
        check=False,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"snakeform run: error: {out}: cannot write: file too large")
    assert "snakeform salvage" in lines[0]
    assert 0 < out.stat().st_size <= 200_000
    fixed = tmp_path / "fixed.mcap"
    assert cli(["salvage", str(out), str(fixed)]) == 0
    run = Run(fixed)
    assert 1.0 < run.end_time_s < 30.0  # seconds of the run survive, the cut tail does not
    # What the line promises, salvage gives: the time of the last flush that finished (a lane's
    # chunk after it may have been written whole too). It named the tick the write failed at,
    # past what had been written.
    promised = float(lines[0].split("the log up to t = ")[1].split(" s ")[0])
    assert promised <= run.end_time_s + 0.005 < promised + 0.4, (promised, run.end_time_s)
    capsys.readouterr()
    # a whole file, but its run was cut: the report says so, as it does of the cut file
    report = tmp_path / "rep"
    assert cli(["report", str(fixed), "--out", str(report), "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert f"; log salvaged, its run CUT, up to {run.end_time_s:.2f} s" in text, text
    info = orjson.loads((report / "summary.json").read_bytes())["run"]
    assert info["complete"] and not info["run_ended"]


def test_a_kernel_cache_that_cannot_be_written_is_a_warning_and_the_run_goes_on(tmp_path):
    # An empty cache folder: numba compiles every kernel, and the largest's file (over 200 kB)
    # passes the 100 kB limit, which the run's log (about 65 kB) does not reach.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), KERNEL_ENV: "numba"}
    out = tmp_path / "run.mcap"
    argv = [sys.executable, "-m", "snakeform.cli", "run", str(_scenario(tmp_path, duration="1"))]
    proc = subprocess.run(
        [*argv, "--out", str(out), "--scan-rate", "0"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
        env=env,
        preexec_fn=lambda: _limit_file_size(100_000),
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "snakeform run: warning: the compiled kernels' cache could not be written (file too "
        "large): they are compiled in memory for this run"
    ]
    assert Run(out).end_time_s == pytest.approx(1.0, abs=0.05)


# --- signals ----------------------------------------------------------------------------------


def _kill_self_in(monkeypatch, module, name: str, signums: list[int], at_call: int = 1):
    """Wrap module.name so that its ``at_call``-th call first sends ``signums`` to us."""
    original = getattr(module, name)
    calls = {"n": 0}

    def wrapper(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == at_call:
            for s in signums:
                os.kill(os.getpid(), s)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapper)


def test_a_first_signal_ends_the_spawn_search(tmp_path, monkeypatch, capsys):
    import snakeform.sim.loop as loop

    _kill_self_in(monkeypatch, loop, "place_followers", [signal.SIGTERM])
    out = tmp_path / "o.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform run: interrupted by SIGTERM"
    assert not out.exists()  # the log is opened after the set-up


def test_a_first_signal_in_the_loop_finishes_the_log_and_names_the_signal(
    tmp_path, monkeypatch, capsys
):
    from snakeform.log.runlog import RunLog

    _kill_self_in(monkeypatch, RunLog, "tick", [signal.SIGINT], at_call=5)
    out = tmp_path / "o.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 130
    assert "interrupted by SIGINT; the log is finished" in capsys.readouterr().err
    result = Run(out).metadata["result"]
    assert result["interrupted"] == "2" and result["signal"] == "SIGINT"
    run = summarize(out).to_dict()["run"]  # summary.json names it too, not only its number
    assert (run["interrupted"], run["signal"]) == (2, "SIGINT")


def test_two_signals_exit_at_once_without_a_traceback(tmp_path, monkeypatch, capsys):
    from snakeform.log.runlog import RunLog

    _kill_self_in(monkeypatch, RunLog, "tick", [signal.SIGINT, signal.SIGTERM], at_call=5)
    out = tmp_path / "o.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform run: interrupted by SIGTERM"
    result = Run(out).metadata["result"]  # the signal that ended the run, as its exit status
    assert result["signal"] == "SIGTERM" and float(result["sim_s"]) < 0.2


def _raised_in_compiled_code(monkeypatch, owner, name: str, at_call: int, ctrl_c=False):
    """Wrap owner.name so that its ``at_call``-th call fails as a signal's handler raising
    inside numba's dispatcher surfaces: a SystemError caused by the handler's Interrupted
    (SIGTERM), or with ``ctrl_c`` by Python's own KeyboardInterrupt."""
    from snakeform.log.signals import Interrupted

    original = getattr(owner, name)
    calls = {"n": 0}

    def wrapper(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == at_call:
            try:
                raise KeyboardInterrupt if ctrl_c else Interrupted(signal.SIGTERM)
            except (Interrupted, KeyboardInterrupt) as exc:
                raise SystemError("returned a result with an exception set") from exc
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapper)


def test_a_signal_raised_inside_a_compiled_kernel_is_still_one_line(tmp_path, monkeypatch, capsys):
    import snakeform.sim.loop as loop
    from snakeform.log.runlog import RunLog

    _raised_in_compiled_code(monkeypatch, RunLog, "tick", at_call=5)  # in the loop
    out = tmp_path / "o.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform run: interrupted by SIGTERM"
    assert Run(out).metadata["result"]["signal"] == "SIGTERM"  # the log finished, naming it
    monkeypatch.undo()
    _raised_in_compiled_code(monkeypatch, loop, "place_followers", at_call=1)  # in the set-up
    out = tmp_path / "p.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform run: interrupted by SIGTERM"
    monkeypatch.undo()  # Ctrl-C's own KeyboardInterrupt, as Python's handler raises it there
    _raised_in_compiled_code(monkeypatch, loop, "place_followers", at_call=1, ctrl_c=True)
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip() == "snakeform run: interrupted"


def test_a_signal_a_ctypes_callback_swallows_in_the_set_up_stops_it(tmp_path, monkeypatch, capfd):
    """SIGTERM while numba compiled in the set-up: its handler's exception, raised inside a
    ctypes callback (llvmlite's), was printed with its traceback and dropped, and the run went
    on to write a log of no tick."""
    import ctypes

    import snakeform.sim.loop as loop

    original = loop.place_followers

    def place(*args, **kwargs):
        swallowing = ctypes.CFUNCTYPE(None)(lambda: os.kill(os.getpid(), signal.SIGTERM))
        swallowing()  # the handler raises inside the callback; ctypes drops it
        return original(*args, **kwargs)

    monkeypatch.setattr(loop, "place_followers", place)
    out = tmp_path / "o.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 143
    err = capfd.readouterr().err.strip().splitlines()
    assert err[-1] == "snakeform run: interrupted by SIGTERM", err
    assert not any("Traceback" in line or "Exception ignored" in line for line in err), err
    assert not out.exists()


def _running(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """A `snakeform run` process of 120 simulated seconds, once its log holds 50 kB."""
    out = tmp_path / "o.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "snakeform.cli",
            "run",
            str(_scenario(tmp_path, duration="120")),
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    deadline = time.monotonic() + 60
    while (not out.exists() or out.stat().st_size < 50_000) and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc, out


def test_two_real_signals_to_a_running_process(tmp_path):
    proc, out = _running(tmp_path)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    fixed = tmp_path / "fixed.mcap"
    assert cli(["salvage", str(out), str(fixed)]) == 0
    assert Run(fixed).end_time_s > 0


def test_a_hangup_finishes_the_log_like_a_first_sigint(tmp_path):
    """A run whose terminal closes (SIGHUP) ends at its tick and finishes its log: no cut file
    for salvage, as the default action of SIGHUP would leave."""
    proc, out = _running(tmp_path)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 129, err
    assert "Traceback" not in err and "interrupted by SIGHUP; the log is finished" in err, err
    assert read_summary_info(out).complete
    result = Run(out).metadata["result"]
    assert result["signal"] == "SIGHUP" and 0 < float(result["sim_s"]) < 120


def test_a_terminal_that_hangs_up_still_gets_exit_129_and_a_finished_log(tmp_path):
    """The run's terminal really goes (a pty whose master closes): the kernel sends SIGHUP and
    writes to the terminal fail with EIO from then on. The closing lines go nowhere, but the
    log is finished and the status is 129 (it was 1: the closing lines' EIO)."""
    import pty
    import select

    out = tmp_path / "o.mcap"
    argv = [sys.executable, "-m", "snakeform.cli", "run", str(_scenario(tmp_path, duration="120"))]
    pid, master = pty.fork()
    if pid == 0:  # the child: its terminal is the pty; it must never return into pytest
        try:
            os.chdir(REPO)
            os.execv(sys.executable, [*argv, "--out", str(out)])
        finally:
            os._exit(127)
    deadline = time.monotonic() + 60
    try:  # drain the terminal (the progress bar draws on it) until the log holds 50 kB
        while (not out.exists() or out.stat().st_size < 50_000) and time.monotonic() < deadline:
            if select.select([master], [], [], 0.05)[0]:
                os.read(master, 65536)
    finally:
        os.close(master)
    while time.monotonic() < deadline + 60:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, signal.SIGKILL)
        pytest.fail("the run did not end after its terminal hung up")
    assert os.waitstatus_to_exitcode(status) == 129
    assert read_summary_info(out).complete
    result = Run(out).metadata["result"]
    assert result["signal"] == "SIGHUP" and 0 < float(result["sim_s"]) < 120


@pytest.mark.parametrize("command", ["export", "report"])
def test_a_reader_that_goes_away_does_not_stop_the_command(command, log, tmp_path):
    """``snakeform export LOG ... | head -1``: stdout's reader closes before the command
    prints. The command still writes every file and exits 0, with nothing on stderr (it said
    "error: broken pipe" and exited 2)."""
    out = tmp_path / "out"
    extra = ["--format", "csv"] if command == "export" else []
    argv = [sys.executable, "-m", "snakeform.cli", command, str(log), *extra, "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    proc.stdout.close()  # the reader goes away at once
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert err == ""
    expected = tmp_path / "expected"
    assert cli([command, str(log), *extra, "--out", str(expected)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in expected.iterdir())
    # the tables and the summary whole, not cut where the pipe broke
    for p in expected.iterdir():
        if p.suffix in (".csv", ".json"):
            assert (out / p.name).read_bytes() == p.read_bytes(), p.name


# --- the terminal -----------------------------------------------------------------------------


@pytest.mark.parametrize("flag", [None, "--progress"])
def test_the_progress_bar_draws_only_on_a_terminal_or_when_forced(flag, tmp_path):
    argv = [
        sys.executable,
        "-m",
        "snakeform.cli",
        "run",
        str(_scenario(tmp_path, duration="3")),
        "--out",
        str(tmp_path / "o.mcap"),
    ]
    proc = subprocess.run(
        argv + ([flag] if flag else []),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert ("sim s" in proc.stderr) == (flag is not None), proc.stderr
    assert "TqdmWarning" not in proc.stderr and "clamping" not in proc.stderr


def test_gui_with_an_unreachable_display_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":97")  # no X server there (checked below)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    from snakeform.physics import x_display_reachable

    assert not x_display_reachable(":97") and not x_display_reachable("localhost:97")
    # a number str.isdigit admits and int refuses is no display, not a traceback
    assert not x_display_reachable("localhost:\u00b2") and not x_display_reachable(":\u00b2")
    msg = _refused(
        ["run", str(_scenario(tmp_path)), "--gui", "--out", str(tmp_path / "g.mcap")], capsys
    )
    assert msg == (
        "snakeform run: error: --gui: cannot reach the X display ':97'; run without --gui, "
        "or under a desktop session or xvfb-run"
    )


def test_a_sweep_name_stays_inside_sweeps_and_a_file_is_no_out_folder(
    tmp_path, monkeypatch, capsys
):
    base = _scenario(tmp_path)
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(f"name: ../../evil\nbase: {base}\nseeds: 1\ngrid:\n  recovery: [stop]\n")
    (tmp_path / "file.txt").write_text("x")
    msg = _refused(["sweep", str(sweep), "--out", str(tmp_path / "file.txt")], capsys)
    assert msg.endswith("file.txt exists and is not a directory")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sweeps").write_text("a file where the default folder goes")
    msg = _refused(["sweep", str(sweep)], capsys)
    assert msg.endswith("--out: cannot write sweeps/evil: sweeps is not a directory"), msg


def _spoilt_copy(log: Path, out: Path) -> None:
    """``log`` rewritten with the truth payloads replaced by bytes that are not JSON."""

    def spoil(topic: str, t: int, data: bytes) -> bytes:
        return b"{not json" if topic.endswith("/truth") and t > 0 else data

    rewritten(log, out, edit_payload=spoil)


@pytest.mark.parametrize("command", ["report", "export", "salvage"])
def test_readers_refuse_fifos_loops_and_bad_payloads_in_one_line(command, log, tmp_path, capsys):
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.mcap"
    loop.symlink_to(tmp_path / "loop2.mcap")
    (tmp_path / "loop2.mcap").symlink_to(loop)
    bad = tmp_path / "bad.mcap"
    _spoilt_copy(log, bad)
    tail = {
        "report": ["--out", str(tmp_path / "r")],
        "salvage": [str(tmp_path / "s.mcap")],
        "export": ["--format", "csv", "--out", str(tmp_path / "e")],
    }[command]
    msg = _refused([command, str(fifo), *tail], capsys)
    assert msg.endswith("is a FIFO, not a regular MCAP file")
    assert "too many levels of symbolic links" in _refused([command, str(loop), *tail], capsys)
    if command != "salvage":  # salvage copies payloads as they are
        msg = _refused([command, str(bad), *tail], capsys)
        assert "/robot_0/truth: message at 0.030 s is not JSON" in msg, msg


def _flipped(log: Path, out: Path, marker: bytes, offset: int, byte: int) -> Path:
    """A copy of log with one byte changed: the one ``offset`` bytes from the first ``marker``."""
    data = bytearray(log.read_bytes())
    data[data.index(marker) + offset] = byte
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize("where", ["into a chunk", "one byte on", "past the end", "2^60"])
def test_a_footer_pointing_anywhere_is_read_past(where, log, tmp_path, capsys):
    # The footer's summary_start (28 bytes before the end: opcode, length, then it) moved:
    # mcap's reader raised RecordLengthLimitExceeded or EndOfFile, or the seek EINVAL.
    data = bytearray(log.read_bytes())
    at = len(data) - 28
    start = int.from_bytes(data[at : at + 8], "little")
    value = {
        "into a chunk": len(data) // 2,
        "one byte on": start + 1,
        "past the end": len(data) + 1000,
        "2^60": 1 << 60,
    }[where]
    data[at : at + 8] = value.to_bytes(8, "little")
    moved = tmp_path / "moved.mcap"
    moved.write_bytes(bytes(data))
    args = ["--format", "csv", "--topics", "/robot_1/truth"]
    assert cli(["export", str(log), *args, "--out", str(tmp_path / "a")]) == 0
    assert cli(["export", str(moved), *args, "--out", str(tmp_path / "b")]) == 0
    assert "Traceback" not in capsys.readouterr().err
    same = (tmp_path / "a" / "robot_1.truth.csv").read_text()
    assert (tmp_path / "b" / "robot_1.truth.csv").read_text() == same


def test_a_message_time_past_int64_is_one_line(log, tmp_path, capsys):
    # MCAP's log times are uint64; past 2^63 - 1 numpy's int64 columns overflowed.
    bad = tmp_path / "late.mcap"
    with open(log, "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    with open(log, "rb") as f, Recorder(bad, metadata=meta) as rec:
        for schema, channel, msg in make_reader(f).iter_messages():
            rec.register(channel.topic, schema.name)
            rec.write(channel.topic, msg.log_time, msg.data)
            if channel.topic == "/robot_1/controller":
                last = msg.data
        rec.write("/robot_1/controller", 2**63, last)  # one more, at the end
    for command, tail in (("report", []), ("export", ["--format", "csv"]), ("replay", [])):
        msg = _refused([command, str(bad), *tail, "--out", str(tmp_path / command)], capsys)
        assert msg == (
            f"snakeform {command}: error: {bad}: /robot_1/controller: a message's log time "
            "9223372036854775808 ns is past 2^63 - 1"
        )


@pytest.mark.parametrize("command", ["report", "export", "replay"])
def test_a_damaged_byte_is_one_line_not_a_traceback(command, log, tmp_path, capsys):
    tail = {
        "report": ["--out", str(tmp_path / "r")],
        "export": ["--format", "csv", "--out", str(tmp_path / "e")],
        "replay": ["--out", str(tmp_path / "p")],
    }[command]
    # A metadata record's text no longer UTF-8 (0xd5 before an ASCII byte): the summary that
    # points at it cannot be read, so the file is scanned, and the scan stops at it, before
    # any channel.
    meta = _flipped(log, tmp_path / "meta.mcap", b"seed", 0, 0xD5)
    msg = _refused([command, str(meta), *tail], capsys)
    assert f"{meta}: damaged: its summary does not parse, and its records stop at byte " in msg
    # The scans' schema (a FileDescriptorSet) no longer parses: its first file's name length.
    schema = _flipped(log, tmp_path / "schema.mcap", b"foxglove/LaserScan.proto", -1, 0xFF)
    if command == "export":  # the one of the three that decodes the scans
        msg = _refused([command, str(schema), *tail], capsys)
        assert "/robot_0/scan: message at 0.000 s is not a foxglove.LaserScan message (its " in msg
        assert "schema does not parse as a FileDescriptorSet" in msg, msg
    else:
        assert cli([command, str(schema), *tail]) in (0, 1)  # replay: 1 if a follower differs
        assert "Traceback" not in capsys.readouterr().err


def test_an_attachment_whose_bytes_fail_its_crc_is_refused(log, tmp_path, capsys):
    """One byte of the world.yaml attachment changed (a wall moved 2 m): every reader took the
    altered world without a word, and a report drew and judged against it."""
    world = read_summary_info(log).attachment_data["world.yaml"]
    data = bytearray(log.read_bytes())
    data[data.index(world) + len(world) // 2] ^= 0x02
    bad = tmp_path / "world.mcap"
    bad.write_bytes(bytes(data))
    outs = {
        "report": ["--out", str(tmp_path / "r")],
        "export": ["--format", "csv", "--out", str(tmp_path / "e")],
        "replay": ["--out", str(tmp_path / "p")],
    }
    for command, tail in outs.items():
        msg = _refused([command, str(bad), *tail], capsys)
        assert msg.endswith(
            f"{bad}: attachment world.yaml: its bytes do not match its CRC: the file is damaged"
        ), msg
    # salvage scans: it stops at the attachment, before any message, and says so
    msg = _refused(["salvage", str(bad), str(tmp_path / "s.mcap")], capsys)
    assert "no message survives (its records stop at byte " in msg
    assert msg.endswith(": an ATTACHMENT record whose CRC does not match)"), msg
    assert not (tmp_path / "s.mcap").exists()


def test_a_damaged_summary_is_read_past_whole_and_said_once(log, tmp_path, capsys):
    """The attachment index's offset of world.yaml damaged, in the summary of a whole file:
    every reader refused it ("unreadable MCAP attachments: " and no reason), though no record
    of the run is lost. It is read from its records, complete, with one line saying so; it was
    read as a cut file, once its summary failed (the result record at its end unread)."""
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        offset = make_reader(f).get_summary().attachment_indexes[-1].offset
    data = bytearray(log.read_bytes())
    at = data.rindex(offset.to_bytes(8, "little"))  # the summary's index, after the record
    data[at] ^= 0xFF
    bad = tmp_path / "summary.mcap"
    bad.write_bytes(bytes(data))
    out = tmp_path / "r"
    assert cli(["report", str(bad), "--out", str(out), "--no-plots"]) == 0
    std = capsys.readouterr()
    assert std.err.strip() == (
        f"snakeform report: warning: {bad}: its summary section does not parse: read from its "
        "records instead"
    )
    assert "; log complete up to " in std.out
    info = orjson.loads((out / "summary.json").read_bytes())["run"]
    assert info["complete"] and info["run_ended"] and info["wall_s"] is not None


@pytest.mark.parametrize("kind", ["controller", "measurement"])
def test_replay_refuses_a_follower_without_its_messages(kind, tmp_path, capsys):
    """robot_1's controller (or measurement) messages gone, robot_2's there: replay said
    robot_1's 0 ticks all agreed, then that the replay differed (exit 1)."""
    log = tmp_path / "two.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--followers", "2", "--out", str(log)]) == 0
    topic = f"/robot_1/{kind}"
    bad = rewritten(log, tmp_path / "l.mcap", drop={topic})
    capsys.readouterr()
    msg = _refused(["replay", str(bad), "--out", str(tmp_path / "p")], capsys)
    assert f"{bad}: {topic}: no {kind} messages: " in msg and "other followers have" in msg


@pytest.mark.parametrize(
    ("topic", "why"),
    [
        # read as a log from before replay, which has no follower's
        ("/robot_1/measurement", "no channel, where its other followers have one"),
        # replayed, each transition a false 'differ'
        ("/events/typed", "no channel: no transition to compare with"),
    ],
)
def test_replay_refuses_a_log_without_a_channel_it_reads(topic, why, tmp_path, capsys):
    log = tmp_path / "two.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--followers", "2", "--out", str(log)]) == 0
    bad = rewritten(log, tmp_path / "l.mcap", without={topic})
    capsys.readouterr()
    msg = _refused(["replay", str(bad), "--out", str(tmp_path / "p")], capsys)
    assert msg == f"snakeform replay: error: {bad}: {topic}: {why}", msg


def _with_params(log: Path, out: Path, **changes: float) -> Path:
    """A copy of log whose robot_1 controller parameters (its metadata) have ``changes``."""

    def edit(meta: dict) -> None:
        params = orjson.loads(meta["controllers"]["robot_1"])
        meta["controllers"]["robot_1"] = orjson.dumps({**params, **changes}).decode()

    return rewritten(log, out, edit_meta=edit)


@pytest.mark.parametrize("command", ["report", "replay"])
@pytest.mark.parametrize(
    ("changes", "why"),
    [
        ({"k_rho": -1.0}, "positive_k_rho: must be > 0; got -1 > 0 false"),
        ({"rho_d": 1.0}, "rho_d_gt_rho_min: rho_d must exceed rho_min; got 1 > 1 false"),
        ({"rho_max": 1e308}, "their bounds fail (a number overflows)"),
    ],
)
def test_logged_parameters_without_bounds_are_one_line(
    command, changes, why, log, tmp_path, capsys
):
    bad = _with_params(log, tmp_path / "bad.mcap", **changes)
    msg = _refused([command, str(bad), "--out", str(tmp_path / "o")], capsys)
    field = f"{bad}: metadata.controllers.robot_1: not usable parameters: "
    assert msg.startswith(f"snakeform {command}: error: {field}{why}"), msg
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("start", "end", "shown"),
    [
        ('"nan"', "1.0", "nan-1.0"),  # float() reads the strings
        ("0.0", '"inf"', "0.0-inf"),
        ("1e300", "1e300", "1e+300-1e+300"),
        ("2.0", "1.0", "2.0-1.0"),
        ("-1.0", "0.5", "-1.0-0.5"),
    ],
)
def test_a_salvage_record_whose_lost_span_is_no_log_time_is_one_line(
    start, end, shown, log, tmp_path, capsys
):
    """A lost span of nan or inf s was taken as is, and one of 1e300 s printed 301 digits."""

    def edit(meta: dict) -> None:
        lost = f'[{{"start_s":{start},"end_s":{end},"topics":null}}]'
        meta["salvage"] = {"input": "x.mcap", "lost": lost}

    bad = rewritten(log, tmp_path / "bad.mcap", edit_meta=edit)
    msg = _refused(["report", str(bad), "--out", str(tmp_path / "o")], capsys)
    why = f"a lost span of {shown} s is not one of log times"
    assert msg.startswith(f"snakeform report: error: {bad}: salvage: metadata 'salvage': {why}")
    assert not (tmp_path / "o").exists()


def test_force_never_overwrites_the_input(log, tmp_path, capsys):
    same = tmp_path / "same"
    same.mkdir()
    named = same / "events.csv"  # the log, named as one of export's files
    named.write_bytes(log.read_bytes())
    for argv in (
        ["export", str(named), "--format", "csv", "--topics", "/events", "--out", str(same)],
        ["report", str(named), "--out", str(same)],
        ["replay", str(named), "--out", str(same)],
    ):
        msg = _refused([*argv, "--force"], capsys)
        assert msg.endswith(f"--out: {same} holds the input {named}; write elsewhere"), msg
    assert named.read_bytes() == log.read_bytes()
    scenario = _scenario(tmp_path)
    as_log = scenario.with_suffix(".mcap")
    scenario.rename(as_log)
    msg = _refused(["run", str(as_log), "--out", str(as_log), "--force"], capsys)
    assert msg.endswith(f"--out: {as_log} is the input {as_log}; write elsewhere"), msg
    assert as_log.read_text().startswith("world:")
    linked = tmp_path / "linked.mcap"  # a hard link to the input: the same file
    os.link(as_log, linked)
    msg = _refused(["run", str(as_log), "--out", str(linked), "--force"], capsys)
    assert msg.endswith(f"--out: {linked} is the input {as_log}; write elsewhere"), msg
    assert as_log.read_text().startswith("world:")


@pytest.mark.parametrize("link", ["symbolic", "hard"])
@pytest.mark.parametrize(
    ("command", "name"),
    [("report", "summary.json"), ("export", "robot_1.truth.csv"), ("replay", "replay.csv")],
)
def test_force_never_writes_through_a_link_to_the_input(link, command, name, tmp_path, capsys):
    """A link to the input log under one of the outputs' names, in the --out folder: with
    --force the command wrote its output through it, into the log."""
    log = tmp_path / "run.mcap"
    assert cli(["run", str(_scenario(tmp_path)), "--out", str(log)]) == 0
    kept = log.read_bytes()
    out = tmp_path / "out"
    out.mkdir()
    if link == "symbolic":
        (out / name).symlink_to(log)
    else:
        os.link(log, out / name)
    extra = ["--format", "csv", "--topics", "/robot_1/truth"] if command == "export" else []
    msg = _refused([command, str(log), *extra, "--out", str(out), "--force"], capsys)
    assert msg.endswith(f"--out: {out / name} is the input {log} (a link to it); write elsewhere")
    assert log.read_bytes() == kept


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["report", "{log}", "--no-plots"], "summary.json"),
        (["report", "{log}"], "trajectories.png"),
        (["export", "{log}", "--format", "parquet"], "robot_1.truth.parquet"),
        (["replay", "{log}"], "transitions.csv"),
        (["sweep", "{sweep}"], "results.csv"),
    ],
)
def test_a_folder_where_an_output_file_goes_is_refused_before_any_work(
    argv, name, log, tmp_path, monkeypatch, capsys
):
    """With --force, a directory under the name of one of the outputs was met only when the
    command wrote it, after all its work (a sweep's every run), and named a temporary file."""

    def no_work(*args, **kwargs):
        raise AssertionError("the work started")

    for owner, work in (
        ("snakeform.report.write", "write_report"),
        ("snakeform.analysis.export", "export"),
        ("snakeform.analysis.replay", "replay"),
        ("snakeform.sweep", "run_sweep"),
    ):  # the modules the commands import their work from, when they run
        monkeypatch.setattr(importlib.import_module(owner), work, no_work)
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"name: w\nbase: {_scenario(tmp_path)}\nseeds: 1\ngrid:\n  recovery: [stop]\n")
    out = tmp_path / "out"
    (out / name).mkdir(parents=True)
    args = [a.format(log=log, sweep=sweep) for a in argv]
    msg = _refused([*args, "--out", str(out), "--force"], capsys)
    assert msg.endswith(
        f"--out: {out / name} is a directory, where the command writes a file; remove it"
    ), msg


def test_enospc_mid_run_is_one_line_and_the_log_salvages(tmp_path, monkeypatch, capsys):
    """The writer's file reports a full disk once 150 kB are written (as ENOSPC would)."""
    from snakeform.log.mcap_writer import McapWriter

    original = McapWriter._write

    def write(self, data: bytes) -> None:
        if self.offset + len(data) > 150_000:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        original(self, data)

    monkeypatch.setattr(McapWriter, "_write", write)
    out = tmp_path / "full.mcap"
    msg = _refused(["run", str(_scenario(tmp_path, duration="30")), "--out", str(out)], capsys)
    assert msg.startswith(f"snakeform run: error: {out}: cannot write: no space left on device")
    monkeypatch.setattr(McapWriter, "_write", original)
    assert cli(["salvage", str(out), str(tmp_path / "fixed.mcap")]) == 0
    assert 0.5 < Run(tmp_path / "fixed.mcap").end_time_s < 30.0


def test_a_second_signal_that_cuts_a_write_names_the_salvage(tmp_path, monkeypatch, capsys):
    """A second SIGINT inside a write of the log's last records (its closing): the log is
    closed as it stands, and the line said only 'interrupted by SIGINT', not that the log
    needs a salvage."""
    import signal

    from snakeform.log.mcap_writer import McapWriter
    from snakeform.log.signals import Interrupted

    original = McapWriter._write

    def write(self, data: bytes) -> None:
        if self._offset + len(data) > 150_000:
            original(self, data[: len(data) // 2])
            raise Interrupted(signal.SIGINT)  # what the handler raises, here mid-write
        original(self, data)

    monkeypatch.setattr(McapWriter, "_write", write)
    out = tmp_path / "torn.mcap"
    assert cli(["run", str(_scenario(tmp_path, duration="30")), "--out", str(out)]) == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("snakeform run: interrupted by SIGINT; the log up to t = "), err
    assert err.endswith(f" s can be recovered with `snakeform salvage {out} FIXED.mcap`"), err
    monkeypatch.setattr(McapWriter, "_write", original)
    assert cli(["salvage", str(out), str(tmp_path / "fixed.mcap")]) == 0


@pytest.mark.parametrize("room", [0, 20_000])  # no byte; the header, not all the channels
def test_enospc_before_the_first_tick_is_one_line_and_leaves_no_file(
    room, tmp_path, monkeypatch, capsys
):
    """A disk full as the log's channels were registered gave 'no space left on device', no
    file named, and left a log of no tick; full at its first bytes, a 0-byte file that the
    next run was refused against."""
    from snakeform.log.mcap_writer import McapWriter

    original = McapWriter._write

    def write(self, data: bytes) -> None:
        if self._offset + len(data) > room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        original(self, data)

    monkeypatch.setattr(McapWriter, "_write", write)
    out = tmp_path / "full.mcap"
    msg = _refused(["run", str(_scenario(tmp_path)), "--out", str(out)], capsys)
    assert msg == f"snakeform run: error: {out}: cannot write: no space left on device", msg
    assert not out.exists()


def test_a_folder_that_refuses_files_is_named_before_any_work(log, tmp_path, monkeypatch, capsys):
    """What a read-only folder does (root ignores mode bits, so the refusal is simulated)."""
    import snakeform.outputs as outputs

    def refuse(**kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(outputs.tempfile, "mkstemp", refuse)
    for argv in (
        ["run", str(tmp_path / "never-read.yaml"), "--out", str(tmp_path / "o.mcap")],
        ["report", str(log), "--out", str(tmp_path / "r")],
        ["salvage", str(log), str(tmp_path / "s.mcap")],
    ):
        msg = _refused(argv, capsys)
        assert msg.endswith(f"cannot write in {tmp_path}: permission denied"), msg


def test_run_force_never_overwrites_the_world_file(tmp_path, capsys):
    # A world file with a log's name: --out at it with --force wrote the log over the world.
    world = tmp_path / "world.mcap"
    world.write_text((REPO / "worlds" / "open.yaml").read_text())
    scenario = tmp_path / "w.yaml"
    scenario.write_text(with_duration(world=str(world)))
    before = world.read_bytes()
    msg = _refused(["run", str(scenario), "--out", str(world), "--force"], capsys)
    assert msg == f"snakeform run: error: --out: {world} is the input {world}; write elsewhere"
    assert world.read_bytes() == before


def _terminated_after(monkeypatch, owner, name: str) -> None:
    """owner.name, wrapped to send this process SIGTERM once it has done its work once."""
    original = getattr(owner, name)

    def then_terminated(*args, **kwargs):
        out = original(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)
        return out

    monkeypatch.setattr(owner, name, then_terminated)


def test_a_terminated_export_or_report_leaves_none_of_its_files(log, tmp_path, monkeypatch, capsys):
    # SIGTERM's default killed them mid-write: parquet files without their footer, a report's
    # figures without its summary.json. Now it stops them as Ctrl-C does and they clean up.
    import importlib

    export_module = importlib.import_module("snakeform.analysis.export")  # not the function
    report_module = importlib.import_module("snakeform.report.write")

    _terminated_after(monkeypatch, export_module._ArrowWriter, "write")
    out = tmp_path / "e"
    assert cli(["export", str(log), "--format", "parquet", "--out", str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform export: interrupted by SIGTERM"
    assert not out.exists()
    # into a folder that was there, with --force: what it held stays, what it added goes
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    assert cli(["export", str(log), "--format", "csv", "--out", str(kept), "--force"]) == 143
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]
    capsys.readouterr()
    _terminated_after(monkeypatch, report_module, "draw_figures")
    out = tmp_path / "r"
    assert cli(["report", str(log), "--out", str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform report: interrupted by SIGTERM"
    assert not out.exists()
    # salvage died of SIGTERM and SIGHUP without a word, and left its .salvage-partial file
    salvage_module = importlib.import_module("snakeform.log.salvage")
    _terminated_after(monkeypatch, salvage_module.McapWriter, "add_message")
    out = tmp_path / "s" / "out.mcap"
    assert cli(["salvage", str(log), str(out)]) == 143
    assert capsys.readouterr().err.strip() == "snakeform salvage: interrupted by SIGTERM"
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())


@pytest.mark.parametrize(
    ("command", "module", "owner", "name"),
    [
        ("export", "snakeform.analysis.export", "_ArrowWriter", "write"),
        ("report", "snakeform.report.write", None, "draw_figures"),
        ("salvage", "snakeform.log.salvage", "McapWriter", "add_message"),
    ],
)
def test_a_full_disk_under_a_reader_names_its_output(
    command, module, owner, name, log, tmp_path, monkeypatch, capsys
):
    """A library's writer (parquet's, a figure's, the file's own) fails on a full disk with
    no file name: the line said "no space left on device" and named nothing."""
    where = importlib.import_module(module)
    where = getattr(where, owner) if owner else where

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "Error writing bytes to file. Detail: [errno 28] No space")

    monkeypatch.setattr(where, name, full)
    out = tmp_path / ("out.mcap" if command == "salvage" else "out")
    argv = {
        "export": ["export", str(log), "--format", "parquet", "--out", str(out)],
        "report": ["report", str(log), "--out", str(out)],
        "salvage": ["salvage", str(log), str(out)],
    }[command]
    msg = _refused(argv, capsys)
    assert msg == f"snakeform {command}: error: {out}: cannot write: no space left on device"
    assert not out.exists()


@pytest.mark.parametrize(
    ("where", "flip", "why"),
    [
        (0, 0x79, "unknown opcode 0x7f, skipped"),
        # a private opcode (MCAP lets a reader skip those silently; snakeform writes none)
        (0, 0x80, "unknown opcode 0x86, skipped"),
        # a message index's opcode: skipped as one, found missing by the summary's chunk index
        (0, 0x01, "not found where the summary indexes it"),
        # a byte of its compression's name (at 37: after the times, sizes and CRC): the scan
        # stopped there as at a cut, and the report called the log complete up to that chunk
        (37, 0x80, "unreadable CHUNK record, skipped"),
    ],
)
def test_a_damaged_chunk_record_is_reported_not_skipped_silently(
    where, flip, why, log, tmp_path, capsys
):
    """The first chunk's record damaged but its length whole: the chunk is skipped, and its
    messages with it, said on stderr with its span; the rest of the log is read."""
    data = bytearray(log.read_bytes())
    offset = 8  # past the magic: walk the records to the first chunk
    while data[offset] != 0x06:
        offset += 9 + int.from_bytes(data[offset + 1 : offset + 9], "little")
    data[offset + where] ^= flip
    bad = tmp_path / "opcode.mcap"
    bad.write_bytes(bytes(data))
    out = tmp_path / "e"
    args = ["--format", "csv", "--topics", "/robot_1/truth", "--out", str(out)]
    assert cli(["export", str(bad), *args]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"snakeform export: warning: {bad}: chunk at byte {offset} (0.000-0.330 s): {why}; "
    ), err
    times = [float(line.split(",")[0]) for line in list((out / "robot_1.truth.csv").open())[1:]]
    assert times[0] == pytest.approx(0.36) and times[-1] > 0.4  # the chunks after it are read


_BOMB = """
import io, resource
import zstandard
from mcap.records import Chunk
from snakeform.log.scanner import _decompress

declared = 4 << 30
buf = io.BytesIO()
with zstandard.ZstdCompressor(level=1).stream_writer(buf, size=declared, closefd=False) as w:
    for _ in range(declared >> 20):
        w.write(bytes(1 << 20))
resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
chunk = Chunk(compression="zstd", data=buf.getvalue(), message_end_time=0,
              message_start_time=0, uncompressed_crc=0, uncompressed_size=100)
try:
    _decompress(chunk)
except ValueError as exc:
    print("refused:", exc)
"""


def test_a_chunk_whose_frame_claims_gigabytes_is_refused_without_allocating_them():
    """A 128 kB zstd frame that declares 4 GiB, in a chunk that says 100 bytes: zstd went by
    the frame's own size, and a reader ran out of memory (here, under a 2 GiB limit)."""
    proc = subprocess.run(
        [sys.executable, "-c", _BOMB], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert proc.stdout.strip() == "refused: uncompressed size mismatch", proc.stderr[-500:]


def _mcap_copy(
    log: Path, out: Path, encoding=None, extra_topic=None, keep=None, chunk_size=None, order=None
) -> Path:
    """``log`` copied by mcap's own writer: in zstd chunks of ``chunk_size`` bytes, or, without
    one, uncompressed and without CRCs (so that its bytes can be edited). The channels' message
    encodings go through ``encoding(topic, encoding)``; ``extra_topic`` (an existing topic, a
    new name) adds a second channel of the first one's schema, with one message of its own; the
    messages of the topics ``keep(topic)`` is false for are left out (their channels kept), and
    ``order(messages)`` gives the messages in the order they are written."""
    from mcap.writer import CompressionType, Writer

    with open(log, "rb") as f:
        reader = make_reader(f)
        messages = list(reader.iter_messages())
        metadata = list(reader.iter_metadata())
        attachments = list(reader.iter_attachments())
    if order is not None:
        messages = order(messages)
    with open(out, "wb") as f:
        if chunk_size is None:
            w = Writer(f, compression=CompressionType.NONE, enable_crcs=False)
        else:
            w = Writer(f, chunk_size=chunk_size)
        w.start("", "rewriter")
        schemas, channels = {}, {}
        for s, c, m in messages:
            if s.id not in schemas:
                schemas[s.id] = w.register_schema(s.name, s.encoding, s.data)
            if c.id not in channels:
                enc = (
                    c.message_encoding
                    if encoding is None
                    else encoding(c.topic, c.message_encoding)
                )
                channels[c.id] = w.register_channel(c.topic, enc, schemas[s.id])
                if extra_topic is not None and c.topic == extra_topic[0]:
                    extra = w.register_channel(extra_topic[1], enc, schemas[s.id])
                    w.add_message(extra, m.log_time, m.data, m.publish_time, 0)
            if keep is None or keep(c.topic):
                w.add_message(channels[c.id], m.log_time, m.data, m.publish_time, m.sequence)
        for md in metadata:
            w.add_metadata(md.name, dict(md.metadata))
        for a in attachments:
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        w.finish()
    return out


@pytest.mark.parametrize("command", ["report", "export", "replay"])
def test_a_snakeform_topic_in_an_encoding_it_cannot_decode_is_refused(
    command, log, tmp_path, capsys
):
    """/robot_1/controller in CBOR: report left the channel out and judged the run without it
    ("never saw its predecessor", exit 0), where export and replay refused it."""
    topic = "/robot_1/controller"
    bad = _mcap_copy(log, tmp_path / "cbor.mcap", lambda t, e: "cbor" if t == topic else e)
    tail = {"report": ["--no-plots"], "export": ["--format", "csv"], "replay": []}[command]
    msg = _refused([command, str(bad), "--out", str(tmp_path / "o"), *tail], capsys)
    assert msg.endswith(
        f"{bad}: {topic}: cannot decode its 'cbor' messages of snakeform.ControllerDebug"
    ), msg


def test_a_channel_id_given_to_two_topics_is_refused(log, tmp_path, capsys):
    """A second Channel record with /robot_1/truth's id under another topic: its messages were
    read as the other topic's without a word (export wrote robot_9.truth.csv and no
    robot_1.truth.csv, report showed no clearance for robot_1)."""
    copy = _mcap_copy(log, tmp_path / "copy.mcap", extra_topic=("/robot_1/truth", "/robot_9/truth"))
    with open(copy, "rb") as f:
        ids = {c.topic: c.id for c in make_reader(f).get_summary().channels.values()}
    data = bytearray(copy.read_bytes())
    # the new channel's record in the data section: its id and schema id (uint16 each) come
    # before its topic (its length, uint32, then the text)
    name = len("/robot_9/truth").to_bytes(4, "little") + b"/robot_9/truth"
    at = data.index(name) - 4
    assert int.from_bytes(data[at : at + 2], "little") == ids["/robot_9/truth"]
    data[at : at + 2] = ids["/robot_1/truth"].to_bytes(2, "little")
    bad = tmp_path / "dup.mcap"
    bad.write_bytes(bytes(data))
    out = tmp_path / "e"
    msg = _refused(["export", str(bad), "--format", "csv", "--out", str(out)], capsys)
    assert msg.endswith(
        f"{bad}: /robot_9/truth: its channel id {ids['/robot_1/truth']} is /robot_1/truth's "
        "too: damaged"
    ), msg
    assert not out.exists()


@pytest.mark.parametrize("command", ["report", "export", "replay"])
def test_a_topic_whose_messages_are_out_of_time_order_is_refused(command, log, tmp_path, capsys):
    """The log's messages written last first (still a valid MCAP): report read it as complete
    up to its first tick, with empty tails, and replay found a differing tick."""
    bad = _mcap_copy(log, tmp_path / "reversed.mcap", order=lambda ms: ms[::-1])
    tail = {"report": ["--no-plots"], "export": ["--format", "csv"], "replay": []}[command]
    msg = _refused([command, str(bad), "--out", str(tmp_path / "o"), *tail], capsys)
    assert "s: its messages are out of time order" in msg and f"{bad}: /" in msg, msg


def test_a_log_rewritten_by_mcaps_own_writer_reads(tmp_path, capsys):
    # mcap's Writer puts Schema and Channel records inside chunks as they come; chunks that
    # overlap in time were merged by log time and a Channel could come before its Schema
    # ("not a  message (cannot decode 'protobuf' messages of schema '')").
    log = tmp_path / "four.mcap"  # several chunks in each of the two lanes
    scenario = str(_scenario(tmp_path, duration="4"))
    assert cli(["run", scenario, "--followers", "2", "--out", str(log)]) == 0
    out = tmp_path / "rewritten.mcap"
    _mcap_copy(log, out, keep=lambda topic: not topic.startswith("/robot_1/"), chunk_size=1 << 16)
    with open(log, "rb") as f:
        messages = list(make_reader(f).iter_messages())
    counts = {}
    for _, c, _ in messages:
        counts[c.topic] = counts.get(c.topic, 0) + 1
    args = ["--format", "csv", "--topics", "/robot_2/scan", "/robot_2/truth"]
    assert cli(["export", str(out), *args, "--out", str(tmp_path / "e")]) == 0, (
        capsys.readouterr().err
    )
    for topic, name in (
        ("/robot_2/scan", "robot_2.scan.csv"),
        ("/robot_2/truth", "robot_2.truth.csv"),
    ):
        rows = (tmp_path / "e" / name).read_text().count("\n") - 1
        assert rows == counts[topic] > 10


def test_port_without_live_is_refused(tmp_path, capsys):
    msg = _refused(["run", str(_scenario(tmp_path)), "--port", "9000"], capsys)
    assert msg == "snakeform run: error: --port: is only used with --live"


def test_a_zero_filled_tail_ends_the_scan_in_one_line(log, tmp_path, capsys):
    # A cut log padded with zeros (a preallocated file, a disk's hole): each 9 zero bytes read
    # as a record of opcode 0, one at a time (25 s for 100 MB), and each was reported.
    from logfixtures import cut_copy

    cut = cut_copy(log, tmp_path / "cut.mcap", 0.6)
    padded = tmp_path / "padded.mcap"
    padded.write_bytes(cut.read_bytes() + bytes(2_000_000))
    args = ["--format", "csv", "--topics", "/robot_1/truth"]
    assert cli(["export", str(cut), *args, "--out", str(tmp_path / "a")]) == 0
    capsys.readouterr()
    assert cli(["export", str(padded), *args, "--out", str(tmp_path / "b")]) == 0
    (line,) = [x for x in capsys.readouterr().err.splitlines() if "warning" in x]
    # the cut chunk's length reaches into the zeros: it reads as a damaged chunk, then the
    # scan stops at the first zero record
    assert "(zero bytes where a record should start)" in line and len(line) < 400, line
    same = (tmp_path / "a" / "robot_1.truth.csv").read_text()
    assert (tmp_path / "b" / "robot_1.truth.csv").read_text() == same
