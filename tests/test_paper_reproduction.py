"""The paper's experiment (Section IV) reproduced with one follower in kinematic mode, with each
lidar backend, and with the loss-handling fixes off (paper notes 45-49); and the paper's leader
loss during obstacle avoidance, in both modes (paper note 61), under the paper's law (9) at the
desk: without the ``corner_trail`` fix, which steers the follower round that corner and so
removes the loss (paper note 72).

The report of the run must show what the paper reports (docs/paper-reproduction.md): no
collision, the input bounds (6) met, every leader loss recovered, rho and alpha inside the
ultimate sets of Theorem 1 once in the empty room, and the nearest obstacle at most a little
inside rho_o_safe; in the clutter, avoidance turns the follower until its leader leaves the
field of view for over a second, and Algorithm 2 finds it again. And the page's first table
holds the figures of the scenario as shipped, in each mode, as the report gives them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from snakeform.agents.follower_config import FIXES
from snakeform.agents.params import ultimate_bounds
from snakeform.analysis import Run, cascade_metrics, follower_series, loss_intervals, summarize
from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run

# The empty room lies east of the dividing wall at x = 2 m; the follower counts as settled in it
# 10 s after it has passed x = 3 m.
EMPTY_ROOM_X = 3.0
SETTLE_S = 10.0
# Algorithm 1's regions other than NONE: avoidance is active.
AVOIDING = ("tf", "tb", "sf", "sb")
# The clutter is behind the follower by 78 s (the desk corner at 72-76 s, paper note 61).
EVENT_S = 78.0


@pytest.fixture(
    scope="module", params=[("planar", None), ("pybullet", None), ("planar", [])], ids=str
)
def paper_run(tmp_path_factory, request):
    """The run once per lidar backend, and once without the loss-handling fixes (paper notes
    45-49; ``follower.fixes: []`` is the paper's controller): all must show the same outcome."""
    backend, fixes = request.param
    over = {"mode": "kinematic", "sensors.lidar.backend": backend}
    if fixes is not None:
        over["follower.fixes"] = fixes
    sc = load_scenario("scenarios/paper_two_rooms.yaml", over)
    path = tmp_path_factory.mktemp("paper") / "paper.mcap"
    result = run(sc, RunOptions(out=path))
    return sc, result, path


def test_the_report_shows_the_papers_claims(paper_run):
    sc, result, path = paper_run
    assert result.sim_s == pytest.approx(sc.duration_s, abs=0.05)
    summary = summarize(path)
    f = summary.followers["robot_1"]
    p = sc.controller
    assert f.collisions == 0 and result.collisions == ()
    assert f.max_abs_v <= p.v_max and f.max_abs_omega <= p.omega_max
    # Theorem 1 item 3: the raw command of law (9) is inside the bounds already.
    assert f.max_abs_v_raw <= p.v_max and f.max_abs_omega_raw <= p.omega_max
    # Losses (the dim corner, and avoidance unless the fixes are off) and blips, counted apart.
    assert f.loss_events >= 5 and f.blips >= 3
    assert f.loss_causes.get("light", 0) >= 3
    assert f.recovered == f.loss_events and f.gave_up == 0
    # A little inside rho_o_safe at the desk's corner, as the paper's dip at about 51 s: the
    # follower meets the corner between two scans (0.3 m/s for 0.03 s is 9 mm).
    assert p.rho_o_safe - 0.03 < f.min_rho_o
    b = summary.bounds["robot_1"]
    rho_lo, rho_hi = b["rho_ultimate_lo"], b["rho_ultimate_hi"]
    a_lo, a_hi = b["alpha_ultimate_lo"], b["alpha_ultimate_hi"]
    assert (rho_lo, rho_hi) == pytest.approx((1.4527, 1.9259), abs=1e-4)
    assert (a_lo, a_hi) == pytest.approx((-0.0499, 0.0499), abs=1e-4)
    tail = f.tail
    assert tail.samples > 500
    assert rho_lo < tail.rho_min and tail.rho_max < rho_hi
    assert a_lo < tail.alpha_min and tail.alpha_max < a_hi


def test_rho_and_alpha_stay_in_the_ultimate_sets_throughout_the_empty_room(paper_run):
    sc, _, path = paper_run
    s = follower_series(Run(path), "robot_1")
    inside = np.nonzero(s.x > EMPTY_ROOM_X)[0]
    assert inside.size, "the follower never reached the empty room"
    t_in = s.t[inside[0]]
    settled = s.t >= t_in + SETTLE_S
    assert s.t[-1] - (t_in + SETTLE_S) >= 30.0  # at least 30 s of the empty room are judged
    rho, alpha = s.true_rho[settled], s.true_alpha[settled]
    rho_lo, rho_hi, a_lo, a_hi = ultimate_bounds(sc.controller)  # Theorem 1, item 1
    assert rho_lo < rho.min() and rho.max() < rho_hi
    assert a_lo < alpha.min() and alpha.max() < a_hi
    # The constraints (4) held during the whole run except while the leader was out of view
    # (paper note 61): every moment outside (4) lies in a loss, or in the 0.1 s before it
    # that the camera's next frame and the debounce take to declare it.
    p = sc.controller
    outside = ~(
        (s.true_rho >= p.rho_min)
        & (s.true_rho <= p.rho_max)
        & (s.true_alpha >= p.alpha_min)
        & (s.true_alpha <= p.alpha_max)
    )
    lost = np.zeros(len(s.t), dtype=bool)
    for iv in loss_intervals(Run(path))["robot_1"]:
        end = s.t[-1] + 1.0 if iv.end_s is None else iv.end_s
        lost |= (s.t >= iv.start_s - 0.1) & (s.t <= end)
    assert not (outside & ~lost).any()


def avoidance_losses(path):
    """The out-of-view losses of 1 s or more of robot_1 that begin while Algorithm 1 is active."""
    log = Run(path)
    m = cascade_metrics(log)
    ctrl = log.table("/robot_1/controller")
    out = []
    for iv in m.intervals["robot_1"]:
        region = str(ctrl["region"][np.searchsorted(ctrl["time_s"], iv.start_s - 1e-9)])
        if iv.cause == "out_of_fov" and iv.miss_s >= 1.0 and region in AVOIDING:
            out.append(iv)
    return m, out


def test_no_loss_at_the_desk_with_the_defaults_nor_with_the_papers_controller(paper_run):
    # With corner_trail (the defaults) the follower steers round the desk's corner along its
    # sightings (note 72); with no fixes at all SF and TF alternate there (note 61): neither
    # loses the leader out of view while avoiding.
    assert avoidance_losses(paper_run[2])[1] == []


@pytest.fixture(scope="module", params=["kinematic", "dynamic"])
def event_run(tmp_path_factory, request):
    """The first 78 s, through the clutter and the door, in each mode, with law (9) steering at
    the desk's corner (every fix but corner_trail)."""
    law_9 = [f for f in FIXES if f != "corner_trail"]
    over = {"mode": request.param, "duration_s": EVENT_S, "follower.fixes": law_9}
    sc = load_scenario("scenarios/paper_two_rooms.yaml", over)
    path = tmp_path_factory.mktemp("event") / f"{request.param}.mcap"
    run(sc, RunOptions(out=path))
    return sc, path


def test_avoidance_turns_the_leader_out_of_view_and_algorithm_2_finds_it(event_run):
    """Paper Section IV: losses while F avoids obstacles, each recovered by the fault-tolerant
    strategy. Here: an out_of_fov loss of >= 1 s that begins while Algorithm 1 is active,
    reaches path following (Algorithm 2 drives to the last seen position) and ends with the
    leader seen again, before the path's end or by the recovery policy; blips apart."""
    sc, path = event_run
    m, events = avoidance_losses(path)
    assert events, "no loss out of view of 1 s or more while Algorithm 1 was active"
    for iv in events:
        assert "path_following" in iv.states
        assert iv.recovered and not iv.gave_up
        assert set(iv.states) <= {"lost", "path_following", "recovery"}
        assert 60.0 < iv.start_s < 76.0  # at the desk's corner, past the dim corner
    # Blips are counted apart from losses: each shorter than blip_s, none among the losses.
    assert m.blip_count >= 3
    assert all(b.duration_s < m.blip_s for bs in m.blips.values() for b in bs)
    assert all(not iv.is_blip(m.blip_s) for iv in m.intervals["robot_1"])
    assert m.recovered == m.loss_events and m.collisions == 0


@pytest.fixture(scope="module", params=["kinematic", "dynamic"])
def default_run(tmp_path_factory, request):
    """The scenario as shipped, in each mode: the columns of docs/paper-reproduction.md's
    first table."""
    sc = load_scenario("scenarios/paper_two_rooms.yaml", {"mode": request.param})
    path = tmp_path_factory.mktemp("default") / f"{request.param}.mcap"
    run(sc, RunOptions(out=path))
    return request.param, path


def test_the_pages_figures_tool_reads_a_log_without_a_loss(tmp_path):
    """tools/paper_figures.py printed a traceback for a log whose follower lost nothing (no
    reacquire time to average)."""
    from tools.paper_figures import figures

    sc = load_scenario("scenarios/paper_two_rooms.yaml", {"mode": "kinematic", "duration_s": 3})
    path = tmp_path / "short.mcap"
    run(sc, RunOptions(out=path))
    lines = figures(str(path))
    assert "losses 0, recovered 0, gave up 0; causes {}; blips 0; mean reacquire -" in lines
    assert "Algorithm 1 active: never; 0.0 s in all" in lines


def _first_table() -> dict[str, list[str]]:
    """docs/paper-reproduction.md's first table: figure -> [paper, kinematic, dynamic]."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "paper-reproduction.md").read_text()
    section = doc.split("## The report's figures", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ")][2:]
    cells = [[c.strip() for c in row.strip("|").split("|")] for row in rows]
    return {c[0]: c[1:] for c in cells}


def test_the_pages_first_table_is_this_run(default_run):
    """The report's figures of the run, each as the page's table writes it, in its column."""
    from tools.paper_figures import active_spans, nearest_obstacle

    mode, path = default_run
    column = 1 if mode == "kinematic" else 2
    table = {k: v[column] for k, v in _first_table().items()}
    f = summarize(path).followers["robot_1"]
    s = follower_series(Run(path), "robot_1")
    assert table["max abs(v_F) (saturated; raw identical)"] == f"{f.max_abs_v:.3f} m/s"
    assert f.max_abs_v_raw == f.max_abs_v
    assert table["max abs(omega_F)"] == f"{f.max_abs_omega:.3f} rad/s"
    losses = "leader losses (miss runs of 0.2 s or more), recovered, gave up"
    assert table[losses] == f"{f.loss_events}, {f.recovered}, {f.gave_up}"
    assert table["blips (miss runs under 0.2 s)"] == str(f.blips)
    assert table["mean time to reacquire"] == f"{f.reacquire_time_mean_s:.2f} s"
    assert table["time tracking"] == f"{100 * f.tracking_fraction:.1f} %"
    assert table["time inside (4)"] == f"{100 * f.constraint_fraction:.1f} %"
    spans = active_spans(s)
    text = " and ".join(f"{a:.1f} to {b:.1f} s" for a, b in spans)
    total = sum(b - a for a, b in spans)
    assert table["Algorithm 1 active (obstacle within rho_o_sen)"] == f"{text} ({total:.1f} s)"
    rho_o, at = nearest_obstacle(s)
    cell = table["min rho_o (measured) / min true clearance from the centre"]
    assert cell.startswith(f"{rho_o:.3f} m at {at:.1f} s"), cell
    assert cell.endswith(f"/ {f.min_clearance:.3f} m"), cell
