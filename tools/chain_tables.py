"""The run-matrix tables of docs/chains.md, from the results.csv that sweeps write.

A sweep folder holds one row per run; the runs of a cell (one value of every grid axis, the
seeds apart) are counted, not averaged: the chain matrix asks whether *every* run of a cell
holds together. One table per sweep folder, a row per cell:

    runs | collisions | survived | give-ups | losses | max depth | causes | seeds not survived

collisions and give-ups are totals over the cell's runs (with the number of runs that had any),
survived is "k of n", losses the median and range over the runs, max depth the deepest causal
cascade, causes the losses' causes summed over the runs (the camera's reason for most of each
loss's missed frames: light, out_of_fov, occluded, ...; "-" where results.csv has no
loss_causes column). ``--by AXIS`` puts one axis across the columns instead (e.g.
controller.tracking), a cell then reading "collisions / survived / give-ups".

Run: python tools/chain_tables.py sweeps/chains_warehouse [more sweep folders] [--by AXIS]
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

from snakeform.sweep.results import METRIC_NAMES

NEEDED = ("seed", "status", *METRIC_NAMES)


def _fail(message: str) -> None:
    print(f"chain_tables: {message}", file=sys.stderr)
    raise SystemExit(2)


def read_runs(folder: Path) -> tuple[list[str], list[dict[str, str]]]:
    """(the grid's axes, the rows) of a sweep folder's results.csv; a missing file or column
    is a one-line error (exit 2)."""
    path = folder / "results.csv"
    if not path.is_file():
        _fail(f"{path}: not found (run the sweep first)")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        names = list(reader.fieldnames or ())
        missing = [c for c in NEEDED if c not in names]
        if missing:
            _fail(f"{path}: no column {', '.join(missing)} (not a sweep's results.csv)")
        rows = list(reader)
    # The axes stand between the seed and the first metric (snakeform.sweep.results).
    axes = names[names.index("seed") + 1 : names.index(METRIC_NAMES[0])]
    return axes, rows


def _true(text: str) -> bool:
    return text.strip().lower() == "true"


def _int(text: str) -> int:
    return int(float(text)) if text not in ("", None) else 0


def cell_figures(rows: Sequence[dict[str, str]]) -> dict[str, object]:
    """The counts of one cell's runs (failed runs counted apart, never as survivors)."""
    ok = [r for r in rows if r["status"] == "ok"]
    losses = [_int(r["loss_events"]) for r in ok]
    causes: dict[str, int] | None = None
    if all("loss_causes" in r for r in ok):
        causes = {}
        for r in ok:
            for cause, n in json.loads(r["loss_causes"] or "{}").items():
                causes[cause] = causes.get(cause, 0) + int(n)
    return {
        "runs": len(rows),
        "failed": len(rows) - len(ok),
        "collisions": sum(_int(r["collisions"]) for r in ok),
        "collided_runs": sum(_int(r["collisions"]) > 0 for r in ok),
        "survived": sum(_true(r["survived"]) for r in ok),
        "gave_up": sum(_int(r["gave_up"]) for r in ok),
        "gave_up_runs": sum(_int(r["gave_up"]) > 0 for r in ok),
        "losses": (statistics.median(losses), min(losses), max(losses)) if losses else None,
        "max_depth": max((_int(r["max_cascade_depth"]) for r in ok), default=0),
        "causes": causes,
        "not_survived": sorted(
            (_int(r["seed"]) for r in ok if not _true(r["survived"])),
        ),
    }


def _cells(axes: Sequence[str], rows: Sequence[dict[str, str]]) -> dict[tuple, list]:
    cells: dict[tuple, list] = {}
    for r in rows:
        cells.setdefault(tuple(r[a] for a in axes), []).append(r)
    return cells


def _losses(f: dict) -> str:
    if f["losses"] is None:
        return "-"
    med, lo, hi = f["losses"]
    return f"{med:g} ({lo}-{hi})" if lo != hi else f"{med:g}"


def _causes(f: dict) -> str:
    if f["causes"] is None:
        return "-"
    ranked = sorted(f["causes"].items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{cause} {n}" for cause, n in ranked) or "none"


def _short(f: dict) -> str:
    failed = f", {f['failed']} failed" if f["failed"] else ""
    return f"{f['collisions']} / {f['survived']} of {f['runs']} / {f['gave_up']}{failed}"


def table(folder: Path, by: str | None = None) -> str:
    """The markdown table of one sweep folder (see the module docstring)."""
    axes, rows = read_runs(folder)
    if by is not None and by not in axes:
        _fail(f"{folder / 'results.csv'}: no grid axis {by} (axes: {', '.join(axes) or 'none'})")
    if by is None:
        head = [*axes, "runs", "collisions (runs)", "survived", "give-ups (runs)", "losses",
                "max depth", "causes", "not survived (seeds)"]  # fmt: skip
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for key, sel in _cells(axes, rows).items():
            f = cell_figures(sel)
            failed = f" ({f['failed']} failed)" if f["failed"] else ""
            vals = [
                *key,
                f"{f['runs']}{failed}",
                f"{f['collisions']} ({f['collided_runs']})",
                f"{f['survived']} of {f['runs']}",
                f"{f['gave_up']} ({f['gave_up_runs']})",
                _losses(f),
                str(f["max_depth"]),
                _causes(f),
                ", ".join(map(str, f["not_survived"])) or "-",
            ]
            out.append("| " + " | ".join(vals) + " |")
        return "\n".join(out) + "\n"
    rest = [a for a in axes if a != by]
    across = list(dict.fromkeys(r[by] for r in rows))
    head = [*rest, *across]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, sel in _cells(rest, rows).items():
        by_value = _cells([by], sel)
        vals = [_short(cell_figures(by_value[(v,)])) if (v,) in by_value else "-" for v in across]
        out.append("| " + " | ".join([*key, *vals]) + " |")
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="sweep output folders")
    ap.add_argument(
        "--by",
        help="a grid axis across the columns, each cell 'collisions / survived / give-ups'",
    )
    args = ap.parse_args()
    for folder in args.folders:
        print(f"### {folder.name}\n")
        print(table(folder, args.by))


if __name__ == "__main__":
    main()
