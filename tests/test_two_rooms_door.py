"""scenarios/two_rooms_door.yaml as shipped, kinematic: ten followers through the door and round
three quarters of the paper's circle. Its route used to drive a second lap, which brought the
leader back to the door while its chain's tail was still coming through: from about 80 s the
whole formation stood still, and no collision, loss or give-up said so (docs/chains.md)."""

from __future__ import annotations

import pytest
from chainclaims import run_and_summarize

from snakeform.config import load_scenario


@pytest.fixture(scope="module")
def door_run(tmp_path_factory):
    sc = load_scenario("scenarios/two_rooms_door.yaml", {"mode": "kinematic"})
    return run_and_summarize(sc, tmp_path_factory.mktemp("door"))


def test_the_door_ten_chain_drives_its_route_to_the_end_and_meets_the_papers_claims(door_run):
    sc, result, summary = door_run
    assert sc.formation.followers == 10 and sc.duration_s == 100.0
    lead = summary.leader
    assert lead.route_done and not lead.stalled
    assert lead.driven_m == pytest.approx(lead.route_m, abs=0.5)
    assert lead.still_from_s < sc.duration_s - 20.0  # done, and standing there since
    assert result.collisions == () and result.sim_s == pytest.approx(100.0, abs=0.05)
    c = summary.cascades
    assert c.survived and c.gave_up == 0 and set(c.end_states.values()) == {"tracking"}
    # Theorem 1's ultimate sets over the last 20 s, on the ticks where it makes its claim: the
    # follower left standing in the doorway has an obstacle within rho_o_sen, and none.
    judged = 0
    for k in range(1, 11):
        f, b = summary.followers[f"robot_{k}"], summary.bounds[f"robot_{k}"]
        assert f.collisions == 0 and f.recovered == f.loss_events, k
        t = f.tail
        if t.samples:
            assert b["rho_ultimate_lo"] < t.rho_min and t.rho_max < b["rho_ultimate_hi"], k
            assert b["alpha_ultimate_lo"] < t.alpha_min < t.alpha_max < b["alpha_ultimate_hi"], k
            judged += t.samples > 500
    assert judged >= 9
