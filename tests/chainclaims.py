"""The paper's claims for one follower, asked of every follower of a chain's run (shared by the
chain tests): no collision, every loss recovered, the chain tracking at the end, and each
follower's true rho and alpha inside Theorem 1's ultimate sets over the summary's tail window."""

from __future__ import annotations

import pytest

from snakeform.analysis import summarize
from snakeform.sim import RunOptions, run


def run_and_summarize(sc, folder):
    """Run the Scenario sc with its log in folder: (sc, its RunResult, summarize() of the log)."""
    path = folder / f"{sc.name}.mcap"
    result = run(sc, RunOptions(out=path))
    return sc, result, summarize(path)


def assert_chain_claims(sc, result, summary, names) -> None:
    """sc: the Scenario run; result: its RunResult; summary: summarize() of its log; names:
    the followers to judge."""
    assert result.sim_s == pytest.approx(sc.duration_s, abs=0.05)
    assert result.collisions == ()
    c = summary.cascades
    assert c.survived and c.collisions == 0 and c.gave_up == 0
    assert set(c.end_states.values()) == {"tracking"}
    for name in names:
        f = summary.followers[name]
        assert f.collisions == 0, name
        assert f.recovered == f.loss_events, name
        b = summary.bounds[name]
        t = f.tail
        assert t.samples > 500, name
        assert b["rho_ultimate_lo"] < t.rho_min and t.rho_max < b["rho_ultimate_hi"], name
        assert b["alpha_ultimate_lo"] < t.alpha_min, name
        assert t.alpha_max < b["alpha_ultimate_hi"], name
