"""``snakeform run SCENARIO``: simulate a scenario and write its MCAP log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snakeform.commands.args import non_negative_int, positive_float
from snakeform.errors import InputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, help="scenario YAML file (see scenarios/)")
    p.add_argument(
        "--followers",
        type=non_negative_int,
        metavar="N",
        help="override the chain length (formation.followers)",
    )
    p.add_argument("--duration", type=positive_float, metavar="S", help="simulated seconds")
    p.add_argument("--seed", type=non_negative_int, metavar="K", help="override the seed")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), help="override the fidelity mode")
    p.add_argument("--gui", action="store_true", help="show the run in PyBullet's window")
    p.add_argument(
        "--out",
        type=Path,
        metavar="PATH.mcap",
        help="log path (default: logs/<scenario>-<seed>.mcap)",
    )
    p.add_argument(
        "--allow-unsafe-params",
        action="store_true",
        help="run even if the controller parameters violate the design conditions",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--safety",
        choices=("on", "off"),
        help="override the collision monitor (off: the paper's controllers literally)",
    )


def overrides_from(args: argparse.Namespace) -> dict:
    o: dict = {}
    if args.followers is not None:
        o["formation.followers"] = args.followers
        o["formation.edges"] = None
    if args.duration is not None:
        o["duration_s"] = args.duration
    if args.seed is not None:
        o["seed"] = args.seed
    if args.mode is not None:
        o["mode"] = args.mode
    if args.allow_unsafe_params:
        o["allow_unsafe_params"] = True
    if getattr(args, "safety", None) is not None:
        o["safety"] = args.safety
    return o


def main(args: argparse.Namespace) -> int:
    from snakeform.config import load_scenario
    from snakeform.log.signals import graceful_signals
    from snakeform.sim import RunOptions, run

    scenario = load_scenario(args.scenario, overrides_from(args))
    out = args.out or Path("logs") / f"{scenario.name}-{scenario.seed}.mcap"
    if out.suffix != ".mcap":
        raise InputError("--out", "", f"must end in .mcap, got {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    with graceful_signals() as stop:
        result = run(
            scenario,
            RunOptions(
                out=out,
                gui=args.gui,
                progress=not args.no_progress,
                should_stop=lambda: stop.signum if stop.requested else None,
            ),
        )
    n_f = result.robots - 1
    print(
        f"{scenario.name}: {result.robots} robots (1 leader, {n_f} follower"
        f"{'s' if n_f != 1 else ''}), {result.mode}, seed {result.seed}"
    )
    print(
        f"simulated {result.sim_s:.1f} s in {result.wall_s:.1f} s wall "
        f"(real-time factor {result.rtf:.1f}x); collisions: {len(result.collisions)}"
    )
    print(f"log: {out}")
    if result.interrupted is not None:
        code = 128 + result.interrupted
        print(
            f"interrupted by signal {result.interrupted}; the log is finished and readable: {out}",
            file=sys.stderr,
        )
        return code
    return 0
