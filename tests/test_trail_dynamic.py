"""Trail tracking on the dynamic body (paper note 76): a trail drawn in an odometry frame whose
heading misread the skid-steer's turns wiggled, and the follower weaved on it until its
predecessor left the camera's field of view. With the gyro's heading the weave is gone."""

import numpy as np
import pytest

from snakeform.analysis import Run, follower_series, summarize
from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run


@pytest.fixture(scope="module")
def forest_pair(tmp_path_factory):
    sc = load_scenario(
        "scenarios/forest.yaml",
        {
            "mode": "dynamic",
            "formation.followers": 2,
            "formation.spawn": "along_route",
            "controller.tracking": "trail",
            "duration_s": 30,
        },
    )
    path = tmp_path_factory.mktemp("trail") / "forest.mcap"
    result = run(sc, RunOptions(out=path))
    return result, summarize(path), Run(path)


def test_a_dynamic_trail_pair_in_the_forest_neither_weaves_nor_loses(forest_pair):
    result, summary, log = forest_pair
    assert result.collisions == ()
    for name in ("robot_1", "robot_2"):
        # With the wheels' heading each follower lost its predecessor 3 times in these 30 s and
        # turned at 0.52 rad/s RMS; the leader's route asks for about 0.06.
        assert summary.followers[name].loss_events == 0, name
        omega = follower_series(log, name).omega[30:]  # after the first 0.9 s
        assert float(np.sqrt(np.mean(omega**2))) < 0.15, name
    assert summary.cascades.survived
