"""Cross-field checks of a scenario that one section's ranges cannot express: the tick count,
an edge list against a follower count, a sibling fan against the bearing bounds, the spawn
mode against the formation and the floor. Each raises an :class:`~snakeform.errors.InputError`
naming the scenario file and the field."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol

from snakeform.agents.params import FollowerParams
from snakeform.errors import InputError, counted, cut
from snakeform.formation import Formation, from_edges, is_chain
from snakeform.ranges import MAX_TICKS
from snakeform.world import WorldSpec

SPAWN_MODES = ("behind", "along_route")


class FormationKeys(Protocol):
    """What these checks read of :class:`snakeform.config.FormationConfig`."""

    edges: tuple[tuple[int, int], ...] | None
    spawn: str
    spawn_path: tuple[tuple[float, float], ...] | None


def check_ticks(duration: float, period: float, src: str) -> None:
    """At least one control tick, and at most MAX_TICKS: duration (s) over period (the control
    period, s); InputError naming src otherwise."""
    if duration < period:
        raise InputError(
            src,
            "duration_s",
            f"must be at least one control period ({period:g} s), got {duration:g}",
        )
    ticks = duration / period
    if ticks > MAX_TICKS:
        raise InputError(
            src,
            "duration_s",
            f"{duration:g} s at {period:g} s a tick is {int(ticks)} ticks, more than the limit "
            f"of {MAX_TICKS} (raise timing.control_period_s or shorten the run)",
        )


def check_edges(formation: FormationKeys, given: Any, src: str) -> None:
    """An explicit edge list is not empty and agrees with an explicit follower count."""
    n = len(formation.edges or ())
    if n == 0:
        raise InputError(
            src, "formation.edges", "must list at least one edge (for no followers: followers: 0)"
        )
    if isinstance(given, Mapping) and "followers" in given and given["followers"] != n:
        raise InputError(
            src,
            "formation.followers",
            f"is {cut(given['followers'])} but formation.edges gives {n} followers; "
            "give one of the two",
        )


def check_bearing(params: FollowerParams, src: str) -> None:
    """The formation gives every follower its bearing setpoint (formation.setpoints: 0 behind
    a lone predecessor, a fan for siblings), and the spawn stands it there: a controller
    alpha_d other than 0 was checked, then replaced by the setpoint, without a word."""
    if params.alpha_d != 0.0:
        raise InputError(
            src,
            "controller.alpha_d_deg",
            f"must be 0, got {math.degrees(params.alpha_d):g}: the formation sets each "
            "follower's bearing (0 behind a lone predecessor; siblings fan out "
            "formation.sibling_spread_deg apart)",
        )


def check_fan(tree: Formation, spread: float, params: FollowerParams, src: str) -> None:
    """Siblings fan out sibling_spread apart (formation.setpoints): the outermost must stay
    inside the controller's bearing bounds, or its setpoint breaks constraint (4)."""
    limit = min(params.alpha_max, -params.alpha_min)
    most = 1 + math.floor((2 * limit - 1e-9) / spread)  # (most - 1) / 2 * spread < limit
    for k in range(tree.size):
        m = len(tree.followers_of(k))
        if m > 1 and (m - 1) / 2 * spread >= limit:
            raise InputError(
                src,
                "formation.edges",
                f"robot_{k} has {m} followers: {math.degrees(spread):g} degrees apart the "
                f"outermost stand {math.degrees((m - 1) / 2 * spread):g} degrees off its axis, "
                f"beyond the controller's {math.degrees(limit):g} degree bearing bound; give at "
                f"most {counted(most, 'follower')} per robot or a smaller "
                "sibling_spread_deg",
            )


def check_spawn(f: FormationKeys, world: WorldSpec, src: str) -> None:
    if f.spawn not in SPAWN_MODES:
        known = " | ".join(SPAWN_MODES)
        raise InputError(src, "formation.spawn", f"must be {known}, got {cut(f.spawn)}")
    if f.spawn_path is not None and f.spawn != "along_route":
        raise InputError(src, "formation.spawn_path", "goes with spawn: along_route")
    if f.spawn == "along_route" and f.edges is not None:
        formation = from_edges(f.edges, src)
        if not is_chain(formation):
            what = "a tree" if formation.kind == "tree" else "a chain numbered otherwise"
            reason = f"along_route places the chain 0 -> 1 -> ... -> N, not {what}"
            raise InputError(src, "formation.spawn", reason)
    for i, (x, y) in enumerate(f.spawn_path or ()):
        if not world.geometry.inside_floor(x, y):
            raise InputError(src, f"formation.spawn_path[{i}]", f"({x}, {y}) is off the floor")
