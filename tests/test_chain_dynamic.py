"""The paper's scenario with a chain of 3 followers in dynamic mode (``make demo``'s run).

Every follower of the chain, judged by the report as the paper judges its single follower: no
collision, the input bounds (6) met by the controller's commands, every leader loss recovered, the
chain tracking at the end, and each follower's true rho and alpha inside the ultimate sets of
Theorem 1 over the last 20 s without obstacles. A follower trails a follower here, which the
paper does not study; its Theorem 1 still holds because its predecessor then drives at the
leader's speed.
"""

from __future__ import annotations

import pytest
from chainclaims import assert_chain_claims, run_and_summarize

from snakeform.config import load_scenario


@pytest.fixture(scope="module")
def chain_run(tmp_path_factory):
    sc = load_scenario(
        "scenarios/paper_two_rooms.yaml", {"mode": "dynamic", "formation.followers": 3}
    )
    return run_and_summarize(sc, tmp_path_factory.mktemp("chain"))


def test_the_dynamic_three_chain_meets_the_papers_claims(chain_run):
    sc, result, summary = chain_run
    p = sc.controller
    names = ("robot_1", "robot_2", "robot_3")
    assert_chain_claims(sc, result, summary, names)
    for name in names:
        f = summary.followers[name]
        # the controller's own commands (the drive clips what it is sent to these bounds anyway)
        assert f.max_abs_v_raw <= p.v_max and f.max_abs_omega_raw <= p.omega_max, name
        # Losses (miss runs of 0.2 s or more) are all recovered; a follower may have none now
        # that the dim corner's misses come in short bursts (docs/sensors.md).
        assert f.recovered == f.loss_events and f.gave_up == 0, name
        assert f.acquired_s is not None and f.acquired_s < 1.0, name
    # The paper's follower came a little inside rho_o_safe at the desk's corner (paper note
    # 61); with the corner trail (a default fix) every follower of the chain stays outside it
    # (0.61-0.64 m against 0.5 m).
    for name in names:
        assert summary.followers[name].min_rho_o >= p.rho_o_safe, name
