"""Shared helpers of the benchmark scripts: timing, machine facts, the result format.

Every ``benchmarks/bench_<name>.py`` script prints a markdown section and writes
``benchmarks/out/<name>.json``; ``benchmarks/run_all.py`` runs them all and regenerates
docs/performance.md from those files. The machine is shared and noisy, so every figure is a
median over repeats, and every comparison is a ratio against a baseline measured in the same
run, alternating the two so that a change in the machine's load affects both alike.

The result file (:func:`write_result`) holds::

    {"benchmark": "<name>", "title": "...", "date": ISO 8601, "machine": {...},
     "params": {...}, "notes": ["..."],
     "figures": [{"name", "value", "unit", "kind": "median" | "ratio", "baseline",
                  "target": {"op": ">=" | "<=", "value"} | null, "met": bool | null}],
     "tables": [{"title", "columns": [...], "rows": [[...], ...]}]}

``figures`` are the headline numbers checked against their targets; ``tables`` carry the
detail. Build figures with :func:`figure` and tables with :func:`table`.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

ROOT = Path(__file__).resolve().parent.parent
PAPER_SCENARIO = ROOT / "scenarios" / "paper_two_rooms.yaml"
# The paper's start has room for 8 followers; longer chains run two_rooms_door.yaml, which
# starts 5.1 m before the door and drives the paper's route from it (docs/chains.md).
DOOR_SCENARIO = ROOT / "scenarios" / "two_rooms_door.yaml"
PAPER_START_FITS = 8


def paper_chain(followers: int, **overrides: Any):
    """The paper's scenario with a chain of ``followers`` and the given dotted overrides; a
    chain longer than PAPER_START_FITS runs DOOR_SCENARIO instead."""
    from snakeform.config import load_scenario

    path = PAPER_SCENARIO if followers <= PAPER_START_FITS else DOOR_SCENARIO
    return load_scenario(path, {"formation.followers": followers, **overrides})


OUT_DIR = Path(__file__).resolve().parent / "out"

T = TypeVar("T")

OPS: Mapping[str, Callable[[float, float], bool]] = {
    ">=": lambda a, b: a >= b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    "<": lambda a, b: a < b,
}


# -- timing -------------------------------------------------------------------------------------


def median(values: Sequence[float]) -> float:
    """The median of a non-empty sequence."""
    if not values:
        raise ValueError("median of nothing")
    return float(statistics.median(values))


def time_call(fn: Callable[[], object], repeats: int, warmup: int = 1) -> list[float]:
    """Wall-clock seconds of ``repeats`` calls of fn (after ``warmup`` untimed calls)."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def alternate(measures: Mapping[str, Callable[[], T]], rounds: int) -> dict[str, list[T]]:
    """Call each measure once per round, in turn (a, b, a, b, ...), and collect what they
    return (typically seconds). Alternating spreads the machine's changing load over all the
    measures alike, so that the medians, and the ratios of paired rounds, compare fairly."""
    out: dict[str, list[T]] = {k: [] for k in measures}
    for _ in range(rounds):
        for k, fn in measures.items():
            out[k].append(fn())
    return out


def paired_ratio(num: Sequence[float], den: Sequence[float]) -> float:
    """The median of the per-round ratios num[i] / den[i] (rounds measured side by side)."""
    return median([a / b for a, b in zip(num, den, strict=True)])


# -- machine and result format ------------------------------------------------------------------


def machine_facts() -> dict[str, Any]:
    """What the figures were measured on (from os and platform)."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        load = None
    try:
        from importlib.metadata import version

        pybullet = version("pybullet")
    except Exception:  # pragma: no cover - pybullet not installed
        pybullet = None
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "pybullet": pybullet,
        "load_avg_1_5_15": load,
    }


def now_iso() -> str:
    return dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat()


def figure(
    name: str,
    value: float,
    unit: str,
    kind: str = "median",
    target: tuple[str, float] | None = None,
    baseline: str | None = None,
    note: str | None = None,
) -> dict[str, Any]:
    """A headline figure. kind: "median" (a median over repeats) or "ratio" (against
    ``baseline``, measured in the same run). target: (op, value) with op in ``OPS``; ``met``
    says whether the figure reaches it (None without a target)."""
    if kind not in ("median", "ratio"):
        raise ValueError(f"kind: must be 'median' or 'ratio', got {kind!r}")
    if kind == "ratio" and not baseline:
        raise ValueError(f"{name}: a ratio needs its baseline")
    met = None
    tgt = None
    if target is not None:
        op, tv = target
        if op not in OPS:
            raise ValueError(f"target op must be one of {sorted(OPS)}, got {op!r}")
        tgt = {"op": op, "value": tv}
        met = bool(math.isfinite(value) and OPS[op](value, tv))
    out = {
        "name": name,
        "value": value,
        "unit": unit,
        "kind": kind,
        "baseline": baseline,
        "target": tgt,
        "met": met,
    }
    if note:
        out["note"] = note
    return out


def table(title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> dict[str, Any]:
    return {"title": title, "columns": list(columns), "rows": [list(r) for r in rows]}


def write_result(
    name: str,
    title: str,
    figures: Sequence[Mapping[str, Any]],
    tables: Sequence[Mapping[str, Any]] = (),
    params: Mapping[str, Any] | None = None,
    notes: Sequence[str] = (),
) -> Path:
    """Write benchmarks/out/<name>.json in the format above and return its path."""
    data = {
        "benchmark": name,
        "title": title,
        "date": now_iso(),
        "machine": machine_facts(),
        "params": dict(params or {}),
        "notes": list(notes),
        "figures": [dict(f) for f in figures],
        "tables": [dict(t) for t in tables],
    }
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    path = OUT_DIR / f"{name}.json"
    path.write_text(json.dumps(data, indent=2, allow_nan=False, default=_jsonable) + "\n")
    return path


def publish(name: str, title: str, figures, tables=(), params=None, notes=()) -> Path:
    """Write the JSON result (:func:`write_result`), print its markdown section and its path."""
    path = write_result(name, title, figures, tables, params, notes)
    print()
    print(markdown(json.loads(path.read_text())))
    print(f"wrote {path}")
    return path


def _jsonable(x: Any) -> Any:
    if hasattr(x, "item"):  # numpy scalars
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


# -- markdown -----------------------------------------------------------------------------------


def fmt(value: Any) -> str:
    """A number for a table: about three significant figures, integers as they are."""
    if isinstance(value, bool) or value is None:
        return "-" if value is None else ("yes" if value else "no")
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        a = abs(value)
        if a >= 100:
            return f"{value:.0f}"
        if a >= 10:
            return f"{value:.1f}"
        if a >= 1:
            return f"{value:.2f}"
        if a == 0:
            return "0"
        return f"{value:.3g}"
    return str(value)


def figure_rows(figures: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = ["| figure | value | kind | target | met |", "|---|---:|---|---|---|"]
    for f in figures:
        kind = f["kind"] if f.get("kind") != "ratio" else f"ratio to {f.get('baseline')}"
        tgt = f.get("target")
        tgt_s = f"{tgt['op']} {fmt(tgt['value'])}" if tgt else "-"
        met = f.get("met")
        met_s = "-" if met is None else ("**yes**" if met else "**no**")
        unit = f" {f['unit']}" if f.get("unit") else ""
        lines.append(f"| {f['name']} | {fmt(f['value'])}{unit} | {kind} | {tgt_s} | {met_s} |")
    return lines


def table_rows(t: Mapping[str, Any]) -> list[str]:
    cols = t["columns"]
    lines = [f"**{t['title']}**", "", "| " + " | ".join(cols) + " |"]
    lines.append("|" + "|".join("---" for _ in cols) + "|")
    for r in t["rows"]:
        lines.append("| " + " | ".join(fmt(v) for v in r) + " |")
    return lines


def markdown(result: Mapping[str, Any], level: int = 2) -> str:
    """A result (as written by :func:`write_result`) as a markdown section."""
    h = "#" * level
    m = result.get("machine", {})
    lines = [f"{h} {result.get('title', result.get('benchmark'))}", ""]
    lines.append(
        f"Measured {result.get('date', '?')} on {m.get('cores', '?')} cores, "
        f"{m.get('processor', '?')}, {m.get('platform', '?')}, Python {m.get('python', '?')}, "
        f"pybullet {m.get('pybullet', '?')}; load average at the end "
        f"{m.get('load_avg_1_5_15', '?')}."
    )
    lines.append("")
    for n in result.get("notes", []):
        lines += [n, ""]
    if result.get("figures"):
        lines += figure_rows(result["figures"]) + [""]
    for t in result.get("tables", []):
        lines += table_rows(t) + [""]
    return "\n".join(lines).rstrip() + "\n"


def parse_args(description: str, argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The common command line: ``--quick`` (fewer repeats, shorter runs: what
    ``make bench`` uses)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument(
        "--quick", action="store_true", help="fewer repeats and shorter runs (make bench)"
    )
    return p.parse_args(sys.argv[1:] if argv is None else argv)
