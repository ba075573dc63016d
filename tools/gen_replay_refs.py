"""Write the reference logs ``make replay-check`` replays (tests/data/replay/), once.

    python tools/gen_replay_refs.py [--force]

Each is a short run of scenarios/paper_two_rooms.yaml (2 followers, 4 s, a 91-beam lidar to
keep the file small) in one fidelity mode. ``snakeform replay`` must reproduce them with no
overrides; after a change that alters the followers' commands on purpose, regenerate them with
this tool and say so in the commit.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "data" / "replay"
MODES = ("kinematic", "dynamic")
OVERRIDES = {
    "formation.followers": 2,
    "formation.edges": None,
    "duration_s": 4.0,
    "sensors.lidar.beams": 91,
}


def reference_path(mode: str) -> Path:
    """The reference log of ``mode``."""
    return OUT / f"{mode}.mcap"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true", help="overwrite existing reference logs")
    args = ap.parse_args(argv)
    paths = [reference_path(m) for m in MODES]
    existing = [p for p in paths if p.exists()]
    if existing and not args.force:
        print(f"{existing[0]}: exists (use --force to overwrite)", file=sys.stderr)
        return 2
    OUT.mkdir(parents=True, exist_ok=True)
    for mode, path in zip(MODES, paths, strict=True):
        scenario = load_scenario(
            ROOT / "scenarios" / "paper_two_rooms.yaml", {**OVERRIDES, "mode": mode}
        )
        result = run(scenario, RunOptions(out=path, overwrite=True))
        print(f"{path.relative_to(ROOT)}: {result.ticks} ticks, {path.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
