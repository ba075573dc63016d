"""The simulation loop's real-time factor, against bare PyBullet stepping the same bodies.

Part 1, the loop alone (issue 2, item 11). N = 1, 5, 10 and 20 Pioneer 3-AT robots in the
``open`` world (an empty 40 x 40 m floor: the cost measured is the loop's and the robots', not
a world's), spawned as a chain 1.5 m apart behind a leader at (10, 0) heading +x. The loop is
:func:`snakeform.sim.run` with ``RunOptions(sensors=False, controllers=False)`` and no log; the
leader's route ends at its start, so the leader and the followers all stand still (the loop
still runs the leader's law, saturates and hands every command to its drive, and looks for
contacts: only the physics work is the same as bare). In each mode:

- **loop**: run()'s own ticks, timed from the first tick to the last by a clock polled as
  ``RunOptions.should_stop`` (set-up and teardown excluded);
- **bare**: the same set-up (a :class:`~snakeform.sim.Simulation` built from the same scenario:
  world and robots loaded), then as many ticks of nothing but PyBullet: dynamic,
  ``session.step()`` (8 physics substeps) with the wheel motors held at zero; kinematic,
  ``resetBasePositionAndOrientation`` of every body plus one ``performCollisionDetection``.

Each is timed in wall-clock and in this process's CPU time. Loop and bare runs alternate;
figures are medians over rounds. RTF = control period / wall time per tick. The loop's overhead
is the median of the per-round CPU-time ratios loop / bare (CPU time, because the machine is
shared: other processes stretch wall time in bursts). Targets: dynamic N = 10 at least 8x real
time, kinematic N = 10 at least 200x, the loop at most 10 % over bare (ratio <= 1.10).

Part 2, the full sensing loop (issue 3, item 9). ``scenarios/paper_two_rooms.yaml`` with
N = 1, 5 and 10 robots (the 9 followers of N = 10 start before the door: common.paper_chain),
sensors and controllers on (lidar 1081 beams per robot per tick, camera, odometry, the paper's
controller), no log, in its own (dynamic) mode and in kinematic mode. No target. A phase
breakdown at N = 10 shows where a tick's time goes.

Prints markdown; writes benchmarks/out/loop.json. Run: python benchmarks/bench_loop.py [--quick]
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from common import (
    ROOT,
    alternate,
    figure,
    median,
    paired_ratio,
    paper_chain,
    parse_args,
    publish,
    table,
)

from snakeform.config import Scenario, load_scenario
from snakeform.robots.pioneer3at import DriveMode
from snakeform.sim import RunOptions, Simulation, run
from snakeform.types import Twist

LOOP_SCENARIO = ROOT / "scenarios" / "open_square.yaml"
FULL_SCENARIO = ROOT / "scenarios" / "paper_two_rooms.yaml"
LOOP_OVERRIDES = {
    "leader.start": {"x": 10.0, "y": 0.0, "yaw_deg": 0.0},
    "leader.route": [[10.0, 0.0]],  # ends where it starts: the leader stands still too
}
LOOP_ROBOTS = (1, 5, 10, 20)
FULL_ROBOTS = (1, 5, 10)
MODES = ("dynamic", "kinematic")
LOOP_OPTIONS = RunOptions(sensors=False, controllers=False)
FULL_OPTIONS = RunOptions()
TARGET_RTF = {"dynamic": 8.0, "kinematic": 200.0}  # at N = 10
TARGET_OVERHEAD = 1.10


@dataclass(frozen=True)
class Plan:
    """Simulated seconds per run, by (mode, N), and the number of alternating rounds."""

    loop_s: dict[tuple[str, int], float]
    full_s: dict[tuple[str, int], float]
    rounds: int
    full_rounds: int
    phase_ticks: int


def plan(quick: bool) -> Plan:
    k = 1.0 if quick else 2.5
    loop_s = {}
    for n in LOOP_ROBOTS:
        loop_s[("dynamic", n)] = k * {1: 6.0, 5: 3.0, 10: 2.0, 20: 1.5}[n]
        loop_s[("kinematic", n)] = k * 20.0
    full_s = {}
    for n in FULL_ROBOTS:
        full_s[("dynamic", n)] = k * {1: 6.0, 5: 3.0, 10: 2.0}[n]
        full_s[("kinematic", n)] = k * {1: 6.0, 5: 3.0, 10: 2.0}[n]
    return Plan(loop_s, full_s, 5 if quick else 9, 3 if quick else 5, 100 if quick else 300)


def loop_scenario(n: int, mode: str, duration_s: float) -> Scenario:
    return load_scenario(
        LOOP_SCENARIO,
        {**LOOP_OVERRIDES, "formation.followers": n - 1, "mode": mode, "duration_s": duration_s},
    )


def full_scenario(n: int, mode: str, duration_s: float) -> Scenario:
    return paper_chain(n - 1, mode=mode, duration_s=duration_s)


@dataclass(frozen=True)
class Cost:
    """Seconds per tick: wall clock, and this process's CPU time (less sensitive to other
    processes on a shared machine)."""

    wall_s: float
    cpu_s: float


class TickClock:
    """Polled by run() at the start of every tick (as ``RunOptions.should_stop``): the time
    from the first poll to the last covers run()'s own ticks, set-up and teardown excluded.
    ``first`` and ``last``: (wall clock, the process's CPU, the main thread's CPU), s."""

    def __init__(self) -> None:
        self.first: tuple[float, float, float] | None = None
        self.last: tuple[float, float, float] | None = None
        self.polls = 0

    def __call__(self) -> None:
        now = (time.perf_counter(), time.process_time(), time.thread_time())
        if self.first is None:
            self.first = now
        self.last = now
        self.polls += 1
        return None

    def cost(self) -> Cost:
        ticks = self.polls - 1
        if ticks < 1 or self.first is None or self.last is None:
            raise RuntimeError("the run was too short to time")
        return Cost((self.last[0] - self.first[0]) / ticks, (self.last[1] - self.first[1]) / ticks)


def loop_cost(scenario: Scenario, options: RunOptions) -> Cost:
    """Per-tick cost of run()'s loop."""
    clock = TickClock()
    run(scenario, replace(options, should_stop=clock))
    return clock.cost()


def bare_cost(scenario: Scenario) -> Cost:
    """Per-tick cost of bare PyBullet work for the scenario's ticks, in the same set-up."""
    sim = Simulation(scenario, LOOP_OPTIONS)
    try:
        n_ticks = sim.ticks
        b = sim.session.bullet
        if scenario.mode is DriveMode.KINEMATIC:
            reset = b.resetBasePositionAndOrientation
            detect = b.performCollisionDetection
            get = b.getBasePositionAndOrientation
            placed = [(r.body_id, *get(r.body_id)) for r in sim.robots]
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(n_ticks):
                for body, pos, orn in placed:
                    reset(body, pos, orn)
                detect()
        else:
            sim.actuate([Twist(0.0, 0.0)] * len(sim.robots))
            step = sim.session.step
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(n_ticks):
                step()
        return Cost((time.perf_counter() - w0) / n_ticks, (time.process_time() - c0) / n_ticks)
    finally:
        sim.close()


def phase_breakdown(scenario: Scenario, options: RunOptions, ticks: int) -> dict[str, float]:
    """Median milliseconds per tick of each phase of :class:`Simulation`, in run()'s order."""
    sim = Simulation(scenario, options)
    names = ("read_states", "sense", "decide", "guard", "actuate", "contacts", "advance")
    times: dict[str, list[float]] = {k: [] for k in names}
    clock = time.perf_counter
    try:
        for _ in range(ticks):
            t0 = clock()
            states = sim.read_states()
            t1 = clock()
            scans, detections, odoms = sim.sense(states)
            t2 = clock()
            raw, _, _ = sim.decide(states, scans, detections, odoms)
            t3 = clock()
            safe, _ = sim.guard(raw, scans)
            t4 = clock()
            sim.actuate(safe)
            t5 = clock()
            sim.contacts()
            t6 = clock()
            sim.advance()
            t7 = clock()
            marks = (t0, t1, t2, t3, t4, t5, t6, t7)
            for k, a, b in zip(names, marks[:-1], marks[1:], strict=True):
                times[k].append(b - a)
    finally:
        sim.close()
    out = {k: 1e3 * median(v) for k, v in times.items()}
    out["total"] = sum(out.values())
    return out


def main() -> int:
    args = parse_args(__doc__.splitlines()[0])
    p = plan(args.quick)
    figures, notes = [], []
    loop_rows, full_rows, phase_rows = [], [], []

    # Part 1: the loop against bare stepping.
    for mode in MODES:
        for n in LOOP_ROBOTS:
            sim_s = p.loop_s[(mode, n)]
            sc = loop_scenario(n, mode, sim_s)
            period = sc.timing.control_period_s
            c = alternate(
                {
                    "loop": lambda sc=sc: loop_cost(sc, LOOP_OPTIONS),
                    "bare": lambda sc=sc: bare_cost(sc),
                },
                p.rounds,
            )
            lw = [x.wall_s for x in c["loop"]]
            bw = [x.wall_s for x in c["bare"]]
            lc = [x.cpu_s for x in c["loop"]]
            bc = [x.cpu_s for x in c["bare"]]
            rtf, rtf_bare = period / median(lw), period / median(bw)
            ratio_cpu, ratio_wall = paired_ratio(lc, bc), paired_ratio(lw, bw)
            loop_rows.append(
                [
                    mode,
                    n,
                    sim_s,
                    rtf,
                    rtf_bare,
                    period / median(lc),
                    1e3 * median(lc),
                    1e3 * median(bc),
                    ratio_cpu,
                    ratio_wall,
                ]
            )
            print(
                f"loop {mode} N={n}: {rtf:.1f}x (bare {rtf_bare:.1f}x), loop/bare cpu "
                f"{ratio_cpu:.3f}, wall {ratio_wall:.3f}",
                flush=True,
            )
            figures.append(
                figure(
                    f"loop RTF, {mode}, N={n}",
                    rtf,
                    "x real time",
                    "median",
                    (">=", TARGET_RTF[mode]) if n == 10 else None,
                )
            )
            if n == 10:
                figures.append(
                    figure(
                        f"loop RTF on CPU time, {mode}, N={n}",
                        period / median(lc),
                        "x real time",
                        "median",
                        note="what the wall-clock RTF would be with a core to itself",
                    )
                )
            figures.append(
                figure(
                    f"loop / bare CPU time, {mode}, N={n}",
                    ratio_cpu,
                    "",
                    "ratio",
                    ("<=", TARGET_OVERHEAD),
                    baseline="bare PyBullet, same bodies",
                )
            )

    # Part 2: the full sensing loop.
    for mode in MODES:
        for n in FULL_ROBOTS:
            sim_s = p.full_s[(mode, n)]
            sc = full_scenario(n, mode, sim_s)
            period = sc.timing.control_period_s
            c = alternate({"full": lambda sc=sc: loop_cost(sc, FULL_OPTIONS)}, p.full_rounds)
            fw = [x.wall_s for x in c["full"]]
            fc = [x.cpu_s for x in c["full"]]
            rtf = period / median(fw)
            full_rows.append([mode, n, sim_s, rtf, 1e3 * median(fw), 1e3 * median(fc)])
            print(f"full sensing {mode} N={n}: {rtf:.2f}x", flush=True)
            figures.append(figure(f"full sensing loop RTF, {mode}, N={n}", rtf, "x real time"))

    # Where a tick's time goes, N = 10.
    cols = ["read_states", "sense", "decide", "guard", "actuate", "contacts", "advance", "total"]
    for label, make, opts in (
        ("loop", loop_scenario, LOOP_OPTIONS),
        ("full sensing", full_scenario, FULL_OPTIONS),
    ):
        for mode in MODES:
            sc = make(10, mode, 60.0)
            ph = phase_breakdown(sc, opts, p.phase_ticks)
            phase_rows.append([label, mode] + [ph[c] for c in cols])

    notes.append(
        "Loop: `open` world, a chain 1.5 m apart, `RunOptions(sensors=False, "
        "controllers=False)`, no log; leader and followers stand still. Bare: the "
        "same set-up, then only `session.step()` (dynamic, motors held at zero) or one "
        "`resetBasePositionAndOrientation` per body plus `performCollisionDetection` "
        "(kinematic), for as many ticks. Full sensing: `scenarios/paper_two_rooms.yaml` (9 "
        "followers start 5.1 m before the door), "
        "sensors and controllers on, no log. RTF = control period / wall time per tick of "
        "run()'s ticks (set-up excluded). Loop and bare runs alternate; medians over "
        f"{p.rounds} rounds ({p.full_rounds} for full sensing); the loop / bare ratio is the "
        "median of per-round ratios of CPU time, which other processes on the shared machine "
        "disturb less than wall time."
    )
    tables = [
        table(
            "The loop against bare PyBullet (medians; CPU: this process's CPU time)",
            [
                "mode",
                "N",
                "sim s/run",
                "RTF (wall)",
                "bare RTF (wall)",
                "RTF (CPU)",
                "loop CPU ms/tick",
                "bare CPU ms/tick",
                "loop/bare CPU",
                "loop/bare wall",
            ],
            loop_rows,
        ),
        table(
            "The full sensing loop, paper_two_rooms (medians)",
            ["mode", "N", "sim s/run", "RTF (wall)", "wall ms/tick", "CPU ms/tick"],
            full_rows,
        ),
        table(
            f"Phase breakdown at N = 10, median wall ms per tick over {p.phase_ticks} ticks",
            ["loop", "mode"] + cols,
            phase_rows,
        ),
    ]
    publish(
        "loop",
        "Simulation loop: real-time factor",
        figures,
        tables,
        params={"quick": args.quick, "rounds": p.rounds, "full_rounds": p.full_rounds},
        notes=notes,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
