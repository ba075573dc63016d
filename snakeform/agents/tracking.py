"""The leader-tracking law (9) of the paper, with paper notes 4-6.

Pure: measurement and parameters in, a command out.
"""

from __future__ import annotations

import math

from snakeform.agents.barrier import barrier_grad
from snakeform.agents.params import FollowerParams
from snakeform.types import Twist


def distance_speed(g_rho: float, p: FollowerParams) -> float:
    """Law (9)'s distance term k_rho gB_rho + v_L_bar tanh(v_L_bar gB_rho / delta_rho), m/s,
    for the barrier gradient g_rho (1/m) of (7): the forward speed before the 1/cos(alpha)."""
    vl = p.v_leader_max
    return p.k_rho * g_rho + vl * math.tanh(vl * g_rho / p.delta_rho)


def tracking_command(rho: float, alpha: float, p: FollowerParams) -> Twist:
    """The raw leader-tracking command (9), before saturation, in the follower's ``base_link``.

    rho: distance to the leader, m; alpha: the leader's bearing, rad (both as in (2)).
    Returns Twist(v [m/s], omega [rad/s]) with

        v     = (k_rho gB_rho + v_L_bar tanh(v_L_bar gB_rho / delta_rho)) / cos(alpha)
        omega = v sin(alpha) / rho + (v_L_bar / rho) tanh(v_L_bar gB_alpha / (rho delta_alpha))
                + k_alpha gB_alpha

    where gB_* are the barrier gradients of (7), (8); omega uses the v of the first line, and
    rho is in the tanh argument (paper note 4). v is negative when rho < rho_d: the follower backs
    off (paper note 6). Inside the constraints (4) this is exactly (9), and with parameters that
    satisfy (10), |v| <= v_max and |omega| <= omega_max (Theorem 1 item 3).

    Outside (4) the whole law is evaluated at the nearest point of (4) (paper note 22): rho and
    alpha are clamped to [rho_min, rho_max] and [alpha_min, alpha_max]: paper note 5 clamps the
    gradient argument "so the commands stay within the input bounds (6)", and only clamping the
    1/cos(alpha), sin(alpha) and 1/rho terms too makes that hold for every measurement. The caller
    still saturates (paper note 6).
    """
    if rho > p.rho_max:
        rho = p.rho_max
    elif rho < p.rho_min:
        rho = p.rho_min
    if alpha > p.alpha_max:
        alpha = p.alpha_max
    elif alpha < p.alpha_min:
        alpha = p.alpha_min
    vl = p.v_leader_max
    g_rho = barrier_grad(rho, p.rho_d, p.rho_min, p.rho_max, p.beta_rho)
    g_alpha = barrier_grad(alpha, p.alpha_d, p.alpha_min, p.alpha_max, p.beta_alpha)
    v = distance_speed(g_rho, p) / math.cos(alpha)
    omega = (
        v * math.sin(alpha) / rho
        + vl / rho * math.tanh(vl * g_alpha / (rho * p.delta_alpha))
        + p.k_alpha * g_alpha
    )
    return Twist(v, omega)
