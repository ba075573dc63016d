"""The follower controller's cost per tick, and the real-time factor of full runs.

Part 1, the controller alone (issue 4). :func:`snakeform.agents.follower.follower_step` with the
paper's parameters, called again and again on a fixed measurement and memory (it is pure, so
every call does the same work), in three cases:

- **tracking**: TRACKING, a visible detection at (1.7 m, 0.03 rad), no obstacle: law (9),
  the barrier values for the log, Algorithm 1 in its NONE row;
- **path following**: PATH_FOLLOWING on a 1.7 m leader-loss path, no camera frame this tick:
  the pose in {T} from odometry, (11)-(12), Algorithm 1;
- **avoidance**: TRACKING with an obstacle at 0.7 m, 30 degrees to the left (the TF region):
  law (9) plus the avoidance turn of Algorithm 1.

Each case is timed in rounds of ``CALLS`` calls; the figure is the median over rounds of the
time per call (target: at most 50 microseconds), with the 90th percentile beside it.

Part 2, full runs. ``scenarios/paper_two_rooms.yaml`` with N = 1, 5 and 10 followers (a chain;
the 10 start before the door, which the paper's start has no room for: common.paper_chain),
in its own (dynamic) mode and in kinematic mode: :func:`snakeform.sim.run` with sensing (lidar,
camera, odometry), the controllers and the drive, no log. RTF = simulated seconds / wall
seconds over run()'s ticks (timed by a clock polled as ``RunOptions.should_stop``, so the
set-up is excluded), also in CPU seconds; median of 3 runs (1 with --quick). No target.

Prints markdown; writes benchmarks/out/controller.json.
Run: python benchmarks/bench_controller.py [--quick]
"""

from __future__ import annotations

import math
import time

from common import PAPER_SCENARIO, figure, median, paper_chain, parse_args, publish, table

from snakeform.agents.follower import (
    FollowerConfig,
    FollowerMemory,
    FollowerState,
    follower_step,
)
from snakeform.agents.params import FollowerParams
from snakeform.sim import RunOptions, run
from snakeform.types import (
    NO_OBSTACLE,
    Detection,
    DetectionReason,
    Measurement,
    Obstacle,
    Pose2D,
)

SCENARIO = PAPER_SCENARIO
FOLLOWERS = (1, 5, 10)
MODES = ("dynamic", "kinematic")
TARGET_US = 50.0
CALLS = 1000  # calls per timed round
DT = 0.03

P = FollowerParams.paper()
# the paper's one-frame debounce, so that the path-following case is reached in one missed frame
CFG = FollowerConfig(loss_debounce=1)


def seen(rho: float, alpha: float) -> Detection:
    return Detection(True, DetectionReason.OK, rho, alpha, 0.0, rho, alpha, 0.0)


MISS = Detection(False, DetectionReason.DROPOUT, None, None, None, 1.7, 0.0, 0.0)


def cases() -> dict[str, tuple[Measurement, FollowerMemory]]:
    """(measurement, memory) of each case, the memories reached by stepping the follower."""
    odom = Pose2D(2.0, 0.5, 0.1)
    first = follower_step(
        Measurement(0.0, seen(1.7, 0.03), NO_OBSTACLE, odom), FollowerMemory.initial(), P, CFG, DT
    )
    tracking = first.memory
    lost = follower_step(Measurement(DT, MISS, NO_OBSTACLE, odom), tracking, P, CFG, DT).memory
    moved = Pose2D(2.01, 0.5, 0.1)
    pf = follower_step(Measurement(2 * DT, None, NO_OBSTACLE, moved), lost, P, CFG, DT).memory
    if pf.state is not FollowerState.PATH_FOLLOWING:
        raise RuntimeError(f"expected path following, got {pf.state}")
    obstacle = Obstacle(0.7, math.radians(30.0))
    return {
        "tracking": (Measurement(3 * DT, seen(1.7, 0.03), NO_OBSTACLE, odom), tracking),
        "path following": (Measurement(3 * DT, None, NO_OBSTACLE, Pose2D(2.3, 0.52, 0.1)), pf),
        "avoidance": (Measurement(3 * DT, seen(1.7, 0.03), obstacle, odom), tracking),
    }


def time_case(meas: Measurement, memory: FollowerMemory, rounds: int) -> list[float]:
    """Seconds per call of follower_step, one value per round of CALLS calls."""
    step = follower_step
    for _ in range(CALLS):  # warm-up
        step(meas, memory, P, CFG, DT)
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(CALLS):
            step(meas, memory, P, CFG, DT)
        out.append((time.perf_counter() - t0) / CALLS)
    return out


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))]


class TickClock:
    """Polled by run() at the start of every tick (as ``RunOptions.should_stop``), so that the
    time between the first and the last poll covers run()'s ticks without its set-up."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def __call__(self) -> None:
        self.wall.append(time.perf_counter())
        self.cpu.append(time.process_time())


def full_run(followers: int, mode: str, duration_s: float) -> tuple[float, float]:
    """(RTF in wall-clock time, RTF in this process's CPU time) of one run of the paper
    scenario, over run()'s ticks."""
    sc = paper_chain(followers, mode=mode, duration_s=duration_s)
    clock = TickClock()
    run(sc, RunOptions(should_stop=clock))
    sim_s = (len(clock.wall) - 1) * sc.timing.control_period_s
    return sim_s / (clock.wall[-1] - clock.wall[0]), sim_s / (clock.cpu[-1] - clock.cpu[0])


def main() -> int:
    args = parse_args(__doc__.splitlines()[0])
    rounds = 50 if args.quick else 200
    runs = 1 if args.quick else 3
    sim_s = 5.0 if args.quick else 10.0
    figures, ctrl_rows, run_rows = [], [], []

    for name, (meas, memory) in cases().items():
        out = follower_step(meas, memory, P, CFG, DT)
        per_call = time_case(meas, memory, rounds)
        med, p90 = 1e6 * median(per_call), 1e6 * percentile(per_call, 0.9)
        ctrl_rows.append([name, out.debug.state.value, out.debug.region.value, med, p90])
        print(f"follower_step, {name}: {med:.1f} us (p90 {p90:.1f})", flush=True)
        figures.append(
            figure(f"follower_step, {name}", med, "us per call", "median", ("<=", TARGET_US))
        )

    for mode in MODES:
        for n in FOLLOWERS:
            both = [full_run(n, mode, sim_s) for _ in range(runs)]
            rtfs = [w for w, _ in both]
            rtf = median(rtfs)
            run_rows.append(
                [mode, n, sim_s, runs, rtf, min(rtfs), max(rtfs), median([c for _, c in both])]
            )
            print(f"full run, {mode}, {n} follower(s): {rtf:.2f}x real time", flush=True)
            figures.append(figure(f"full run RTF, {mode}, {n} follower(s)", rtf, "x real time"))

    notes = [
        f"Controller: `follower_step` with `FollowerParams.paper()` and the default "
        f"`FollowerConfig` but the paper's one-frame loss debounce, {rounds} rounds of {CALLS} "
        "calls per case on a fixed measurement "
        "and memory; median and 90th percentile of the time per call over rounds.",
        f"Full runs: `scenarios/paper_two_rooms.yaml`, `formation.followers` = N (10 start "
        "5.1 m before the door: the paper's start has room for 8), "
        f"{sim_s:g} s simulated, `run(scenario, RunOptions())` (lidar, camera, odometry, the "
        f"controllers and the drive; no log); RTF = simulated s / wall s over run()'s ticks "
        f"(set-up excluded), median of {runs}; RTF (CPU) uses this process's CPU time, which "
        "the other processes on the shared machine disturb less.",
    ]
    tables = [
        table(
            "follower_step per call (microseconds)",
            ["case", "state", "region", "median us", "p90 us"],
            ctrl_rows,
        ),
        table(
            "Full runs on paper_two_rooms (sensing, control, drive; no log)",
            ["mode", "followers", "sim s/run", "runs", "RTF (wall)", "min", "max", "RTF (CPU)"],
            run_rows,
        ),
    ]
    publish(
        "controller",
        "Follower controller: cost per tick and full-run real-time factor",
        figures,
        tables,
        params={"quick": args.quick, "rounds": rounds, "calls": CALLS, "runs": runs},
        notes=notes,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
