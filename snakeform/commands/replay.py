"""``snakeform replay LOG``: feed a log's measurements into the current follower controller,
with overrides, and report where its commands differ from the logged ones (open-loop).

Exit 0 when every follower's every tick agrees, 1 when some differ (the report says where), 2
on bad input. See :mod:`snakeform.analysis.replay`.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from snakeform.commands.args import add_force_argument, add_log_argument, path_arg
from snakeform.errors import one_line

OPEN_LOOP = (
    "open-loop: every follower is fed the measurements it logged, whatever it now commands; "
    "the world does not react"
)


MAX_LISTED = 6
"""Differing transitions printed per follower; transitions.csv has them all."""


def _tolerance(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0.0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"must be finite and >= 0, got {text}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Replay a log's logged measurements through the current follower controller, with "
        f"overrides, and compare its commands with the logged ones. It is {OPEN_LOOP}. Exit "
        "status: 0 all ticks agree, 1 some differ, 2 bad input."
    )
    add_log_argument(p)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting: controller.<field> (every follower; angles as _deg), "
        "controller.tracking, follower.<field>, recovery (repeatable)",
    )
    from snakeform.agents.recovery import policy_names  # loaded by now: the parsers need it

    p.add_argument(
        "--policy",
        metavar="NAME",
        help=f"the recovery policy to replay with: {', '.join(policy_names())}",
    )
    p.add_argument(
        "--tracking",
        choices=("paper", "trail"),
        help="the leader-tracking law to replay with: paper, law (9); trail, along the "
        "predecessor's remembered trail",
    )
    p.add_argument(
        "--out",
        type=path_arg,
        metavar="DIR",
        help="folder of replay.csv, transitions.csv and replay.png (default: the log's path "
        "without .mcap, plus -replay)",
    )
    p.add_argument(
        "--tol",
        type=_tolerance,
        default=1e-9,
        metavar="X",
        help="commands agree within X m/s and rad/s (default 1e-9)",
    )
    add_force_argument(p, "the files of an --out folder that already holds files")


def write_csv(path: Path, results) -> None:
    """Per follower and tick: time (s), logged and replayed v (m/s) and w (rad/s), their
    differences, states, regions and whether the tick agrees."""
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(
            [
                "robot", "t_s", "v_logged", "v_replayed", "dv", "w_logged", "w_replayed",
                "dw", "state_logged", "state_replayed", "region_logged", "region_replayed",
                "agrees",
            ]
        )  # fmt: skip
        for r in results:
            cols = (r.logged_v, r.replayed_v, r.dv, r.logged_w, r.replayed_w, r.dw)
            lv, rv, dv, lw, rw, dw = (c.tolist() for c in cols)
            bad = r.differs.tolist()
            for i, t in enumerate(r.t_s.tolist()):
                nums = (t, lv[i], rv[i], dv[i], lw[i], rw[i], dw[i])
                out.writerow(
                    [r.robot, *map(repr, nums), r.logged_state[i], r.replayed_state[i]]
                    + [r.logged_region[i], r.replayed_region[i], int(not bad[i])]
                )


def write_transitions(path: Path, results) -> None:
    """Every differing transition: robot, kind, n (the n-th of its kind), logged and replayed
    times (s; empty when absent on that side)."""
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["robot", "kind", "n", "logged_s", "replayed_s"])
        for r in results:
            for tr in r.transitions:
                out.writerow(
                    [r.robot, tr.kind, tr.n]
                    + ["" if x is None else repr(x) for x in (tr.logged_s, tr.replayed_s)]
                )


def write_plot(path: Path, results, changes, log: Path) -> None:
    """Logged and replayed v and w against time, a row per follower (InputError naming
    ``log`` for values no figure can show)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from snakeform.report.plots import drawable, save_png

    n = max(1, len(results))
    fig, axes = plt.subplots(
        n, 2, figsize=(11, 2.2 * n + 0.8), squeeze=False, sharex=True, layout="constrained"
    )
    try:
        # its values' own warnings (a command of 1e308 overflowed the transforms) are a figure
        # that cannot be drawn, as in save_png, not lines of numpy's on stderr
        with drawable(path, log):
            _draw_rows(fig, axes, results, changes)
        save_png(fig, path, log, dpi=110)  # constrained: the title above the rows, not on them
    finally:
        plt.close(fig)


def _draw_rows(fig, axes, results, changes) -> None:
    for row, r in zip(axes, results, strict=False):
        for ax, logged, replayed, unit in (
            (row[0], r.logged_v, r.replayed_v, "v (m/s)"),
            (row[1], r.logged_w, r.replayed_w, "ω (rad/s)"),
        ):
            ax.plot(r.t_s, logged, lw=1.6, label="logged")
            ax.plot(r.t_s, replayed, lw=1.0, ls="--", label="replayed")
            first = r.first_differing
            if first is not None:
                ax.axvline(r.t_s[first], color="tab:red", lw=0.8, alpha=0.6)
            ax.set_ylabel(unit)
            ax.set_title(r.robot, loc="left", fontsize=9)
            ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    title = "replay (open-loop)" + (": " + ", ".join(changes) if changes else ": no overrides")
    fig.suptitle(title, fontsize=10)


def report_lines(results, tol: float) -> list[str]:
    lines = []
    for r in results:
        first = r.first_differing
        n = len(r.t_s)
        agree = f"{100 * r.agree_share:.1f} % of {n} ticks agree"
        if first is None:
            lines.append(f"{r.robot}: all {n} ticks agree (tol {tol:g}); {agree}")
        else:
            dv = float(abs(r.dv).max())
            dw = float(abs(r.dw).max())
            lines.append(
                f"{r.robot}: first differing tick {first} (t = {r.t_s[first]:.3f} s); "
                f"max |dv| {dv:.3g} m/s, max |dw| {dw:.3g} rad/s; {agree}"
            )
        for tr in r.transitions[:MAX_LISTED]:
            lines.append(f"  {tr.describe()}")
        if len(r.transitions) > MAX_LISTED:
            more = len(r.transitions) - MAX_LISTED
            lines.append(f"  ... and {more} more differing transitions (transitions.csv)")
    return lines


def _unread(topic: str) -> bool:
    """The topics replay does not read, whose damage does not stop it: the scans."""
    return topic.endswith("/scan")


REPLAY_FILES = ("replay.png", "replay.csv", "transitions.csv")
"""What a replay writes in its folder: the figure, the per-tick table, the transitions."""


def main(args: argparse.Namespace) -> int:
    from snakeform.analysis.replay import replay, replay_setup
    from snakeform.analysis.run import Run
    from snakeform.commands.args import check_input_log, warnings_to_stderr
    from snakeform.errors import InputError
    from snakeform.log.reader import damaged_chunks
    from snakeform.outputs import check_output_dir, output_dir, writing_to

    check_input_log(args.log, "replay")  # the input first: a bad log is named before --out
    # The ticks of a damaged chunk are lost, and what follows them would differ for no change
    # of the code (a false regression). A cut log is a whole prefix: it replays.
    damaged = damaged_chunks(args.log, _unread)
    if damaged:
        more = f" (and {len(damaged) - 1} more)" if len(damaged) > 1 else ""
        raise InputError(
            args.log, "", f"{damaged[0]}{more}: replay needs every tick, and its ticks are lost"
        )
    run = Run(args.log)
    # A salvage of a damaged log makes a whole file of what survived: the record it leaves
    # says which ticks are missing inside it.
    gaps = [span for span in run.lost if span.holds(t for t in run.topics if not _unread(t))]
    if gaps:
        more = f" (and {len(gaps) - 1} more)" if len(gaps) > 1 else ""
        raise InputError(
            args.log,
            "",
            f"salvaged from a damaged log, which lost {gaps[0].text()}{more}: replay needs "
            "every tick, and those ticks are lost",
        )
    setup = replay_setup(run, args.set, args.policy, args.tracking)
    out = args.out or args.log.with_name(args.log.stem + "-replay")
    check_output_dir(out, "--out", args.force, inputs=(args.log,), names=REPLAY_FILES)
    with warnings_to_stderr("replay"):
        results = replay(run, setup, args.tol)
    plot, table, transitions = (out / name for name in REPLAY_FILES)
    with writing_to(out), output_dir(out):  # the figure first: values it cannot show stop it
        write_plot(plot, results, setup.changes, Path(args.log))
        write_csv(table, results)
        write_transitions(transitions, results)
    changes = ", ".join(setup.changes) or "no overrides"
    print(f"replay of {one_line(str(args.log))} ({changes}); {OPEN_LOOP}")
    for line in report_lines(results, args.tol):
        print(line)
    differ = [r.robot for r in results if not r.agrees]
    print(f"wrote replay.csv, transitions.csv and replay.png in {one_line(str(out))}")
    if differ:
        print(f"differ: {', '.join(differ)}")
        return 1
    print(f"every follower agrees ({len(results)})")
    return 0
