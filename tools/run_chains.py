"""Run chains of N followers on two_rooms and corridor and tabulate each follower's figures.

    python tools/run_chains.py [--mode kinematic] [--out logs/chains] [--n 2 3 5 10]

Writes one log and one report per run under --out and prints a markdown table per run (the
figures of docs/chains.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from snakeform.analysis import summarize
from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run

SCENARIOS = {"two_rooms": "scenarios/paper_two_rooms.yaml", "corridor": "scenarios/corridor.yaml"}
# Neither shipped start has room for ten followers (the spawn refuses). In two_rooms the
# 10-chain runs scenarios/two_rooms_door.yaml, which starts 5.1 m before the door; in the
# corridor it starts on the third leg, bent back around two corners.
LONG_CHAIN = {("two_rooms", 10): "scenarios/two_rooms_door.yaml"}
OVERRIDES = {
    ("corridor", 10): {
        "leader.start": {"x": -1.0, "y": 0.0, "yaw_deg": 0.0},
        "leader.route": [[4.0, 0.0], [4.0, 6.0], [12.5, 6.0]],
        "duration_s": 80.0,
    },
}


def fmt(x, spec=".2f") -> str:
    return "-" if x is None else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="kinematic", choices=("kinematic", "dynamic"))
    ap.add_argument("--out", type=Path, default=Path("logs/chains"))
    ap.add_argument("--n", type=int, nargs="+", default=[2, 3, 5, 10])
    ap.add_argument("--worlds", nargs="+", default=list(SCENARIOS))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    for world in a.worlds:
        for n in a.n:
            over = {"formation.followers": n, "mode": a.mode, **OVERRIDES.get((world, n), {})}
            sc = load_scenario(LONG_CHAIN.get((world, n), SCENARIOS[world]), over)
            log = a.out / f"{world}-{n}-{a.mode}.mcap"
            res = run(sc, RunOptions(out=log))
            s = summarize(log)
            c = s.cascades
            print(
                f"\n#### {world}, N = {n}, {a.mode}: {res.sim_s:.0f} s simulated, "
                f"{len(res.collisions)} collisions, survived {c.survived}, "
                f"max cascade depth {c.max_depth}\n"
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
                tail_a = (
                    f"{fmt(t.alpha_min, '.3f')}..{fmt(t.alpha_max, '.3f')}" if t.samples else "-"
                )
                print(
                    f"| {name} | {f.collisions} | {fmt(f.min_rho_o)} | "
                    f"{fmt(f.min_clearance)} | {f.loss_events} | {f.recovered} | "
                    f"{f.gave_up} | {fmt(f.acquired_s)} | {100 * f.tracking_fraction:.1f} | "
                    f"{100 * f.constraint_fraction:.1f} | {tail_rho} | {tail_a} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
