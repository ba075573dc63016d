"""The ``corner_trail`` fix (paper note 72): near a wall, law (9) steers along the sightings.

Not the paper. Under law (9) the follower heads for its predecessor's current position, which at
a corner lies across the inner wall; Algorithm 1's turn away in region TF and law (9)'s turn
towards the predecessor nearly cancel, and the follower drives on into region SF, which stops it
and turns it away until the predecessor leaves the camera's field of view. With the fix the
follower remembers where it saw its predecessor (trail tracking's memory, paper note 50, in
``robot_K/odom``, m) and, while Algorithm 1's region of the last tick is TF or SF, takes trail
tracking's command along those sightings instead of law (9)'s. Pure: no state, no I/O.
"""

from __future__ import annotations

from snakeform.agents.avoidance import Region
from snakeform.agents.params import FollowerParams
from snakeform.agents.trail import Point, Trail, remembered, trail_command
from snakeform.types import Pose2D, Twist

NEAR_WALL = (Region.TF, Region.SF)
"""Algorithm 1's regions with an obstacle ahead within rho_o_sen: there the sightings steer."""


def remember(
    trail: Trail | None, seen: Point, new_frame: bool, pose: Pose2D, rejoining: bool
) -> Trail:
    """The sightings remembered after one tick of seeing the predecessor, kept as trail
    tracking keeps them (note 50). seen: where the latest frame puts the predecessor (odom, m);
    new_frame: that frame arrived this tick; pose: the follower's odometry pose now; rejoining:
    the follower has just (re)gained sight of its predecessor, and starts a new trail unless it
    stands within TRAIL_REJOIN of the old one."""
    return remembered(trail, seen, new_frame, pose, may_restart=rejoining)


def corner_command(
    law_9: Twist,
    region: Region,
    trail: Trail,
    seen: Point,
    pose: Pose2D,
    rho: float,
    alpha: float,
    p: FollowerParams,
) -> tuple[Twist, Trail, Point | None]:
    """TRACKING's command with the fix, the sightings to remember and the trail's target:
    law (9)'s command ``law_9`` (m/s, rad/s), ``trail`` as it is and no target, or, when the
    last tick's region is TF or SF, trail tracking's command along ``trail`` to the predecessor
    at ``seen`` (odom, m) for the follower at odometry pose ``pose``, whose latest frame gave
    rho (m) and alpha (rad), the trail without the part behind the follower, as trail tracking
    keeps it, and the virtual target on it (odom, m; :class:`~snakeform.agents.trail.TrailTerms`).
    Trail tracking blends back into law (9) as alpha nears the camera's bounds
    (snakeform.agents.trail.trail_command)."""
    if region not in NEAR_WALL:
        return law_9, trail, None
    terms = trail_command(trail, seen, pose, rho, alpha, p)
    return terms.command, terms.trail, terms.target
