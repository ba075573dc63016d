"""The warehouse and its 10-chain (scenarios/warehouse.yaml), kinematic, under the paper's law:
every follower judged as the paper judges its one follower. No collision, the input bounds (6)
met by the raw commands, every loss recovered (there are none: the turns' radius, 6.3 m, is
above sqrt(10) rho_d = 4.74 m), the chain tracking at the end and each follower's true rho and
alpha inside Theorem 1's ultimate sets over the last 20 s, standing in the clear."""

from __future__ import annotations

import pytest
from chainclaims import assert_chain_claims, run_and_summarize

from snakeform.config import load_scenario
from snakeform.world import load_world


def test_warehouse_aisles_are_three_metres():
    geo = load_world("warehouse").geometry
    for y in (-8.4, -4.2, 0.0, 4.2, 8.4):
        # An aisle's centreline is 1.5 m from both rack faces along the racks' whole length.
        assert geo.path_clearance([(-8.0, y), (8.0, y)], include_walls=False) == pytest.approx(1.5)
    assert load_world("warehouse").floor_size == (40.0, 30.0)


@pytest.fixture(scope="module")
def warehouse_run(tmp_path_factory):
    sc = load_scenario("scenarios/warehouse.yaml")
    return run_and_summarize(sc, tmp_path_factory.mktemp("warehouse"))


def test_the_warehouse_ten_chain_meets_the_papers_claims(warehouse_run):
    sc, result, summary = warehouse_run
    p = sc.controller
    assert sc.formation.followers == 10 and sc.follower.tracking == "paper"
    names = [f"robot_{k}" for k in range(1, 11)]
    assert_chain_claims(sc, result, summary, names)
    for name in names:
        f = summary.followers[name]
        assert f.max_abs_v_raw <= p.v_max and f.max_abs_omega_raw <= p.omega_max, name
        assert f.constraint_fraction == 1.0, name  # (4) held throughout
        assert f.loss_events == 0, name  # the docstring's "there are none"
        # Clear of Algorithm 1's safe region all the way: the tail cuts the U-turns deepest.
        assert f.min_rho_o > p.rho_o_safe, name
