"""The follower's controller in the simulator (issue 4): tests that fail if a law is wrong.

Every test runs a real simulation through :class:`snakeform.sim.Simulation`, driving its phases
tick by tick exactly as :func:`snakeform.sim.run` does, and judges the follower by ground truth
(the robots' true poses), never by what the follower believes:

- Theorem 1 on 20 seeded leader trajectories, with exact and with noisy camera measurements;
- Algorithm 1 with an obstacle in the follower's way, in both drive modes;
- the leader-loss strategy (Algorithm 2) with the camera blinded for 3 s and for 8 s;
- every recovery policy with the leader invisible for the rest of the run;
- the design check at scenario level, and robustness to bursty camera dropouts.

Scenarios are built in code by the ``make_scenario`` and ``make_world`` fixtures (conftest.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

import snakeform.agents.follower as follower_module
from snakeform.agents.avoidance import Region
from snakeform.agents.follower import EventKind, FollowerEvent, LossContext
from snakeform.agents.params import FollowerParams, ultimate_bounds, within_constraints
from snakeform.config import Scenario
from snakeform.errors import InputError
from snakeform.robots.pioneer3at import DriveParams
from snakeform.sensors.camera import CameraConfig
from snakeform.sim import RunOptions, Simulation
from snakeform.tick import Contact
from snakeform.types import Pose2D, Twist, wrap_angle

P = FollowerParams.paper()
RHO_LO, RHO_HI, ALPHA_LO, ALPHA_HI = ultimate_bounds(P)
DT = 0.03  # the scenarios' control period, s
FRAME = 1.0 / CameraConfig().rate_hz  # camera frame period, s
K = EventKind
# The paper's loss handling: paper notes 45-49 off, a loss on the first missed frame (note 16).
PAPER_LOSS = {"fixes": [], "loss_debounce": 1}


# --------------------------------------------------------------------------------------------
# Running a scenario and recording ground truth.
# --------------------------------------------------------------------------------------------


@dataclass
class Trace:
    """One run, tick by tick (index i is the tick at t[i] s, before the physics advances).

    pose[i, k]: robot k's true (x, y, theta) in ``world`` (m, rad). rho, alpha: the paper's (2)
    between robot 1 and robot 0 from those true poses (m, rad). raw[i, k]: robot k's raw
    command (v m/s, omega rad/s). state, phase, region: follower 1's state, recovery phase and
    Algorithm 1 region at the end of the tick. seen[i]: a camera frame saw the leader this
    tick. events: (tick, event) of follower 1. losses: tick -> the loss context frozen that tick.
    clearance[i, k]: true distance (m) from robot k's centre to the nearest obstacle surface.
    """

    t: np.ndarray
    pose: np.ndarray
    raw: np.ndarray
    rho: np.ndarray
    alpha: np.ndarray
    state: list[str]
    phase: list[str | None]
    region: list[str]
    seen: np.ndarray
    events: list[tuple[int, FollowerEvent]]
    losses: dict[int, LossContext]
    contacts: list[Contact]
    clearance: np.ndarray

    def ticks_of(self, kind: EventKind) -> list[int]:
        return [i for i, e in self.events if e.kind is kind]

    def last_seen_before(self, i: int) -> int:
        """The last tick before tick i with a usable camera frame."""
        return int(np.flatnonzero(self.seen[:i])[-1])


def true_rho_alpha(follower: Pose2D, leader: Pose2D) -> tuple[float, float]:
    """(2) from true poses: the distance (m) and the leader's bearing in the follower's
    base_link (rad)."""
    rel = follower.relative(leader)
    return math.hypot(rel.x, rel.y), math.atan2(rel.y, rel.x)


def simulate(scenario: Scenario, hold_until_s: float = 0.0) -> Trace:
    """Run the scenario to its duration. Until hold_until_s (s) the follower's command is
    replaced by a stop, so that it starts from the error the leader opens meanwhile; its
    controller still runs, sees and remembers."""
    sim = Simulation(scenario, RunOptions())
    geo = scenario.world.geometry
    n = sim.ticks
    per_tick = ("t", "pose", "raw", "rho", "alpha", "state", "phase", "region", "seen")
    cols: dict[str, list] = {k: [] for k in (*per_tick, "clearance")}
    events: list[tuple[int, FollowerEvent]] = []
    losses: dict[int, LossContext] = {}
    contacts: list[Contact] = []
    try:
        for i in range(n):
            t = sim.session.time_s
            states = sim.read_states()
            scans, detections, odoms = sim.sense(states)
            raw, outputs, _ = sim.decide(states, scans, detections, odoms)
            if t < hold_until_s:
                raw[1] = Twist(0.0, 0.0)
            sim.actuate(raw)
            contacts.extend(sim.contacts())
            out = outputs[1]
            events.extend((i, e) for e in out.events)
            if any(e.kind is K.LEADER_LOST for e in out.events):
                losses[i] = out.memory.loss
            poses = [s.pose for s in states]
            rho, alpha = true_rho_alpha(poses[1], poses[0])
            det = detections.get(1)
            cols["t"].append(t)
            cols["pose"].append([(p.x, p.y, p.theta) for p in poses])
            cols["raw"].append([(c.v, c.omega) for c in raw])
            cols["rho"].append(rho)
            cols["alpha"].append(alpha)
            cols["state"].append(out.debug.state.value)
            cols["phase"].append(out.debug.recovery_phase)
            cols["region"].append(out.debug.region.value)
            cols["seen"].append(det is not None and det.visible)
            cols["clearance"].append(geo.clearance_many(np.array([(p.x, p.y) for p in poses])))
            sim.advance()
    finally:
        sim.close()
    return Trace(
        t=np.array(cols["t"]),
        pose=np.array(cols["pose"]),
        raw=np.array(cols["raw"]),
        rho=np.array(cols["rho"]),
        alpha=np.array(cols["alpha"]),
        state=cols["state"],
        phase=cols["phase"],
        region=cols["region"],
        seen=np.array(cols["seen"]),
        events=events,
        losses=losses,
        contacts=contacts,
        clearance=np.array(cols["clearance"]),
    )


def inside_ultimate(tr: Trace, rho_tol: float = 0.0, alpha_tol: float = 0.0) -> np.ndarray:
    return (
        (tr.rho > RHO_LO - rho_tol)
        & (tr.rho < RHO_HI + rho_tol)
        & (tr.alpha > ALPHA_LO - alpha_tol)
        & (tr.alpha < ALPHA_HI + alpha_tol)
    )


def inside_4(tr: Trace) -> np.ndarray:
    return np.array([within_constraints(r, a, P) for r, a in zip(tr.rho, tr.alpha, strict=True)])


def assert_every_loss_recovered(tr: Trace) -> None:
    """Each leader_lost is followed by a leader_reacquired before the next loss, the run ends
    tracking, and the follower never gave up."""
    kinds = [e.kind for _, e in tr.events if e.kind in (K.LEADER_LOST, K.LEADER_REACQUIRED)]
    assert kinds == [K.LEADER_LOST, K.LEADER_REACQUIRED] * (len(kinds) // 2)
    assert not tr.ticks_of(K.GAVE_UP)
    assert tr.state[-1] == "tracking"


# --------------------------------------------------------------------------------------------
# Theorem 1.
# --------------------------------------------------------------------------------------------

SEEDS = range(20)
THEOREM_DURATION_S = 45.0
TRANSIENT_S = 20.0  # s after the release: the ultimate sets must be entered by then
FLOOR_HALF = 15.0  # m: waypoints stay this far inside the open world's 20 m half-width


def seeded_route(rng: np.random.Generator) -> tuple[float, list[list[float]], float]:
    """A leader route from the origin: (start yaw, waypoints, hold time).

    Ten legs of 3 to 6 m, each turning left or right by 30 to 120 degrees (a leg that would
    leave the central 30 x 30 m turns back towards the origin). The first leg starts up to
    0.6 rad off the start yaw, so the leader also opens a bearing error while the follower is
    held still for the hold time (1 to 4 s); the leader's own pure pursuit bounds its commands
    by v_L_bar = 0.3 m/s and omega_L_bar = 2 rad/s.
    """
    yaw = float(rng.uniform(-math.pi, math.pi))
    heading = yaw + float(rng.uniform(-0.6, 0.6))
    x = y = 0.0
    points = []
    for _ in range(10):
        length = float(rng.uniform(3.0, 6.0))
        nx, ny = x + length * math.cos(heading), y + length * math.sin(heading)
        if abs(nx) > FLOOR_HALF or abs(ny) > FLOOR_HALF:
            heading = math.atan2(-y, -x) + float(rng.uniform(-0.5, 0.5))
            nx, ny = x + length * math.cos(heading), y + length * math.sin(heading)
        points.append([round(nx, 3), round(ny, 3)])
        x, y = nx, ny
        turn = float(rng.uniform(math.radians(30.0), math.radians(120.0)))
        heading += turn if rng.random() < 0.5 else -turn
    return yaw, points, float(rng.uniform(1.0, 4.0))


def theorem_run(make_scenario, seed: int, camera: dict) -> tuple[Trace, float]:
    yaw, route, hold = seeded_route(np.random.default_rng(1000 + seed))
    scenario = make_scenario(
        seed=seed,
        duration_s=THEOREM_DURATION_S,
        leader={"start": {"x": 0.0, "y": 0.0, "yaw_deg": math.degrees(yaw)}, "route": route},
        sensors={"camera": camera},
    )
    return simulate(scenario, hold_until_s=hold), hold


def filtered_noise(sigma: float, gain: float, k: float = 4.0) -> float:
    """k standard deviations of the error that white measurement noise of sigma leaves in a
    first-order loop x' = -gain (x + noise) sampled every DT: sigma sqrt(g dt / (2 - g dt))."""
    gd = gain * DT
    return k * sigma * math.sqrt(gd / (2.0 - gd))


def noise_tolerances(camera: CameraConfig) -> tuple[float, float]:
    """(rho_tol m, alpha_tol rad): how far camera noise alone may carry the true rho and alpha
    past the ultimate sets, for the paper's parameters.

    Theorem 1 assumes exact measurements. With noise, the law (9) acts on the measured values,
    so the true error sits where the loop puts the measured one plus the noise the loop lets
    through. Linearising (9) at the outer edge of each set gives the loop gains: for alpha,
    k_alpha B' + (v_L_bar / rho) sech^2(v_L_bar gB / (rho delta_alpha)) v_L_bar B' /
    (rho delta_alpha), at rho = rho_lo where it is largest (about 3.8 /s); for rho, k_rho B' +
    v_L_bar sech^2(v_L_bar gB / delta_rho) v_L_bar B' / delta_rho (about 0.07 /s, so almost
    all depth noise is filtered out). The bearing noise (0.3 deg) and the depth noise at rho_hi
    then give 4 sigma tolerances of about 0.005 rad and 0.0006 m.
    """
    b_alpha = 2.0 * P.beta_alpha / (P.alpha_max - P.alpha_d) ** 2
    g_alpha_edge = b_alpha * (ALPHA_HI - P.alpha_d)
    arg = P.v_leader_max * g_alpha_edge / (RHO_LO * P.delta_alpha)
    gain_alpha = P.k_alpha * b_alpha + (P.v_leader_max / RHO_LO) * (
        1.0 - math.tanh(arg) ** 2
    ) * P.v_leader_max * b_alpha / (RHO_LO * P.delta_alpha)
    b_rho = 2.0 * P.beta_rho / (P.rho_max - P.rho_d) ** 2
    arg = P.v_leader_max * b_rho * (RHO_HI - P.rho_d) / P.delta_rho
    gain_rho = (
        P.k_rho * b_rho
        + P.v_leader_max * (1.0 - math.tanh(arg) ** 2) * P.v_leader_max * b_rho / P.delta_rho
    )
    return (
        filtered_noise(camera.depth_sigma(RHO_HI), gain_rho),
        filtered_noise(camera.bearing_sigma, gain_alpha),
    )


def check_theorem_1(tr: Trace, hold: float, rho_tol: float, alpha_tol: float) -> None:
    # Item 2: the constraints (4) hold throughout, the held start included.
    assert inside_4(tr).all()
    # The follower tracked throughout: the law (9) is what is being judged.
    assert set(tr.state) == {"tracking"}
    released = tr.t >= hold
    # A real transient: while the follower was held the leader opened at least 0.2 m.
    assert tr.rho[np.argmax(released)] > P.rho_d + 0.2
    # Item 1: the ultimate sets are entered within the transient and never left after.
    inside = inside_ultimate(tr, rho_tol, alpha_tol)
    entry = int(np.argmax(inside & released))
    assert inside[entry] and tr.t[entry] - hold <= TRANSIENT_S
    assert inside[entry:].all(), (
        f"left the ultimate sets at t = {tr.t[entry + np.argmin(inside[entry:])]:.2f} s"
    )
    assert tr.t[-1] - tr.t[entry] >= THEOREM_DURATION_S - 5.0 - TRANSIENT_S  # stayed >= 20 s
    # Item 3: the raw commands of (9) respect the input bounds (6) without saturation.
    raw = tr.raw[released, 1]
    assert np.abs(raw[:, 0]).max() <= P.v_max and np.abs(raw[:, 1]).max() <= P.omega_max


@pytest.mark.parametrize("seed", SEEDS)
def test_theorem_1_with_exact_measurements(make_scenario, seed):
    """The theorem's own hypotheses (exact rho and alpha): no tolerance at all. What remains of
    the simulator, 30 Hz frames held over 33.3 Hz ticks, does not break the bounds."""
    tr, hold = theorem_run(make_scenario, seed, {"noise": False})
    check_theorem_1(tr, hold, 0.0, 0.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_theorem_1_with_camera_noise(make_scenario, seed):
    """With the stereo camera's noise the ultimate sets hold up to the noise the loop lets
    through (see noise_tolerances). When the leader moves across the line of sight at full
    speed, alpha's decay rate at the edge of its set is only about 0.002 rad/s, so a bearing
    noise of 0.3 degrees can carry alpha a fraction of a milliradian past the edge (seen with
    other seeds during development)."""
    tr, hold = theorem_run(make_scenario, seed, {})
    rho_tol, alpha_tol = noise_tolerances(CameraConfig())
    check_theorem_1(tr, hold, rho_tol, alpha_tol)


def test_noise_tolerances_are_small_against_the_sets():
    """The tolerances widen the ultimate sets by about 10 % in alpha and 0.1 % in rho."""
    rho_tol, alpha_tol = noise_tolerances(CameraConfig())
    assert 0.0 < rho_tol < 0.002 * (RHO_HI - RHO_LO)
    assert 0.0 < alpha_tol < 0.06 * (ALPHA_HI - ALPHA_LO)
    assert noise_tolerances(CameraConfig(bearing_sigma=0.0, sigma_disparity=0.0)) == (0.0, 0.0)


# --------------------------------------------------------------------------------------------
# Algorithm 1.
# --------------------------------------------------------------------------------------------

# The leader turns a 117 degree corner at the origin and stops 3.6 m further on. The follower,
# heading for the leader, cuts the corner right through this cylinder (its surface is about
# 0.45 m from the leader's own path). Turning away from it the follower loses sight of the
# leader, and the straight path to the last detection passes the cylinder too, so Algorithm 1
# wraps both tracking and path following.
CYLINDER = {"center": [-1.25, 0.8], "radius": 0.3, "height": 0.8}
CORNER_ROUTE = [[0.0, 0.0], [-1.6, 3.2]]
# Every tick (Algorithm 1 acts on each period's scan), 0.75 degree beams, 3 m range.
AVOID_LIDAR = {"beams": 361, "range_max": 3.0, "scan_every_tick": True, "num_threads": 1}


def stopping_distance(mode: str, drive: DriveParams, v: float) -> float:
    """How far past the point where Algorithm 1 orders v = 0 the follower's centre may still
    travel from speed v (m/s), m. The obstacle is measured once per control period, so one
    period of travel at v always counts; in the dynamic mode the drive's ramp then brakes at
    accel_max, adding v^2 / (2 accel_max). The kinematic mode stops dead."""
    travel = v * DT
    if mode == "dynamic":
        return travel + v**2 / (2.0 * drive.accel_max)
    return travel


def corner_scenario(make_scenario, make_world, mode: str, duration_s: float = 35.0):
    world = make_world({"name": "corner", "floor": {"size": [40, 40]}, "cylinders": [CYLINDER]})
    return make_scenario(
        world=str(world),
        mode=mode,
        seed=3,
        duration_s=duration_s,
        leader={"start": {"x": -2.5, "y": 0.0, "yaw_deg": 0.0}, "route": CORNER_ROUTE},
        sensors={"lidar": AVOID_LIDAR},
    )


def test_the_obstacle_is_in_the_followers_way(make_scenario, make_world, monkeypatch):
    """Without Algorithm 1 the follower drives into the cylinder: the test below is not vacuous."""
    monkeypatch.setattr(
        follower_module, "arbitrate", lambda nominal, rho_o, alpha_o, p, *_: (nominal, Region.NONE)
    )
    tr = simulate(corner_scenario(make_scenario, make_world, "kinematic", duration_s=25.0))
    assert any(c.robot == 1 and c.other == "cylinders[0]" for c in tr.contacts)
    assert tr.clearance[:, 1].min() < 0.05


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_algorithm_1_keeps_the_clearance_and_tracking_resumes(make_scenario, make_world, mode):
    # 40 s: in dynamic mode, with the gyro's heading (paper note 76), the look-back turns to the
    # last seen position itself, where the leader no longer is, and the follower finds it in
    # the approach at 28.8 s (at 19.2 s with the wheels' heading); inside from 30.5 s.
    scenario = corner_scenario(make_scenario, make_world, mode, duration_s=40.0)
    tr = simulate(scenario)
    clearance = tr.clearance[:, 1]
    # From the fastest the follower drove (about 0.3 m/s; v_F_bar's 0.7 m/s would allow the
    # dynamic body 25 cm, more than its nose's 0.254 m from the centre: no bound at all).
    v = float(np.abs(tr.raw[:, 1, 0]).max())
    assert 0.0 < v <= P.v_max
    assert clearance.min() >= P.rho_o_safe - stopping_distance(mode, scenario.drive, v)
    assert not tr.contacts  # neither robot touched anything
    # The avoidance was engaged: the follower came inside rho_o_sen and Algorithm 1 stopped it
    # and turned it away (front safe region) at least once, on every SF tick.
    assert clearance.min() < P.rho_o_sen and "sf" in tr.region and "tf" in tr.region
    sf = np.array([r == "sf" for r in tr.region])
    assert (tr.raw[sf, 1, 0] == 0.0).all() and (tr.raw[sf, 1, 1] != 0.0).all()
    # It goes on tracking: the cylinder hides the leader at least once, every loss is
    # recovered, and rho and alpha are back in the ultimate sets for the last 5 s.
    assert tr.ticks_of(K.LEADER_LOST)
    assert_every_loss_recovered(tr)
    last = tr.t >= tr.t[-1] - 5.0
    assert inside_ultimate(tr)[last].all()


# --------------------------------------------------------------------------------------------
# Leader loss (Algorithm 2) with the camera blinded.
# --------------------------------------------------------------------------------------------


# The leader-loss scenarios are turned by TURNED about the origin, and the leader starts facing
# START_OFFSET to the left of its route, so that it first turns in place and the follower,
# spawned behind it, has to swing round too: world, the follower's odom and {T} are then all
# rotated from one another, and a frame mix-up cannot pass unseen.
TURNED = math.radians(130.0)
START_OFFSET = math.radians(70.0)


def turned_leader(route: list[list[float]]) -> dict:
    """A leader at the origin on the route (given as if it started along +x) turned by TURNED,
    facing START_OFFSET left of it."""
    c, s = math.cos(TURNED), math.sin(TURNED)
    return {
        "start": {"x": 0.0, "y": 0.0, "yaw_deg": math.degrees(TURNED + START_OFFSET)},
        "route": [[c * x - s * y, s * x + c * y] for x, y in route],
    }


def world_of(loss: LossContext, pose_at_loss: np.ndarray) -> tuple[float, float]:
    """The follower's goal (in {T}) placed in ``world`` through its true pose at the loss."""
    frame = Pose2D(*pose_at_loss)
    g = frame.compose(Pose2D(loss.goal.x, loss.goal.y, 0.0))
    return g.x, g.y


def single_loss(tr: Trace, t_start: float, frames: int = 1) -> tuple[int, int]:
    """(tick of the loss, tick of the last frame seen before it); exactly one loss, declared by
    the frames-th blinded frame (the debounce)."""
    (i_loss,) = tr.ticks_of(K.LEADER_LOST)
    assert t_start + (frames - 1) * FRAME <= tr.t[i_loss] < t_start + frames * FRAME + DT
    return i_loss, tr.last_seen_before(i_loss)


def test_three_second_blinding(make_scenario):
    """The leader drives straight, the camera goes blind for 3 s, and meanwhile the leader
    reaches a 46 degree corner and begins to turn (20 degrees by the end). The follower drives
    along the straight path to the last seen point using odometry only; at v_follow = 0.3 m/s
    the 1.7 m path takes about 6 s, so when the camera returns it is still on its way, and it
    reacquires the leader at once."""
    t0, t1 = 15.0, 18.0
    scenario = make_scenario(
        duration_s=35.0,
        leader=turned_leader([[5.0, 0.0], [5.0 + 8.0 * math.cos(0.8), 8.0 * math.sin(0.8)]]),
        sensors={"camera": {"blackouts": [[t0, t1]]}},
        follower=PAPER_LOSS,
    )
    tr = simulate(scenario)
    i_loss, i_seen = single_loss(tr, t0)
    last_seen = tr.pose[i_seen, 0, :2]  # the leader's true position at the last detection
    start = tr.pose[i_loss, 1, :2]
    # The goal the follower planned is where the leader really was (camera noise: mm).
    goal = world_of(tr.losses[i_loss], tr.pose[i_loss, 1])
    assert math.dist(goal, last_seen) < 0.05
    assert tr.ticks_of(K.PATH_FOLLOWING_START) == [i_loss + 1]
    # While blind: on the true segment from the loss position to the last seen point, and
    # moving along it at v_follow.
    u = (last_seen - start) / np.linalg.norm(last_seen - start)
    blind = (tr.t >= tr.t[i_loss]) & (tr.t < t1)
    rel = tr.pose[blind, 1, :2] - start
    cross = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    assert cross.max() < 0.03
    along = rel[-1] @ u
    assert along == pytest.approx(P.v_follow * (t1 - tr.t[i_loss]), abs=0.05)
    assert set(np.array(tr.state)[blind]) <= {"lost", "path_following"}
    # Reacquired with the first frame after the blinding, tracking from then on.
    (i_back,) = tr.ticks_of(K.LEADER_REACQUIRED)
    assert t1 <= tr.t[i_back] < t1 + FRAME + DT
    assert set(tr.state[i_back:]) == {"tracking"}
    # The follower passes within 0.2 m of the last seen point (true positions).
    after = tr.pose[i_loss:, 1, :2]
    assert np.linalg.norm(after - last_seen, axis=1).min() < 0.2
    # And rho, alpha return into the ultimate sets and stay there.
    inside = inside_ultimate(tr)
    back = i_back + int(np.argmax(inside[i_back:]))
    assert tr.t[back] - t1 < 10.0 and inside[back:].all()


def test_long_blinding_with_the_standoff_stops_rho_d_short(make_scenario):
    """The same blinding with the fixes on (paper note 45): the path ends rho_d short of the
    leader's true position at the last detection, and the recovery then looks back and drives
    on to that position (paper note 46) until the camera returns."""
    t0, t1 = 10.0, 18.0
    scenario = make_scenario(
        duration_s=24.0,
        leader=turned_leader([[12.0, 0.0], [12.0 + 8.0 * math.cos(0.6), 8.0 * math.sin(0.6)]]),
        sensors={"camera": {"blackouts": [[t0, t1]]}},
    )
    tr = simulate(scenario)
    i_loss, i_seen = single_loss(tr, t0, scenario.follower.loss_debounce)
    (i_end,) = tr.ticks_of(K.PATH_FOLLOWING_END)
    gap = math.dist(tr.pose[i_end, 1, :2], tr.pose[i_seen, 0, :2])
    assert gap == pytest.approx(P.rho_d, abs=0.2)
    assert "approach" in set(np.array(tr.phase, dtype=object)[i_end:])
    (i_back,) = tr.ticks_of(K.LEADER_REACQUIRED)
    assert t1 <= tr.t[i_back] < t1 + FRAME + DT


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_long_blinding_reaches_the_last_seen_point(make_scenario, mode):
    """Blind for 8 s while the leader drives straight on: the follower has time to reach the end
    of its path. There its true position is within 0.2 m of the leader's true position at the
    last detection, although it steered by wheel odometry alone (with the real skid-steer slip
    in the dynamic mode). The leader, 2.4 m ahead by then, is reacquired as the camera returns."""
    t0, t1 = 10.0, 18.0
    scenario = make_scenario(
        mode=mode,
        duration_s=24.0,
        leader=turned_leader([[12.0, 0.0], [12.0 + 8.0 * math.cos(0.6), 8.0 * math.sin(0.6)]]),
        sensors={"camera": {"blackouts": [[t0, t1]]}},
        follower=PAPER_LOSS,
    )
    tr = simulate(scenario)
    i_loss, i_seen = single_loss(tr, t0, scenario.follower.loss_debounce)
    (i_end,) = tr.ticks_of(K.PATH_FOLLOWING_END)
    assert tr.t[i_end] < t1
    assert math.dist(tr.pose[i_end, 1, :2], tr.pose[i_seen, 0, :2]) < 0.2
    (i_back,) = tr.ticks_of(K.LEADER_REACQUIRED)
    assert t1 <= tr.t[i_back] < t1 + FRAME + DT
    assert set(tr.state[i_back:]) == {"tracking"}


# --------------------------------------------------------------------------------------------
# Recovery policies.
# --------------------------------------------------------------------------------------------

# The leader turns 46 degrees left 5 m along its route (turned as in turned_leader); the camera
# goes blind for good at 19 s, in the turn, so that the leader's last heading differs from the
# follower's path heading by about 22 degrees. Camera noise is off so that the last heading is
# known exactly; the odometry keeps its noise and drift.
POLICY_ROUTE = [[5.0, 0.0], [5.0 + 8.0 * math.cos(0.8), 8.0 * math.sin(0.8)]]
BLIND_FROM = 19.0


@dataclass
class Lost:
    trace: Trace
    i_loss: int
    last_pos: np.ndarray  # the leader's true position at the last detection, world, m
    last_heading: float  # and its true heading, world, rad
    tol: float  # rad: heading tolerance of a recovery turn


def lose_for_good(make_scenario, policy: str) -> Lost:
    scenario = make_scenario(
        duration_s=40.0,
        recovery=policy,
        leader=turned_leader(POLICY_ROUTE),
        sensors={"camera": {"noise": False, "blackouts": [[BLIND_FROM, 1000.0]]}},
        follower=PAPER_LOSS,
    )
    tr = simulate(scenario)
    i_loss, i_seen = single_loss(tr, BLIND_FROM)
    heading = float(tr.pose[i_seen, 0, 2])
    # A turn ends within align_tolerance of its target, and the target is the last heading as
    # the odometry carries it: its heading error grows with the distance d driven since the
    # last frame, by heading_drift d systematically and heading_sigma sqrt(d) at random (3 sigma).
    odo = scenario.sensors.odometry
    d = float(np.linalg.norm(np.diff(tr.pose[i_seen:, 1, :2], axis=0), axis=1).sum())
    tol = (
        scenario.follower.align_tolerance
        + abs(odo.heading_drift) * d
        + 3.0 * odo.heading_sigma * math.sqrt(d)
    )
    return Lost(tr, i_loss, tr.pose[i_seen, 0, :2], heading, tol)


def heading_error(theta, target: float) -> np.ndarray:
    return np.array([wrap_angle(float(a) - target) for a in np.atleast_1d(theta)])


def assert_still(tr: Trace, i: int) -> None:
    """From tick i on the follower does not move (position and heading)."""
    span = np.ptp(tr.pose[i:, 1], axis=0)
    assert span.max() < 1e-9


def path_end(lost: Lost) -> int:
    (i_end,) = lost.trace.ticks_of(K.PATH_FOLLOWING_END)
    assert math.dist(lost.trace.pose[i_end, 1, :2], lost.last_pos) < 0.2
    return i_end


def assert_sweeps(lost: Lost, ticks: np.ndarray, amplitude: float) -> None:
    """During ticks the follower turns in place to last heading + amplitude, then to last
    heading - amplitude (left first), each within the turn tolerance."""
    tr = lost.trace
    err = heading_error(tr.pose[ticks, 1, 2], lost.last_heading)
    i_left, i_right = int(np.argmax(err)), int(np.argmin(err))
    assert i_left < i_right
    assert err[i_left] == pytest.approx(amplitude, abs=lost.tol)
    assert err[i_right] == pytest.approx(-amplitude, abs=lost.tol)
    assert np.ptp(tr.pose[ticks, 1, :2], axis=0).max() < 1e-9  # in place


def test_paper_policy_stops_at_the_goal_and_holds_still(make_scenario):
    lost = lose_for_good(make_scenario, "paper")
    tr = lost.trace
    i_end = path_end(lost)
    assert tr.ticks_of(K.RECOVERY_START) == tr.ticks_of(K.GAVE_UP) == [i_end]
    assert set(tr.state[i_end:]) == {"gave_up"}
    assert_still(tr, i_end)


def test_align_and_sweep_turns_to_the_last_heading_sweeps_and_gives_up(make_scenario):
    lost = lose_for_good(make_scenario, "align_and_sweep")
    tr = lost.trace
    cfg = make_scenario().follower
    i_end = path_end(lost)
    (i_gave_up,) = tr.ticks_of(K.GAVE_UP)
    # The leader's last heading really differs from where the path left the follower.
    assert abs(heading_error(tr.pose[i_end, 1, 2], lost.last_heading)[0]) > math.radians(15)
    phases = np.array(tr.phase, dtype=object)
    i_sweep = int(np.flatnonzero(phases == "sweep")[0])
    assert set(phases[i_end:i_sweep]) == {"align"}
    assert abs(heading_error(tr.pose[i_sweep, 1, 2], lost.last_heading)[0]) < lost.tol
    assert_sweeps(lost, np.arange(i_sweep, i_gave_up + 1), cfg.sweep_amplitude)
    assert abs(heading_error(tr.pose[i_gave_up, 1, 2], lost.last_heading)[0]) < lost.tol
    # It turned in place all along, then gave up and holds still.
    assert np.ptp(tr.pose[i_end:, 1, :2], axis=0).max() < 1e-9
    assert set(tr.state[i_gave_up:]) == {"gave_up"}
    assert_still(tr, i_gave_up)


def test_extrapolate_drives_on_along_the_last_heading(make_scenario):
    lost = lose_for_good(make_scenario, "extrapolate")
    tr = lost.trace
    cfg = make_scenario().follower
    i_end = path_end(lost)
    (i_gave_up,) = tr.ticks_of(K.GAVE_UP)
    phases = np.array(tr.phase, dtype=object)
    i_drive = int(np.flatnonzero(phases == "drive")[0])
    i_sweep = int(np.flatnonzero(phases == "sweep")[0])
    assert set(phases[i_end:i_drive]) == {"align"} and set(phases[i_drive:i_sweep]) == {"drive"}
    assert abs(heading_error(tr.pose[i_drive, 1, 2], lost.last_heading)[0]) < lost.tol
    # It drove extrapolate_distance on from the last seen point along the last heading.
    h = lost.last_heading
    target = lost.last_pos + cfg.extrapolate_distance * np.array([math.cos(h), math.sin(h)])
    assert math.dist(tr.pose[i_sweep, 1, :2], target) < 0.2
    moved = tr.pose[i_sweep, 1, :2] - tr.pose[i_drive, 1, :2]
    assert abs(wrap_angle(math.atan2(moved[1], moved[0]) - h)) < math.radians(5.0)
    assert_sweeps(lost, np.arange(i_sweep, i_gave_up + 1), cfg.sweep_amplitude)
    assert_still(tr, i_gave_up)


def test_stop_policy_never_moves_while_lost(make_scenario):
    lost = lose_for_good(make_scenario, "stop")
    tr = lost.trace
    assert tr.ticks_of(K.RECOVERY_START) == [lost.i_loss + 1]
    assert not tr.ticks_of(K.PATH_FOLLOWING_START) and not tr.ticks_of(K.GAVE_UP)
    assert set(tr.state[lost.i_loss + 1 :]) == {"recovery"}
    assert_still(tr, lost.i_loss)
    # Meanwhile the leader drove on out of reach.
    assert tr.rho[-1] > P.rho_max


# --------------------------------------------------------------------------------------------
# The design check, and robustness.
# --------------------------------------------------------------------------------------------


def test_unsafe_gain_is_refused_at_scenario_level(make_scenario):
    with pytest.raises(InputError) as e:
        make_scenario(controller={"k_rho": 0.01})
    assert "controller" in str(e.value) and "k_rho" in str(e.value)
    assert "allow-unsafe-params" in str(e.value)
    s = make_scenario(controller={"k_rho": 0.01}, allow_unsafe_params=True)
    assert s.controller.k_rho == 0.01 and s.allow_unsafe_params
    assert make_scenario().controller == P


@pytest.mark.parametrize("mode, duration_s", [("kinematic", 80.0), ("dynamic", 30.0)])
def test_bursty_dropouts_every_loss_is_recovered(make_scenario, mode, duration_s):
    """20 % of the frames lost in bursts of 3 frames on average (a Gilbert-Elliott chain), on a
    route with turns: many losses, each recovered, and the pair stays inside (4)."""
    scenario = make_scenario(
        mode=mode,
        duration_s=duration_s,
        leader={"route": [[6.0, 0.0], [10.0, 4.0], [6.0, 8.0], [0.0, 8.0], [-4.0, 4.0]]},
        sensors={"camera": {"dropout_rate": 0.2, "burst_length": 3.0}},
    )
    tr = simulate(scenario)
    n_lost = len(tr.ticks_of(K.LEADER_LOST))
    assert n_lost >= duration_s / 2.0  # about one loss every 0.5 s
    assert_every_loss_recovered(tr)
    assert inside_4(tr).all()
    leader_path = np.linalg.norm(np.diff(tr.pose[:, 0, :2], axis=0), axis=1).sum()
    follower_path = np.linalg.norm(np.diff(tr.pose[:, 1, :2], axis=0), axis=1).sum()
    assert follower_path > 0.9 * leader_path
