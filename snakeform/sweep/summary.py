"""A sweep's summary: plots of cascade depth and survival, and a markdown table per policy."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from snakeform.sweep.spec import FOLLOWERS_AXIS
from snakeform.sweep.stats import mean_ci, rng_for

POLICY_AXES = ("policy", "recovery")
DROPOUT_AXIS = "sensors.camera.dropout_rate"


def policy_axis(axes: Sequence[str]) -> str | None:
    return next((a for a in POLICY_AXES if a in axes), None)


def _is_numeric(values: Iterable[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def _plot(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[tuple[str, Sequence[Any]]],
    x_axis: str,
    metric: str,
    ylabel: str,
    panel_axis: str | None,
    path: Path,
    title: str,
    ylim: tuple[float | None, float | None],
    seed: int,
) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    values = dict(axes)
    policy = policy_axis([a for a, _ in axes])
    groups = list(values[policy]) if policy else [None]
    panels = list(values[panel_axis]) if panel_axis else [None]
    xs = list(values[x_axis])
    numeric = _is_numeric(xs)
    if numeric:
        xs = sorted(xs)
    # room for the title's two lines beside one panel, and for the legend right of the panels
    width = max(3.6 * len(panels) + 0.6, 4.6) + (1.0 if policy else 0.0)
    fig = Figure(figsize=(width, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    # lines of different policies are shifted a little sideways so that their error bars show
    span = (max(xs) - min(xs) if numeric and len(xs) > 1 else 1.0) * 0.015
    ax0 = None
    for j, pv in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), j + 1, sharey=ax0)
        ax0 = ax0 or ax
        for gi, g in enumerate(groups):
            shift = (gi - (len(groups) - 1) / 2) * span
            px, py, lo, hi = [], [], [], []
            for i, xv in enumerate(xs):
                sel = [
                    r[metric]
                    for r in rows
                    if r.get(x_axis) == xv
                    and (g is None or r.get(policy) == g)
                    and (pv is None or r.get(panel_axis) == pv)
                    and r.get(metric) is not None
                ]
                if sel:
                    e = mean_ci(sel, rng_for(seed, "plot", metric, x_axis, xv, g, pv))
                    px.append((xv if numeric else i) + shift)
                    py.append(e.mean)
                    # a single run has no interval: no bar
                    lo.append(0.0 if e.n < 2 else e.mean - e.lo)
                    hi.append(0.0 if e.n < 2 else e.hi - e.mean)
            if px:
                ax.errorbar(
                    px, py, yerr=[lo, hi], marker="o", ms=4, capsize=3, label=g or "all runs"
                )
        if not numeric:
            ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        elif len(xs) <= 8:
            ax.set_xticks(xs, [f"{x:g}" for x in xs])
        ax.set_xlabel(x_axis)
        if j == 0:
            ax.set_ylabel(ylabel)
        if pv is not None:
            ax.set_title(f"{panel_axis.rsplit('.', 1)[-1]} = {pv}", fontsize=9)
        ax.grid(alpha=0.3)
    ax0.set_ylim(*ylim)
    if policy:  # one legend for the figure: a panel may have no runs to plot
        labelled = {}
        for ax in fig.axes:
            labelled.update(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
        if labelled:
            fig.legend(
                list(labelled.values()), list(labelled), loc="outside right upper",
                fontsize=7, title=policy, title_fontsize=7,
            )  # fmt: skip
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=90)


def summary_plots(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[tuple[str, Sequence[Any]]],
    out_dir: Path,
    seed: int = 0,
) -> tuple[list[Path], list[str]]:
    """Plot the sweep's ok rows: the mean max cascade depth against the camera dropout rate and
    the survival rate against the chain length, one line per recovery policy (means over seeds
    and the other axes, with error bars from their 95 % percentile bootstrap intervals, seeded
    from ``seed``; see :mod:`snakeform.sweep.stats`). Without those axes, the same metrics are
    plotted against the first numeric axis (or the first axis); the notes say so. Returns the
    plots written and the notes."""
    names = [a for a, _ in axes]
    ok = [r for r in rows if r.get("status") == "ok"]
    notes: list[str] = []
    plots: list[Path] = []
    if not ok:
        return plots, ["no successful runs: no plots"]
    policy = policy_axis(names)
    if policy is None:
        notes.append("no recovery axis: one line for all runs")
    others = [a for a in names if a != policy]
    fallback = next((a for a in others if _is_numeric(dict(axes)[a])), None)
    fallback = fallback or (others[0] if others else policy)
    has_d, has_n = DROPOUT_AXIS in names, FOLLOWERS_AXIS in names
    depth_x = DROPOUT_AXIS if has_d else (FOLLOWERS_AXIS if has_n else fallback)
    surv_x = FOLLOWERS_AXIS if has_n else (DROPOUT_AXIS if has_d else fallback)
    if depth_x != DROPOUT_AXIS:
        notes.append(f"no {DROPOUT_AXIS} axis: cascade depth plotted against {depth_x}")
    if surv_x != FOLLOWERS_AXIS:
        notes.append(f"no {FOLLOWERS_AXIS} axis: survival plotted against {surv_x}")
    specs = [
        ("cascade_depth", depth_x, "max_cascade_depth", "mean max cascade depth", "Cascade depth"),
        ("survival", surv_x, "survived", "fraction survived", "Survival"),
    ]
    ylims = {"cascade_depth": (0.0, None), "survival": (-0.05, 1.05)}
    for stem, x_axis, metric, ylabel, title in specs:
        if x_axis is None:
            continue
        panel = next(
            (a for a in (FOLLOWERS_AXIS, DROPOUT_AXIS) if a in names and a != x_axis), None
        )
        label = x_axis.rsplit(".", 1)[-1]
        path = out_dir / f"{stem}_vs_{label}.png"
        title = f"{title}\n({len(ok)} runs; mean and 95 % bootstrap interval)"
        _plot(ok, axes, x_axis, metric, ylabel, panel, path, title, ylims[stem], seed)
        plots.append(path)
    return plots, notes


def summary_table(
    rows: Sequence[Mapping[str, Any]],
    axes: Sequence[str],
    values: Mapping[str, Sequence[Any]] | None = None,
) -> str:
    """A markdown table per recovery policy (or for all runs): runs, failures, survival, mean
    and largest max cascade depth, mean loss events, give-ups and collisions, mean reacquire
    time. values: each axis's values in the grid's order, which the policies then keep (else
    they are sorted by name)."""
    policy = policy_axis(axes)
    keys: list[Any] = [None]
    if policy and values is not None and policy in values:
        keys = list(values[policy])
    elif policy:
        keys = sorted({r.get(policy) for r in rows}, key=str)
    lines = [
        f"| {policy or 'group'} | runs | failed | survived | mean max depth | largest depth | "
        "loss events/run | gave up/run | collisions/run | mean reacquire s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]

    def mean(xs: list) -> str:
        xs = [float(x) for x in xs if x is not None]
        return f"{sum(xs) / len(xs):.2f}" if xs else "-"

    for k in keys:
        sel = [r for r in rows if policy is None or r.get(policy) == k]
        ok = [r for r in sel if r.get("status") == "ok"]
        depth = [r["max_cascade_depth"] for r in ok]
        surv = f"{sum(bool(r['survived']) for r in ok) / len(ok):.0%}" if ok else "-"
        lines.append(
            f"| {k if k is not None else 'all'} | {len(sel)} | {len(sel) - len(ok)} | {surv} | "
            f"{mean(depth)} | {max(depth) if depth else '-'} | "
            f"{mean([r['loss_events'] for r in ok])} | {mean([r['gave_up'] for r in ok])} | "
            f"{mean([r['collisions'] for r in ok])} | "
            f"{mean([r['mean_reacquire_s'] for r in ok])} |"
        )
    return "\n".join(lines) + "\n"
