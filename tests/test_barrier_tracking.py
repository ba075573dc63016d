"""Barrier functions (7), (8), B_alpha_o and the tracking law (9), against hand arithmetic, the
input bounds of Theorem 1 item 3, and a kinematic closed loop for items 1 and 2."""

import dataclasses
import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from snakeform.agents.barrier import (
    barrier,
    barrier_grad,
    obstacle_barrier,
    obstacle_barrier_grad,
)
from snakeform.agents.params import FollowerParams, check_design, ultimate_bounds
from snakeform.agents.tracking import tracking_command
from snakeform.types import wrap_angle

PAPER = FollowerParams.paper()
A35 = math.radians(35.0)
A120 = math.radians(120.0)


# --- (7), (8) -------------------------------------------------------------------------------


def test_distance_barrier_hand_values():
    # rho_d = 1.5, [1, 3], beta = 10.
    assert barrier(2.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(10 * 0.5**2 / 1.5**2, rel=1e-14)
    assert barrier(1.2, 1.5, 1.0, 3.0, 10.0) == pytest.approx(10 * 0.3**2 / 0.5**2, rel=1e-14)
    assert barrier(1.5, 1.5, 1.0, 3.0, 10.0) == 0.0
    assert barrier(3.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(10.0, rel=1e-14)
    assert barrier(1.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(10.0, rel=1e-14)


def test_distance_barrier_gradient_hand_values():
    assert barrier_grad(2.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(2 * 10 * 0.5 / 2.25, rel=1e-14)
    assert barrier_grad(1.2, 1.5, 1.0, 3.0, 10.0) == pytest.approx(2 * 10 * -0.3 / 0.25, rel=1e-14)
    assert barrier_grad(1.5, 1.5, 1.0, 3.0, 10.0) == 0.0
    # Extremes are +/- G_rho's two candidates: 2 beta / 1.5 and 2 beta / 0.5 (paper note 2).
    assert barrier_grad(3.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(20 / 1.5, rel=1e-14)
    assert barrier_grad(1.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(-40.0, rel=1e-14)


def test_bearing_barrier_hand_values():
    # (8) with alpha_d = 0.1 (asymmetric), [-35, 35] deg, beta = 1.
    a = 0.3
    assert barrier(a, 0.1, -A35, A35, 1.0) == pytest.approx(0.2**2 / (A35 - 0.1) ** 2, rel=1e-14)
    assert barrier(-0.3, 0.1, -A35, A35, 1.0) == pytest.approx(0.4**2 / (0.1 + A35) ** 2, rel=1e-14)
    assert barrier_grad(-0.3, 0.1, -A35, A35, 1.0) == pytest.approx(
        2 * -0.4 / (0.1 + A35) ** 2, rel=1e-14
    )


def test_clamping_outside_the_interval_paper_note_5():
    assert barrier_grad(3.7, 1.5, 1.0, 3.0, 10.0) == barrier_grad(3.0, 1.5, 1.0, 3.0, 10.0)
    assert barrier_grad(0.2, 1.5, 1.0, 3.0, 10.0) == barrier_grad(1.0, 1.5, 1.0, 3.0, 10.0)
    assert barrier(9.0, 1.5, 1.0, 3.0, 10.0) == pytest.approx(10.0, rel=1e-14)
    assert barrier_grad(1.2, 0.0, -A35, A35, 1.0) == pytest.approx(2 / A35, rel=1e-14)


@given(st.floats(1.0 + 1e-3, 3.0 - 1e-3))
def test_distance_gradient_is_the_derivative(x):
    assume(abs(x - 1.5) > 1e-3)
    h = 1e-6
    numeric = (barrier(x + h, 1.5, 1.0, 3.0, 10.0) - barrier(x - h, 1.5, 1.0, 3.0, 10.0)) / (2 * h)
    assert barrier_grad(x, 1.5, 1.0, 3.0, 10.0) == pytest.approx(numeric, rel=1e-5, abs=1e-6)


# --- B_alpha_o (paper note 8) -------------------------------------------------------------------


def test_obstacle_barrier_and_gradient():
    assert obstacle_barrier(0.5, A120, 1.0) == pytest.approx((0.5 - A120) ** 2 / A120**2)
    assert obstacle_barrier(-0.5, A120, 1.0) == pytest.approx((-0.5 + A120) ** 2 / A120**2)
    assert obstacle_barrier(0.0, A120, 1.0) == pytest.approx(1.0)
    assert obstacle_barrier(2.5, A120, 1.0) == 0.0
    # Left obstacle: negative gradient (turn right); right obstacle: positive (turn left).
    assert obstacle_barrier_grad(0.5, A120, 1.0) == pytest.approx(2 * (0.5 - A120) / A120**2)
    assert obstacle_barrier_grad(-0.5, A120, 1.0) == pytest.approx(2 * (-0.5 + A120) / A120**2)
    # Dead ahead: the second branch, 2 beta / alpha_od > 0, i.e. turn left.
    assert obstacle_barrier_grad(0.0, A120, 1.0) == pytest.approx(2.0 / A120)
    assert obstacle_barrier_grad(0.0, A120, 1.0) > 0
    # Beyond alpha_od: zero.
    assert obstacle_barrier_grad(2.2, A120, 1.0) == 0.0
    assert obstacle_barrier_grad(-2.2, A120, 1.0) == 0.0
    assert obstacle_barrier_grad(math.pi, A120, 1.0) == 0.0
    # Bearings are wrapped.
    assert obstacle_barrier_grad(0.5 + 2 * math.pi, A120, 1.0) == pytest.approx(
        obstacle_barrier_grad(0.5, A120, 1.0), rel=1e-12
    )


# --- (9) ------------------------------------------------------------------------------------


def hand_law_9(rho, alpha):
    """(9) with the paper's numbers written out, rho in the tanh argument (paper note 4)."""
    g_rho = (2 * 10 * (rho - 1.5) / 1.5**2) if rho > 1.5 else (2 * 10 * (rho - 1.5) / 0.5**2)
    g_alpha = 2 * 1 * alpha / A35**2
    v = (0.0068 * g_rho + 0.3 * math.tanh(0.3 * g_rho / 0.35)) / math.cos(alpha)
    w = (
        v / rho * math.sin(alpha)
        + 0.3 / rho * math.tanh(0.3 * g_alpha / (rho * 0.1))
        + 0.39 * g_alpha
    )
    return v, w


@pytest.mark.parametrize(
    ("rho", "alpha"),
    [(2.0, 0.2), (1.2, -0.3), (2.9, 0.55), (1.05, 0.6), (1.5, 0.1), (2.2, 0.0)],
)
def test_tracking_law_9_hand_values(rho, alpha):
    v, w = hand_law_9(rho, alpha)
    cmd = tracking_command(rho, alpha, PAPER)
    assert cmd.v == pytest.approx(v, rel=1e-12, abs=1e-15)
    assert cmd.omega == pytest.approx(w, rel=1e-12, abs=1e-15)


def test_tracking_law_specific_numbers():
    # rho = 2, alpha = 0.2: gB_rho = 40/9, gB_alpha = 0.4/A35^2 = 1.07194.
    cmd = tracking_command(2.0, 0.2, PAPER)
    g_a = 0.4 / A35**2
    assert g_a == pytest.approx(1.07194, abs=1e-5)
    v = (0.0068 * 40 / 9 + 0.3 * math.tanh(0.3 * (40 / 9) / 0.35)) / math.cos(0.2)
    assert cmd.v == pytest.approx(v, rel=1e-12)
    assert cmd.v == pytest.approx(0.3366, abs=1e-4)
    # Without the rho of paper note 4 the tanh term would be 0.15 tanh(3.2158) = 0.1495, not
    # 0.15 tanh(1.6079) = 0.1384: the value below pins the corrected form.
    w = cmd.v * math.sin(0.2) / 2 + 0.15 * math.tanh(0.3 * g_a / 0.2) + 0.39 * g_a
    assert cmd.omega == pytest.approx(w, rel=1e-12)


def test_tracking_at_the_desired_point_is_still():
    cmd = tracking_command(1.5, 0.0, PAPER)
    assert cmd.v == 0.0 and cmd.omega == 0.0


def test_backs_off_when_too_close_paper_note_6():
    assert tracking_command(1.2, 0.0, PAPER).v < 0
    assert tracking_command(2.0, 0.0, PAPER).v > 0


def test_turns_toward_the_leader():
    assert tracking_command(2.0, 0.3, PAPER).omega > 0
    assert tracking_command(2.0, -0.3, PAPER).omega < 0


def test_outside_constraints_evaluates_at_the_nearest_point():
    assert tracking_command(3.6, 0.9, PAPER) == tracking_command(3.0, A35, PAPER)
    assert tracking_command(0.4, -1.2, PAPER) == tracking_command(1.0, -A35, PAPER)


# --- Theorem 1 item 3 -----------------------------------------------------------------------


@settings(max_examples=400, deadline=None)
@given(st.floats(1.0, 3.0), st.floats(-A35, A35))
def test_theorem_1_input_bounds_inside_constraints(rho, alpha):
    cmd = tracking_command(rho, alpha, PAPER)
    assert abs(cmd.v) <= PAPER.v_max
    assert abs(cmd.omega) <= PAPER.omega_max


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-3, 50.0), st.floats(-math.pi, math.pi))
def test_input_bounds_hold_for_any_measurement(rho, alpha):
    cmd = tracking_command(rho, alpha, PAPER)
    assert abs(cmd.v) <= PAPER.v_max
    assert abs(cmd.omega) <= PAPER.omega_max


@settings(max_examples=200, deadline=None)
@given(
    rho_min=st.floats(0.5, 2.0),
    span_lo=st.floats(0.1, 1.5),
    span_hi=st.floats(0.1, 3.0),
    fov=st.floats(math.radians(10), math.radians(70)),
    alpha_d_frac=st.floats(-0.8, 0.8),
    beta_rho=st.floats(0.5, 20.0),
    beta_alpha=st.floats(0.2, 5.0),
    k_rho_frac=st.floats(0.01, 0.999),
    k_alpha_frac=st.floats(0.01, 0.999),
    delta_rho=st.floats(0.01, 1.0),
    delta_alpha=st.floats(0.01, 1.0),
    rho_frac=st.floats(0.0, 1.0),
    alpha_frac=st.floats(0.0, 1.0),
)
def test_corrected_conditions_10_bound_the_inputs(
    rho_min,
    span_lo,
    span_hi,
    fov,
    alpha_d_frac,
    beta_rho,
    beta_alpha,
    k_rho_frac,
    k_alpha_frac,
    delta_rho,
    delta_alpha,
    rho_frac,
    alpha_frac,
):
    """Any gains within the corrected bounds of (10) keep the raw command inside (6)."""
    p = dataclasses.replace(
        PAPER,
        rho_min=rho_min,
        rho_d=rho_min + span_lo,
        rho_max=rho_min + span_lo + span_hi,
        alpha_min=-fov,
        alpha_max=fov,
        alpha_d=alpha_d_frac * fov,
        beta_rho=beta_rho,
        beta_alpha=beta_alpha,
        delta_rho=delta_rho,
        delta_alpha=delta_alpha,
    )
    g_rho = max(2 * beta_rho / span_hi, 2 * beta_rho / span_lo)
    g_alpha = max(2 * beta_alpha / (fov - p.alpha_d), 2 * beta_alpha / (p.alpha_d + fov))
    k_rho_max = (0.7 * math.cos(fov) - 0.3) / g_rho
    k_alpha_max = (2.0 * rho_min - 0.3 - 0.7 * math.sin(fov)) / (g_alpha * rho_min)
    assume(k_rho_max > 0 and k_alpha_max > 0)
    p = dataclasses.replace(p, k_rho=k_rho_frac * k_rho_max, k_alpha=k_alpha_frac * k_alpha_max)
    assert not {"k_rho", "k_alpha"} & {v.condition for v in check_design(p)}
    rho = p.rho_min + rho_frac * (p.rho_max - p.rho_min)
    alpha = p.alpha_min + alpha_frac * (p.alpha_max - p.alpha_min)
    cmd = tracking_command(rho, alpha, p)
    assert abs(cmd.v) <= p.v_max * (1 + 1e-12)
    assert abs(cmd.omega) <= p.omega_max * (1 + 1e-12)


# --- Theorem 1 items 1 and 2 in a kinematic closed loop -------------------------------------


def unicycle(x, y, th, v, w, dt):
    """Exact integration of (1) over dt with constant (v, w)."""
    if abs(w) < 1e-12:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    th2 = th + w * dt
    return (
        x + v / w * (math.sin(th2) - math.sin(th)),
        y - v / w * (math.cos(th2) - math.cos(th)),
        wrap_angle(th2),
    )


def clip(x, b):
    return -b if x < -b else (b if x > b else x)


LEADERS = {
    "straight": (lambda t: 0.3, lambda t: 0.0),
    "circle": (lambda t: 0.3, lambda t: 0.3),
    "weave": (lambda t: 0.3, lambda t: 0.6 * math.sin(0.2 * t)),
    "stop_and_go": (lambda t: 0.3 * (math.sin(0.3 * t) > 0), lambda t: 0.4 * math.sin(0.13 * t)),
    "reversing": (lambda t: 0.3 * math.sin(0.1 * t), lambda t: 0.2),
    "sharp": (lambda t: 0.3, lambda t: 2.0 * math.sin(0.5 * t)),
}


@pytest.mark.parametrize("leader", sorted(LEADERS))
@pytest.mark.parametrize(("rho0", "alpha0"), [(2.5, 0.3), (1.1, -0.5)])
def test_theorem_1_closed_loop(leader, rho0, alpha0):
    """A leader with |v_L| <= 0.3 m/s, follower on saturated (9) at 0.03 s: (4) holds all the
    time, and after 40 s rho and alpha are inside the ultimate sets."""
    v_l, w_l = LEADERS[leader]
    dt = 0.03
    lx, ly, lth = 0.0, 0.0, 0.3
    fth = 0.1
    fx = lx - rho0 * math.cos(fth + alpha0)
    fy = ly - rho0 * math.sin(fth + alpha0)
    lo, hi, alo, ahi = ultimate_bounds(PAPER)
    late = []
    for k in range(int(80.0 / dt)):
        t = k * dt
        rho = math.hypot(lx - fx, ly - fy)
        alpha = wrap_angle(math.atan2(ly - fy, lx - fx) - fth)
        assert 1.0 <= rho <= 3.0, (t, rho)
        assert -A35 <= alpha <= A35, (t, alpha)
        if t > 40.0:
            late.append((rho, alpha))
        cmd = tracking_command(rho, alpha, PAPER)
        assert abs(cmd.v) <= 0.7 and abs(cmd.omega) <= 2.0
        lx, ly, lth = unicycle(lx, ly, lth, v_l(t), w_l(t), dt)
        fx, fy, fth = unicycle(fx, fy, fth, clip(cmd.v, 0.7), clip(cmd.omega, 2.0), dt)
    assert lo < min(r for r, _ in late) and max(r for r, _ in late) < hi
    assert alo < min(a for _, a in late) and max(a for _, a in late) < ahi
