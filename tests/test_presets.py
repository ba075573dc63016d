"""The top-level ``preset`` key (snakeform.presets): ``preset: paper`` is the paper's controller
literally, exactly the switches it stands for (the three of issue 13 and the one-frame loss
debounce of issue 14), and explicit keys still override it."""

from __future__ import annotations

from pathlib import Path

import pytest

from snakeform.commands.args import key_value
from snakeform.config import load_scenario
from snakeform.errors import InputError
from tools.payload_hashes import record

PAPER_SWITCHES = {
    "safety": "off",
    "follower.fixes": [],
    "controller.tracking": "paper",
    "follower.loss_debounce": 1,
}


def _switches(sc):
    return sc.safety.enabled, sc.follower.fixes, sc.follower.tracking


def test_paper_preset_sets_the_three_switches():
    default = load_scenario("scenarios/corridor.yaml", {"controller.tracking": "trail"})
    assert _switches(default)[0] is True and default.follower.fixes
    paper = load_scenario("scenarios/corridor.yaml", {"preset": "paper"})
    assert _switches(paper) == (False, (), "paper")
    assert (paper.follower.loss_debounce, default.follower.loss_debounce) == (1, 3)
    assert paper == load_scenario("scenarios/corridor.yaml", PAPER_SWITCHES)
    assert load_scenario("scenarios/corridor.yaml", {"preset": "default"}) == load_scenario(
        "scenarios/corridor.yaml"
    )


@pytest.mark.parametrize(
    "explicit, expected",
    [
        ({"safety": "on"}, (True, (), "paper")),
        ({"safety": {"enabled": True}}, (True, (), "paper")),
        ({"follower.fixes": ["too_close"]}, (False, ("too_close",), "paper")),
        ({"controller.tracking": "trail"}, (False, (), "trail")),
    ],
)
def test_explicit_keys_override_the_preset(explicit, expected):
    sc = load_scenario("scenarios/corridor.yaml", {"preset": "paper", **explicit})
    assert _switches(sc) == expected


def test_an_explicit_debounce_overrides_the_preset():
    sc = load_scenario("scenarios/corridor.yaml", {"preset": "paper", "follower.loss_debounce": 4})
    assert sc.follower.loss_debounce == 4 and sc.follower.fixes == ()


def test_unknown_preset_is_one_line_naming_the_key():
    with pytest.raises(InputError, match=r"corridor.yaml: preset: unknown preset 'papr'"):
        load_scenario("scenarios/corridor.yaml", {"preset": "papr"})


def test_cli_set_reads_yaml_values():
    assert key_value("preset=paper") == ("preset", "paper")
    assert key_value("follower.fixes=[]") == ("follower.fixes", [])


def test_the_paper_preset_changes_what_the_followers_do():
    # 10 s of the corridor's 3-chain in both modes (in its first 4 s the two drive alike). The
    # preset's scenario equals the switches' (test_paper_preset_sets_the_three_switches), and
    # a seeded run is a function of its scenario (tests/test_determinism.py); what is left to
    # show is that the switches reach the run: the followers' commands differ from the
    # default scenario's, the leader's do not.
    scenarios = [Path("scenarios/corridor.yaml")]
    preset = record(scenarios, 10.0, {"preset": "paper"})["corridor.yaml"]
    default = record(scenarios, 10.0, {})["corridor.yaml"]
    assert set(preset) == set(default) == {"kinematic", "dynamic"}
    for mode in preset:
        # the paper's tracking keeps no trail: the default's followers log theirs
        trails = {f"/robot_{k}/trail" for k in (1, 2, 3)}
        assert set(default[mode]) - set(preset[mode]) == trails, mode
        followers = [t for t in preset[mode] if t.endswith("/cmd") and t != "/robot_0/cmd"]
        assert len(followers) == 3
        assert all(preset[mode][t] != default[mode][t] for t in followers), mode
        for leader in ("/robot_0/cmd", "/robot_0/truth"):
            assert preset[mode][leader] == default[mode][leader], (mode, leader)


def test_the_paper_presets_debounce_reaches_the_run(tmp_path):
    """The preset's one-frame loss debounce (follower.loss_debounce: 1) reaches the followers:
    with short camera dropouts it declares a loss at every miss run, which the project's
    three-frame debounce waits out. Its other switches show in the test above (commands,
    trails) and in tests/test_safety_sim.py (safety off)."""
    from snakeform.analysis import Run
    from snakeform.sim import RunOptions, run

    over = {
        "preset": "paper",
        "mode": "kinematic",
        "duration_s": 12.0,
        "sensors.camera.dropout_rate": 0.1,
        "sensors.camera.burst_length": 1.5,
    }
    lost = {}
    for debounce in (None, 3):
        extra = {} if debounce is None else {"follower.loss_debounce": debounce}
        sc = load_scenario("scenarios/corridor.yaml", {**over, **extra})
        path = tmp_path / f"debounce-{debounce}.mcap"
        run(sc, RunOptions(out=path))
        kinds = Run(path).table("/events/typed")["kind"]
        lost[debounce] = sum(str(k) == "leader_lost" for k in kinds)
    assert lost[3] >= 1 and lost[None] > 2 * lost[3], lost
