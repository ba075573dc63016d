"""``snakeform probe``: the JSON contract, the summary and bad poses."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from snakeform.commands.probe import add_arguments, main, probe
from snakeform.errors import InputError
from snakeform.types import Pose2D
from snakeform.world import world_from_mapping

# A 10 x 10 m floor with one box whose near face is 1.8 m ahead of the origin.
WORLD = {
    "name": "probe_test",
    "floor": {"size": [10, 10]},
    "boxes": [{"center": [2.0, 0.0], "size": [0.4, 2.0, 1.0]}],
}
REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def world_file(tmp_path) -> Path:
    import yaml

    path = tmp_path / "probe_test.yaml"
    path.write_text(yaml.safe_dump(WORLD))
    return path


def run(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(argv)


def test_json_contract(world_file, capsys):
    assert main(run([str(world_file), "--at", "0", "0", "0", "--json", "--no-noise"])) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"lidar", "detection"}
    lidar = out["lidar"]
    assert set(lidar) == {
        "angle_min",
        "angle_increment",
        "range_min",
        "range_max",
        "ranges",
        "nearest",
    }
    assert len(lidar["ranges"]) == 1081
    assert lidar["angle_min"] == pytest.approx(-math.radians(135))
    assert lidar["angle_increment"] == pytest.approx(math.radians(0.25))
    assert (lidar["range_min"], lidar["range_max"]) == (0.1, 30.0)
    assert all(isinstance(r, float) and 0.1 <= r <= 30.0 for r in lidar["ranges"])
    # The box face is 1.8 m ahead of the centre, 1.61 m from the laser along beam 540 (0 deg).
    assert lidar["nearest"]["rho"] == pytest.approx(1.8, abs=0.002)
    assert lidar["nearest"]["alpha"] == pytest.approx(0.0, abs=1e-9)
    assert lidar["ranges"][540] == pytest.approx(1.61, abs=0.002)
    assert out["detection"] == {"visible": False, "reason": "no_target", "rho": None, "alpha": None}


def test_target_ahead_is_detected():
    spec = world_from_mapping(WORLD, "test")
    out = probe(spec, Pose2D(-2.0, 0.0, 0.0), Pose2D(-0.5, 0.0, 0.0), noise=False, seed=0)
    det = out["detection"]
    assert det["visible"] is True and det["reason"] == "ok"
    assert det["rho"] == pytest.approx(1.5, abs=1e-6)
    assert det["alpha"] == pytest.approx(0.0, abs=1e-6)
    # The target masks the box: the nearest return is its payload's rear face.
    assert out["lidar"]["nearest"]["rho"] == pytest.approx(1.5 - 0.24, abs=0.002)
    noisy = probe(spec, Pose2D(-2.0, 0.0, 0.0), Pose2D(-0.5, 0.0, 0.0), noise=True, seed=1)
    assert noisy["detection"]["rho"] != det["rho"]
    assert noisy["detection"]["rho"] == pytest.approx(1.5, abs=0.02)
    assert noisy == probe(spec, Pose2D(-2.0, 0.0, 0.0), Pose2D(-0.5, 0.0, 0.0), True, 1)


def test_target_behind_the_box_is_occluded():
    spec = world_from_mapping(WORLD, "test")
    out = probe(spec, Pose2D(1.0, 0.0, 0.0), Pose2D(3.2, 0.0, 0.0), noise=False, seed=0)
    assert out["detection"]["reason"] == "occluded"
    assert out["detection"]["rho"] is None


def test_human_summary(world_file, capsys):
    main(run([str(world_file), "--at", "-2", "0", "0", "--target", "-0.5", "0", "0", "--no-noise"]))
    text = capsys.readouterr().out
    assert "1081 beams" in text
    assert "VISIBLE (ok)" in text
    assert "nearest return from the centre: rho 1.26" in text


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--at", "2.0", "0.3", "0"], ["--at", "overlap boxes[0] (its centre inside it;"]),
        # it said "inside" of a centre outside the box, within the robot's half width of it
        (["--at", "1.6", "0.0", "0"], ["--at", "overlap boxes[0] (its centre 0.200 m from it;"]),
        # the disc within the half width fits, a corner does not: it was accepted
        (["--at", "4.7", "0", "45"], ["--at", "would stick out of the floor"]),
        (["--at", "1.55", "0.0", "45"], ["--at", "overlap boxes[0]"]),  # a corner in the box
        (["--at", "7", "0", "0"], ["--at", "outside the floor"]),
        (["--at", "4.85", "0", "0"], ["--at", "floor"]),
        (["--at", "-2", "0", "0", "--target", "-1.7", "0.1", "0"], ["--target", "overlap"]),
        (["--at", "-2", "0", "0", "--target", "0", "9", "0"], ["--target", "outside the floor"]),
    ],
)
def test_bad_poses_raise_input_errors(world_file, argv, words):
    with pytest.raises(InputError) as err:
        main(run([str(world_file), *argv]))
    assert err.value.exit_code == 2
    for w in words:
        assert w in str(err.value)


def test_an_overlap_names_the_obstacle_the_robot_is_deepest_in(tmp_path):
    """Turned 45 degrees, the robot's front corner is 0.09 m into the wall of boxes[0] and its
    back corner 0.04 m into boxes[1]: the refusal named the first contact Bullet listed
    (boxes[1], by 0.042 m), not the overlap."""
    import yaml

    world = {**WORLD, "boxes": [*WORLD["boxes"], {"center": [1.05, 0.0], "size": [0.4, 0.3, 1.0]}]}
    path = tmp_path / "two_boxes.yaml"
    path.write_text(yaml.safe_dump(world))
    with pytest.raises(InputError) as err:
        main(run([str(path), "--at", "1.55", "0", "45"]))
    assert "would overlap boxes[0] (by 0.092 m)" in str(err.value)


def test_world_file_errors_raise_input_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nfloor: {size: [10, -3]}\n")
    with pytest.raises(InputError, match="bad.yaml"):
        main(run([str(bad), "--at", "0", "0", "0"]))
    with pytest.raises(InputError, match="no_such_world"):
        main(run(["no_such_world", "--at", "0", "0", "0"]))


def test_exit_status_two_from_the_command_line(world_file):
    proc = subprocess.run(
        [sys.executable, "-m", "snakeform.cli", "probe", str(world_file), "--at", "2", "0", "0"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "--at" in proc.stderr and "overlap boxes[0] (its centre inside it" in proc.stderr
    assert "Traceback" not in proc.stderr
