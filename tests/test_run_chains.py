"""RunOptions.observe and tools/run_chains.py's tally of a run without a log (the 100-chains of
docs/chains.md): the tally from the tick records must match what the log of the same run says."""

from __future__ import annotations

import sys
from collections import Counter

import pytest
from mcap.reader import make_reader

from snakeform.analysis import Run
from snakeform.analysis.events import events
from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run
from tools.run_chains import EndTally, main, overrides


def test_the_no_log_tally_counts_what_the_log_of_the_same_run_records(tmp_path):
    over = overrides("two_rooms", 3, "kinematic", "trail", "along_route", 1)
    sc = load_scenario("scenarios/paper_two_rooms.yaml", {**over, "duration_s": 20.0})
    ticks: list[int] = []
    tally = EndTally()

    def observe(record) -> None:
        ticks.append(record.tick)
        tally(record)

    res = run(sc, RunOptions(out=tmp_path / "run.mcap", observe=observe))
    assert ticks == list(range(res.ticks))

    log = Run(tmp_path / "run.mcap")
    kinds = Counter(e.kind for e in events(log))
    # Seed 1's dim corner: the two rooms' light misses make losses in the first 20 s.
    assert kinds["leader_lost"] > 0
    for kind in ("leader_lost", "leader_reacquired", "gave_up"):
        assert tally.counts[kind] == kinds[kind], kind
    lost_by = Counter(e.robot for e in events(log) if e.kind == "leader_lost")
    assert {f"robot_{k}": n for k, n in tally.lost_by.items()} == dict(lost_by)
    end = {r: str(log.table(f"/{r}/controller")["state"][-1]) for r in log.followers}
    assert {f"robot_{k}": st for k, st in tally.end.items()} == end
    line = tally.line(len(res.collisions))
    survived = all(st in ("tracking", "too_close") for st in end.values()) and not res.collisions
    assert line.startswith(f"survived {survived} ")
    assert f"{kinds['gave_up']} give-ups, {kinds['leader_lost']} declared losses" in line


def test_scan_rate_logs_the_chains_scans_at_that_rate_and_is_refused_without_a_log(
    tmp_path, monkeypatch, capsys
):
    argv = ["run_chains.py", "--n", "2", "--worlds", "two_rooms", "--set", "duration_s=3"]
    monkeypatch.setattr(sys, "argv", [*argv, "--scan-rate", "2", "--out", str(tmp_path)])
    main()
    (log,) = tmp_path.glob("*.mcap")
    with open(log, "rb") as f:
        counts = Counter(ch.topic for _, ch, _ in make_reader(f).iter_messages())
    ticks = counts["/robot_0/truth"]
    assert ticks == 100  # 3 s of 30 ms ticks
    # 2 Hz on the sensors' clock: the instants 0, 0.5, ... 2.5 s
    assert [counts[f"/robot_{k}/scan"] for k in range(3)] == [6, 6, 6]
    assert "survived" in capsys.readouterr().out

    monkeypatch.setattr(sys, "argv", [*argv, "--no-log", "--scan-rate", "2"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 2
    assert "--scan-rate sets the log's scan rate: it cannot go with --no-log" in (
        capsys.readouterr().err
    )
