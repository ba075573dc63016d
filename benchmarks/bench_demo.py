"""``make demo``'s wall time: its run and its report (issue 12's target: at most 40 s on a quiet
2-core machine).

The demo's commands are read from the Makefile's ``demo`` recipe (``snakeform run`` of the
paper's scenario with 3 followers, dynamic, 200 s, then ``snakeform report`` of its log), with
``logs/`` replaced by a temporary directory, so the benchmark runs what ``make demo`` runs and
never touches logs/. Each command is a subprocess of this interpreter
(``python -m snakeform.cli ...``), timed in wall-clock (``time.perf_counter``) and in CPU time
(the finished child's user + system time, ``resource.getrusage(RUSAGE_CHILDREN)``); the demo's
wall time is the sum of the two. Median over ROUNDS rounds (1 with --quick).

Then (not with --quick) the run, cut to its first PROFILE_RUN_S simulated seconds, and the report
run once more under cProfile, and the functions with the largest cumulative time (snakeform's
and matplotlib's) are tabulated: what dominates each.

Prints markdown; writes benchmarks/out/demo.json. Run: python benchmarks/bench_demo.py [--quick]
"""

from __future__ import annotations

import os
import pstats
import re
import resource
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, figure, median, parse_args, publish, table

ROUNDS = 3
TARGET_S = 40.0
PROFILE_ROWS = 12
PROFILE_RUN_S = 40.0


def demo_commands(makefile: Path = ROOT / "Makefile") -> list[list[str]]:
    """The argument lists of the ``demo`` recipe's snakeform commands, as written."""
    lines = makefile.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if re.match(r"demo\s*:", line))
    out = []
    for line in lines[start + 1 :]:
        if not line.startswith("\t"):
            break
        words = shlex.split(line.strip())
        if words and words[0].endswith("/snakeform"):
            out.append(words[1:])
    if [w[0] for w in out] != ["run", "report"]:
        raise SystemExit(f"{makefile}: the demo recipe is not a run and a report: {out}")
    return out


def in_dir(args: list[str], folder: Path) -> list[str]:
    """args with every ``logs/...`` path moved into folder and the repository's files (the
    scenario) made absolute: the commands run in folder, so that ``python -m`` imports snakeform
    from PYTHONPATH or the installed package, not from the current directory."""
    out = []
    for a in args:
        if a.startswith("logs/"):
            out.append(str(folder / a.removeprefix("logs/")))
        else:
            out.append(str(ROOT / a) if (ROOT / a).is_file() else a)
    return out


def timed(args: list[str], cwd: Path) -> tuple[float, float]:
    """(wall s, CPU s) of ``python -m snakeform.cli args`` run to its end."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "snakeform.cli", *args],
        cwd=cwd,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu


def profile_rows(args: list[str], cwd: Path, out: Path) -> list[list]:
    """[function, cumulative s, own s, calls] of the PROFILE_ROWS snakeform and matplotlib
    functions with the largest cumulative time in one profiled run of the command."""
    subprocess.run(
        [sys.executable, "-m", "cProfile", "-o", str(out), "-m", "snakeform.cli", *args],
        cwd=cwd,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    stats = pstats.Stats(str(out)).stats
    rows = []
    for (file, line, name), (_, calls, own, cum, _) in stats.items():
        if "snakeform" in file or "matplotlib" in file:
            where = file.split("site-packages/")[-1].split(str(ROOT) + "/")[-1]
            rows.append([f"{where}:{line} {name}", cum, own, calls])
    rows.sort(key=lambda r: -r[1])
    return rows[:PROFILE_ROWS]


def main() -> int:
    args = parse_args(__doc__.splitlines()[0])
    rounds = 1 if args.quick else ROUNDS
    run_cmd, report_cmd = demo_commands()
    load = [round(x, 2) for x in os.getloadavg()]
    runs, reports, rows = [], [], []
    with tempfile.TemporaryDirectory(prefix="bench-demo-") as tmp:
        folder = Path(tmp)
        for k in range(rounds):
            r = timed(in_dir(run_cmd, folder), folder)
            p = timed(in_dir(report_cmd, folder), folder)
            runs.append(r)
            reports.append(p)
            rows.append([k + 1, r[0], r[1], p[0], p[1], r[0] + p[0]])
        log_mb = (folder / "demo.mcap").stat().st_size / 1e6
        profiles = {
            name: [] if args.quick else profile_rows(in_dir(cmd, folder), folder, folder / "p")
            for name, cmd in (
                ("run", [*run_cmd, "--duration", f"{PROFILE_RUN_S:g}"]),
                ("report", report_cmd),
            )
        }
    total = median([r[0] + p[0] for r, p in zip(runs, reports, strict=True)])
    figures = [
        figure("make demo, wall time (run + report)", total, "s", target=("<=", TARGET_S)),
        figure("make demo's run, wall time", median([w for w, _ in runs]), "s"),
        figure("make demo's run, CPU time", median([c for _, c in runs]), "s"),
        figure("make demo's report, wall time", median([w for w, _ in reports]), "s"),
        figure("make demo's report, CPU time", median([c for _, c in reports]), "s"),
    ]
    publish(
        "demo",
        "make demo: run and report",
        figures,
        tables=[
            table(
                "Rounds (s)",
                ["round", "run wall", "run CPU", "report wall", "report CPU", "demo wall"],
                rows,
            ),
            *(
                table(
                    f"The {name} profiled once (cProfile; s, inflated by the profiler"
                    + (f"; the first {PROFILE_RUN_S:g} s simulated)" if name == "run" else ")"),
                    ["function", "cumulative s", "own s", "calls"],
                    rows,
                )
                for name, rows in profiles.items()
            ),
        ],
        params={
            "run": " ".join(run_cmd),
            "report": " ".join(report_cmd),
            "rounds": rounds,
            "quick": args.quick,
            "load_avg_at_start": load,
            "log_mb": log_mb,
        },
        notes=[
            "The Makefile's demo recipe with logs/ moved to a temporary directory; each command "
            "a fresh process (imports included), as make runs it.",
        ],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
