"""The follower controller's parameters and the paper's design conditions.

All lengths are in metres, speeds in m/s, yaw rates in rad/s and angles in radians. Bearings
(alpha, alpha_o) are measured in the follower's body frame ``base_link``, counter-clockwise
positive (REP-103: x forward, y left).

The design conditions are those of the paper with the corrections of paper notes 1-3:

* (10): the gain bounds on k_rho and k_alpha with G_rho, G_alpha the maximum barrier gradients
  and xi_alpha = max(|sin alpha_min|, |sin alpha_max|), and the four conditions that put the
  ultimate sets inside the constraints (4), with the constant kappa = 0.2785;
* (13): the path-following bounds;
* Section III-B: |v_avoid| <= v_max and k_alpha_o <= omega_max / G_alpha_o.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import orjson

from snakeform.ranges import Angle, AngularSpeed, Gain, HalfTurn, PositiveMetres, Speed

KAPPA = 0.2785
"""The constant of |x| - x tanh(x/eps) <= KAPPA * eps (Polycarpou and Ioannou; paper note 1)."""

_HALF_PI = 0.5 * math.pi


@dataclass(frozen=True, slots=True)
class FollowerParams:
    """The paper's follower parameters (Sections II-IV), in SI units and radians.

    Constraints (4), in the follower's ``base_link``:
        rho_min, rho_max: distance bounds to the leader, m.
        alpha_min, alpha_max: bearing bounds of the leader, rad (alpha_min < 0 < alpha_max for a
            camera looking forward; both inside (-pi/2, pi/2)).
    Leader tracking (7)-(9):
        rho_d: desired distance, m. alpha_d: desired bearing, rad.
        beta_rho, beta_alpha: barrier heights, dimensionless (B = beta at the bounds).
        k_rho: distance gain, m^2/s (it multiplies grad B_rho, in 1/m, to give m/s).
        delta_rho: robustness width of the distance tanh term, m/s * 1/m = 1/s.
        k_alpha: bearing gain, rad^2/s (it multiplies grad B_alpha, in 1/rad, to give rad/s).
        delta_alpha: robustness width of the bearing tanh term, 1/s.
        v_leader_max: the known bound on the leader's speed v_L_bar, m/s.
    Input bounds (6):
        v_max: follower speed bound v_F_bar, m/s. omega_max: yaw-rate bound omega_F_bar, rad/s.
    Obstacle avoidance (Section III-B):
        rho_o_safe: safe distance from the follower's centre (includes its footprint), m.
        rho_o_sen: sensitive distance, where avoidance starts, m.
        beta_alpha_o: height of the obstacle-bearing barrier, dimensionless.
        k_alpha_o: avoidance turn gain, rad^2/s. alpha_od: critical obstacle bearing, rad.
        v_avoid: speed of the escape in the back safe region, m/s (positive: forward).
    Leader-loss path following (11)-(13):
        k1: virtual-target gain, 1/s. k2: heading gain, rad/s. gamma: Lyapunov weight, 1/m.
        v_follow: constant path-following speed, m/s (paper note 14).
        theta_delta: approach-angle amplitude, rad. beta_delta: approach-angle slope, 1/m.

    The constructor does not validate; call :func:`check_design` (or
    :func:`sanity_violations`) before using a set of parameters.
    """

    rho_min: PositiveMetres
    rho_max: PositiveMetres
    alpha_min: Angle
    alpha_max: Angle
    rho_d: PositiveMetres
    alpha_d: Angle
    beta_rho: Gain
    beta_alpha: Gain
    k_rho: Gain
    delta_rho: Gain
    k_alpha: Gain
    delta_alpha: Gain
    v_leader_max: Speed
    v_max: Speed
    omega_max: AngularSpeed
    rho_o_safe: PositiveMetres
    rho_o_sen: PositiveMetres
    beta_alpha_o: Gain
    k_alpha_o: Gain
    alpha_od: HalfTurn
    v_avoid: Speed
    k1: Gain
    k2: Gain
    gamma: Gain
    v_follow: Speed
    theta_delta: HalfTurn
    beta_delta: Gain

    @classmethod
    def paper(cls) -> FollowerParams:
        """The experiment's values (paper Section IV, as listed in paper note 17).

        rho in [1, 3] m, alpha in [-35, 35] deg, rho_d = 1.5 m, alpha_d = 0, beta_rho = 10,
        beta_alpha = 1, k_rho = 0.0068, delta_rho = 0.35, k_alpha = 0.39, delta_alpha = 0.1,
        v_L_bar = 0.3 m/s, v_F_bar = 0.7 m/s, omega_F_bar = 2 rad/s, rho_o_safe = 0.5 m,
        rho_o_sen = 0.9 m, beta_alpha_o = 1, k_alpha_o = 1, alpha_od = 120 deg,
        v_avoid = 0.3 m/s, k1 = k2 = gamma = 1, v_follow = 0.3 m/s, theta_delta = pi/2,
        beta_delta = 1.
        """
        deg = math.radians
        # One line per group of the paper's list: constraints (4), barriers and gains of (9),
        # the input bounds (6), Algorithm 1, the path following (11)-(13).
        return cls(
            rho_min=1.0, rho_max=3.0, alpha_min=deg(-35.0), alpha_max=deg(35.0),
            rho_d=1.5, alpha_d=0.0, beta_rho=10.0, beta_alpha=1.0,
            k_rho=0.0068, delta_rho=0.35, k_alpha=0.39, delta_alpha=0.1, v_leader_max=0.3,
            v_max=0.7, omega_max=2.0,
            rho_o_safe=0.5, rho_o_sen=0.9, beta_alpha_o=1.0, k_alpha_o=1.0, alpha_od=deg(120.0),
            v_avoid=0.3,
            k1=1.0, k2=1.0, gamma=1.0, v_follow=0.3, theta_delta=0.5 * math.pi, beta_delta=1.0,
        )  # fmt: skip

    def to_metadata(self) -> str:
        """The parameters as a log's ``controllers`` metadata holds them: a JSON object of every
        field, in declaration order (SI units, radians)."""
        return orjson.dumps({f.name: getattr(self, f.name) for f in fields(self)}).decode()

    @classmethod
    def from_metadata(cls, text: str) -> FollowerParams | None:
        """The parameters back from :meth:`to_metadata`'s JSON text; None when it is not JSON
        or lacks a field (see :meth:`from_fields`)."""
        try:
            return cls.from_fields(orjson.loads(text))
        except orjson.JSONDecodeError:
            return None

    @classmethod
    def from_fields(cls, data: Any) -> FollowerParams | None:
        """The parameters from a mapping of every field to a number (SI, radians), e.g. a
        scenario's ``controller``; None when ``data`` is not one."""
        names = [f.name for f in fields(cls)]
        if not isinstance(data, Mapping) or not all(
            isinstance(data.get(n), int | float) and not isinstance(data.get(n), bool)
            for n in names
        ):
            return None
        return cls(**{n: float(data[n]) for n in names})


@dataclass(frozen=True, slots=True)
class DesignViolation:
    """One design condition that does not hold: ``lhs relation rhs`` is false.

    condition: the condition's name (``"k_rho"``, ``"k_alpha"``, ``"rho_ultimate_lower"``,
    ``"rho_ultimate_upper"``, ``"alpha_ultimate_lower"``, ``"alpha_ultimate_upper"``,
    ``"v_follow"``, ``"omega_path"``, ``"v_avoid"``, ``"k_alpha_o"``, or a sanity condition
    such as ``"rho_d_gt_rho_min"``, ``"positive_k_rho"``, ``"finite_rho_max"``).
    lhs, rhs: the two sides, in the units of the quantity compared. relation: ``"<="``,
    ``"<"``, ``">"`` or ``">="``. message: one human-readable sentence.
    """

    condition: str
    lhs: float
    rhs: float
    relation: str
    message: str


def within_constraints(rho: float, alpha: float, p: FollowerParams) -> bool:
    """True when (rho [m], alpha [rad]) satisfies the constraints (4), bounds included."""
    return p.rho_min <= rho <= p.rho_max and p.alpha_min <= alpha <= p.alpha_max


def g_rho(p: FollowerParams) -> float:
    """G_rho (paper note 2): the largest |grad B_rho| on [rho_min, rho_max], 1/m."""
    return max(2.0 * p.beta_rho / (p.rho_max - p.rho_d), 2.0 * p.beta_rho / (p.rho_d - p.rho_min))


def g_alpha(p: FollowerParams) -> float:
    """G_alpha (paper note 2): the largest |grad B_alpha| on [alpha_min, alpha_max], 1/rad."""
    return max(
        2.0 * p.beta_alpha / (p.alpha_max - p.alpha_d),
        2.0 * p.beta_alpha / (p.alpha_d - p.alpha_min),
    )


def g_alpha_o(p: FollowerParams) -> float:
    """G_alpha_o = 2 beta_alpha_o / alpha_od (paper note 8): the largest |grad B_alpha_o|, 1/rad."""
    return 2.0 * p.beta_alpha_o / p.alpha_od


def xi_rho(p: FollowerParams) -> float:
    """xi_rho = min(cos alpha_min, cos alpha_max): the smallest cos(alpha) inside (4)."""
    return min(math.cos(p.alpha_min), math.cos(p.alpha_max))


def xi_alpha(p: FollowerParams) -> float:
    """xi_alpha = max(|sin alpha_min|, |sin alpha_max|) (paper note 3): the largest |sin alpha|."""
    return max(abs(math.sin(p.alpha_min)), abs(math.sin(p.alpha_max)))


def ultimate_bounds(p: FollowerParams) -> tuple[float, float, float, float]:
    """The ultimate sets of Theorem 1 item 1 with kappa = 0.2785 (paper note 1).

    Returns (rho_lo, rho_hi) in m and (alpha_lo, alpha_hi) in rad:
    rho_d -/+ (rho_d - rho_min|max)^2 / (2 beta_rho) * sqrt(kappa delta_rho / k_rho), and
    likewise for alpha with delta_alpha and k_alpha. For the paper's values about
    (1.4527, 1.9259, -0.0499, 0.0499).
    """
    s_rho = math.sqrt(KAPPA * p.delta_rho / p.k_rho)
    s_alpha = math.sqrt(KAPPA * p.delta_alpha / p.k_alpha)
    return (
        p.rho_d - (p.rho_d - p.rho_min) ** 2 / (2.0 * p.beta_rho) * s_rho,
        p.rho_d + (p.rho_max - p.rho_d) ** 2 / (2.0 * p.beta_rho) * s_rho,
        p.alpha_d - (p.alpha_d - p.alpha_min) ** 2 / (2.0 * p.beta_alpha) * s_alpha,
        p.alpha_d + (p.alpha_max - p.alpha_d) ** 2 / (2.0 * p.beta_alpha) * s_alpha,
    )


_RELATIONS = {
    "<=": lambda a, b: a <= b,
    "<": lambda a, b: a < b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
}

# Parameters that must be strictly positive (sanity, before any design condition).
_POSITIVE = (
    "rho_min",
    "beta_rho",
    "beta_alpha",
    "k_rho",
    "delta_rho",
    "k_alpha",
    "delta_alpha",
    "v_leader_max",
    "v_max",
    "omega_max",
    "rho_o_safe",
    "beta_alpha_o",
    "k_alpha_o",
    "alpha_od",
    "v_avoid",
    "k1",
    "k2",
    "gamma",
    "v_follow",
    "theta_delta",
    "beta_delta",
)


def _condition(
    name: str, lhs: float, relation: str, rhs: float, what: str
) -> tuple[str, float, float, str, str]:
    return (name, float(lhs), float(rhs), relation, what)


def _sanity_conditions(p: FollowerParams) -> list[tuple[str, float, float, str, str]]:
    out = []
    for f in fields(p):
        value = getattr(p, f.name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            out.append(_condition(f"finite_{f.name}", math.nan, "<", math.inf, "not a number"))
        elif not math.isfinite(value):
            out.append(_condition(f"finite_{f.name}", value, "<", math.inf, "must be finite"))
    if out:
        return out
    for name in _POSITIVE:
        out.append(_condition(f"positive_{name}", getattr(p, name), ">", 0.0, "must be > 0"))
    out += [
        _condition("rho_d_gt_rho_min", p.rho_d, ">", p.rho_min, "rho_d must exceed rho_min"),
        _condition("rho_d_lt_rho_max", p.rho_d, "<", p.rho_max, "rho_d must be below rho_max"),
        _condition(
            "alpha_d_gt_alpha_min", p.alpha_d, ">", p.alpha_min, "alpha_d must exceed alpha_min"
        ),
        _condition(
            "alpha_d_lt_alpha_max", p.alpha_d, "<", p.alpha_max, "alpha_d must be below alpha_max"
        ),
        _condition(
            "alpha_min_gt_minus_half_pi",
            p.alpha_min,
            ">",
            -_HALF_PI,
            "alpha_min must exceed -pi/2 (law (9) divides by cos alpha)",
        ),
        _condition(
            "alpha_max_lt_half_pi",
            p.alpha_max,
            "<",
            _HALF_PI,
            "alpha_max must be below pi/2 (law (9) divides by cos alpha)",
        ),
        _condition(
            "rho_o_safe_lt_rho_o_sen",
            p.rho_o_safe,
            "<",
            p.rho_o_sen,
            "rho_o_safe must be below rho_o_sen",
        ),
        # Below pi/2 an obstacle at alpha_od < |alpha_o| <= pi/2 inside rho_o_safe is in R_SF
        # with a zero avoidance turn: v = 0 and omega = 0, a deadlock (paper note 27).
        _condition(
            "alpha_od_ge_half_pi",
            p.alpha_od,
            ">=",
            _HALF_PI,
            "alpha_od must be at least pi/2 or the front safe region can deadlock",
        ),
        _condition("alpha_od_le_pi", p.alpha_od, "<=", math.pi, "alpha_od must not exceed pi"),
    ]
    return out


def k_rho_bound(p: FollowerParams) -> float:
    """The largest k_rho allowed by (10): (v_F_bar xi_rho - v_L_bar) / G_rho (m/s per unit)."""
    return (p.v_max * xi_rho(p) - p.v_leader_max) / g_rho(p)


def k_alpha_bound(p: FollowerParams) -> float:
    """The largest k_alpha allowed by (10):
    (omega_F_bar rho_min - v_L_bar - v_F_bar xi_alpha) / (G_alpha rho_min) (rad/s per unit)."""
    return (p.omega_max * p.rho_min - p.v_leader_max - p.v_max * xi_alpha(p)) / (
        g_alpha(p) * p.rho_min
    )


def _design_conditions(p: FollowerParams) -> list[tuple[str, float, float, str, str]]:
    rho_lo, rho_hi, alpha_lo, alpha_hi = ultimate_bounds(p)
    omega_path = (
        p.k2
        + p.theta_delta * p.beta_delta * p.v_follow
        + 2.0 * math.sqrt(3.0) / 9.0 * p.gamma * p.v_follow
    )
    return [
        _condition(
            "k_rho",
            p.k_rho,
            "<=",
            k_rho_bound(p),
            "(10): k_rho <= (v_F_bar xi_rho - v_L_bar)/G_rho",
        ),
        _condition(
            "k_alpha",
            p.k_alpha,
            "<=",
            k_alpha_bound(p),
            "(10): k_alpha <= (omega_F_bar rho_min - v_L_bar - v_F_bar xi_alpha)/(G_alpha rho_min)",
        ),
        _condition(
            "rho_ultimate_lower", rho_lo, ">", p.rho_min, "(10): ultimate rho set above rho_min"
        ),
        _condition(
            "rho_ultimate_upper", rho_hi, "<", p.rho_max, "(10): ultimate rho set below rho_max"
        ),
        _condition(
            "alpha_ultimate_lower",
            alpha_lo,
            ">",
            p.alpha_min,
            "(10): ultimate alpha set above alpha_min",
        ),
        _condition(
            "alpha_ultimate_upper",
            alpha_hi,
            "<",
            p.alpha_max,
            "(10): ultimate alpha set below alpha_max",
        ),
        _condition("v_follow", p.v_follow, "<=", p.v_max, "(13): v_follow <= v_F_bar"),
        _condition(
            "omega_path",
            omega_path,
            "<=",
            p.omega_max,
            "(13): k2 + theta_delta beta_delta v_follow + 2 sqrt(3)/9 gamma v_follow"
            " <= omega_F_bar",
        ),
        _condition("v_avoid", abs(p.v_avoid), "<=", p.v_max, "III-B: |v_avoid| <= v_F_bar"),
        _condition(
            "k_alpha_o",
            p.k_alpha_o,
            "<=",
            p.omega_max / g_alpha_o(p),
            "III-B: k_alpha_o <= omega_F_bar / G_alpha_o",
        ),
    ]


# The conditions that compare angles (rad): their messages give the degrees the files use too.
_ANGLE_CONDITIONS = frozenset(
    {
        "alpha_d_gt_alpha_min",
        "alpha_d_lt_alpha_max",
        "alpha_min_gt_minus_half_pi",
        "alpha_max_lt_half_pi",
        "alpha_od_ge_half_pi",
        "alpha_od_le_pi",
        "alpha_ultimate_lower",
        "alpha_ultimate_upper",
    }
)


def _violations(conditions) -> list[DesignViolation]:
    out = []
    for name, lhs, rhs, relation, what in conditions:
        if not _RELATIONS[relation](lhs, rhs):
            got = f"{lhs:.6g} {relation} {rhs:.6g}"
            if name in _ANGLE_CONDITIONS:
                got += f" rad ({math.degrees(lhs):.6g} {relation} {math.degrees(rhs):.6g} deg)"
            out.append(
                DesignViolation(
                    condition=name,
                    lhs=lhs,
                    rhs=rhs,
                    relation=relation,
                    message=f"{name}: {what}; got {got} false",
                )
            )
    return out


def listed(violations: Sequence[DesignViolation]) -> str:
    """The violations' messages in one line, as an error gives them."""
    return "; ".join(v.message for v in violations)


def sanity_violations(p: FollowerParams) -> list[DesignViolation]:
    """The basic sanity conditions that fail: finite numbers, positive gains and bounds,
    rho_min < rho_d < rho_max, alpha_min < alpha_d < alpha_max inside (-pi/2, pi/2),
    rho_o_safe < rho_o_sen and pi/2 <= alpha_od <= pi. If any fails, the laws are undefined
    or can deadlock for these parameters."""
    return _violations(_sanity_conditions(p))


def check_design(p: FollowerParams) -> list[DesignViolation]:
    """Every design condition that fails; an empty list means the parameters are sound.

    First the sanity conditions (:func:`sanity_violations`); when they all hold, conditions
    (10) and (13) and the obstacle-avoidance bounds of Section III-B (see the module
    docstring). When a sanity condition fails, only the sanity violations are returned,
    because the design conditions are then undefined (e.g. a division by rho_max - rho_d).
    """
    sanity = sanity_violations(p)
    if sanity:
        return sanity
    return _violations(_design_conditions(p))


def design_margins(p: FollowerParams) -> dict[str, float]:
    """The slack of each condition of (10), (13) and Section III-B, by condition name.

    Positive means satisfied: rhs - lhs for ``<=``/``<`` and lhs - rhs for ``>``/``>=``, in
    the units of the quantity compared. Raises ValueError when a sanity condition fails.
    """
    sanity = sanity_violations(p)
    if sanity:
        raise ValueError(listed(sanity))
    return {
        name: (rhs - lhs) if relation in ("<=", "<") else (lhs - rhs)
        for name, lhs, rhs, relation, _ in _design_conditions(p)
    }
