"""Multi-region obstacle avoidance: the regions of Section III-B and Algorithm 1.

The obstacle is the nearest lidar return in the follower's ``base_link`` (paper note 9): distance
rho_o in m from the follower's centre (math.inf when there is none) and bearing alpha_o in rad.
"""

from __future__ import annotations

import enum
import math

from snakeform.agents.barrier import obstacle_barrier_grad
from snakeform.agents.params import FollowerParams
from snakeform.types import Twist, wrap_angle

_HALF_PI = 0.5 * math.pi


class Region(enum.StrEnum):
    """Where the nearest obstacle lies (Section III-B); values are the log's strings.

    NONE: no obstacle within rho_o_sen. TF / TB: transition region, rho_o_safe < rho_o <=
    rho_o_sen, in front (|alpha_o| <= pi/2) / behind. SF / SB: safe region, rho_o <=
    rho_o_safe, in front / behind.
    """

    NONE = "none"
    TF = "tf"
    TB = "tb"
    SF = "sf"
    SB = "sb"


def obstacle_region(
    rho_o: float,
    alpha_o: float,
    p: FollowerParams,
    prev: Region = Region.NONE,
    bearing_band: float = 0.0,
    distance_band: float = 0.0,
) -> Region:
    """The region of the obstacle at (rho_o [m], alpha_o [rad], ``base_link``).

    rho_o = math.inf (no return) or rho_o > rho_o_sen gives NONE; alpha_o is wrapped to
    (-pi, pi] first, and |alpha_o| = pi/2 counts as front. A NaN rho_o or alpha_o is a bug
    upstream and raises ValueError.

    Hysteresis (paper note 49): prev is the region of the previous tick. A boundary is crossed
    into the more cautious side at the paper's value and back only beyond it by a band:
    leaving the safe regions needs rho_o > rho_o_safe + distance_band (m), leaving the
    transition regions for NONE rho_o > rho_o_sen + distance_band, and changing sides needs
    |alpha_o| beyond pi/2 by bearing_band (rad), front to back no further than alpha_od. With
    both bands 0 (the default) this is the paper's partition exactly.
    """
    held = prev is not Region.NONE
    if rho_o > p.rho_o_sen + (distance_band if held else 0.0):
        return Region.NONE
    if math.isnan(rho_o) or math.isnan(alpha_o):
        raise ValueError(f"obstacle_region: NaN input (rho_o={rho_o}, alpha_o={alpha_o})")
    bearing = abs(wrap_angle(alpha_o))
    if prev is Region.TF or prev is Region.SF:
        # Held in front no further than alpha_od: beyond it the avoidance turn is 0 (paper
        # note 8), and SF, with v = 0, would leave the follower standing still.
        front = bearing <= min(_HALF_PI + bearing_band, p.alpha_od)
    elif prev is Region.TB or prev is Region.SB:
        front = bearing <= _HALF_PI - bearing_band
    else:
        front = bearing <= _HALF_PI
    was_safe = prev is Region.SF or prev is Region.SB
    if rho_o > p.rho_o_safe + (distance_band if was_safe else 0.0):
        return Region.TF if front else Region.TB
    return Region.SF if front else Region.SB


def front_speed(v_avoid: float, front: float, p: FollowerParams) -> float:
    """Region SB's forward speed when it checks the front (paper note 48), m/s.

    front: the least distance (m) from the follower's centre to a return in its lane ahead
    (``Measurement.front``). v_avoid in full when front >= rho_o_sen, 0 when front <=
    rho_o_safe, linear in between: the escape forward never drives into what is ahead.
    """
    span = p.rho_o_sen - p.rho_o_safe
    share = (front - p.rho_o_safe) / span
    return v_avoid * (0.0 if share <= 0.0 else (1.0 if share >= 1.0 else share))


def avoidance_turn(alpha_o: float, p: FollowerParams) -> float:
    """omega_F,a = k_alpha_o grad B_alpha_o(alpha_o), rad/s (positive: turn left).

    Turns away from the obstacle: right for one on the left, left for one on the right or dead
    ahead, 0 beyond |alpha_o| > alpha_od (paper note 8). |omega_F,a| <= k_alpha_o G_alpha_o.
    """
    return p.k_alpha_o * obstacle_barrier_grad(alpha_o, p.alpha_od, p.beta_alpha_o)


def arbitrate(
    nominal: Twist,
    rho_o: float,
    alpha_o: float,
    p: FollowerParams,
    prev: Region = Region.NONE,
    bands: tuple[float, float] = (0.0, 0.0),
    front: float | None = None,
) -> tuple[Twist, Region]:
    """Algorithm 1: combine a nominal command with obstacle avoidance by region.

    nominal: the objective's command (leader tracking (9), path following (12) or a recovery
    motion), ``base_link``, m/s and rad/s. prev, bands: the previous region and the hysteresis
    bands (bearing rad, distance m) of :func:`obstacle_region`. front: the clearance ahead (m)
    that region SB checks, or None for the paper's blind escape. Returns the command and the
    region:

    * NONE: the nominal command unchanged;
    * TB: the nominal command, except that a backward v (law (9) backs off when rho < rho_d,
      paper note 6) becomes 0 (paper note 18): the paper wrote Algorithm 1 for forward motion,
      and reversing here drives onto the obstacle behind. The turn is kept;
    * TF: v nominal, omega = clip(omega_nominal + omega_F,a, -omega_max, omega_max) (paper note 7);
    * SF: v = 0, omega = omega_F,a (stop and turn away). For alpha_od > pi/2 omega_F,a is
      non-zero everywhere in SF (|alpha_o| <= pi/2 < alpha_od, and it is
      2 beta_alpha_o/alpha_od > 0 dead ahead); at alpha_od = pi/2, which the sanity check
      still takes, it is zero only at |alpha_o| = pi/2 exactly (paper note 27); with a
      smaller alpha_od an obstacle at alpha_od < |alpha_o| <= pi/2 would leave the follower
      standing still;
    * SB: v = v_avoid, omega = 0 (drive straight away from the obstacle behind); with front
      given, v = :func:`front_speed` (paper note 48).

    The output is not saturated except in TF; the caller saturates every command.
    """
    region = obstacle_region(rho_o, alpha_o, p, prev, bands[0], bands[1])
    if region is Region.NONE:
        return nominal, region
    if region is Region.TB:
        return (Twist(0.0, nominal.omega) if nominal.v < 0.0 else nominal), region
    if region is Region.TF:
        w = nominal.omega + avoidance_turn(alpha_o, p)
        w = p.omega_max if w > p.omega_max else (-p.omega_max if w < -p.omega_max else w)
        return Twist(nominal.v, w), region
    if region is Region.SF:
        return Twist(0.0, avoidance_turn(alpha_o, p)), region
    v = p.v_avoid if front is None else front_speed(p.v_avoid, front, p)
    return Twist(v, 0.0), region
