"""The paper's experiment (Section IV) reproduced with one follower in kinematic mode, with each
lidar backend, and with the loss-handling fixes off (paper notes 45-49).

The report of the run must show what the paper reports (docs/paper-reproduction.md): no
collision, the input bounds (6) met, every leader loss recovered, rho and alpha inside the
ultimate sets of Theorem 1 once in the empty room, and the nearest obstacle never inside
rho_o_safe.
"""

from __future__ import annotations

import numpy as np
import pytest

from snakeform.analysis import Run, follower_series, summarize
from snakeform.config import load_scenario
from snakeform.sim import RunOptions, run

# The empty room lies east of the dividing wall at x = 2 m; the follower counts as settled in it
# 10 s after it has passed x = 3 m.
EMPTY_ROOM_X = 3.0
SETTLE_S = 10.0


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
    assert f.loss_events > 10  # the dim corner makes the leader drop out, as in the paper
    assert f.recovered == f.loss_events and f.gave_up == 0
    assert f.min_rho_o >= p.rho_o_safe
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
    assert rho.min() > 1.4527 and rho.max() < 1.9259
    assert np.abs(alpha).max() < 0.0499
    # The constraints (4) held during the whole run, obstacles and losses included.
    p = sc.controller
    assert s.true_rho.min() >= p.rho_min and s.true_rho.max() <= p.rho_max
    assert s.true_alpha.min() >= p.alpha_min and s.true_alpha.max() <= p.alpha_max
