"""Run the chains that show issue 13's loss mechanisms and print one JSON line per run.

    python tools/loss_cases.py [--cases corridor-3 two_rooms_door-5 ...] [--mode dynamic]
                               [--set follower.fixes=[]] [--out DIR]

Each case is a shipped scenario with N followers from its shipped start (seed 1). A line holds
the run's sweep metrics (collisions, losses, recovered, gave up, survived), and per follower
the give-ups, the share of time in state too_close, and the number of region changes
(docs/chains.md, "Loss handling").
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from snakeform.analysis import Run
from snakeform.analysis.summary import run_metrics
from snakeform.commands.args import key_value
from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run

CASES = {
    "corridor-3": ("scenarios/corridor.yaml", 3),
    "corridor-5": ("scenarios/corridor.yaml", 5),
    "two_rooms_door-5": ("scenarios/two_rooms_door.yaml", 5),
    "two_rooms_door-10": ("scenarios/two_rooms_door.yaml", 10),
}


LOST_STATES = ("lost", "path_following", "recovery", "gave_up")


def follower_figures(log: Path, rho_min: float = 1.0) -> dict[str, dict[str, float]]:
    """Per follower: the share of ticks in too_close and in gave_up, the number of region
    changes, and near_rejected: camera frames that saw the predecessor nearer than rho_min
    while the follower was in a lost state (the tick's controller state after the frame)."""
    r = Run(log)
    out = {}
    for name in r.followers:
        tab = r.table(f"/{name}/controller")
        det = r.table(f"/{name}/detection")
        states = np.asarray(tab["state"]).astype(str)
        regions = np.asarray(tab["region"]).astype(str)
        rho = np.array([np.nan if x is None else x for x in det["rho"]], dtype=float)
        near = np.asarray(det["visible"], dtype=bool) & (rho < rho_min)
        at = np.searchsorted(tab["time_s"], det["time_s"][near]).clip(0, len(states) - 1)
        out[name] = {
            "too_close_pct": round(100.0 * float(np.mean(states == "too_close")), 2),
            "gave_up_pct": round(100.0 * float(np.mean(states == "gave_up")), 2),
            "region_changes": int(np.count_nonzero(regions[1:] != regions[:-1])),
            "near_rejected": int(np.isin(states[at], LOST_STATES).sum()),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--mode", default="dynamic", choices=("kinematic", "dynamic"))
    ap.add_argument("--set", type=key_value, action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--reuse", action="store_true", help="read a case's log if it exists")
    ap.add_argument("--force", action="store_true", help="overwrite a case's log if it exists")
    a = ap.parse_args()
    over = dict(a.set)
    out = a.out or Path(tempfile.mkdtemp(prefix="loss_cases_"))
    out.mkdir(parents=True, exist_ok=True)
    logs = {case: out / f"{case}-{a.mode}.mcap" for case in a.cases}
    taken = [log for log in logs.values() if log.exists()]
    if taken and not (a.reuse or a.force):  # refused before the first case runs
        ap.error(f"{taken[0]} exists; pass --reuse to read it or --force to overwrite it")
    for case, log in logs.items():
        path, n = CASES[case]
        sc = load_scenario(path, {"formation.followers": n, "mode": a.mode, **over})
        if not (a.reuse and log.exists()):
            run(sc, RunOptions(out=log, overwrite=a.force))
        row = run_metrics(log)
        keep = ("collisions", "loss_events", "recovered", "gave_up", "survived", "sim_s")
        line = {"case": case, "mode": a.mode, "set": over, **{k: row[k] for k in keep}}
        line["followers"] = follower_figures(log, sc.controller.rho_min)
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
