"""The collision monitor as a pure function (snakeform.agents.safety), with plain numbers.

The footprint is the Pioneer 3-AT's rectangle (0.508 x 0.489 m, centred); the defaults are
stop_distance 0.12 m, time_before_collision 0.6 s, simulation_time_step 0.05 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from snakeform.agents.safety import (
    SafetyDecision,
    SafetyMemory,
    SafetyParams,
    arc_poses,
    clearance,
    intervention_step,
    limit_command,
)
from snakeform.config import load_scenario, safety_params
from snakeform.types import Twist

FOOT = (-0.254, 0.254, -0.2445, 0.2445)
P = SafetyParams()
STOP = P.stop_distance
T = P.time_before_collision
CORNER = math.hypot(0.254, 0.2445)  # the radius the footprint sweeps turning in place


def pts(*xy):
    return np.array(xy, float).reshape(-1, 2)


def test_clearance_is_signed_distance_from_the_rectangle():
    x = np.array([1.254, 0.0, 0.554, 0.0])
    y = np.array([0.0, 0.0, 0.6445, -0.1445])
    d = clearance(x, y, FOOT)
    assert d == pytest.approx([1.0, -0.2445, 0.5, -0.1])


def test_arc_poses_follow_the_unicycle():
    t = np.array([1.0])
    x, y, th = arc_poses(0.5, math.pi / 2, t)
    r = 0.5 / (math.pi / 2)
    assert (x[0], y[0], th[0]) == pytest.approx((r, r, math.pi / 2))
    x, y, th = arc_poses(-0.3, 0.0, t)
    assert (x[0], y[0], th[0]) == pytest.approx((-0.3, 0.0, 0.0))


def test_a_far_obstacle_leaves_the_command_alone():
    cmd = Twist(0.5, 0.1)
    d = limit_command(cmd, pts((1.5, 0.0), (-1.0, 0.3)), FOOT, P)
    assert d.command == cmd and d.scale == 1.0 and not d.limited and d.cause == -1


def test_approach_scales_the_command_to_reach_the_stop_distance_no_sooner_than_the_horizon():
    # A return 0.15 m beyond the stop band straight ahead: at 0.5 m/s it is reached in 0.3 s.
    gap = STOP + 0.15
    d = limit_command(Twist(0.5, 0.0), pts((0.254 + gap, 0.0)), FOOT, P)
    assert d.time_to_collision == pytest.approx(0.3, abs=1e-9)
    assert d.scale == pytest.approx(0.3 / T)
    assert d.command.v == pytest.approx(0.5 * 0.3 / T) and d.command.omega == 0.0
    assert d.cause == 0 and d.cause_clearance == pytest.approx(gap)
    # Scaling keeps the path: omega is scaled with v.
    d = limit_command(Twist(0.5, 0.2), pts((0.254 + gap, 0.0)), FOOT, P)
    assert d.command.omega / d.command.v == pytest.approx(0.2 / 0.5)


def test_reversing_is_checked_behind_and_driving_away_is_not_limited():
    behind = pts((-0.254 - STOP - 0.066, 0.0))
    d = limit_command(Twist(-0.5, 0.0), behind, FOOT, P)
    assert d.limited and d.time_to_collision == pytest.approx(0.066 / 0.5, abs=1e-9)
    assert d.command.v == pytest.approx(-0.5 * (0.066 / 0.5) / T)
    assert not limit_command(Twist(0.5, 0.0), behind, FOOT, P).limited


def test_inside_the_stop_band_motion_towards_stops_and_motion_away_passes():
    close = pts((0.254 + 0.04, 0.0))  # 0.04 m from the front, inside the 0.12 m band
    stop = limit_command(Twist(0.3, 0.0), close, FOOT, P)
    assert stop.scale == 0.0 and stop.command == Twist(0.0, 0.0)
    away = limit_command(Twist(-0.3, 0.0), close, FOOT, P)
    assert away.command == Twist(-0.3, 0.0)


def test_turning_in_place_is_allowed_when_nothing_is_in_the_swept_footprint():
    # Returns all round just beyond the swept circle plus the stop distance.
    a = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    r = CORNER + STOP + 0.01
    ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    assert limit_command(Twist(0.0, 1.0), ring, FOOT, P).command == Twist(0.0, 1.0)
    # A wall 0.35 m to the left of the centre: 0.1 m from the side, beyond the stop band, but
    # inside the swept circle: turning would swing a corner into it.
    wall = pts(*[(x, 0.35) for x in np.linspace(-1, 1, 41)])
    assert limit_command(Twist(0.0, 0.0), wall, FOOT, P).command == Twist(0.0, 0.0)
    assert limit_command(Twist(0.3, 0.0), wall, FOOT, P).command == Twist(0.3, 0.0)
    turn = limit_command(Twist(0.0, 1.0), wall, FOOT, P)
    assert turn.limited and turn.scale < 0.3


def test_off_no_points_or_no_motion_pass_untouched():
    near = pts((0.3, 0.0))
    off = SafetyParams(enabled=False)
    assert limit_command(Twist(0.5, 0.0), near, FOOT, off).command == Twist(0.5, 0.0)
    assert limit_command(Twist(0.5, 0.0), np.empty((0, 2)), FOOT, P).scale == 1.0
    assert limit_command(Twist(0.0, 0.0), near, FOOT, P).scale == 1.0


def test_params_refuse_a_step_longer_than_the_horizon():
    with pytest.raises(ValueError, match="simulation_time_step"):
        SafetyParams(time_before_collision=0.1, simulation_time_step=0.2).validate()


def test_an_intervention_starts_once_and_ends_after_the_release_time():
    limited = SafetyDecision(Twist(0.1, 0.0), 0.2, 0.12, 3, 0.1)
    free = SafetyDecision(Twist(0.5, 0.0), 1.0, math.inf, -1, math.inf)
    m, ev = intervention_step(SafetyMemory(), limited, 1.0, 0.3)
    assert ev == "start" and m.active and m.since_s == 1.0
    m, ev = intervention_step(m, SafetyDecision(Twist(0.0, 0.0), 0.0, 0.0, 1, 0.05), 1.03, 0.3)
    assert ev is None and m.min_scale == 0.0 and m.last_s == 1.03
    m, ev = intervention_step(m, free, 1.2, 0.3)
    assert ev is None and m.active
    m, ev = intervention_step(m, free, 1.33, 0.3)
    assert ev == "end" and not m.active and m.last_s - m.since_s == pytest.approx(0.03)
    m, ev = intervention_step(m, free, 1.4, 0.3)
    assert ev is None


@pytest.mark.parametrize(
    "value, enabled",
    [("off", False), ("on", True), ("false", False), ("true", True), ("{enabled: false}", False)],
)
def test_the_safety_key_takes_a_switch_or_a_mapping(tmp_path, value, enabled):
    """``safety: off`` is the boolean false under YAML 1.1 and the string "off" under YAML 1.2:
    both turn the monitor off, as does ``{enabled: false}``."""
    text = Path("scenarios/paper_two_rooms.yaml").read_text()
    path = tmp_path / "s.yaml"
    worlds = Path("worlds").resolve()
    text = text.replace("world: ../worlds/", f"safety: {value}\nworld: {worlds}/")
    path.write_text(text)
    sc = load_scenario(path)
    assert sc.safety.enabled is enabled
    assert sc.raw["safety"]["enabled"] is enabled
    assert safety_params("off", "x") == safety_params(False, "x") == SafetyParams(enabled=False)
    assert safety_params(None, "x") == safety_params("on", "x") == SafetyParams()
