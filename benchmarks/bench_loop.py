"""The simulation loop's real-time factor, against bare PyBullet stepping the same bodies.

Part 1, the loop alone (issue 2, item 11). N = 1, 5, 10 and 20 Pioneer 3-AT robots in the
``open`` world (an empty 40 x 40 m floor: the cost measured is the loop's and the robots', not
the world's), spawned as a chain 1.5 m apart behind a leader at (10, 0) heading +x. The loop is
:func:`snakeform.sim.run` with ``RunOptions(sensors=False, controllers=False)`` and no log: the
leader drives its route, the followers hold still (zero command). In each mode:

- **loop**: ``run()``'s own wall time over its ticks (set-up excluded), RTF = sim s / wall s;
- **bare**: the same session set-up (a :class:`~snakeform.sim.Simulation` built from the same
  scenario: world and robots loaded), then the same number of ticks of nothing but PyBullet:
  dynamic, ``session.step()`` (8 physics substeps) with the wheel motors held at zero;
  kinematic, ``resetBasePositionAndOrientation`` of every body plus one
  ``performCollisionDetection``.

Loop and bare runs alternate; figures are medians over rounds, and the loop's overhead is the
median of the per-round wall-time ratios loop / bare. Targets: dynamic N = 10 at least 8x real
time, kinematic N = 10 at least 200x, the loop at most 10 % over bare stepping (ratio <= 1.10).

Part 2, the full sensing loop (issue 3, item 9). ``scenarios/paper_two_rooms.yaml`` with
N = 1, 5 and 10 robots, sensors and controllers on (lidar 1081 beams per robot per tick,
camera, odometry, the paper's controller), no log, in its own (dynamic) mode and in kinematic
mode. No target; a phase breakdown at N = 10 shows where a tick's time goes.

Prints markdown; writes benchmarks/out/loop.json. Run: python benchmarks/bench_loop.py [--quick]
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

from common import (
    ROOT,
    alternate,
    figure,
    markdown,
    median,
    paired_ratio,
    parse_args,
    table,
    write_result,
)

from snakeform.config import Scenario, load_scenario
from snakeform.robots.pioneer3at import DriveMode
from snakeform.sim import RunOptions, Simulation, run
from snakeform.types import Twist

LOOP_SCENARIO = ROOT / "scenarios" / "open_square.yaml"
FULL_SCENARIO = ROOT / "scenarios" / "paper_two_rooms.yaml"
LOOP_OVERRIDES = {
    "leader.start": {"x": 10.0, "y": 0.0, "yaw_deg": 0.0},
    "leader.route": [[18.0, 0.0], [18.0, 15.0], [-18.0, 15.0]],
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
        loop_s[("dynamic", n)] = k * {1: 8.0, 5: 4.0, 10: 3.0, 20: 2.0}[n]
        loop_s[("kinematic", n)] = k * 30.0
    full_s = {}
    for n in FULL_ROBOTS:
        full_s[("dynamic", n)] = k * {1: 6.0, 5: 3.0, 10: 2.0}[n]
        full_s[("kinematic", n)] = k * {1: 6.0, 5: 3.0, 10: 2.0}[n]
    return Plan(loop_s, full_s, 3 if quick else 5, 3 if quick else 5, 100 if quick else 300)


def loop_scenario(n: int, mode: str, duration_s: float) -> Scenario:
    return load_scenario(
        LOOP_SCENARIO,
        {**LOOP_OVERRIDES, "formation.followers": n - 1, "mode": mode, "duration_s": duration_s},
    )


def full_scenario(n: int, mode: str, duration_s: float) -> Scenario:
    return load_scenario(
        FULL_SCENARIO, {"formation.followers": n - 1, "mode": mode, "duration_s": duration_s}
    )


def loop_wall(scenario: Scenario, options: RunOptions) -> float:
    """Wall seconds of run()'s ticks (its own measure, set-up excluded)."""
    return run(scenario, options).wall_s


def bare_wall(scenario: Scenario) -> float:
    """Wall seconds of bare PyBullet work for the scenario's ticks, in the same set-up."""
    sim = Simulation(scenario, LOOP_OPTIONS)
    try:
        n_ticks = round(scenario.duration_s / scenario.timing.control_period_s)
        b = sim.session.bullet
        if scenario.mode is DriveMode.KINEMATIC:
            reset = b.resetBasePositionAndOrientation
            detect = b.performCollisionDetection
            get = b.getBasePositionAndOrientation
            placed = [(r.body_id, *get(r.body_id)) for r in sim.robots]
            t0 = time.perf_counter()
            for _ in range(n_ticks):
                for body, pos, orn in placed:
                    reset(body, pos, orn)
                detect()
            return time.perf_counter() - t0
        sim.actuate([Twist(0.0, 0.0)] * len(sim.robots))
        step = sim.session.step
        t0 = time.perf_counter()
        for _ in range(n_ticks):
            step()
        return time.perf_counter() - t0
    finally:
        sim.close()


def phase_breakdown(scenario: Scenario, options: RunOptions, ticks: int) -> dict[str, float]:
    """Median milliseconds per tick of each phase of :class:`Simulation`, in run()'s order."""
    sim = Simulation(scenario, options)
    names = ("read_states", "sense", "decide", "actuate", "contacts", "advance")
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
            sim.actuate(raw)
            t4 = clock()
            sim.contacts()
            t5 = clock()
            sim.advance()
            t6 = clock()
            for k, a, b in zip(
                names, (t0, t1, t2, t3, t4, t5), (t1, t2, t3, t4, t5, t6), strict=True
            ):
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
            w = alternate(
                {
                    "loop": lambda sc=sc: loop_wall(sc, LOOP_OPTIONS),
                    "bare": lambda sc=sc: bare_wall(sc),
                },
                p.rounds,
            )
            rtf_loop = sim_s / median(w["loop"])
            rtf_bare = sim_s / median(w["bare"])
            ratio = paired_ratio(w["loop"], w["bare"])
            loop_rows.append(
                [
                    mode,
                    n,
                    sim_s,
                    p.rounds,
                    rtf_loop,
                    rtf_bare,
                    ratio,
                    1e3 * median(w["loop"]) / (sim_s / sc.timing.control_period_s),
                ]
            )
            print(
                f"loop {mode} N={n}: {rtf_loop:.1f}x, bare {rtf_bare:.1f}x, ratio {ratio:.3f}",
                flush=True,
            )
            figures.append(
                figure(
                    f"loop RTF, {mode}, N={n}",
                    rtf_loop,
                    "x real time",
                    "median",
                    (">=", TARGET_RTF[mode]) if n == 10 else None,
                )
            )
            figures.append(
                figure(
                    f"loop / bare wall time, {mode}, N={n}",
                    ratio,
                    "",
                    "ratio",
                    ("<=", TARGET_OVERHEAD),
                    baseline="bare PyBullet stepping",
                )
            )

    # Part 2: the full sensing loop.
    for mode in MODES:
        for n in FULL_ROBOTS:
            sim_s = p.full_s[(mode, n)]
            sc = full_scenario(n, mode, sim_s)
            walls = alternate({"full": lambda sc=sc: loop_wall(sc, FULL_OPTIONS)}, p.full_rounds)
            rtf = sim_s / median(walls["full"])
            full_rows.append(
                [
                    mode,
                    n,
                    sim_s,
                    p.full_rounds,
                    rtf,
                    1e3 * median(walls["full"]) / (sim_s / sc.timing.control_period_s),
                ]
            )
            print(f"full sensing {mode} N={n}: {rtf:.2f}x", flush=True)
            figures.append(figure(f"full sensing loop RTF, {mode}, N={n}", rtf, "x real time"))

    # Where a tick's time goes, N = 10.
    cols = ["read_states", "sense", "decide", "actuate", "contacts", "advance", "total"]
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
        "controllers=False)`, no log; the leader drives, the followers hold still. Bare: the "
        "same set-up, then only `session.step()` (dynamic, motors held at zero) or one "
        "`resetBasePositionAndOrientation` per body plus `performCollisionDetection` "
        "(kinematic), for as many ticks. Full sensing: `scenarios/paper_two_rooms.yaml`, "
        "sensors and controllers on, no log. RTF = simulated s / wall s of the ticks (set-up "
        "excluded). Loop and bare runs alternate; medians over rounds; the loop / bare ratio "
        "is the median of per-round ratios."
    )
    tables = [
        table(
            "The loop against bare PyBullet (medians)",
            [
                "mode",
                "N",
                "sim s/run",
                "rounds",
                "loop RTF",
                "bare RTF",
                "loop/bare",
                "loop ms/tick",
            ],
            loop_rows,
        ),
        table(
            "The full sensing loop, paper_two_rooms (medians)",
            ["mode", "N", "sim s/run", "rounds", "RTF", "ms/tick"],
            full_rows,
        ),
        table(
            f"Phase breakdown at N = 10, median ms per tick over {p.phase_ticks} ticks",
            ["loop", "mode"] + cols,
            phase_rows,
        ),
    ]
    path = write_result(
        "loop",
        "Simulation loop: real-time factor",
        figures,
        tables,
        params={"quick": args.quick, "rounds": p.rounds, "full_rounds": p.full_rounds},
        notes=notes,
    )
    print()
    print(markdown(json.loads(path.read_text())))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
