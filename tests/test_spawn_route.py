"""formation.spawn: along_route (snakeform/spawn_route.py), and the refusal of spirals by both
spawns: chains laid on the route extended backwards or on a scenario's spawn_path, in the
hall, the warehouse, the corridor and the paper's rooms."""

from __future__ import annotations

import math

import pytest
import shapely
from test_spawn import geometry  # noqa: F401 (the fixture)

from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.formation import chain, setpoints
from snakeform.sim.loop import formation_of
from snakeform.spawn import place_followers, spawn_poses
from snakeform.spawn_route import coils
from snakeform.types import Pose2D, wrap_angle

RHO_D = 1.5
CORRIDOR_10 = {
    "leader.start": {"x": -1.0, "y": 0.0, "yaw_deg": 0.0},
    "leader.route": [[4.0, 0.0], [4.0, 6.0], [12.5, 6.0]],
    "formation.spawn_path": [[-4.0, 0.0], [-4.0, -6.0], [-13.0, -6.0]],
}


def _spawn(name: str, followers: int, geometry, **over) -> tuple[Pose2D, ...]:  # noqa: F811
    values = {"formation.followers": followers, "formation.spawn": "along_route", **over}
    sc = load_scenario(f"scenarios/{name}.yaml", values)
    formation = formation_of(sc)
    sps = setpoints(formation, sc.controller.rho_d, sc.formation.sibling_spread)
    return place_followers(sc, formation, sps, geometry)


def _check_chain(poses: tuple[Pose2D, ...], line: shapely.LineString) -> None:
    """rho_d from the predecessor, facing it, on the line, never ahead of the predecessor."""
    arcs = [line.project(shapely.Point(p.x, p.y)) for p in poses]
    for k in range(1, len(poses)):
        p, q = poses[k - 1], poses[k]
        assert math.hypot(p.x - q.x, p.y - q.y) == pytest.approx(RHO_D, abs=1e-9)
        assert wrap_angle(math.atan2(p.y - q.y, p.x - q.x) - q.theta) == pytest.approx(0.0)
        assert line.distance(shapely.Point(q.x, q.y)) < 1e-9
        assert arcs[k] > arcs[k - 1]


@pytest.mark.parametrize("n", [25, 100])
def test_hall_chain_spawns_straight_back_along_the_route(n, geometry):  # noqa: F811
    poses = _spawn("hall_100", n, geometry)
    assert [(p.x, p.y, p.theta) for p in poses] == [
        (pytest.approx(-40.0 - RHO_D * k, abs=1e-9), 0.0, 0.0) for k in range(n + 1)
    ]


def test_warehouse_chain_spawns_along_its_aisle(geometry):  # noqa: F811
    sc = load_scenario("scenarios/warehouse.yaml")
    assert sc.formation.spawn == "along_route"
    poses = _spawn("warehouse", 10, geometry)
    _check_chain(poses, shapely.LineString([(2.0, -8.4), (-13.0, -8.4)]))
    assert (poses[-1].x, poses[-1].y) == pytest.approx((-13.0, -8.4))


def test_corridor_chain_of_ten_bends_back_round_two_corners(geometry):  # noqa: F811
    poses = _spawn("corridor", 10, geometry, **CORRIDOR_10)
    _check_chain(poses, shapely.LineString([(-1.0, 0.0), (-4.0, 0.0), (-4.0, -6.0), (-13, -6)]))
    # The legs' lengths are whole multiples of rho_d: robots stand on both corners.
    assert [(round(p.x, 9), round(p.y, 9)) for p in poses[2:7:4]] == [(-4.0, 0.0), (-4.0, -6.0)]
    assert (poses[-1].x, poses[-1].y) == pytest.approx((-10.0, -6.0))


def test_default_line_refuses_where_the_corridor_ends(geometry):  # noqa: F811
    # Behind the shipped start the corridor runs 19.9 m to its closed end: twelve followers fit.
    assert len(_spawn("corridor", 12, geometry)) == 13
    with pytest.raises(InputError) as info:
        _spawn("corridor", 13, geometry)
    assert info.value.field == "formation.spawn"
    assert "no place on the chain's line for robot_13 at 1.50 m from robot_12 (-24.00, -6.00)" in (
        str(info.value)
    )
    assert "(-25.50, -6.00) is blocked" in str(info.value)


def test_a_short_spawn_path_is_refused_naming_it(geometry):  # noqa: F811
    with pytest.raises(InputError) as info:
        _spawn("two_rooms_door", 10, geometry, **{"formation.spawn_path": [[-8.8, 0.0]]})
    assert info.value.field == "formation.spawn_path"
    assert "robot_5" in str(info.value) and "the line ends first" in str(info.value)


def test_a_spiral_spawn_path_is_refused(geometry):  # noqa: F811
    # A square spiral behind the leader at (-8, -8) on the open floor: the fifth follower's
    # only crossing, (-9, -8.62), lies 0.62 m from the leader's first link, ahead of its
    # predecessor along the chain.
    spiral = [[-11.0, -8.0], [-11.0, -10.0], [-9.0, -10.0], [-9.0, -8.3]]
    assert len(_spawn("open_square", 4, geometry, **{"formation.spawn_path": spiral})) == 5
    with pytest.raises(InputError) as info:
        _spawn("open_square", 5, geometry, **{"formation.spawn_path": spiral})
    assert info.value.field == "formation.spawn_path"
    assert "ahead of its predecessor along the chain (a spiral)" in str(info.value)


def test_coils_is_ahead_of_the_predecessor_along_the_line():
    line = [(0.0, 0.0), (-1.5, 0.0), (-1.5, -1.5)]
    assert coils(line, (0.0, -1.5))  # beside the leader: 1.5 m from the first link too
    assert not coils(line, (-1.5, -3.0))  # straight on
    assert not coils(line, (-3.0, -1.5))  # a second 90 degree bend, away from the chain
    assert not coils(line[:2], (0.0, -1.5))  # no line above the last link yet


def test_behind_search_refuses_a_spiral():
    # Free only at the corners of a 1.5 m square behind the leader: the third follower's only
    # free spot, (0, -1.5), is 1.5 m from the leader (the old point check passes it) but
    # beside the leader's link, ahead of its predecessor along the chain.
    spots = [(-1.5, 0.0), (-1.5, -1.5), (0.0, -1.5)]

    def free(x: float, y: float) -> bool:
        return any(math.hypot(x - a, y - b) < 1e-6 for a, b in spots)

    formation = chain(3)
    targets = setpoints(formation, RHO_D, math.radians(25.0))
    leader = Pose2D(0.0, 0.0, 0.0)
    two = spawn_poses(chain(2), leader, setpoints(chain(2), RHO_D, 0.4), free, 0.36)
    assert [(round(p.x, 9), round(p.y, 9)) for p in two[1:]] == spots[:2]
    with pytest.raises(InputError, match="no room to spawn robot_3"):
        spawn_poses(formation, leader, targets, free, 0.36)


@pytest.mark.parametrize(
    ("over", "field", "reason"),
    [
        ({"formation.spawn": "ahead"}, "formation.spawn", "must be behind | along_route"),
        ({"formation.spawn_path": [[-8.0, 0.0]]}, "formation.spawn_path", "goes with spawn"),
        (
            {
                "formation.spawn": "along_route",
                "formation.edges": [[0, 1], [0, 2]],
                "formation.followers": 2,
            },
            "formation.spawn",
            "the chain 0 -> 1 -> ... -> N, not a tree",
        ),
        (  # a chain still, but robot_1 follows robot_2: along_route places robot_1 first
            {
                "formation.spawn": "along_route",
                "formation.edges": [[0, 2], [2, 1]],
                "formation.followers": 2,
            },
            "formation.spawn",
            "the chain 0 -> 1 -> ... -> N, not a chain numbered otherwise",
        ),
        (
            {"formation.spawn": "along_route", "formation.spawn_path": [[0.0, 0.0], [0.0, 9.0]]},
            "formation.spawn_path[1]",
            "off the floor",
        ),
        ({"controller.tracking": "pursuit"}, "controller.tracking", "must be paper | trail"),
        ({"follower.tracking": "trail"}, "follower.tracking", "is set as controller.tracking"),
        # the file's top-level recovery hid it: the run went on with align_and_sweep
        ({"follower.recovery": "stop"}, "follower.recovery", "is set as the top-level recovery"),
    ],
)
def test_bad_spawn_and_tracking_keys_name_their_field(over, field, reason):
    with pytest.raises(InputError) as info:
        load_scenario("scenarios/paper_two_rooms.yaml", over)
    assert info.value.field == field
    assert reason in info.value.reason


def test_tracking_is_read_into_the_followers_config_and_logged_with_the_controller():
    sc = load_scenario("scenarios/corridor.yaml", {"controller.tracking": "trail"})
    assert sc.follower.tracking == "trail"
    assert sc.raw["controller"]["tracking"] == "trail" and "tracking" not in sc.raw["follower"]
    assert load_scenario("scenarios/corridor.yaml").follower.tracking == "paper"


def test_the_top_level_recovery_is_the_followers_policy():
    assert load_scenario("scenarios/paper_two_rooms.yaml").follower.recovery == "align_and_sweep"
    sc = load_scenario("scenarios/paper_two_rooms.yaml", {"recovery": "stop"})
    assert sc.follower.recovery == "stop" and sc.raw["recovery"] == "stop"
