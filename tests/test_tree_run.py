"""Theorem 1 for the off-axis followers of a tree: two siblings share the leader, at alpha_d =
-/+ 22.5 degrees (the default 45 degree spread), and each has one follower behind it on axis.
scenarios/open_square.yaml, kinematic, with the theorem's own hypothesis of exact measurements.

A sibling's alpha_d lies near one of its bearing bounds, so its ultimate alpha set is tight on
that side: 0.011 rad wide, against 0.05 rad each side for a follower on axis. With the
camera's bearing noise (sigma 0.3 degrees) the sibling on the outside of the square's left turns
reached 1.7 mrad past that edge in the same run (docs/controller.md)."""

from __future__ import annotations

import math

import pytest
from chainclaims import run_and_summarize

from snakeform.config import load_scenario

TREE = [[0, 1], [0, 2], [1, 3], [2, 4]]


@pytest.fixture(scope="module")
def tree_run(tmp_path_factory):
    over = {"formation.edges": TREE, "formation.followers": 4, "sensors.camera.noise": False}
    sc = load_scenario("scenarios/open_square.yaml", over)
    return run_and_summarize(sc, tmp_path_factory.mktemp("tree"))


def test_every_follower_of_a_tree_ends_inside_its_own_ultimate_sets(tree_run):
    sc, result, summary = tree_run
    assert result.collisions == () and summary.cascades.survived
    setpoint = {r: summary.bounds[r]["alpha_d"] for r in summary.bounds}
    assert setpoint["robot_1"] == pytest.approx(-math.radians(22.5))
    assert setpoint["robot_2"] == pytest.approx(math.radians(22.5))
    assert setpoint["robot_3"] == setpoint["robot_4"] == 0.0
    for name, f in summary.followers.items():
        b, t = summary.bounds[name], f.tail
        assert f.loss_events == 0 and f.constraint_fraction == 1.0, name
        assert t.samples > 600, name  # the last 20 s, every tick of them judged
        assert b["rho_ultimate_lo"] < t.rho_min and t.rho_max < b["rho_ultimate_hi"], name
        assert b["alpha_ultimate_lo"] < t.alpha_min, name
        assert t.alpha_max < b["alpha_ultimate_hi"], name
    # The window holds the square's second corner (at 107 s): the siblings are judged through
    # a turn, the outer one (robot_2, right of the leader) within 6 mrad of its tight edge.
    edge = summary.bounds["robot_2"]["alpha_ultimate_hi"]
    assert 0.0 < edge - summary.followers["robot_2"].tail.alpha_max < 0.006
