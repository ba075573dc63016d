"""The same scenario and seed give identical message payloads and log times, in both modes."""

from __future__ import annotations

import hashlib

import pytest
from mcap.reader import make_reader

from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run


def message_hashes(path) -> list[tuple[str, int, str]]:
    out = []
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            out.append((channel.topic, msg.log_time, hashlib.sha256(msg.data).hexdigest()))
    return out


def _log(tmp_path, name, mode, seed):
    sc = load_scenario(
        "scenarios/paper_two_rooms.yaml",
        {
            "duration_s": 4.0,
            "mode": mode,
            "seed": seed,
            "formation.followers": 2,
            "sensors.camera.dropout_rate": 0.1,
            "sensors.camera.burst_length": 2.0,
        },
    )
    path = tmp_path / f"{name}.mcap"
    run(sc, RunOptions(out=path))
    return message_hashes(path)


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_same_seed_same_messages(tmp_path, mode):
    a = _log(tmp_path, "a", mode, 11)
    b = _log(tmp_path, "b", mode, 11)
    assert len(a) > 1000
    assert a == b
    c = _log(tmp_path, "c", mode, 12)
    truth = [(t, lt) for t, lt, _ in a if t.endswith("/truth")]
    assert truth == [(t, lt) for t, lt, _ in c if t.endswith("/truth")]  # same schedule...
    assert a != c  # ...but the noise differs with the seed
