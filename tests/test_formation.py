"""Formation graphs: validation of every bad shape, setpoints, spawn checks, a tree in motion."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from snakeform.agents.params import (
    FollowerParams,
    check_design,
    k_alpha_bound,
    within_constraints,
)
from snakeform.analysis import Run, follower_series
from snakeform.config import load_scenario, scenario_from_mapping
from snakeform.errors import InputError
from snakeform.formation import Setpoint, chain, follower_params, from_edges, setpoints
from snakeform.sim import RunOptions, Simulation, run
from snakeform.spawn import spawn_poses
from snakeform.types import Pose2D, RobotState, Twist, wrap_angle

RADIUS = 0.36


def test_default_chain():
    f = chain(3)
    assert f.predecessor == (None, 0, 1, 2)
    assert f.order == (0, 1, 2, 3)
    assert f.depth(3) == 3
    assert f.to_metadata() == {"nodes": "0,1,2,3", "edges": "0->1;1->2;2->3", "kind": "chain"}


def test_tree():
    f = from_edges([[0, 1], [0, 2], [1, 3]], "t.yaml")
    assert f.predecessor == (None, 0, 0, 1)
    assert f.followers_of(0) == (1, 2)
    assert f.to_metadata()["kind"] == "tree"


def test_a_chain_numbered_out_of_order_is_logged_as_a_chain():
    """No robot of 0 -> 2 -> 1 has two followers: a chain, which the log called a tree."""
    f = from_edges([[0, 2], [2, 1]], "c.yaml")
    assert f.predecessor == (None, 2, 0) and f.order == (0, 2, 1)
    assert f.to_metadata() == {"nodes": "0,1,2", "edges": "0->2;2->1", "kind": "chain"}


@pytest.mark.parametrize(
    ("edges", "message"),
    [
        ([[0, 1], [2, 3]], r"exactly one root \(robot 0\).*\[2\]"),
        ([[0, 1], [0, 2], [1, 2]], r"robot 2 has predecessors \[0, 1\]"),
        ([[0, 1], [1, 2], [2, 1]], r"robot 1 has predecessors|cycle"),
        ([[1, 2], [2, 1]], r"cycle|exactly one root|missing"),
        ([[0, 1], [1, 3]], r"missing ids \[2\]"),
        # an id of 10**12 names the first missing ones, and builds no list of them all
        (
            [[0, 1], [1, 10**12]],
            r"0\.\.1000000000000 with none skipped: missing ids \[2, 3, 4, 5, 6, \.\.\.\]",
        ),
        ([[0, -1]], r"negative ids \[-1\]"),
        ([[0, 0]], r"self-loop 0->0"),
        ([[0, 1], [0, 1]], r"duplicate edge 0->1"),
        ([[1, 0]], r"robot 0 is the leader"),
        ([[0, 1, 2]], r"\[predecessor, follower\]"),
        ([[0, "a"]], r"\[predecessor, follower\]"),
    ],
)
def test_bad_graphs_are_refused_naming_what_is_wrong(edges, message):
    with pytest.raises(InputError, match=message) as e:
        from_edges(edges, "f.yaml")
    assert str(e.value).startswith("f.yaml: formation.edges")


def test_a_cycle_that_keeps_one_predecessor_each_is_named():
    # 0 -> 1 and a separate 2 -> 3 -> 2 loop: every node has at most one predecessor.
    with pytest.raises(InputError, match=r"cycle: (2->3, 3->2|3->2, 2->3)"):
        from_edges([[0, 1], [2, 3], [3, 2]], "f.yaml")


def test_sibling_setpoints_fan_out_and_pass_the_design_check():
    f = from_edges([[0, 1], [0, 2], [0, 3]], "t")
    sps = setpoints(f, 1.5, math.radians(25))
    assert sps[0] is None
    assert [round(math.degrees(s.alpha_d), 6) for s in sps[1:]] == [-25.0, 0.0, 25.0]
    assert sps[2] == Setpoint(1.5, 0.0)
    assert sps[3].rho_d == pytest.approx(1.5 / math.cos(math.radians(25)))
    base = FollowerParams.paper()
    for sp in sps[1:]:
        p = follower_params(base, sp)
        assert check_design(p) == []
        assert p.alpha_d == sp.alpha_d
    assert follower_params(base, sps[2]) is base  # the middle sibling runs the paper's values
    # paper note 28: the outer siblings' k_alpha is lowered to 95 % of their bound (10)
    for sp in (sps[1], sps[3]):
        moved = dataclasses.replace(base, rho_d=sp.rho_d, alpha_d=sp.alpha_d)
        assert base.k_alpha > k_alpha_bound(moved)
        assert follower_params(base, sp).k_alpha == pytest.approx(0.95 * k_alpha_bound(moved))


def _free(x, y):
    return True


@pytest.mark.parametrize("edges", [[[0, 1], [1, 2], [2, 3]], [[0, 1], [0, 2], [0, 3], [2, 4]]])
def test_spawn_satisfies_the_constraints_at_t0(edges):
    f = from_edges(edges, "t")
    p = FollowerParams.paper()
    sps = setpoints(f, p.rho_d, math.radians(25))
    poses = spawn_poses(f, Pose2D(0, 0, 0.4), sps, _free, RADIUS)
    for k in range(1, f.size):
        rel = poses[k].relative(poses[f.predecessor[k]])
        rho, alpha = math.hypot(rel.x, rel.y), math.atan2(rel.y, rel.x)
        assert rho == pytest.approx(sps[k].rho_d, abs=1e-9)
        assert alpha == pytest.approx(sps[k].alpha_d, abs=1e-9)
        assert within_constraints(rho, alpha, p)
        for j in range(k):
            assert math.hypot(poses[j].x - poses[k].x, poses[j].y - poses[k].y) >= 2 * RADIUS


def test_spawn_swings_around_an_obstacle_and_still_faces_its_predecessor():
    f = chain(1)
    sps = setpoints(f, 1.5, 0.4)

    def free(x, y):  # a wall straight behind the leader
        return not (-1.8 < x < -1.2 and abs(y) < 0.5)

    poses = spawn_poses(f, Pose2D(0, 0, 0), sps, free, RADIUS)
    assert free(poses[1].x, poses[1].y)
    rel = poses[1].relative(poses[0])
    assert math.hypot(rel.x, rel.y) == pytest.approx(1.5)
    assert math.atan2(rel.y, rel.x) == pytest.approx(0.0, abs=1e-9)
    assert abs(poses[1].theta) >= math.radians(10) - 1e-9


def test_spawn_with_no_room_says_so():
    f = chain(2)

    def boxed_in(x, y):
        return math.hypot(x, y) < 1.0

    with pytest.raises(InputError, match="no room to spawn robot_1"):
        spawn_poses(f, Pose2D(0, 0, 0), setpoints(f, 1.5, 0.4), boxed_in, RADIUS)
    # Five siblings squeezed 0.1 rad apart: those that overlap swing away, none overlaps.
    fan = from_edges([[0, k] for k in range(1, 6)], "t")
    poses = spawn_poses(fan, Pose2D(0, 0, 0), setpoints(fan, 1.5, 0.1), _free, RADIUS)
    for a in range(6):
        for b in range(a + 1, 6):
            d = math.hypot(poses[a].x - poses[b].x, poses[a].y - poses[b].y)
            assert d >= 2 * RADIUS


def _scenario(**over):
    data = {
        "name": "tree",
        "world": "open",
        "seed": 3,
        "duration_s": 45,
        "mode": "kinematic",
        "leader": {
            "start": {"x": -12.0, "y": 0.0, "yaw_deg": 0},
            "route": [[0.0, 0.0], [6.0, 6.0], [12.0, 6.0]],
        },
        # three abreast fit inside the 35 degree bearing bound only closer than the default
        "formation": {"edges": [[0, 1], [0, 2], [0, 3]], "sibling_spread_deg": 30},
        "controller": {"preset": "paper"},
        "sensors": {"lidar": {"range_max": 8.0}},
    }
    data.update(over)
    return scenario_from_mapping(data, None)


def test_spawn_is_checked_against_the_world():
    sc = _scenario(leader={"start": {"x": -19.5, "y": 0.0, "yaw_deg": 0}, "route": [[0, 0]]})
    with pytest.raises(InputError, match="no room to spawn robot_"):
        Simulation(sc, RunOptions(sensors=False))


def test_tree_of_one_leader_and_three_followers_runs_without_collisions():
    sc = _scenario()
    result = run(sc, RunOptions())
    assert result.collisions == ()
    final = result.final_states
    start = sc.leader.start
    assert math.hypot(final[0].pose.x - start.x, final[0].pose.y - start.y) > 12.0
    for k in (1, 2, 3):
        rel = final[k].pose.relative(final[0].pose)
        rho, alpha = math.hypot(rel.x, rel.y), math.atan2(rel.y, rel.x)
        assert within_constraints(rho, alpha, sc.controller), (k, rho, alpha)
    # The siblings keep apart: no two closer than two footprint radii (0.71 m).
    for a in (1, 2, 3):
        for b in range(a + 1, 4):
            pa, pb = final[a].pose, final[b].pose
            assert math.hypot(pa.x - pb.x, pa.y - pb.y) > 0.71


def test_two_siblings_at_the_default_spread_do_not_avoid_each_other(tmp_path):
    """Siblings sense each other as obstacles (there is no communication): at the default
    spread two of them stand farther apart than rho_o_sen, so on open floor, through the
    route's bend too, neither enters an obstacle region nor stops (at 25 degrees both were in
    one on nearly every tick, and stopped now and then)."""
    sc = _scenario(formation={"edges": [[0, 1], [0, 2]]}, duration_s=40)
    out = tmp_path / "fan.mcap"
    assert run(sc, RunOptions(out=out)).collisions == ()
    log = Run(out)
    for robot in ("robot_1", "robot_2"):
        s = follower_series(log, robot)
        after = s.ctrl_t > 3.0  # past the start, where the leader pulls away
        assert set(s.region[after]) == {"none"}, (robot, set(s.region[after]))
        assert (s.cmd_v[s.cmd_t > 3.0] > 0.05).all(), robot
        assert s.rho_o[after][np.isfinite(s.rho_o[after])].min() > sc.controller.rho_o_sen


def test_followers_flag_overrides_the_chain_length(tmp_path):
    out = tmp_path / "x.mcap"
    cmd = [
        sys.executable,
        "-m",
        "snakeform.cli",
        "run",
        "scenarios/open_square.yaml",
        "--followers",
        "3",
        "--duration",
        "1",
        "--mode",
        "kinematic",
        "--out",
        str(out),
        "--no-progress",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    assert "4 robots (1 leader, 3 followers)" in res.stdout


def test_spawn_backtracks_when_a_later_follower_is_cornered():
    """A pocket 1.6 m wide and 2.4 m deep behind the leader: robot_1 fits straight behind it, but
    then robot_2 has no spot within 90 degrees. The search swings robot_1 instead."""

    def pocket(x, y):
        return x > -2.4 and abs(y) < 0.8

    f = chain(2)
    sps = setpoints(f, 1.5, 0.4)
    # With robot_1 straight behind, at (-1.5, 0), no swing within 90 degrees fits robot_2.
    for deg in range(-90, 91, 10):
        h = math.radians(deg)
        assert not pocket(-1.5 - 1.5 * math.cos(h), -1.5 * math.sin(h))
    poses = spawn_poses(f, Pose2D(0, 0, 0), sps, pocket, RADIUS)
    assert abs(poses[1].theta) >= math.radians(10) - 1e-9  # robot_1 moved off the straight spot
    for k in (1, 2):
        assert pocket(poses[k].x, poses[k].y)
        rel = poses[k].relative(poses[k - 1])
        assert math.hypot(rel.x, rel.y) == pytest.approx(1.5)
        assert math.atan2(rel.y, rel.x) == pytest.approx(0.0, abs=1e-9)
    assert math.hypot(poses[2].x - poses[0].x, poses[2].y - poses[0].y) >= 2 * RADIUS


def test_spawn_needs_a_line_of_sight_to_the_predecessor():
    f = chain(1)
    sps = setpoints(f, 1.5, 0.4)

    def sees(viewer, target, others):  # blind within 0.5 m of the leader's axis
        return abs(viewer.y) > 0.5

    poses = spawn_poses(f, Pose2D(0, 0, 0), sps, _free, RADIUS, sees=sees)
    assert abs(poses[1].y) > 0.5
    rel = poses[1].relative(poses[0])
    assert math.atan2(rel.y, rel.x) == pytest.approx(0.0, abs=1e-9)  # still facing it
    with pytest.raises(InputError, match="from which its camera sees robot_0.*line of sight"):
        spawn_poses(f, Pose2D(0, 0, 0), sps, _free, RADIUS, sees=lambda v, t, o: False)


def test_spawn_keeps_the_sight_of_followers_already_placed():
    """Two siblings of robot_0, the second one's straight spot in robot_1's line of sight:
    it must go elsewhere."""
    fan = from_edges([[0, 1], [0, 2]], "t")
    sps = (None, Setpoint(3.0, 0.0), Setpoint(1.5, 0.0))

    def sees(viewer, target, others):  # blocked by a robot within 0.3 m of the line
        dx, dy = target.x - viewer.x, target.y - viewer.y
        for q in others:
            u = max(
                0.0, min(1.0, ((q.x - viewer.x) * dx + (q.y - viewer.y) * dy) / (dx**2 + dy**2))
            )
            if math.hypot(viewer.x + u * dx - q.x, viewer.y + u * dy - q.y) < 0.3:
                return False
        return True

    unchecked = spawn_poses(fan, Pose2D(0, 0, 0), sps, _free, RADIUS)
    assert unchecked[1] == Pose2D(-3.0, 0.0, 0.0) and unchecked[2] == Pose2D(-1.5, 0.0, 0.0)
    assert not sees(unchecked[1], unchecked[0], [unchecked[2]])
    poses = spawn_poses(fan, Pose2D(0, 0, 0), sps, _free, RADIUS, sees=sees)
    assert sees(poses[1], poses[0], [poses[2]]) and sees(poses[2], poses[0], [poses[1]])
    # The least sharp way out: no swing sharper than 10 degrees.
    assert max(abs(p.theta) for p in poses[1:]) == pytest.approx(math.radians(10))


PILLAR_WORLD = {
    "name": "pillar",
    "floor": {"size": [30, 30]},
    # Between the leader at the origin and the spot 1.5 m straight behind it.
    "cylinders": [{"center": [-0.75, 0.0], "radius": 0.15, "height": 1.0}],
}


def test_the_spawn_sight_check_agrees_with_the_camera(make_world, make_scenario):
    """Straight behind the leader, a pillar hides it. The spawn swings robot_1 to where the real
    (ray-cast) camera sees robot_0, and the camera does report the straight spot occluded."""
    world = make_world(PILLAR_WORLD)
    sc = make_scenario(world=str(world), sensors={"camera": {"noise": False}})
    sim = Simulation(sc, RunOptions())
    try:
        spawn = sim.spawn[1]
        assert abs(spawn.theta) >= math.radians(10) - 1e-9
        cam, leader = sim.cameras[1], sim.robots[0]
        states = sim.read_states()
        frame = cam.frame(states[1], states[0], leader.body_id, leader.geometry, chain_bad=False)
        assert frame.visible, frame.reason
        behind = RobotState(Pose2D(-1.5, 0.0, 0.0), Twist(0.0, 0.0))
        sim.robots[1]._teleport(behind.pose)
        frame = cam.frame(behind, states[0], leader.body_id, leader.geometry, chain_bad=False)
        assert frame.reason.value == "occluded"
    finally:
        sim.close()


def test_followers_spawn_outside_the_safe_region(make_world, make_scenario):
    """A post 0.4 m beside the spot straight behind the leader: the footprint fits there, but
    the follower would start in Algorithm 1's safe region (rho_o < rho_o_safe = 0.5 m), stopped
    and turning away from its leader. It is placed farther off, where its first tick tracks."""
    world = make_world(
        {
            "name": "post",
            "floor": {"size": [30, 30]},
            "cylinders": [{"center": [-1.5, 0.5], "radius": 0.1, "height": 1.0}],
        }
    )
    sc = make_scenario(world=str(world))
    geo = sc.world.geometry
    assert 0.36 < geo.clearance(-1.5, 0.0) < sc.controller.rho_o_safe
    sim = Simulation(sc, RunOptions())
    try:
        spawn = sim.spawn[1]
        assert geo.clearance(spawn.x, spawn.y) > sc.controller.rho_o_safe
        states = sim.read_states()
        outputs = sim.decide(states, *sim.sense(states)).followers
        assert outputs[1].debug.region.value in ("none", "tf", "tb")
        assert outputs[1].debug.state.value == "tracking"
    finally:
        sim.close()


def test_followers_do_not_spawn_on_the_route_the_leader_is_about_to_drive(make_scenario):
    """The leader faces east but its route goes west, over the spot straight behind it. The
    follower is placed more than rho_o_sen (0.9 m) off that route, the smallest such swing."""
    sc = make_scenario(leader={"start": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}, "route": [[-8, 0]]})
    sim = Simulation(sc, RunOptions(sensors=False))
    try:
        spawn = sim.spawn[1]
    finally:
        sim.close()
    assert abs(spawn.y) > sc.controller.rho_o_sen
    assert abs(spawn.theta) == pytest.approx(math.radians(40.0))
    assert math.hypot(spawn.x, spawn.y) == pytest.approx(1.5)


def test_a_long_chain_in_clutter_is_placed_without_coiling_or_refused():
    """The corridor's third leg: ten followers bend back around two corners, every follower
    more than rho_d from each robot ahead of its predecessor (no coil), each seeing its
    predecessor. From the paper's start in the cluttered room ten do not fit without coiling,
    and the run is refused, naming the follower that has no place."""
    over = {
        "formation.followers": 10,
        "mode": "kinematic",
        "leader.start": {"x": -1.0, "y": 0.0, "yaw_deg": 0.0},
        "leader.route": [[4.0, 0.0], [4.0, 6.0], [12.5, 6.0]],
    }
    sc = load_scenario("scenarios/corridor.yaml", over)
    sim = Simulation(sc, RunOptions(sensors=False))
    try:
        poses = sim.spawn
    finally:
        sim.close()
    assert max(abs(p.theta) for p in poses) >= math.radians(80)  # really bent
    # ... gently: the 90 degrees are spread so that no link bends more than 30 degrees
    # (the first placement found with swings up to 90 degrees bent one by 70).
    bends = [abs(wrap_angle(poses[k].theta - poses[k - 1].theta)) for k in range(1, 11)]
    assert max(bends) == pytest.approx(math.radians(30))
    for k in range(3, 11):
        for a in range(k - 1):
            assert math.hypot(poses[k].x - poses[a].x, poses[k].y - poses[a].y) >= 1.5 - 1e-9
    with pytest.raises(InputError, match="no room to spawn robot_9 .*coil the chain"):
        Simulation(
            load_scenario("scenarios/paper_two_rooms.yaml", {"formation.followers": 10}),
            RunOptions(sensors=False),
        )
    # scenarios/two_rooms_door.yaml is where the ten go instead: 5.1 m before the door.
    sim = Simulation(load_scenario("scenarios/two_rooms_door.yaml"), RunOptions(sensors=False))
    try:
        poses = sim.spawn
    finally:
        sim.close()
    assert len(poses) == 11
    for k in range(3, 11):
        for a in range(k - 1):
            assert math.hypot(poses[k].x - poses[a].x, poses[k].y - poses[a].y) >= 1.5 - 1e-9
