"""run() keeps its set-up out of the garbage collector's full passes (gc.freeze) while it ticks,
and hands it back at its end, however the run ends: a sweep's worker runs many in one process."""

from __future__ import annotations

import gc

import pytest

from snakeform.errors import InputError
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


def test_the_collector_waits_out_the_set_up_and_collects_while_the_run_ticks(make_scenario):
    passes: list[tuple[int, bool]] = []  # (generation, whether the loop had started)
    ticking: list[bool] = []

    def count(phase, info):
        if phase == "start":
            passes.append((info["generation"], bool(ticking)))

    def observe(record):
        ticking.append(gc.isenabled())
        for _ in range(2000):  # cycles, so that the loop's own passes come
            a: list = []
            a.append(a)

    gc.callbacks.append(count)
    try:
        run(make_scenario(duration_s=0.3), RunOptions(observe=observe))
    finally:
        gc.callbacks.remove(count)
    assert ticking == [True] * 10
    assert passes and all(during_the_loop for _, during_the_loop in passes)
    assert gc.isenabled()


def test_a_collector_the_caller_turned_off_stays_off_and_a_failed_set_up_restores_it(
    make_scenario, tmp_path
):
    gc.disable()
    try:
        seen: list[bool] = []
        run(
            make_scenario(duration_s=0.1), RunOptions(observe=lambda _: seen.append(gc.isenabled()))
        )
        assert seen and not any(seen) and not gc.isenabled()
    finally:
        gc.enable()
    taken = tmp_path / "taken.mcap"
    taken.write_bytes(b"not a log")
    with pytest.raises(InputError, match="already exists"):
        run(make_scenario(duration_s=0.1), RunOptions(out=taken, overwrite=False))
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert taken.read_bytes() == b"not a log"
