"""The collision monitor's points, gathered for all robots at once (sim/guard.py), against the
per-robot reference: every lidar return and sonar echo of the robot (``scan_points``,
``reading_points``), of which the monitor keeps those within its reach. Compiled and numpy,
in a real 10-robot run, under commands whose reach takes in walls, neighbours and echoes."""

from __future__ import annotations

import numpy as np
import pytest

from snakeform.agents.safety import limit_command, reach
from snakeform.config import load_scenario
from snakeform.measurement import scan_points
from snakeform.sensors import kernels
from snakeform.sensors.kernels import KERNEL_ENV
from snakeform.sensors.sonar import reading_points
from snakeform.sim import RunOptions, Simulation
from snakeform.types import Twist

TICKS = 12
COMMANDS_PER_TICK = 3


def reference(layer, scan, sonar, cmd):
    """(points, n_lidar, transducers) as the monitor would keep them from all of the robot's
    returns, and its decision on all of them."""
    x, y = scan_points(scan, layer.laser_xy)
    echoes, transducers = reading_points(sonar, layer.sonar_cone)
    points = np.concatenate([np.stack([x, y], axis=1), echoes])
    d = limit_command(cmd, points, layer.footprint, layer.params)
    near = np.hypot(points[:, 0], points[:, 1]) <= reach(cmd, layer.footprint, layer.params)
    return points[near], int(near[: len(x)].sum()), transducers[near[len(x) :]], d, points


@pytest.mark.parametrize("mode", ["numba", "numpy"])
def test_the_guards_points_are_the_returns_within_reach(mode, monkeypatch):
    kernels.kernel_module()
    monkeypatch.setenv(KERNEL_ENV, mode)
    sc = load_scenario(
        "scenarios/two_rooms_door.yaml", {"formation.followers": 9, "mode": "kinematic"}
    )
    sim = Simulation(sc, RunOptions())
    rng = np.random.default_rng(5)
    seen = {"lidar": 0, "sonar": 0, "limited": 0}
    try:
        layer = sim.team.safety
        for _ in range(TICKS):
            states = sim.read_states()
            scans, detections, odoms = sim.sense(states)
            grid = sim.team.grid(scans)
            for _ in range(COMMANDS_PER_TICK):
                cmds = [Twist(rng.uniform(-2, 2), rng.uniform(-1, 1)) for _ in states]
                within = np.array([reach(c, layer.footprint, layer.params) for c in cmds])
                got = layer._points(scans, sim.sonar_readings, within, grid)
                for k, cmd in enumerate(cmds):
                    points, n_lidar, transducers = got[k]
                    ref_points, ref_lidar, ref_transducers, ref_d, all_points = reference(
                        layer, scans[k], sim.sonar_readings[k], cmd
                    )
                    np.testing.assert_array_equal(points, ref_points)
                    assert n_lidar == ref_lidar
                    np.testing.assert_array_equal(transducers, ref_transducers)
                    d = limit_command(cmd, points, layer.footprint, layer.params)
                    assert (d.command, d.scale, d.time_to_collision) == (
                        ref_d.command,
                        ref_d.scale,
                        ref_d.time_to_collision,
                    )
                    if d.cause >= 0:
                        np.testing.assert_array_equal(points[d.cause], all_points[ref_d.cause])
                    seen["lidar"] += n_lidar
                    seen["sonar"] += len(points) - n_lidar
                    seen["limited"] += d.limited
            raw, _, _ = sim.decide(states, scans, detections, odoms)
            sim.actuate(raw)
            sim.advance()
    finally:
        sim.close()
    assert min(seen.values()) > 0, seen
