"""A sweep's statistics on constructed results tables, against values computed by hand: means,
percentile bootstrap intervals recomputed with numpy from the same resamples, degenerate
intervals, exact permutation p-values from enumerated permutations, and pairing by seed."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from snakeform.sweep import load_sweep
from snakeform.sweep.report import write_summary
from snakeform.sweep.stats import (
    N_RESAMPLES,
    cell_estimates,
    compare,
    compare_policies,
    mean_ci,
    rng_for,
)

REPO = Path(__file__).resolve().parent.parent


def test_mean_and_percentile_interval_match_numpy_on_the_same_resamples():
    x = [0.0, 1.0, 1.0, 3.0, 5.0, 8.0]
    e = mean_ci(x, np.random.default_rng(11))
    assert e.n == 6 and e.mean == pytest.approx(18.0 / 6)
    # scipy draws the resample indices as one (resamples, n) integers call on the Generator
    idx = np.random.default_rng(11).integers(0, 6, (N_RESAMPLES, 6))
    means = np.asarray(x)[idx].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    assert (e.lo, e.hi) == (pytest.approx(lo, abs=1e-12), pytest.approx(hi, abs=1e-12))
    assert 0.9 < e.lo < e.mean < e.hi < 5.5
    # the same seed gives the same interval; booleans count as 0/1 and None is left out
    assert mean_ci([True, False, None, True, True], rng_for(3, "x")) == mean_ci(
        [1, 0, 1, 1], rng_for(3, "x")
    )


def test_degenerate_and_tiny_samples():
    e = mean_ci([2.5, 2.5, 2.5, 2.5], np.random.default_rng(0))
    assert (e.n, e.mean, e.lo, e.hi) == (4, 2.5, 2.5, 2.5)
    one = mean_ci([7.0], np.random.default_rng(0))
    assert one.n == 1 and one.mean == 7.0 and np.isnan(one.lo) and one.text() == "7.00"
    assert mean_ci([None], np.random.default_rng(0)).text() == "-"
    diff, p = compare([1, 2, 3], [1, 2, 3], True, np.random.default_rng(0))
    assert (diff.mean, diff.lo, diff.hi, p) == (0.0, 0.0, 0.0, 1.0)


def test_paired_permutation_p_value_by_enumeration():
    # differences 1, 2, 3: the 8 sign flips give means 2, 4/3, 2/3, 0, 0, -2/3, -4/3, -2;
    # only the observed one reaches 2, so the two-sided p is 2 * 1/8
    diff, p = compare([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], True, np.random.default_rng(0))
    assert diff.mean == 2.0 and p == pytest.approx(0.25)
    flips = [np.mean(np.array(s) * [1, 2, 3]) for s in itertools.product((1, -1), repeat=3)]
    assert 2 * sum(f >= 2.0 for f in flips) / 8 == pytest.approx(p)


def test_independent_permutation_p_value_by_enumeration():
    # a = {3, 4}, b = {1, 2}: of the 6 ways to pick a from {1, 2, 3, 4}, the differences of
    # means are 2, 1, 0, 0, -1, -2; only the observed one reaches 2: p = 2 * 1/6
    diff, p = compare([3.0, 4.0], [1.0, 2.0], False, np.random.default_rng(0))
    assert diff.mean == 2.0 and p == pytest.approx(1 / 3)
    # the two-sample interval resamples each group: mean(a) - mean(b) lies in [3-2, 4-1]
    assert 1.0 <= diff.lo <= diff.mean <= diff.hi <= 3.0
    # one arm with a single run (the others failed): a difference but no p-value
    diff, p = compare([3.0, 4.0], [None, 1.0], False, np.random.default_rng(0))
    assert diff.mean == 2.5 and math.isnan(p)


def _table(policies=("paper", "stop"), seeds=range(5)):
    """Per seed a run-to-run spread of 10 per seed, and stop = paper + 1 exactly."""
    rows = []
    for n in (2, 4):
        for s in seeds:
            for p in policies:
                depth = 10.0 * s + n + (p == "stop")
                rows.append(
                    {"formation.followers": n, "recovery": p, "seed": s, "status": "ok",
                     "max_cascade_depth": depth, "survived": s % 2 == 0, "loss_events": s,
                     "gave_up": 0, "collisions": 0, "mean_reacquire_s": 1.0 + s}
                )  # fmt: skip
    return rows


AXES = (("formation.followers", (2, 4)), ("recovery", ("paper", "stop")))


def test_cells_and_paired_comparison_on_a_constructed_table():
    rows = _table()
    cells = cell_estimates(rows, AXES, ["max_cascade_depth", "survived"], seed=0)
    assert [c[0] for c in cells] == [
        (("formation.followers", n), ("recovery", p)) for n in (2, 4) for p in ("paper", "stop")
    ]
    cell, runs, failed, est = cells[1]  # N = 2, stop: depths 3, 13, 23, 33, 43
    assert (runs, failed) == (5, 0)
    assert est["max_cascade_depth"].mean == pytest.approx(23.0)
    assert est["survived"].mean == pytest.approx(3 / 5)  # seeds 0, 2, 4
    # pooled over N, paired by (N, seed): every difference is exactly -1, so the interval is
    # [-1, -1]; of the 2^10 within-pair swaps only the observed one reaches -1: p = 2 / 1024
    comps = compare_policies(rows, AXES, "recovery", ["max_cascade_depth", "loss_events"], 0)
    depth, losses = comps
    assert (depth.a, depth.b, depth.n, depth.paired) == ("paper", "stop", 10, True)
    assert (depth.diff.mean, depth.diff.lo, depth.diff.hi) == (-1.0, -1.0, -1.0)
    assert depth.p == pytest.approx(2 / 1024)
    assert (losses.diff.mean, losses.p) == (0.0, 1.0)
    # the same runs as independent groups: the spread between seeds swamps the difference
    shuffled = [dict(r, seed=i) for i, r in enumerate(rows)]  # no seed shared: not paired
    unpaired = compare_policies(shuffled, AXES, "recovery", ["max_cascade_depth"], 0)[0]
    assert not unpaired.paired and unpaired.diff.mean == pytest.approx(-1.0)
    assert unpaired.diff.lo < -5 and unpaired.diff.hi > 3 and unpaired.p > 0.5
    # within one cell, and with a failed run dropping its pair
    rows[0] = dict(rows[0], status="failed", max_cascade_depth=None)
    within = compare_policies(rows, AXES, "recovery", ["max_cascade_depth"], 0,
                              within=(("formation.followers", 2),))[0]  # fmt: skip
    assert within.n == 4 and within.paired and within.p == pytest.approx(2 / 16)
    # a policy without a run to compare: no estimate, and n = 0 (it gave the other group's n)
    lone = [dict(r, status="failed") if r["recovery"] == "stop" else r for r in shuffled]
    none = compare_policies(lone, AXES, "recovery", ["max_cascade_depth"], 0)[0]
    assert none.n == 0 and math.isnan(none.diff.mean) and math.isnan(none.p)


def test_write_summary_states_the_method_and_writes_the_tables(tmp_path):
    sweep_file = tmp_path / "s.yaml"
    sweep_file.write_text(
        f"name: s\nbase: {REPO / 'scenarios' / 'open_square.yaml'}\nseeds: 5\n"
        "grid:\n  formation.followers: [2, 4]\n  recovery: [paper, stop]\n"
    )
    sweep = load_sweep(sweep_file, check=False)
    rows = [dict(r, wall_s=2.0, cpu_s=1.5) for r in _table()]
    timing = {"sweep": "s", "finished": "2026-12-16T13:00:00Z", "backend": "local",
              "workers": 2, "executed": 20, "wall_s": 21.0, "runs_cpu_s": 30.0,
              "process_cpu_s": 33.0}  # fmt: skip
    write_summary(sweep, rows, [timing], tmp_path)
    text = (tmp_path / "summary.md").read_text()
    assert "**Statistics.**" in text and "percentile bootstrap" in text
    # It said each mean had an interval, and the pooled table's have none.
    pooled = text[text.index("## By policy") : text.index("## Per cell")]
    assert "| paper | 10 | 0 |" in pooled and "[" not in pooled
    assert "Each mean of a cell has a 95% percentile bootstrap interval" in text
    assert "the pooled table's plain means have none" in text
    assert "| 2026-12-16T13:00:00Z | local | 2 | 20 | 21.0 | 30.0 | 33.0 |" in text
    assert "Per ok run: 2.0 s wall and 1.5 s CPU" in text
    assert "| followers=2, recovery=stop | 5 | 0 | 0.60 [" in text
    assert "| max_cascade_depth | paper | stop | 10 | yes | -1.00 [-1.00, -1.00] | 0.002 |" in text
    with (tmp_path / "compare.csv").open() as fh:
        comp = list(csv.DictReader(fh))
    cells = {r["cell"] for r in comp}
    assert cells == {"all", "followers=2", "followers=4"}
    d2 = next(r for r in comp if r["cell"] == "followers=2" and r["metric"] == "max_cascade_depth")
    assert float(d2["diff"]) == -1.0 and float(d2["p"]) == pytest.approx(2 / 32)
    with (tmp_path / "cells.csv").open() as fh:
        c = list(csv.DictReader(fh))
    assert len(c) == 4 and float(c[0]["max_cascade_depth_mean"]) == pytest.approx(22.0)


def test_a_list_axis_reads_the_same_in_cells_csv_as_in_results_csv(tmp_path):
    """cells.csv wrote a list value as Python prints it, `[[0, 1], [0, 2]]`, where results.csv
    and results.parquet hold `[[0,1],[0,2]]`: a join of the two on the axis failed."""
    from snakeform.sweep.results import plain_scalar

    trees = {2: [[0, 1], [0, 2]], 4: [[0, 1], [1, 2]]}
    sweep_file = tmp_path / "s.yaml"
    sweep_file.write_text(
        f"name: s\nbase: {REPO / 'scenarios' / 'open_square.yaml'}\nseeds: 5\n"
        f"grid:\n  formation.edges: {list(trees.values())}\n  recovery: [paper, stop]\n"
    )
    sweep = load_sweep(sweep_file, check=False)
    rows = []
    for r in _table():
        row = {k: v for k, v in r.items() if k != "formation.followers"}
        rows.append(
            dict(row, wall_s=2.0, cpu_s=1.5, **{"formation.edges": trees[r["formation.followers"]]})
        )
    write_summary(sweep, rows, [], tmp_path)
    with (tmp_path / "cells.csv").open() as fh:
        written = {r["formation.edges"] for r in csv.DictReader(fh)}
    assert (
        written == {plain_scalar(t) for t in trees.values()} == {"[[0,1],[0,2]]", "[[0,1],[1,2]]"}
    )
