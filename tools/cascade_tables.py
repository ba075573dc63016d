"""The tables of docs/cascades.md, from the cells.csv and compare.csv that sweeps write.

For each sweep folder given, one table per chain length: the policies' means with their 95 %
bootstrap intervals (the sweep's own, from cells.csv), then the policies compared against one
reference policy on the same metrics (compare.csv, paired by seed within each cell).

Run: python tools/cascade_tables.py sweeps/cascade_study_forest [more sweep folders]
     [--against paper]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path

FOLLOWERS = "formation.followers"
POLICY = "policy"
# (metric, column title, digits)
SHOWN = (
    ("survived", "survived", 2),
    ("max_cascade_depth", "max depth", 2),
    ("geometric_losses", "geometric losses", 1),
    ("open_losses", "open at end", 2),
    ("gave_up", "give-ups", 1),
    ("mean_reacquire_s", "reacquire s", 1),
)


def _num(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


def _interval(mean: float, lo: float, hi: float, digits: int) -> str:
    mean, lo, hi = mean + 0.0, lo + 0.0, hi + 0.0  # no "-0.00" for a flipped zero
    if math.isnan(mean):
        return "-"
    if math.isnan(lo):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _fail(message: str) -> None:
    print(f"cascade_tables: {message}", file=sys.stderr)
    raise SystemExit(2)


def _read(path: Path, needed: Sequence[str]) -> list[dict[str, str]]:
    """The rows of a sweep's csv file; a missing file or column is a one-line error (exit 2)."""
    if not path.is_file():
        _fail(f"{path}: not found (run the sweep first)")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in needed if c not in (reader.fieldnames or ())]
        if missing:
            _fail(f"{path}: no column {', '.join(missing)} (a sweep over {FOLLOWERS} and {POLICY})")
        return list(reader)


def cell_tables(folder: Path) -> str:
    """Per chain length, each policy's mean [interval] of the SHOWN metrics."""
    cells = _read(folder / "cells.csv", [FOLLOWERS, POLICY, "runs"])
    out = []
    for n in sorted({c[FOLLOWERS] for c in cells}, key=int):
        sel = [c for c in cells if c[FOLLOWERS] == n]
        runs = {c["runs"] for c in sel}
        out.append(f"**{n} followers** ({'/'.join(sorted(runs))} runs per policy)\n")
        out.append("| policy | " + " | ".join(t for _, t, _ in SHOWN) + " |")
        out.append("|---|" + "---:|" * len(SHOWN))
        for c in sel:
            vals = [
                _interval(_num(c[f"{m}_mean"]), _num(c[f"{m}_lo"]), _num(c[f"{m}_hi"]), d)
                for m, _, d in SHOWN
            ]
            out.append(f"| {c[POLICY]} | " + " | ".join(vals) + " |")
        out.append("")
    return "\n".join(out)


def compare_table(folder: Path, against: str) -> str:
    """Each policy minus ``against`` on the SHOWN metrics, per chain length (paired by seed),
    as difference [interval] and the permutation test's p-value."""
    rows = _read(folder / "compare.csv", ["cell", "metric", "a", "b", "diff", "lo", "hi", "p"])

    # compare.csv names a cell by its short axis names: "followers=10, dropout_rate=0.15"
    def followers(cell: str) -> int:
        return int(cell.split(",")[0].split("=")[1])

    cells = sorted({r["cell"] for r in rows if r["cell"].startswith("followers=")}, key=followers)
    out = [
        f"| followers | policy - {against} | " + " | ".join(t for _, t, _ in SHOWN) + " |",
        "|---|---|" + "---:|" * len(SHOWN),
    ]
    for cell in cells:
        sel = [r for r in rows if r["cell"] == cell and against in (r["a"], r["b"])]
        others = sorted({r["b"] if r["a"] == against else r["a"] for r in sel})
        for other in others:
            vals = []
            for m, _, d in SHOWN:
                r = next((x for x in sel if x["metric"] == m and other in (x["a"], x["b"])), None)
                if r is None:
                    vals.append("-")
                    continue
                sign = 1.0 if r["a"] == other else -1.0  # compare.csv holds a - b
                lo, hi = sign * _num(r["lo"]), sign * _num(r["hi"])
                diff = _interval(sign * _num(r["diff"]), min(lo, hi), max(lo, hi), d)
                p = _num(r["p"])
                vals.append(diff if math.isnan(p) else f"{diff}, p {p:.2g}")
            out.append(f"| {followers(cell)} | {other} | " + " | ".join(vals) + " |")
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="sweep output folders")
    ap.add_argument("--against", default="paper", help="the reference policy (default: paper)")
    args = ap.parse_args()
    for folder in args.folders:
        print(f"### {folder.name}\n")
        print(cell_tables(folder))
        print(f"Against `{args.against}`, paired by seed within each chain length:\n")
        print(compare_table(folder, args.against))


if __name__ == "__main__":
    main()
