"""A sweep's written summary: summary.md (method, cost, the tables), cells.csv (every cell's
means and intervals) and compare.csv (every policy pair on every metric, pooled and per cell).
The statistics are those of :mod:`snakeform.sweep.stats`."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from snakeform.sweep.results import plain_scalar
from snakeform.sweep.stats import (
    CONFIDENCE,
    N_RESAMPLES,
    Comparison,
    cell_estimates,
    compare_policies,
    metrics_in,
)
from snakeform.sweep.summary import policy_axis, summary_table

if TYPE_CHECKING:
    from snakeform.sweep.spec import Sweep

# The metrics shown in summary.md's cell table (all of them go to cells.csv).
CELL_COLUMNS = (
    "survived",
    "leader_stalled",
    "max_cascade_depth",
    "coincident_max_depth",
    "loss_events",
    "geometric_losses",
    "open_losses",
    "blips",
    "gave_up",
    "mean_reacquire_s",
)


def method_text(seed: int) -> str:
    """The statistics' method, as summary.md states it."""
    pct = f"{CONFIDENCE:.0%}"
    return (
        f"**Statistics.** A cell is one combination of the grid's values; its seeds are "
        f"independent runs. Each mean of a cell has a {pct} percentile bootstrap interval in "
        f"brackets (scipy.stats.bootstrap, {N_RESAMPLES} resamples); the pooled table's plain "
        f"means have none, as they mix cells (the compare tables give the pooled differences "
        f"theirs). The compare table gives, for each "
        f"pair of policies a and b, mean(a) - mean(b) with its bootstrap interval and a two-sided "
        f"permutation test's p-value (scipy.stats.permutation_test, {N_RESAMPLES} resamples, or "
        f"every permutation when there are fewer). Runs are paired by seed and the other axes' "
        f"values when the design is paired (then the interval is that of the mean paired "
        f"difference and the test swaps a and b within pairs); otherwise the groups are "
        f"independent samples. The resampling is seeded from the sweep's first seed ({seed}). "
        f"No correction for multiple comparisons is applied. A run with no value for a metric "
        f"(e.g. no reacquisition to time) is left out of that metric.\n"
    )


def _cost_text(timings: Sequence[Mapping[str, Any]], rows: Sequence[Mapping[str, Any]]) -> str:
    lines = [
        "**Cost.** Each invocation of `snakeform sweep` on this folder: wall time, the CPU time "
        "of the runs it executed (sum of their `cpu_s`), and the CPU time of the driver and its "
        "ended child processes (the local pool; not Ray's workers).\n",
        "| finished (UTC) | backend | workers | runs executed | wall s | runs' CPU s | "
        "process CPU s |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for t in timings:
        lines.append(
            f"| {t.get('finished')} | {t.get('backend')} | {t.get('workers') or '-'} | "
            f"{t.get('executed')}{' (interrupted)' if t.get('interrupted') else ''} | "
            f"{t.get('wall_s', 0):.1f} | {t.get('runs_cpu_s', 0):.1f} | "
            f"{t.get('process_cpu_s', 0):.1f} |"
        )
    ok = [r for r in rows if r.get("status") == "ok" and r.get("cpu_s") is not None]
    if ok:
        cpu = sum(r["cpu_s"] for r in ok)
        wall = sum(r["wall_s"] for r in ok)
        lines.append(
            f"\nPer ok run: {wall / len(ok):.1f} s wall and {cpu / len(ok):.1f} s CPU on "
            f"average ({len(ok)} runs, {cpu:.0f} CPU s in all)."
        )
    return "\n".join(lines) + "\n"


def _cell_name(cell: Sequence[tuple[str, Any]]) -> str:
    return ", ".join(f"{a.rsplit('.', 1)[-1]}={v}" for a, v in cell) or "all runs"


def _p_text(p: float) -> str:
    if math.isnan(p):
        return "-"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _compare_md(comps: Sequence[Comparison], policy: str) -> str:
    lines = [
        f"| metric | {policy} a | {policy} b | n | paired | mean(a) - mean(b) [{CONFIDENCE:.0%}] "
        "| p |",
        "|---|---|---|---:|---|---:|---:|",
    ]
    order = {m: i for i, m in enumerate(dict.fromkeys(c.metric for c in comps))}
    for c in sorted(comps, key=lambda c: order[c.metric]):  # by metric, then pair
        lines.append(
            f"| {c.metric} | {c.a} | {c.b} | {c.n} | {'yes' if c.paired else 'no'} | "
            f"{c.diff.text()} | {_p_text(c.p)} |"
        )
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, header: Sequence[str], lines: Sequence[Sequence[Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for line in lines:
            w.writerow(["" if (isinstance(v, float) and math.isnan(v)) else v for v in line])


def write_summary(
    sweep: Sweep,
    rows: Sequence[Mapping[str, Any]],
    timings: Sequence[Mapping[str, Any]],
    out: Path,
    notes: Sequence[str] = (),
) -> None:
    """Write out/summary.md, out/cells.csv and, with a policy axis, out/compare.csv."""
    seed = sweep.seed_base
    names = list(sweep.axis_names)
    metrics = metrics_in(rows)
    cells = cell_estimates(rows, sweep.axes, metrics, seed)
    _write_csv(
        out / "cells.csv",
        [
            *names,
            "runs",
            "failed",
            *(f"{m}_{k}" for m in metrics for k in ("n", "mean", "lo", "hi")),
        ],
        [
            [*(plain_scalar(v) for _, v in cell), n, failed]
            + [x for m in metrics for x in (e[m].n, e[m].mean, e[m].lo, e[m].hi)]
            for cell, n, failed, e in cells
        ],
    )
    total = sweep.combinations * len(sweep.seeds)
    runs = f"{len(rows)} runs" if len(rows) == total else f"{len(rows)} of its {total} runs so far"
    text = [
        f"# Sweep {sweep.name}\n",
        f"{runs} of {sweep.base.name}: {sweep.combinations} cells x "
        f"{len(sweep.seeds)} seeds ({sweep.seeds[0]} to {sweep.seeds[-1]}).\n",
        method_text(seed),
        _cost_text(timings, rows),
        "## By policy, pooled over the other axes\n",
        summary_table(rows, names, dict(sweep.axes)),
        f"## Per cell: mean [{CONFIDENCE:.0%} bootstrap interval]\n",
    ]
    shown = [m for m in CELL_COLUMNS if m in metrics]
    lines = [
        "| cell | runs | failed | " + " | ".join(shown) + " |",
        "|---|---:|---:|" + "---:|" * len(shown),
    ]
    for cell, n, failed, e in cells:
        lines.append(
            f"| {_cell_name(cell)} | {n} | {failed} | "
            + " | ".join(e[m].text() for m in shown)
            + " |"
        )
    text.append("\n".join(lines) + "\n")
    policy = policy_axis(names)
    if policy is not None and len(dict(sweep.axes)[policy]) > 1:
        pooled = compare_policies(rows, sweep.axes, policy, metrics, seed)
        text += [
            f"## Compare: each {policy} pair, pooled over the other axes\n",
            _compare_md(pooled, policy),
        ]
        others = [(a, v) for a, v in sweep.axes if a != policy]
        per_cell: list[tuple[str, Comparison]] = [("all", c) for c in pooled]
        if others:
            import itertools

            for values in itertools.product(*(v for _, v in others)):
                within = tuple(zip([a for a, _ in others], values, strict=True))
                for c in compare_policies(rows, sweep.axes, policy, metrics, seed, within):
                    per_cell.append((_cell_name(within), c))
            text.append(
                "Per cell (the other axes fixed), the same comparisons are in compare.csv.\n"
            )
        _write_csv(
            out / "compare.csv",
            ["cell", "metric", "a", "b", "n", "paired", "diff", "lo", "hi", "p"],
            [
                [cell, c.metric, c.a, c.b, c.n, c.paired, c.diff.mean, c.diff.lo, c.diff.hi, c.p]
                for cell, c in per_cell
            ],
        )
    if notes:
        text.append("".join(f"- {n}\n" for n in notes))
    (out / "summary.md").write_text("\n".join(text))
