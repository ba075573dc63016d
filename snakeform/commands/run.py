"""``snakeform run SCENARIO``: simulate a scenario and write its MCAP log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snakeform.commands.args import (
    add_progress_arguments,
    followers,
    key_value,
    non_negative_int,
    path_arg,
    positive_float,
    rate_hz,
    wants_progress,
    whole_number,
)
from snakeform.errors import InputError, counted, one_line


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=path_arg, help="scenario YAML file (see scenarios/)")
    p.add_argument(
        "--followers",
        type=followers,
        metavar="N",
        help="override the chain length (formation.followers; not for a tree's formation.edges)",
    )
    p.add_argument("--duration", type=positive_float, metavar="S", help="simulated seconds")
    p.add_argument("--seed", type=non_negative_int, metavar="K", help="override the seed")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), help="override the fidelity mode")
    p.add_argument("--gui", action="store_true", help="show the run in PyBullet's window")
    p.add_argument(
        "--out",
        type=path_arg,
        metavar="PATH.mcap",
        help="log path (default: logs/<scenario>-<seed>.mcap)",
    )
    p.add_argument(
        "--allow-unsafe-params",
        action="store_true",
        help="run even if the controller parameters violate the design conditions",
    )
    p.add_argument(
        "--force", action="store_true", help="overwrite the log if it exists (else refused)"
    )
    p.add_argument(
        "--scan-rate",
        type=rate_hz,
        metavar="HZ",
        help="log the lidar scans at HZ on the simulated clock (default: every scan; 0: none)",
    )
    add_progress_arguments(p)
    p.add_argument(
        "--safety",
        choices=("on", "off"),
        help="override the collision monitor (off: the paper's controllers literally)",
    )
    p.add_argument(
        "--set",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key by its dotted path, VALUE read as YAML (repeatable), "
        "e.g. --set preset=paper",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="also serve the run to Foxglove over its WebSocket protocol while it runs (the "
        "log's topics and schemas; the log is still written)",
    )
    p.add_argument(
        "--port",
        type=whole_number(0, 65535),
        default=None,
        metavar="P",
        help="the --live server's port on 127.0.0.1 (default 8765; 0: any free port)",
    )
    p.add_argument("--realtime", action="store_true", help="hold the simulation to the wall clock")


def overrides_from(args: argparse.Namespace, with_set: bool = True) -> dict:
    """The scenario overrides of run's flags (and ``--set``'s, with_set)."""
    o: dict = {}
    if args.followers is not None:
        o["formation.followers"] = args.followers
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
    if with_set:
        given = getattr(args, "set", None) or []
        seen: set[str] = set()
        for key, _ in given:  # one of the two would be lost, and nothing said which
            if key in o:
                flag = _FLAG_OF.get(key, key)
                raise InputError("--set", key, f"is given by {flag} too: give one of the two")
            if key in seen:
                raise InputError("--set", key, "is given twice: give it once")
            seen.add(key)
        o.update(given)
        edges = o.get("formation.edges")
        if isinstance(edges, list) and "formation.followers" not in o:
            # A tree's size is its edges' count: the file's chain length no longer applies,
            # as a followers count given clears the file's edges (sweep axes alike).
            o["formation.followers"] = len(edges)
    return o


# The flags that set a scenario key, by key (the others are named by their key).
_FLAG_OF = {
    "formation.followers": "--followers",
    "duration_s": "--duration",
    "seed": "--seed",
    "mode": "--mode",
    "allow_unsafe_params": "--allow-unsafe-params",
    "safety": "--safety",
}


def blame_override(error: InputError, args: argparse.Namespace) -> InputError:
    """error, named on the flag that set its field (``--duration`` ...) when the scenario loads
    without that flag's value, and on ``--set`` when it loads without the ``--set`` values
    (the other flags kept): they made it invalid, not the file (a value, an item of a list,
    or parameters that no longer fit together)."""
    from snakeform.config import load_scenario

    if error.source == str(args.scenario) and error.field == "formation.followers":
        if args.followers is not None and _edges_of(args) is not None:
            return InputError(
                "--followers",
                "",
                "sets a chain's length, and the scenario's formation.edges give a tree: edit "
                "its edges, or add --set formation.edges=null to run a chain instead",
            )
    if error.source != str(args.scenario):
        return error
    flag, flags = _FLAG_OF.get(error.field), overrides_from(args, with_set=False)
    if flag is not None and error.field in flags:
        given = overrides_from(args)
        del given[error.field]
        try:
            load_scenario(args.scenario, given)
        except InputError:
            return error  # the file's own fault (too)
        return InputError(flag, "", error.reason)
    if not args.set:
        return error
    try:
        load_scenario(args.scenario, overrides_from(args, with_set=False))
    except InputError:
        return error  # the file's own fault (too)
    return InputError("--set", error.field, error.reason)


def _edges_of(args: argparse.Namespace):
    """The formation.edges that --set or the scenario file give (None: a chain)."""
    from snakeform.inputs import read_yaml

    given = dict(getattr(args, "set", None) or [])
    if "formation.edges" in given:
        return given["formation.edges"]
    formation = read_yaml(args.scenario).get("formation")
    return formation.get("edges") if isinstance(formation, dict) else None


def main(args: argparse.Namespace) -> int:
    from snakeform.config import load_scenario
    from snakeform.log.signals import graceful_signals, signal_name
    from snakeform.outputs import check_output_file, default_log_path, make_parent, remove_empty
    from snakeform.sim import RunOptions, run

    if args.port is not None and not args.live:
        raise InputError("--port", "", "is only used with --live")
    if args.out is not None:  # before any work: a bad --out must not wait for the spawn search
        check_output_file(args.out, "--out", args.force, ".mcap", inputs=(args.scenario,))
    with graceful_signals(defer=False) as stop:
        try:
            scenario = load_scenario(args.scenario, overrides_from(args))
        except InputError as e:
            raise blame_override(e, args) from None
        out = args.out or default_log_path(Path("logs"), scenario.name, scenario.seed)
        flag = "--out" if args.out else "the default --out"
        # again with the world file the scenario names, which --force must not overwrite either
        inputs = (args.scenario, scenario.world_path)
        check_output_file(out, flag, args.force, ".mcap", inputs=inputs)
        made = make_parent(out, flag)
        live = None
        try:
            if getattr(args, "live", False):
                from snakeform.log.live import DEFAULT_PORT, LiveView
                from snakeform.sim.loop import formation_of

                port = DEFAULT_PORT if args.port is None else args.port
                scans = getattr(args, "scan_rate", None) != 0
                live = LiveView(formation_of(scenario).size, port, scans=scans)
                print(f"live: ws://127.0.0.1:{live.port} (Foxglove: Open connection)", flush=True)
            result = run(
                scenario,
                RunOptions(
                    out=out,
                    gui=args.gui,
                    progress=wants_progress(args),
                    stop=stop,
                    overwrite=args.force,
                    tee=None if live is None else live.publish,
                    realtime=getattr(args, "realtime", False),
                    scan_rate_hz=getattr(args, "scan_rate", None),
                ),
            )
        except BaseException:  # no log written (no place to spawn, a signal in the set-up)
            remove_empty(made)
            raise
        finally:
            if live is not None:
                live.close()
    n_f = result.robots - 1
    print(
        f"{one_line(scenario.name)}: {counted(result.robots, 'robot')} (1 leader, "
        f"{counted(n_f, 'follower')}), {result.mode}, seed {result.seed}"
    )
    short = 0 < result.sim_s < 0.1  # one tick of 0.03 s read 'simulated 0.0 s'
    sim = f"{result.sim_s:.3g}" if short else f"{result.sim_s:.1f}"
    print(
        f"simulated {sim} s in {result.wall_s:.1f} s wall "
        f"(real-time factor {result.rtf:.1f}x); collisions: {len(result.collisions)}"
    )
    print(f"log: {one_line(str(out))}")
    if result.interrupted is not None:
        code = 128 + result.interrupted
        print(
            f"interrupted by {signal_name(result.interrupted)}; the log is finished and "
            f"readable: {one_line(str(out))}",
            file=sys.stderr,
        )
        return code
    return 0
