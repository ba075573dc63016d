"""How a run's cost grows with the chain: N = 10 against N = 101 robots in the long hall.

Both runs are ``scenarios/hall_100.yaml`` (the 400 m hall, docs/worlds.md), kinematic, with
full sensing, the controllers and the MCAP log: N = 101 is the shipped scenario (100
followers), N = 10 the same scenario with 9 followers, so the world, the route and the sensors
are the same and only the chain's length differs. Each run is :func:`snakeform.sim.run` with
``RunOptions(out=...)``, as the CLI runs it, for a few simulated seconds from the start.

- **Per tick**: run()'s own ticks, timed by a clock polled as ``RunOptions.should_stop``
  (set-up, spawn and the log's closing excluded), in wall-clock and in this process's CPU time.
  RTF = control period / wall time per tick.
- **Per robot**: CPU time per tick divided by N. The growth figure is the median over rounds of
  the per-round ratio (N = 101 per robot) / (N = 10 per robot); target at most 1.3 (issue 12).
- **Whole run**: the simulated seconds over the wall time of the whole run() call, set-up and
  spawn included (short runs: set-up weighs heavily here).

The two sizes alternate, round by round. A phase breakdown of a tick (no log) follows, from
bench_loop's ``phase_breakdown``.

Prints markdown; writes benchmarks/out/scaling.json. Run: python benchmarks/bench_scaling.py
[--quick]
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from bench_loop import FULL_OPTIONS, Cost, TickClock, phase_breakdown
from common import ROOT, alternate, figure, median, paired_ratio, parse_args, publish, table

from snakeform.config import Scenario, load_scenario
from snakeform.sim import RunOptions, run

HALL_SCENARIO = ROOT / "scenarios" / "hall_100.yaml"
SIZES = (10, 101)  # robots: 9 and 100 followers
TARGET_RTF_101 = 1.0
TARGET_GROWTH = 1.3
TITLE = "Scaling with the chain: N = 10 and N = 101 in the long hall"


@dataclass(frozen=True)
class Plan:
    sim_s: dict[int, float]
    rounds: int
    phase_ticks: dict[int, int]


def plan(quick: bool) -> Plan:
    if quick:
        return Plan({10: 3.0, 101: 2.0}, 3, {10: 60, 101: 15})
    return Plan({10: 6.0, 101: 4.0}, 5, {10: 200, 101: 50})


def hall_scenario(n: int, duration_s: float) -> Scenario:
    return load_scenario(
        HALL_SCENARIO,
        {"formation.followers": n - 1, "mode": "kinematic", "duration_s": duration_s},
    )


@dataclass(frozen=True)
class Round:
    """One logged run: its per-tick cost, and the whole run() call's wall and CPU seconds."""

    tick: Cost
    run_wall_s: float
    run_cpu_s: float
    log_bytes: int


def logged_run(scenario: Scenario, tmp: Path) -> Round:
    clock = TickClock()
    log = tmp / f"{scenario.name}-{scenario.formation.followers}.mcap"
    w0, c0 = time.perf_counter(), time.process_time()
    run(scenario, replace(FULL_OPTIONS, out=log, should_stop=clock))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    size = log.stat().st_size
    log.unlink()
    return Round(clock.cost(), wall, cpu, size)


def main() -> int:
    args = parse_args(__doc__.splitlines()[0])
    p = plan(args.quick)
    scenarios = {n: hall_scenario(n, p.sim_s[n]) for n in SIZES}
    period = scenarios[10].timing.control_period_s
    with tempfile.TemporaryDirectory() as tmp:
        rounds = alternate(
            {n: (lambda sc=sc: logged_run(sc, Path(tmp))) for n, sc in scenarios.items()},
            p.rounds,
        )
    rows, figures = [], []
    per_robot_cpu = {n: [r.tick.cpu_s / n for r in rounds[n]] for n in SIZES}
    per_robot_wall = {n: [r.tick.wall_s / n for r in rounds[n]] for n in SIZES}
    for n in SIZES:
        rs = rounds[n]
        wall = median([r.tick.wall_s for r in rs])
        cpu = median([r.tick.cpu_s for r in rs])
        whole = median([p.sim_s[n] / r.run_wall_s for r in rs])
        rows.append(
            [
                n,
                p.sim_s[n],
                period / wall,
                period / cpu,
                1e3 * wall,
                1e3 * cpu,
                1e3 * median(per_robot_cpu[n]),
                whole,
                median([r.run_wall_s for r in rs]),
                median([r.log_bytes for r in rs]) / 1e6,
            ]
        )
        print(f"N={n}: RTF {period / wall:.3f}, CPU/robot/tick {1e3 * cpu / n:.2f} ms", flush=True)
        figures.append(
            figure(
                f"full run with log RTF, kinematic, hall, N={n}",
                period / wall,
                "x real time",
                target=(">=", TARGET_RTF_101) if n == 101 else None,
            )
        )
        figures.append(
            figure(f"CPU per robot per tick, N={n}", 1e3 * median(per_robot_cpu[n]), "ms")
        )
    figures.append(
        figure(
            "CPU per robot per tick, N=101 / N=10",
            paired_ratio(per_robot_cpu[101], per_robot_cpu[10]),
            "",
            "ratio",
            ("<=", TARGET_GROWTH),
            baseline="N=10, same world, same run",
        )
    )
    figures.append(
        figure(
            "wall per robot per tick, N=101 / N=10",
            paired_ratio(per_robot_wall[101], per_robot_wall[10]),
            "",
            "ratio",
            baseline="N=10, same world, same run",
        )
    )

    cols = ["read_states", "sense", "decide", "guard", "actuate", "contacts", "advance", "total"]
    phase_rows = []
    for n in SIZES:
        ph = phase_breakdown(hall_scenario(n, 60.0), RunOptions(), p.phase_ticks[n])
        phase_rows.append([n, p.phase_ticks[n]] + [ph[c] for c in cols] + [ph["total"] / n])

    notes = [
        "`scenarios/hall_100.yaml` (the 400 m hall), kinematic, sensors, controllers and the "
        "MCAP log on, from the scenario's start; N = 10 is the same scenario with 9 followers. "
        f"The two sizes alternate over {p.rounds} rounds; medians. Per tick: run()'s ticks "
        "only (set-up, spawn and log closing excluded), CPU = this process's CPU time. The "
        "N=101 / N=10 figures are medians of per-round ratios. Whole-run RTF: simulated "
        "seconds / wall time of the whole run() call, set-up and spawn included."
    ]
    tables = [
        table(
            "Logged runs in the hall (medians)",
            [
                "N",
                "sim s/run",
                "RTF (wall)",
                "RTF (CPU)",
                "wall ms/tick",
                "CPU ms/tick",
                "CPU ms/robot/tick",
                "whole-run RTF",
                "whole-run wall s",
                "log MB",
            ],
            rows,
        ),
        table(
            "Phase breakdown in the hall, no log: median wall ms per tick",
            ["N", "ticks"] + cols + ["total / N"],
            phase_rows,
        ),
    ]
    params = {"quick": args.quick, "rounds": p.rounds, "sim_s": p.sim_s}
    publish("scaling", TITLE, figures, tables, params=params, notes=notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
