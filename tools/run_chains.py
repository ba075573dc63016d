"""Run chains of N followers in the shipped worlds and tabulate each follower's figures.

    python tools/run_chains.py [--mode kinematic] [--out logs/chains] [--n 2 3 5 10]
        [--worlds two_rooms corridor forest warehouse hall] [--tracking paper trail]
        [--spawn behind | along_route] [--seeds 1 2 3] [--set preset=paper] [--tag before]
        [--scan-rate HZ | --no-log]

Writes one log per run under --out and prints a markdown table per run (the figures of
docs/chains.md), headed by the run's collisions, survival and give-ups.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from snakeform.agents.follower import EventKind
from snakeform.analysis import summarize
from snakeform.analysis.events import SEEING_STATES
from snakeform.analysis.series import true_rho_alpha
from snakeform.commands.args import key_value, rate_hz
from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.outputs import check_output_file
from snakeform.sim import RunOptions, run

SCENARIOS = {
    "two_rooms": "scenarios/paper_two_rooms.yaml",
    "corridor": "scenarios/corridor.yaml",
    "forest": "scenarios/forest.yaml",
    "warehouse": "scenarios/warehouse.yaml",
    "hall": "scenarios/hall_100.yaml",
}

# The paper's start in two_rooms has no room for five followers on a line (along_route refuses;
# behind coils ten): there the 5- and 10-chains run scenarios/two_rooms_door.yaml, which starts
# 5.1 m before the door. The corridor's dead end behind its shipped start holds twelve
# (docs/worlds.md). The hall's 25-chain runs hall_100's route for 360 s.
LONG_CHAIN = {
    ("two_rooms", 5): "scenarios/two_rooms_door.yaml",
    ("two_rooms", 10): "scenarios/two_rooms_door.yaml",
    ("hall", 25): "scenarios/hall_25.yaml",
}


# formation.spawn: along_route lays the chain on the line behind the leader: where the straight
# line back from the start has no room for ten, these spawn paths follow the free floor.
SPAWN_PATHS = {
    ("two_rooms", 5): [[-8.8, 0.0], [-8.8, -3.8], [-2.8, -3.8]],  # west, south, then east
    ("two_rooms", 10): [[-8.8, 0.0], [-8.8, -3.8], [-2.8, -3.8]],
    ("forest", 10): [[-14.0, 0.0], [-14.0, -12.0]],  # west, then south in the clear start area
}


def overrides(world: str, n: int, mode: str, tracking: str, spawn: str, seed: int | None) -> dict:
    """The scenario keys a run of n followers sets (seed None: the scenario's own). A spawn
    path is given only to along_route; tracking None leaves the scenario's (or preset's)."""
    over = {
        "formation.followers": n,
        "mode": mode,
        **({} if seed is None else {"seed": seed}),
        **({} if tracking is None else {"controller.tracking": tracking}),
        "formation.spawn": spawn,
    }
    if spawn == "along_route" and (world, n) in SPAWN_PATHS:
        over["formation.spawn_path"] = SPAWN_PATHS[world, n]
    return over


def fmt(x, spec=".2f") -> str:
    return "-" if x is None else format(x, spec)


class EndTally:
    """A run's chain figures from its tick records (RunOptions.observe), for a run without a
    log: each follower's declared losses, recoveries and give-ups, and its state at the end.
    Its losses count every declared loss; the log's figure sets the blips apart (a miss run
    under 0.2 s), so it can be a little larger than a logged run's."""

    def __init__(self) -> None:
        self.counts: Counter[EventKind] = Counter()
        self.lost_by: Counter[int] = Counter()
        self.end: dict[int, str] = {}

    def __call__(self, record) -> None:
        for k, out in record.followers.items():
            for e in out.events:
                self.counts[e.kind] += 1
                if e.kind is EventKind.LEADER_LOST:
                    self.lost_by[k] += 1
            self.end[k] = out.memory.state.value

    def line(self, collisions: int) -> str:
        seeing = sum(st in SEEING_STATES for st in self.end.values())
        c = self.counts
        return (
            f"survived {seeing == len(self.end) and collisions == 0} ({seeing} of "
            f"{len(self.end)} followers seeing their predecessor at the end), "
            f"{c[EventKind.GAVE_UP]} give-ups, {c[EventKind.LEADER_LOST]} declared losses "
            f"({c[EventKind.LEADER_REACQUIRED]} recovered) by {len(self.lost_by)} followers"
        )


def end_check(sc, res, tally, world, n, mode, tracking, spawn) -> None:
    """Print a run's collisions, its chain figures (an EndTally) and its followers' true
    (rho, alpha) at the end against (4)."""
    poses = [st.pose for st in res.final_states]
    x, y, th = (np.array([getattr(q, k) for q in poses]) for k in ("x", "y", "theta"))
    rho, alpha = true_rho_alpha(x[1:], y[1:], th[1:], x[:-1], y[:-1])
    p = sc.controller
    inside = (rho >= p.rho_min) & (rho <= p.rho_max) & (alpha >= p.alpha_min)
    inside &= alpha <= p.alpha_max
    print(
        f"\n#### {world}, N = {n}, {mode}, tracking {tracking}, spawn {spawn}, seed {sc.seed}, "
        f"no log: {res.sim_s:.0f} s simulated, {len(res.collisions)} collisions, "
        f"{tally.line(len(res.collisions))}, "
        f"{int(inside.sum())} of {n} followers inside (4) at the end (true rho "
        f"{rho.min():.2f}..{rho.max():.2f} m, alpha {alpha.min():.3f}..{alpha.max():.3f} rad), "
        f"leader at x = {x[0]:.1f} m, tail at x = {x[-1]:.1f} m",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="kinematic", choices=("kinematic", "dynamic"))
    ap.add_argument("--out", type=Path, default=Path("logs/chains"))
    ap.add_argument("--n", type=int, nargs="+", default=[2, 3, 5, 10])
    ap.add_argument("--worlds", nargs="+", default=["two_rooms", "corridor"], choices=SCENARIOS)
    ap.add_argument("--tracking", nargs="+", default=["paper"], choices=("paper", "trail"))
    ap.add_argument("--spawn", default="behind", choices=("behind", "along_route"))
    ap.add_argument("--seeds", type=int, nargs="+", default=[None], help="default: the scenario's")
    ap.add_argument(
        "--set",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a dotted scenario key for every run (VALUE read as YAML), e.g. preset=paper",
    )
    ap.add_argument("--tag", default="", help="added to each log's name (e.g. before)")
    ap.add_argument(
        "--no-log",
        action="store_true",
        help="write no log (long chains): print the collisions, survival, give-ups and "
        "declared losses from the tick records, and each follower's true rho and alpha at "
        "the end, and whether they lie inside (4)",
    )
    ap.add_argument(
        "--scan-rate",
        type=rate_hz,
        default=None,
        metavar="HZ",
        help="log the lidar scans at HZ (0: none; default: every scan), as snakeform run "
        "--scan-rate: a long chain's log without most of its bytes",
    )
    ap.add_argument("--force", action="store_true", help="overwrite logs that exist")
    a = ap.parse_args()
    if a.no_log and a.scan_rate is not None:
        ap.error("--scan-rate sets the log's scan rate: it cannot go with --no-log")
    extra = dict(a.set)
    a.out.mkdir(parents=True, exist_ok=True)
    runs = [
        (world, n, tracking, seed)
        for world in a.worlds
        for n in a.n
        for tracking in a.tracking
        for seed in a.seeds
    ]
    planned = []
    for world, n, tracking, seed in runs:
        over = {**overrides(world, n, a.mode, tracking, a.spawn, seed), **extra}
        sc = load_scenario(LONG_CHAIN.get((world, n), SCENARIOS[world]), over)
        tag = f"-{a.tag}" if a.tag else ""
        log = a.out / f"{world}-{n}-{a.mode}-{tracking}-{a.spawn}-{sc.seed}{tag}.mcap"
        if not a.no_log:
            try:  # every log checked before the first run starts
                check_output_file(log, "--out", a.force, ".mcap")
            except InputError as exc:
                ap.error(str(exc))
        planned.append((world, n, tracking, sc, log))
    for world, n, tracking, sc, log in planned:
        seed = sc.seed
        if a.no_log:
            tally = EndTally()
            res = run(sc, RunOptions(observe=tally))
            end_check(sc, res, tally, world, n, a.mode, tracking, a.spawn)
            continue
        res = run(sc, RunOptions(out=log, scan_rate_hz=a.scan_rate, overwrite=a.force))
        s = summarize(log)
        c = s.cascades
        gave_up = sum(f.gave_up for f in s.followers.values())
        print(
            f"\n#### {world}, N = {n}, {a.mode}, tracking {tracking}, spawn {a.spawn}, "
            f"seed {seed}: {res.sim_s:.0f} s simulated, {len(res.collisions)} collisions, "
            f"survived {c.survived}, {gave_up} give-ups, max cascade depth {c.max_depth}, "
            f"{sum(f.loss_events for f in s.followers.values())} losses, "
            f"monitor {'on' if sc.safety.enabled else 'off'}, fixes {list(sc.follower.fixes)}\n"
        )
        print(
            "| follower | collisions | min rho_o (m) | min clearance (m) | losses | "
            "recovered | gave up | first seen (s) | tracking % | in (4) % | "
            "tail rho (m) | tail alpha (rad) |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for name, f in s.followers.items():
            t = f.tail
            tail_rho = f"{fmt(t.rho_min)}..{fmt(t.rho_max)}" if t.samples else "-"
            tail_a = f"{fmt(t.alpha_min, '.3f')}..{fmt(t.alpha_max, '.3f')}" if t.samples else "-"
            print(
                f"| {name} | {f.collisions} | {fmt(f.min_rho_o)} | "
                f"{fmt(f.min_clearance)} | {f.loss_events} | {f.recovered} | "
                f"{f.gave_up} | {fmt(f.acquired_s)} | {100 * f.tracking_fraction:.1f} | "
                f"{100 * f.constraint_fraction:.1f} | {tail_rho} | {tail_a} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
