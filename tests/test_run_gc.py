"""run() keeps its set-up out of the garbage collector's full passes (gc.freeze) while it ticks,
and hands it back at its end, however the run ends: a sweep's worker runs many in one process."""

from __future__ import annotations

import gc

import pytest

from snakeform.log.reader import read_summary_info
from snakeform.sim import RunOptions, run


def test_the_set_up_is_frozen_while_the_run_ticks_and_released_after(make_scenario, tmp_path):
    frozen: list[int] = []
    result = run(
        make_scenario(duration_s=0.3),
        RunOptions(out=tmp_path / "a.mcap", observe=lambda _: frozen.append(gc.get_freeze_count())),
    )
    assert result.ticks == 10 and len(frozen) == 10
    # The session, the world, the scenes and the log were built before the loop: all frozen.
    assert min(frozen) > 1000
    assert gc.get_freeze_count() == 0


def test_a_run_that_raises_releases_the_frozen_set_up(make_scenario, tmp_path):
    def fail(record):
        if record.tick == 3:
            raise RuntimeError("an observer failed")

    with pytest.raises(RuntimeError, match="an observer failed"):
        run(make_scenario(duration_s=0.3), RunOptions(out=tmp_path / "b.mcap", observe=fail))
    assert gc.get_freeze_count() == 0
    # The log was still closed: complete, with the ticks before the failure.
    info = read_summary_info(tmp_path / "b.mcap")
    assert info.complete and info.end_time_ns == 3 * 30_000_000
