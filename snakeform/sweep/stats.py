"""A sweep's statistics: per-cell means with percentile bootstrap intervals, and policy
comparisons by a difference of means with its bootstrap interval and a permutation test.

Method (also stated in every summary.md and in docs/cascades.md): a *cell* is one combination
of the grid's values; its seeds are independent replicates. A cell's mean of a metric has a 95 %
percentile bootstrap interval (:func:`scipy.stats.bootstrap`, ``method='percentile'``,
:data:`N_RESAMPLES` resamples). A comparison of policies a and b on a metric is *paired* when
each run of a has a run of b with the same seed and the same values of the other axes (a sweep's
grid always crosses seeds with policies): then the statistic is the mean of the paired
differences, its interval a bootstrap of those differences, and the permutation test
(:func:`scipy.stats.permutation_test`, ``permutation_type='samples'``) swaps a and b within
pairs. Otherwise the runs are two independent samples: the statistic is mean(a) - mean(b), the
bootstrap resamples each group, and the permutation test relabels the runs. The p-value is
two-sided; with fewer distinct permutations than :data:`N_RESAMPLES`, scipy enumerates them all
(an exact test). A run without a value for the metric (a failed run, or no reacquisition to time)
is left out of that metric, with its pair. Every resampling draws from a numpy Generator seeded
from the sweep's first seed and a CRC-32 of what is estimated, so the figures are reproducible
and do not depend on the order in which they are computed. No correction for multiple
comparisons is applied: with many pairs and metrics, some p-values below 0.05 are expected by
chance.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

CONFIDENCE = 0.95
N_RESAMPLES = 9999
# The metrics given intervals and compared, in this order, when the rows have them.
STAT_METRICS = (
    "survived",
    "max_cascade_depth",
    "loss_events",
    "gave_up",
    "mean_reacquire_s",
    "max_reacquire_s",
    "all_tracking_after_s",
    "collisions",
    "blips",
    "chain_recovery_mean_s",
    "chain_gave_up",
    "coincident_max_depth",
    "geometric_losses",
    "open_losses",
    "leader_stalled",
)


@dataclass(frozen=True, slots=True)
class Estimate:
    """A mean over n runs with its percentile bootstrap interval [lo, hi] (the metric's units;
    NaN bounds with fewer than 2 values, NaN mean with none)."""

    n: int
    mean: float
    lo: float
    hi: float

    def text(self, digits: int = 2) -> str:
        if self.n == 0:
            return "-"
        if math.isnan(self.lo):
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


@dataclass(frozen=True, slots=True)
class Comparison:
    """Policy a against policy b on one metric: n (pairs, or n_a + n_b runs when not paired),
    paired, diff (mean of a minus mean of b) with its bootstrap interval and the two-sided
    permutation p-value (NaN when there is too little data)."""

    a: str
    b: str
    metric: str
    n: int
    paired: bool
    diff: Estimate
    p: float


def rng_for(seed: int, *label: Any) -> np.random.Generator:
    """The Generator for one estimate: from the sweep's seed and a CRC-32 of its label."""
    return np.random.default_rng([seed, zlib.crc32(repr(label).encode())])


def _mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


def _diff_of_means(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def _mean_of_diffs(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x - y, axis=axis)


def _values(xs: Sequence[Any]) -> np.ndarray:
    return np.array([float(x) for x in xs if x is not None], dtype=float)


def _percentile_ci(
    samples: tuple[np.ndarray, ...],
    statistic: Any,
    rng: np.random.Generator,
    n_resamples: int,
    confidence: float,
) -> Estimate:
    """The statistic of the samples with its percentile bootstrap interval (each sample
    resampled on its own); NaN bounds when a sample has fewer than 2 values, and [s, s] when
    every sample is constant (every resample gives s)."""
    from scipy.stats import bootstrap

    n = sum(int(x.size) for x in samples)
    if any(x.size == 0 for x in samples):
        return Estimate(0, math.nan, math.nan, math.nan)
    m = float(statistic(*samples))
    if any(x.size < 2 for x in samples):
        return Estimate(n, m, math.nan, math.nan)
    if all(np.all(x == x[0]) for x in samples):
        return Estimate(n, m, m, m)
    res = bootstrap(
        samples,
        statistic,
        n_resamples=n_resamples,
        vectorized=True,
        confidence_level=confidence,
        method="percentile",
        rng=rng,
    )
    ci = res.confidence_interval
    return Estimate(n, m, float(ci.low), float(ci.high))


def mean_ci(
    xs: Sequence[Any],
    rng: np.random.Generator,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """The mean of xs (None left out; booleans count 0/1) and its percentile bootstrap
    interval. Values that are all equal give the degenerate interval [mean, mean]."""
    return _percentile_ci((_values(xs),), _mean, rng, n_resamples, confidence)


def compare(
    xa: Sequence[Any],
    xb: Sequence[Any],
    paired: bool,
    rng: np.random.Generator,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
) -> tuple[Estimate, float]:
    """(mean(a) - mean(b) with its bootstrap interval, two-sided permutation p-value).

    paired: xa[i] and xb[i] are one pair (a pair with a None is left out); the difference is
    the mean of the paired differences. Otherwise two independent samples (None left out)."""
    from scipy.stats import permutation_test

    if paired:
        pairs = [(a, b) for a, b in zip(xa, xb, strict=True) if a is not None and b is not None]
        a = _values([p[0] for p in pairs])
        b = _values([p[1] for p in pairs])
        diff = mean_ci(list(a - b), rng, n_resamples, confidence)
        if a.size < 2 or np.all(a == b):
            return diff, (1.0 if a.size >= 2 else math.nan)
        kind, stat = "samples", _mean_of_diffs
    else:
        a, b = _values(xa), _values(xb)
        if a.size == 0 or b.size == 0:
            return Estimate(0, math.nan, math.nan, math.nan), math.nan
        diff = _percentile_ci((a, b), _diff_of_means, rng, n_resamples, confidence)
        if min(a.size, b.size) < 2:  # scipy's test needs two in each (2 vs 1 crashed it)
            return diff, math.nan
        kind, stat = "independent", _diff_of_means
    res = permutation_test(
        (a, b),
        stat,
        permutation_type=kind,
        vectorized=True,
        n_resamples=n_resamples,
        alternative="two-sided",
        rng=rng,
    )
    return diff, float(res.pvalue)


def metrics_in(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The :data:`STAT_METRICS` that some ok row has a value for."""
    ok = [r for r in rows if r.get("status") == "ok"]
    return [m for m in STAT_METRICS if any(r.get(m) is not None for r in ok)]


def cell_estimates(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[tuple[str, Sequence[Any]]],
    metrics: Sequence[str],
    seed: int,
) -> list[tuple[tuple[tuple[str, Any], ...], int, int, dict[str, Estimate]]]:
    """Per cell (grid order; cells without rows left out): (the axis values, runs, failed runs,
    {metric: Estimate over the cell's ok runs})."""
    import itertools

    names = [a for a, _ in axes]
    out = []
    for values in itertools.product(*(v for _, v in axes)):
        cell = tuple(zip(names, values, strict=True))
        sel = [r for r in rows if all(r.get(a) == v for a, v in cell)]
        if not sel:
            continue
        ok = [r for r in sel if r.get("status") == "ok"]
        est = {m: mean_ci([r.get(m) for r in ok], rng_for(seed, "cell", cell, m)) for m in metrics}
        out.append((cell, len(sel), len(sel) - len(ok), est))
    return out


def _key(row: Mapping[str, Any], others: Sequence[str]) -> tuple:
    return (*(repr(row.get(a)) for a in others), row.get("seed"))


def compare_policies(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[tuple[str, Sequence[Any]]],
    policy_axis: str,
    metrics: Sequence[str],
    seed: int,
    within: Sequence[tuple[str, Any]] = (),
) -> list[Comparison]:
    """Every pair of policies (a before b in the axis's order) on every metric, over the ok
    rows that match ``within`` (axis values; empty: all rows, pooled over the other axes).
    Paired by (the other axes' values, seed) when each key is unique in both groups and they
    share at least two keys; the unmatched runs are then left out."""
    names = [a for a, _ in axes]
    policies = list(dict(axes)[policy_axis])
    others = [a for a in names if a != policy_axis]
    ok = [r for r in rows if r.get("status") == "ok" and all(r.get(a) == v for a, v in within)]
    groups = {p: [r for r in ok if r.get(policy_axis) == p] for p in policies}
    out = []
    for i, a in enumerate(policies):
        for b in policies[i + 1 :]:
            ka = {_key(r, others): r for r in groups[a]}
            kb = {_key(r, others): r for r in groups[b]}
            shared = [k for k in ka if k in kb]
            unique = len(ka) == len(groups[a]) and len(kb) == len(groups[b])
            paired = unique and len(shared) >= 2
            for m in metrics:
                rng = rng_for(seed, "compare", tuple(within), a, b, m)
                if paired:
                    xa = [ka[k].get(m) for k in shared]
                    xb = [kb[k].get(m) for k in shared]
                    n = sum(x is not None and y is not None for x, y in zip(xa, xb, strict=True))
                else:
                    xa = [r.get(m) for r in groups[a]]
                    xb = [r.get(m) for r in groups[b]]
                    na, nb = (sum(x is not None for x in xs) for xs in (xa, xb))
                    n = na + nb if na and nb else 0  # no estimate without both groups
                diff, p = compare(xa, xb, paired, rng)
                out.append(Comparison(str(a), str(b), m, n, paired, diff, p))
    return out
