"""FollowerParams, the paper's values and the design conditions (10), (13) with paper notes 1-3."""

import dataclasses
import math

import pytest

from snakeform.agents.params import (
    KAPPA,
    DesignViolation,
    FollowerParams,
    check_design,
    design_margins,
    g_alpha,
    g_alpha_o,
    g_rho,
    sanity_violations,
    ultimate_bounds,
    within_constraints,
    xi_alpha,
    xi_rho,
)

PAPER = FollowerParams.paper()
DEG35 = 35.0 * math.pi / 180.0


def names(violations):
    return {v.condition for v in violations}


def test_field_order_is_the_public_api():
    assert [f.name for f in dataclasses.fields(FollowerParams)] == [
        "rho_min", "rho_max", "alpha_min", "alpha_max", "rho_d", "alpha_d", "beta_rho",
        "beta_alpha", "k_rho", "delta_rho", "k_alpha", "delta_alpha", "v_leader_max", "v_max",
        "omega_max", "rho_o_safe", "rho_o_sen", "beta_alpha_o", "k_alpha_o", "alpha_od",
        "v_avoid", "k1", "k2", "gamma", "v_follow", "theta_delta", "beta_delta",
    ]  # fmt: skip
    assert [f.name for f in dataclasses.fields(DesignViolation)] == [
        "condition", "lhs", "rhs", "relation", "message",
    ]  # fmt: skip


def test_paper_values_are_the_experiment_of_paper_note_17():
    p = PAPER
    assert (p.rho_min, p.rho_max, p.rho_d) == (1.0, 3.0, 1.5)
    assert p.alpha_min == pytest.approx(-DEG35, abs=1e-15)
    assert p.alpha_max == pytest.approx(DEG35, abs=1e-15)
    assert p.alpha_d == 0.0
    assert (p.beta_rho, p.beta_alpha, p.k_rho, p.delta_rho) == (10.0, 1.0, 0.0068, 0.35)
    assert (p.k_alpha, p.delta_alpha) == (0.39, 0.1)
    assert (p.v_leader_max, p.v_max, p.omega_max) == (0.3, 0.7, 2.0)
    assert (p.rho_o_safe, p.rho_o_sen, p.beta_alpha_o, p.k_alpha_o) == (0.5, 0.9, 1.0, 1.0)
    assert p.alpha_od == pytest.approx(120.0 * math.pi / 180.0, abs=1e-15)
    assert p.v_avoid == 0.3
    assert (p.k1, p.k2, p.gamma, p.v_follow, p.beta_delta) == (1.0, 1.0, 1.0, 0.3, 1.0)
    assert p.theta_delta == pytest.approx(math.pi / 2, abs=1e-15)


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER.k_rho = 1.0  # type: ignore[misc]


def test_paper_values_pass_the_design_check():
    assert check_design(PAPER) == []
    assert sanity_violations(PAPER) == []


def test_corrected_constants_paper_notes_2_3():
    assert g_rho(PAPER) == pytest.approx(40.0, abs=1e-12)  # max(20/1.5, 20/0.5)
    assert g_alpha(PAPER) == pytest.approx(2.0 / DEG35, rel=1e-12)
    assert g_alpha(PAPER) == pytest.approx(3.274, abs=5e-4)
    assert xi_rho(PAPER) == pytest.approx(math.cos(DEG35), rel=1e-12)
    assert xi_alpha(PAPER) == pytest.approx(math.sin(DEG35), rel=1e-12)  # positive, not min
    assert g_alpha_o(PAPER) == pytest.approx(2.0 / (2.0 * math.pi / 3.0), rel=1e-12)


def test_ultimate_bounds_match_paper_note_1():
    lo, hi, alo, ahi = ultimate_bounds(PAPER)
    assert (lo, hi, alo, ahi) == pytest.approx((1.4527, 1.9259, -0.0499, 0.0499), abs=1e-3)
    # Independent arithmetic: rho_d -/+ (rho_d - bound)^2 / (2 beta) sqrt(kappa delta / k).
    s = math.sqrt(0.2785 * 0.35 / 0.0068)
    assert lo == pytest.approx(1.5 - 0.25 / 20.0 * s, rel=1e-12)
    assert hi == pytest.approx(1.5 + 2.25 / 20.0 * s, rel=1e-12)
    sa = math.sqrt(0.2785 * 0.1 / 0.39)
    assert ahi == pytest.approx(DEG35**2 / 2.0 * sa, rel=1e-12)
    assert alo == pytest.approx(-ahi, rel=1e-12)
    assert KAPPA == 0.2785


def test_k_rho_too_large_is_reported():
    v = check_design(dataclasses.replace(PAPER, k_rho=0.01))
    assert names(v) == {"k_rho"}
    (k,) = v
    assert k.lhs == 0.01 and k.relation == "<="
    assert k.rhs == pytest.approx((0.7 * math.cos(DEG35) - 0.3) / 40.0, rel=1e-12)
    assert k.rhs == pytest.approx(0.00684, abs=1e-5)
    assert "k_rho" in k.message


def test_k_alpha_bound_uses_corrected_xi_and_g():
    v = check_design(dataclasses.replace(PAPER, k_alpha=0.40))
    assert names(v) == {"k_alpha"}
    bound = (2.0 * 1.0 - 0.3 - 0.7 * math.sin(DEG35)) / ((2.0 / DEG35) * 1.0)
    assert v[0].rhs == pytest.approx(bound, rel=1e-12)
    assert v[0].rhs == pytest.approx(0.3966, abs=1e-4)
    assert check_design(dataclasses.replace(PAPER, k_alpha=0.396)) == []


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        # rho_hi = 1.5 + 0.1125 sqrt(kappa d / k) >= 3 once d > 4.34; rho_lo <= 1 once d > 39.
        ({"delta_rho": 5.0}, {"rho_ultimate_upper"}),
        ({"delta_rho": 50.0}, {"rho_ultimate_upper", "rho_ultimate_lower"}),
        # alpha_hi = 0.1866 sqrt(kappa d / 0.39) >= 0.6109 once d > 15.0 (symmetric).
        ({"delta_alpha": 20.0}, {"alpha_ultimate_upper", "alpha_ultimate_lower"}),
        ({"v_follow": 0.8}, {"v_follow", "omega_path"}),
        # 1 + (pi/2) 0.65 + 2 sqrt(3)/9 0.65 = 2.27 > 2 while 0.65 <= 0.7.
        ({"v_follow": 0.65}, {"omega_path"}),
        ({"k2": 1.5}, {"omega_path"}),
        ({"v_avoid": 0.8}, {"v_avoid"}),
        # omega_max / G_alpha_o = 2 / (2 / (2 pi / 3)) = 2.094.
        ({"k_alpha_o": 2.2}, {"k_alpha_o"}),
    ],
)
def test_each_design_condition_is_checked(change, expected):
    assert names(check_design(dataclasses.replace(PAPER, **change))) == expected


def test_omega_path_condition_values():
    (v,) = check_design(dataclasses.replace(PAPER, v_follow=0.65))
    assert v.lhs == pytest.approx(1.0 + math.pi / 2 * 0.65 + 2 * 3**0.5 / 9 * 0.65, rel=1e-12)
    assert v.rhs == 2.0


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"rho_d": 0.9}, "rho_d_gt_rho_min"),
        ({"rho_d": 3.0}, "rho_d_lt_rho_max"),
        ({"alpha_d": 0.7}, "alpha_d_lt_alpha_max"),
        ({"alpha_d": -0.7}, "alpha_d_gt_alpha_min"),
        ({"rho_o_safe": 1.0}, "rho_o_safe_lt_rho_o_sen"),
        ({"k_rho": -0.001}, "positive_k_rho"),
        ({"delta_alpha": 0.0}, "positive_delta_alpha"),
        ({"alpha_max": 1.6}, "alpha_max_lt_half_pi"),
        ({"alpha_min": -1.6}, "alpha_min_gt_minus_half_pi"),
        ({"alpha_od": 1.2}, "alpha_od_ge_half_pi"),
        ({"rho_max": math.inf}, "finite_rho_max"),
        ({"k1": math.nan}, "finite_k1"),
    ],
)
def test_sanity_conditions(change, expected):
    v = check_design(dataclasses.replace(PAPER, **change))
    assert expected in names(v)
    # Only sanity violations come back when the design conditions would be undefined.
    assert names(v) <= {
        x.condition for x in sanity_violations(dataclasses.replace(PAPER, **change))
    }


def test_design_margins():
    m = design_margins(PAPER)
    assert set(m) == {
        "k_rho", "k_alpha", "rho_ultimate_lower", "rho_ultimate_upper", "alpha_ultimate_lower",
        "alpha_ultimate_upper", "v_follow", "omega_path", "v_avoid", "k_alpha_o",
    }  # fmt: skip
    assert all(x > 0 for x in m.values())
    assert m["k_rho"] == pytest.approx((0.7 * math.cos(DEG35) - 0.3) / 40.0 - 0.0068, rel=1e-9)
    assert m["v_follow"] == pytest.approx(0.4, rel=1e-12)
    assert design_margins(dataclasses.replace(PAPER, k_rho=0.01))["k_rho"] < 0
    with pytest.raises(ValueError, match="rho_d"):
        design_margins(dataclasses.replace(PAPER, rho_d=0.5))


def test_within_constraints_includes_bounds():
    assert within_constraints(1.0, DEG35 - 1e-12, PAPER)
    assert within_constraints(3.0, -DEG35 + 1e-12, PAPER)
    assert not within_constraints(0.999, 0.0, PAPER)
    assert not within_constraints(3.001, 0.0, PAPER)
    assert not within_constraints(2.0, DEG35 + 1e-6, PAPER)
    assert not within_constraints(2.0, -DEG35 - 1e-6, PAPER)
