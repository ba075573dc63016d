"""The robots' controllers, as pure functions of plain numbers (no PyBullet, no I/O).

Units are SI and angles radians; every bearing and command is in the robot's ``base_link``
(x forward, y left), every leader-loss pose in the frozen loss frame {T}. See each module:
params (FollowerParams, design conditions), barrier ((7), (8), B_alpha_o), tracking ((9)),
avoidance (regions, Algorithm 1), path_following ((11)-(12)), recovery (policies after the
path), follower (the state machine and ``follower_step``). The barrier functions are not
re-exported here, so that ``snakeform.agents.barrier`` stays the module.
"""

from snakeform.agents.avoidance import Region, arbitrate, avoidance_turn, obstacle_region
from snakeform.agents.follower import (
    EventKind,
    FollowerConfig,
    FollowerDebug,
    FollowerEvent,
    FollowerMemory,
    FollowerOutput,
    FollowerState,
    follower_step,
)
from snakeform.agents.params import (
    KAPPA,
    DesignViolation,
    FollowerParams,
    check_design,
    design_margins,
    ultimate_bounds,
    within_constraints,
)
from snakeform.agents.path_following import StraightPath, path_following_command
from snakeform.agents.recovery import get_policy, policy_names, register_policy
from snakeform.agents.tracking import tracking_command

__all__ = [
    "KAPPA",
    "DesignViolation",
    "EventKind",
    "FollowerConfig",
    "FollowerDebug",
    "FollowerEvent",
    "FollowerMemory",
    "FollowerOutput",
    "FollowerParams",
    "FollowerState",
    "Region",
    "StraightPath",
    "arbitrate",
    "avoidance_turn",
    "check_design",
    "design_margins",
    "follower_step",
    "get_policy",
    "obstacle_region",
    "path_following_command",
    "policy_names",
    "register_policy",
    "tracking_command",
    "ultimate_bounds",
    "within_constraints",
]
