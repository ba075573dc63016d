"""The spawn search's poses, pinned: the search may get faster, never place a robot elsewhere;
the fast checks it decides by, against the exact geometry; a 100-chain in a long hall.

The poses and refusals below were recorded from the search as it stood before it was sped up
(issue 12, commit e745547): floats exactly, messages word for word.
"""

from __future__ import annotations

import numpy as np
import pytest

from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.formation import setpoints
from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import Pioneer3AT
from snakeform.sim.loop import formation_of
from snakeform.spawn import clearance_grid, place_followers
from snakeform.types import Pose2D
from snakeform.world import load_world, shipped_worlds
from snakeform.world.geometry import CLEARANCE_TOL

PINNED = {
    ("two_rooms_door", 10): [
        (-2.5, 0.0, 0.0),
        (-4.0, 0.0, 0.0),
        (-5.5, 0.0, 0.0),
        (-7.0, 0.0, 0.0),
        (-8.409538931178863, -0.5130302149885031, 0.3490658503988659),
        (-9.373720345708673, -1.66209687966697, 0.8726646259971647),
        (-9.373720345708673, -3.16209687966697, 1.5707963267948966),
        (-8.623720345708673, -4.461134985343628, 2.0943951023931953),
        (-7.324682240032015, -5.211134985343628, 2.617993877991494),
        (-5.824682240032015, -5.211134985343629, 3.1415926535897927),
        (-4.6756155753535475, -4.246953570813821, -2.4434609527920617),
    ],
    ("paper_two_rooms", 3): [
        (-8.5, -1.0, -1.5707963267948966),
        (-8.5, 0.5, -1.5707963267948966),
        (-8.5, 2.0, -1.5707963267948966),
        (-8.5, 3.5, -1.5707963267948966),
    ],
    ("paper_two_rooms", 8): [
        (-8.5, -1.0, -1.5707963267948966),
        (-8.760472266500395, 0.477211629518312, -1.3962634015954636),
        (-8.247442051511893, 1.8867505606971746, -1.9198621771937625),
        (-8.997442051511893, 3.1857886663738326, -1.0471975511965979),
        (-8.484411836523389, 4.5953275975526955, -1.9198621771937625),
        (-7.0748729053445265, 5.108357812541199, -2.792526803190927),
        (-5.7758347996678685, 4.358357812541199, 2.6179938779914944),
        (-4.366295868489006, 3.8453275975526955, 2.792526803190927),
        (-2.9567569373101437, 3.3322973825641924, 2.792526803190927),
    ],
    # The corridor's dead end was extended 12 m west (issue 13): its old 5-chain's bends, shifted
    # by 12 m, are now the last links of a 13-chain, float for float.
    ("corridor", 13): [
        (-6.0, -6.0, 0.0),
        *[(-7.5 - 1.5 * k, -6.0, 0.0) for k in range(8)],
        (-19.47721162951831, -6.260472266500395, 0.17453292519943295),
        (-20.954423259036624, -6.52094453300079, 0.17453292519943295),
        (-22.454423259036624, -6.52094453300079, 0.0),
        (-23.931634888554935, -6.260472266500395, -0.17453292519943295),
        (-25.341173819733797, -5.747442051511892, -0.3490658503988659),
    ],
}

REFUSED = {
    ("paper_two_rooms", 9): (
        "scenarios/paper_two_rooms.yaml: formation: no room to spawn robot_9 at 1.50 m from "
        "robot_8 (-6.04, 2.84): every direction within 90 degrees of its place is blocked by an "
        "obstacle (closer than the safe distance rho_o_safe), the leader's route ahead, the "
        "floor's edge or another robot, or would coil the chain (nearer than rho_d to a robot "
        "ahead in its own line); move leader.start or use fewer followers"
    ),
    ("corridor", 14): (
        "scenarios/corridor.yaml: formation: no spot for robot_14 at 1.50 m from robot_13 "
        "(-25.01, -5.55) from which its camera sees robot_13: 5 free direction(s) within 90 "
        "degrees, each with the line of sight blocked by an obstacle or another robot; move "
        "leader.start or use fewer followers"
    ),
}


@pytest.fixture(scope="module")
def geometry():
    session = PhysicsSession()
    try:
        yield Pioneer3AT(session, Pose2D(0.0, 0.0, 0.0)).geometry
    finally:
        session.close()


def _spawn(name: str, followers: int, geometry) -> list[tuple[float, float, float]]:
    sc = load_scenario(f"scenarios/{name}.yaml", {"formation.followers": followers})
    formation = formation_of(sc)
    sps = setpoints(formation, sc.controller.rho_d, sc.formation.sibling_spread)
    return [(p.x, p.y, p.theta) for p in place_followers(sc, formation, sps, geometry)]


@pytest.mark.parametrize("case", sorted(PINNED))
def test_spawn_poses_are_pinned(case, geometry):
    assert _spawn(*case, geometry) == PINNED[case]


@pytest.mark.parametrize("case", sorted(PINNED))
def test_pinned_spawns_keep_the_spawns_rules(case, geometry):
    """What the pins hold, checked on its own: each follower rho_d from its predecessor and
    facing it, with a clear line to it, outside rho_o_safe of every obstacle, and no robot
    nearer than rho_d to another (the chain does not coil)."""
    name, n = case
    sc = load_scenario(f"scenarios/{name}.yaml", {"formation.followers": n})
    p, geo = sc.controller, sc.world.geometry
    poses = np.array(_spawn(*case, geometry))
    step = poses[:-1, :2] - poses[1:, :2]
    assert np.hypot(*step.T) == pytest.approx(p.rho_d, abs=1e-9)
    bearing = np.arctan2(step[:, 1], step[:, 0]) - poses[1:, 2]
    assert np.abs(np.angle(np.exp(1j * bearing))) == pytest.approx(0.0, abs=1e-9)
    assert not geo.segments_blocked(poses[:-1, :2], poses[1:, :2]).any()
    assert min(geo.clearance(x, y) for x, y, _ in poses[1:]) > p.rho_o_safe
    gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    assert gaps[~np.eye(len(poses), dtype=bool)].min() >= p.rho_d - 1e-9


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_spawn_refusals_are_pinned(case, geometry):
    with pytest.raises(InputError) as e:
        _spawn(*case, geometry)
    assert str(e.value) == REFUSED[case]


# -- the fast checks the search decides by: the exact geometry's answers, or certain bounds ----


def _random_points(geo, n: int, seed: int) -> np.ndarray:
    sx, sy = geo.spec.floor_size
    return np.random.default_rng(seed).uniform((-sx / 2, -sy / 2), (sx / 2, sy / 2), (n, 2))


def _has_obstacles(geo) -> bool:
    return geo._tree is not None or len(geo._cyl_r) > 0


@pytest.mark.parametrize("name", shipped_worlds())
def test_clearance_bound_is_the_clearance_to_a_nanometre(name):
    geo = load_world(name).geometry
    xy = _random_points(geo, 5000, 0)
    exact = geo.clearance_many(xy)
    bound = geo.clearance_bound_many(xy)
    finite = np.isfinite(exact)
    # A world with obstacles gives finite clearances to compare; one without (open) none.
    assert finite.mean() > 0.5 if _has_obstacles(geo) else not finite.any()
    assert (np.isfinite(bound) == finite).all()
    assert np.abs(bound[finite] - exact[finite]).max(initial=0.0) <= CLEARANCE_TOL
    # With a reach, exact below it; beyond it, at least the reach and at least the clearance.
    near = geo.clearance_bound_many(xy, reach=1.0)
    below = exact < 1.0 - CLEARANCE_TOL
    assert np.abs(near[below] - exact[below]).max(initial=0.0) <= CLEARANCE_TOL
    assert (near[~below] >= np.minimum(exact[~below], 1.0) - CLEARANCE_TOL).all()


def test_the_clearance_grid_bounds_the_clearance():
    geo = load_world("two_rooms").geometry
    grid = clearance_grid(geo, reach=1.0)
    xy = _random_points(geo, 3000, 3)
    exact = geo.clearance_many(xy)
    bounds = np.array([grid.bound(x, y) for x, y in xy])
    assert (bounds[:, 0] <= np.minimum(exact, 1.0)).all()
    assert (bounds[:, 1] >= exact).all()
    # Tight: within twice a cell's half diagonal (2 x 3.54 cm) of the truth below the reach.
    assert (np.minimum(exact, 1.0) - bounds[:, 0]).max() < 0.0708
    assert (bounds[:, 1] - exact)[exact < 1.0].max() < 0.0708


def test_a_hundred_followers_stand_straight_in_a_long_hall(make_world, make_scenario, geometry):
    """A 400 m x 6 m walled hall, the leader 40 m in, facing the far end: the 100 followers
    are placed straight behind it, 1.5 m apart, the last at the hall's far end."""
    walls = [[[-200, -3], [200, -3]], [[-200, 3], [200, 3]]]
    walls += [[[-200, -3], [-200, 3]], [[200, -3], [200, 3]]]
    world = make_world(
        {
            "name": "hall",
            "floor": {"size": [404, 10]},
            "walls": [{"from": a, "to": b} for a, b in walls],
        }
    )
    sc = make_scenario(
        world=str(world),
        leader={"start": {"x": -40.0, "y": 0.0, "yaw_deg": 0.0}, "route": [[190.0, 0.0]]},
        formation={"followers": 100},
    )
    formation = formation_of(sc)
    sps = setpoints(formation, sc.controller.rho_d, sc.formation.sibling_spread)
    poses = place_followers(sc, formation, sps, geometry)
    assert poses == tuple(Pose2D(-40.0 - 1.5 * k, 0.0, 0.0) for k in range(101))
