"""Write the reference logs ``make replay-check`` replays (build/replay-refs/ by default).

    python tools/gen_replay_refs.py [--out DIR] [--force]

Each is a short run of scenarios/paper_two_rooms.yaml (2 followers, 4 s, a 91-beam lidar to
keep the file small) in one fidelity mode. Logs are not kept in git: record them with the code
before a change (``make replay-refs``), and ``make replay-check`` replays them through the code
after it; ``snakeform replay`` must reproduce them with no overrides unless the change alters the
followers' commands on purpose. tests/test_replay.py writes them afresh in a temporary folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "build" / "replay-refs"
MODES = ("kinematic", "dynamic")
OVERRIDES = {
    "formation.followers": 2,
    "formation.edges": None,
    "duration_s": 4.0,
    "sensors.lidar.beams": 91,
}


def reference_path(mode: str, out: Path = OUT) -> Path:
    """The reference log of ``mode`` in the folder ``out``."""
    return out / f"{mode}.mcap"


def write_references(out: Path) -> list[tuple[Path, int]]:
    """Run each mode's reference scenario into ``out`` (created; existing logs overwritten);
    return each log's path and its number of ticks."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for mode in MODES:
        path = reference_path(mode, out)
        scenario = load_scenario(
            ROOT / "scenarios" / "paper_two_rooms.yaml", {**OVERRIDES, "mode": mode}
        )
        written.append((path, run(scenario, RunOptions(out=path, overwrite=True)).ticks))
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help="folder of the logs (build/replay-refs)")
    ap.add_argument("--force", action="store_true", help="overwrite existing reference logs")
    args = ap.parse_args(argv)
    existing = [p for p in (reference_path(m, args.out) for m in MODES) if p.exists()]
    if existing and not args.force:
        print(f"{existing[0]}: exists (use --force to overwrite)", file=sys.stderr)
        return 2
    for path, ticks in write_references(args.out):
        print(f"{path}: {ticks} ticks, {path.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
