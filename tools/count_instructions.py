"""The CPU instructions a run's log costs per tick, counted by callgrind: a figure that the
machine's load does not move.

On the shared 2-core machine, wall and CPU time move by 2x from one hour to the next, so an
A/B of a change of a few per cent in the log's cost needs many alternating rounds, and often
cannot tell. Valgrind's callgrind counts the instructions a process executes instead, which
for the same code and input agree to within 1 % from run to run (the worker thread's timing
moves a few waits). This script records the ticks of one run once, with this checkout
(:func:`snakeform.sim.loop.recorded`), then, for each checkout given, writes them through
:class:`~snakeform.log.runlog.RunLog` under callgrind in fresh processes: once, and ``--reps``
times over. The difference of the two counts, divided by the extra ticks, is the
log's instructions per tick, imports and set-up excluded, on every thread (the main thread's
encoding and the worker's zstd); zstd's share is read from the counts of the zstandard
module's functions.

A count is not a time: an instruction of Python's interpreter costs more than one of zstd's
inner loops, and a ``rep movsb`` copy counts one instruction per byte. Compare counts of the
same work, before and after a change. Each count takes about a minute (callgrind runs the
interpreter some 50 times slower); the two counts of a checkout run side by side.

    python tools/count_instructions.py [--followers 9] [--seconds 3] [--reps 3]
        [--checkout DIR ...]      # clones or worktrees of the project (default: this one)
        [--log-options JSON]      # RunLog.open's keywords, e.g. a sweep's log:
                                  # '{"content": "metrics", "compression": "lz4"}'

Needs valgrind (``callgrind_annotate`` comes with it).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "two_rooms_door.yaml"

# Run in each checkout: write the pickled ticks through RunLog ``reps`` times.
_CHILD = """
import json, pickle, sys
from pathlib import Path
from snakeform.log.runlog import RunLog
header, records = pickle.loads(Path(sys.argv[1]).read_bytes())
options = json.loads(sys.argv[4])
for _ in range(int(sys.argv[2])):
    log = RunLog.open(Path(sys.argv[3]), header, overwrite=True, **options)
    for record in records:
        log.tick(record)
    log.close(wall_s=0.0, interrupted=None, sim_s=records[-1].t_ns / 1e9)
"""
_COUNT = re.compile(r"^\s*([\d,]+)\s")


def counts(annotated: str) -> tuple[int, int]:
    """(all instructions, zstandard's) from ``callgrind_annotate --inclusive=no`` output: the
    PROGRAM TOTALS line, and the sum of the lines of functions in zstandard's module."""
    total, zstd = None, 0
    for line in annotated.splitlines():
        m = _COUNT.match(line)
        if m is None:
            continue
        n = int(m.group(1).replace(",", ""))
        if "PROGRAM TOTALS" in line:
            total = n
        elif "/zstandard/" in line:
            zstd += n
    if total is None:
        raise ValueError("no PROGRAM TOTALS line in callgrind_annotate's output")
    return total, zstd


def per_tick(once: tuple[int, int], more: tuple[int, int], extra_ticks: int) -> tuple[float, float]:
    """(instructions, zstd's) per tick: the counts of the longer run less the shorter's."""
    return ((more[0] - once[0]) / extra_ticks, (more[1] - once[1]) / extra_ticks)


def record(followers: int, seconds: float, out: Path) -> int:
    """Record the ticks of SCENARIO with this many followers, kinematic, into out (pickled
    with the run's header); the number of ticks."""
    from snakeform.config import load_scenario
    from snakeform.sim.loop import recorded

    overrides = {"formation.followers": followers, "mode": "kinematic", "duration_s": seconds}
    header, records = recorded(load_scenario(SCENARIO, overrides))
    out.write_bytes(pickle.dumps((header, records)))
    return len(records)


def count(
    checkout: Path, ticks_file: Path, reps: int, work: Path, log_options: str = "{}"
) -> tuple[int, int]:
    """(all instructions, zstandard's) of writing the ticks reps times, in checkout, with
    RunLog.open's keywords ``log_options`` (JSON)."""
    tag = hashlib.sha1(f"{checkout}|{reps}|{log_options}".encode()).hexdigest()[:12]
    out_file = work / f"callgrind.{tag}"
    # One hash seed: str hashes, and so dict probes, would otherwise differ from run to run.
    env = {**os.environ, "PYTHONPATH": str(checkout), "PYTHONHASHSEED": "0"}
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}", sys.executable]
    cmd += ["-c", _CHILD, str(ticks_file), str(reps), str(work / f"log.{tag}.mcap"), log_options]
    subprocess.run(cmd, env=env, cwd=checkout, check=True, capture_output=True)
    annotate = ["callgrind_annotate", "--inclusive=no", "--threshold=100", str(out_file)]
    text = subprocess.run(annotate, check=True, capture_output=True, text=True).stdout
    return counts(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--followers", type=int, default=9)
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated s of the run")
    parser.add_argument("--reps", type=int, default=3, help="times the longer count writes it")
    parser.add_argument("--checkout", type=Path, action="append", default=None)
    parser.add_argument("--log-options", default="{}", help="RunLog.open's keywords, a JSON object")
    args = parser.parse_args(argv)
    try:
        options = json.loads(args.log_options)
    except json.JSONDecodeError as exc:
        parser.error(f"--log-options: not JSON: {exc}")
    if not isinstance(options, dict):
        parser.error("--log-options: not a JSON object")
    if args.reps < 2 or args.followers < 0 or not args.seconds > 0:
        parser.error("--reps must be at least 2, --followers >= 0 and --seconds > 0")
    missing = [tool for tool in ("valgrind", "callgrind_annotate") if shutil.which(tool) is None]
    if missing:
        print(
            f"count_instructions: {', '.join(missing)} not found: install valgrind", file=sys.stderr
        )
        return 2
    checkouts = [c.resolve() for c in (args.checkout or [ROOT])]
    for c in checkouts:
        if not (c / "snakeform" / "__init__.py").is_file():
            print(f"count_instructions: {c}: not a checkout of snakeform", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory(prefix="count-instructions-") as tmp:
        work = Path(tmp)
        ticks_file = work / "ticks.pickle"
        ticks = record(args.followers, args.seconds, ticks_file)
        print(f"{args.followers + 1} robots, {ticks} ticks of {SCENARIO.name}, kinematic")
        print(f"RunLog.open's keywords: {args.log_options}\n")
        print("| checkout | commit | instructions per tick | of which zstd | ratio to the first |")
        print("|---|---|---:|---:|---:|")
        first = None
        for checkout in checkouts:
            try:
                with ThreadPoolExecutor(2) as pool:
                    once, more = pool.map(
                        lambda reps, c=checkout: count(c, ticks_file, reps, work, args.log_options),
                        (1, args.reps),
                    )
            except subprocess.CalledProcessError as exc:  # e.g. a checkout whose types differ
                last = (exc.stderr or b"").decode(errors="replace").strip().splitlines()[-1:]
                print(f"count_instructions: {checkout}: {' '.join(last)}", file=sys.stderr)
                return 2
            total, zstd = per_tick(once, more, (args.reps - 1) * ticks)
            first = first or total
            # "-dirty": the checkout's counted code is not its commit's alone.
            commit = subprocess.run(
                ["git", "describe", "--always", "--dirty", "--abbrev=7"],
                cwd=checkout,
                capture_output=True,
                text=True,
            ).stdout.strip()
            print(
                f"| {checkout} | {commit or '-'} | {total / 1e6:.3f} M | {zstd / 1e6:.3f} M "
                f"| {total / first:.4f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
