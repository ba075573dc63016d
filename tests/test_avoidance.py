"""Regions of Section III-B and Algorithm 1, row by row, with the paper's values."""

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from snakeform.agents.avoidance import Region, arbitrate, avoidance_turn, obstacle_region
from snakeform.agents.params import FollowerParams
from snakeform.types import Twist, wrap_angle

P = FollowerParams.paper()
AOD = math.radians(120.0)  # alpha_od
NOMINAL = Twist(0.4, 0.5)


@pytest.mark.parametrize(
    ("rho_o", "alpha_o", "region"),
    [
        (math.inf, 0.0, Region.NONE),
        (0.95, 0.0, Region.NONE),  # beyond rho_o_sen = 0.9
        (0.9, 0.2, Region.TF),  # rho_o_sen itself is in the transition region
        (0.7, math.pi / 2, Region.TF),  # |alpha_o| = pi/2 counts as front
        (0.7, -math.pi / 2, Region.TF),
        (0.7, 2.0, Region.TB),
        (0.7, -3.1, Region.TB),
        (0.5, 0.1, Region.SF),  # rho_o_safe itself is in the safe region
        (0.2, -1.0, Region.SF),
        (0.3, -3.0, Region.SB),
        (0.3, math.pi, Region.SB),
        (0.7, 0.1 + 2 * math.pi, Region.TF),  # bearings are wrapped
    ],
)
def test_regions(rho_o, alpha_o, region):
    assert obstacle_region(rho_o, alpha_o, P) is region


def test_region_values_are_log_strings():
    assert [r.value for r in Region] == ["none", "tf", "tb", "sf", "sb"]


def test_nan_is_refused():
    with pytest.raises(ValueError, match="NaN"):
        obstacle_region(math.nan, 0.0, P)
    with pytest.raises(ValueError, match="NaN"):
        arbitrate(NOMINAL, 0.4, math.nan, P)


def test_avoidance_turn_hand_values():
    # omega_a = k_alpha_o * 2 beta (alpha_o -/+ alpha_od) / alpha_od^2 with k = beta = 1.
    assert avoidance_turn(0.3, P) == pytest.approx(2 * (0.3 - AOD) / AOD**2, rel=1e-12)
    assert avoidance_turn(-0.3, P) == pytest.approx(2 * (-0.3 + AOD) / AOD**2, rel=1e-12)
    assert avoidance_turn(0.0, P) == pytest.approx(2 / AOD, rel=1e-12)  # dead ahead: left
    assert avoidance_turn(2.5, P) == 0.0  # beyond alpha_od
    assert avoidance_turn(0.3, P) == pytest.approx(-0.8181, abs=1e-4)


@given(st.floats(-math.pi, math.pi))
def test_avoidance_turn_is_bounded_and_turns_away(alpha_o):
    w = avoidance_turn(alpha_o, P)
    assert abs(w) <= P.k_alpha_o * 2 * P.beta_alpha_o / P.alpha_od + 1e-12
    a = wrap_angle(alpha_o)
    if 0 < a <= AOD - 1e-9:
        assert w < 0  # obstacle on the left: turn right
    elif -AOD + 1e-9 < a <= 0:
        assert w > 0  # on the right or ahead: turn left
    else:
        assert w == 0.0


def test_row_none_keeps_nominal():
    cmd, region = arbitrate(NOMINAL, math.inf, 0.0, P)
    assert region is Region.NONE and cmd == NOMINAL
    cmd, region = arbitrate(NOMINAL, 1.5, 0.0, P)
    assert region is Region.NONE and cmd == NOMINAL


def test_row_tf_adds_the_avoidance_turn():
    cmd, region = arbitrate(NOMINAL, 0.8, 0.3, P)
    assert region is Region.TF
    assert cmd.v == 0.4
    assert cmd.omega == pytest.approx(0.5 + 2 * (0.3 - AOD) / AOD**2, rel=1e-12)


def test_row_tf_saturates_both_ways_paper_note_7():
    cmd, _ = arbitrate(Twist(0.4, 1.9), 0.8, -0.3, P)  # 1.9 + 0.8181 -> 2
    assert cmd == Twist(0.4, 2.0)
    cmd, _ = arbitrate(Twist(0.4, -1.9), 0.8, 0.3, P)  # -1.9 - 0.8181 -> -2
    assert cmd == Twist(0.4, -2.0)


def test_row_tb_keeps_nominal():
    cmd, region = arbitrate(NOMINAL, 0.8, 2.5, P)
    assert region is Region.TB and cmd == NOMINAL


def test_row_tb_does_not_back_onto_the_obstacle():
    """Backing off (v < 0) towards an obstacle behind is stopped; the turn is kept."""
    cmd, region = arbitrate(Twist(-0.3, 0.5), 0.8, 2.5, P)
    assert region is Region.TB and cmd == Twist(0.0, 0.5)
    cmd, region = arbitrate(Twist(-0.3, 0.5), 0.8, 0.3, P)  # obstacle in front: backing away
    assert region is Region.TF and cmd.v == -0.3


def test_row_sf_stops_and_turns_away():
    cmd, region = arbitrate(NOMINAL, 0.45, -0.4, P)
    assert region is Region.SF
    assert cmd.v == 0.0
    assert cmd.omega == pytest.approx(2 * (-0.4 + AOD) / AOD**2, rel=1e-12)
    cmd, _ = arbitrate(NOMINAL, 0.45, 0.0, P)
    assert cmd == Twist(0.0, pytest.approx(2 / AOD, rel=1e-12))
    assert cmd.omega > 0  # an obstacle dead ahead makes the follower turn left


def test_row_sb_drives_away():
    cmd, region = arbitrate(NOMINAL, 0.45, 3.0, P)
    assert region is Region.SB and cmd == Twist(0.3, 0.0)


def _walk(obstacles, nominal, steps=2000, dt=0.03):
    """A kinematic follower under Algorithm 1 among point obstacles; returns min distance and
    regions seen."""
    x = y = th = 0.0
    d_min = math.inf
    seen = set()
    for _ in range(steps):
        d, ox, oy = min((math.hypot(ox - x, oy - y), ox, oy) for ox, oy in obstacles)
        d_min = min(d_min, d)
        alpha_o = wrap_angle(math.atan2(oy - y, ox - x) - th)
        cmd, region = arbitrate(nominal, d, alpha_o, P)
        seen.add(region)
        v = max(-P.v_max, min(P.v_max, cmd.v))
        w = max(-P.omega_max, min(P.omega_max, cmd.omega))
        x, y, th = x + v * dt * math.cos(th), y + v * dt * math.sin(th), wrap_angle(th + w * dt)
    return d_min, seen


WALL = [(3.0, k / 20.0) for k in range(-60, 61)]
CORNER = WALL + [(k / 20.0, 1.5) for k in range(0, 61)]


@pytest.mark.parametrize(
    ("obstacles", "nominal"),
    [([(3.0, 0.05)], Twist(0.5, 0.0)), (WALL, Twist(0.5, 0.0)), (CORNER, Twist(0.5, 0.3))],
)
def test_algorithm_1_keeps_the_safe_distance(obstacles, nominal):
    """Driving a nominal command into obstacles, rho_o never falls below rho_o_safe by more
    than one period of travel (the kinematic analogue of the paper's 'inertia' dip)."""
    d_min, seen = _walk(obstacles, nominal)
    assert d_min >= P.rho_o_safe - P.v_max * 0.03
    assert {Region.TF, Region.SF, Region.SB} <= seen


@pytest.mark.parametrize("alpha_od_deg", [90.0, 95.0, 120.0])
def test_the_bearing_band_holds_sf_only_where_its_turn_exists(alpha_od_deg):
    """With the hysteresis's bearing band, SF is held past 90 degrees no further than alpha_od:
    beyond it the avoidance turn is 0, and SF (v = 0) would leave the follower standing."""
    p = dataclasses.replace(FollowerParams.paper(), alpha_od=math.radians(alpha_od_deg))
    bands = (math.radians(10.0), 0.05)
    for deg in (91.0, 94.0, 96.0, 99.0):
        cmd, region = arbitrate(Twist(0.3, 0.0), 0.4, math.radians(deg), p, Region.SF, bands)
        assert cmd.v > 0.0 or cmd.omega != 0.0, (deg, cmd, region)  # never standing still
        held = deg <= alpha_od_deg
        assert region is (Region.SF if held else Region.SB), (deg, region)
    # the band still holds the other way: SB turns back to SF only 10 degrees inside 90
    assert obstacle_region(0.4, math.radians(85.0), p, Region.SB, *bands) is Region.SB
    assert obstacle_region(0.4, math.radians(79.0), p, Region.SB, *bands) is Region.SF
