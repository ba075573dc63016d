"""Scenario files: validation errors name the file and the field, and the CLI exits 2."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from snakeform.config import load_scenario
from snakeform.errors import InputError

REPO = Path(__file__).resolve().parent.parent
BASE = yaml.safe_load((REPO / "scenarios" / "paper_two_rooms.yaml").read_text())


def _write(tmp_path: Path, data: dict, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _with(**changes) -> dict:
    d = yaml.safe_load(yaml.safe_dump(BASE))
    d["world"] = str(REPO / "worlds" / "two_rooms.yaml")
    for dotted, value in changes.items():
        node = d
        *parents, last = dotted.split("__")
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value
    return d


def test_the_shipped_scenario_resolves_every_default():
    sc = load_scenario(REPO / "scenarios" / "paper_two_rooms.yaml")
    assert sc.controller.alpha_max == pytest.approx(math.radians(35))
    assert sc.timing.substeps == 8 and sc.timing.physics_dt_s == pytest.approx(0.00375)
    assert sc.world_path == (REPO / "worlds" / "two_rooms.yaml").resolve()
    assert sc.raw["controller"]["k_rho"] == 0.0068
    assert sc.raw["sensors"]["camera"]["d_max"] == 3.0


@pytest.mark.parametrize(
    ("changes", "field", "reason"),
    [
        ({"colour": "red"}, "colour", "unknown key"),
        ({"seed": "one"}, "seed", "must be an integer in [0, 9223372036854775807], got 'one'"),
        ({"duration_s": -5}, "duration_s", "must be a number in (0, 86400], got -5"),
        ({"mode": "fast"}, "mode", "dynamic or kinematic"),
        ({"controller__k_rho": "big"}, "controller.k_rho", "in (0, 10000], got 'big'"),
        ({"controller__alpha_max": 0.6}, "controller.alpha_max", "use alpha_max_deg"),
        ({"controller__k_rho": 0.01}, "controller", "k_rho"),
        ({"sensors__camera__d_max": -3.0}, "sensors.camera", "d_max"),
        ({"sensors__lidar__fov_deg": 400}, "sensors.lidar", "fov"),
        # a denormal beam spacing overflowed the casts' index arithmetic (a numpy warning)
        ({"sensors__lidar__fov_deg": 1e-300}, "sensors.lidar.fov_deg", "[0.0001, 360], got 1e-300"),
        ({"sensors__camera__focal_px": 1e-300}, "sensors.camera.focal_px", "in [1, 1e+06]"),
        ({"sensors__camera__baseline": 1e-9}, "sensors.camera.baseline", "in [0.001, 10]"),
        ({"sensors__lidar__beams": 10.5}, "sensors.lidar.beams", "integer in [2, 20000], got 10.5"),
        ({"sensors__radar": {}}, "sensors.radar", "unknown key"),
        ({"sensors__sonar__cone_deg": 200}, "sensors.sonar.cone_deg", "in (0, 180), got 200"),
        ({"safety": "maybe"}, "safety", "must be on, off or a mapping"),
        ({"sensors": []}, "sensors", "must be a mapping, got list"),
        ({"sensors": 0}, "sensors", "must be a mapping, got int"),
        ({"safety__stop_distance": -0.1}, "safety.stop_distance", "in [0, 1], got -0.1"),
        ({"timing": {"physics_dt_s": 0.004}}, "timing.physics_dt_s", "whole number"),
        ({"follower": {"fixes": ["hysteresis", "hysteresis"]}}, "follower.fixes", "distinct"),
        ({"timing": {"physics_dt_s": 0.004, "physics_substeps": 3}}, "timing", "not both"),
        ({"leader__start": {"x": -3.6, "y": -5.2}}, "leader.start", "closer to an obstacle than"),
        ({"leader__start": {"x": 30.0, "y": 0.0}}, "leader.start", "outside the floor"),
        ({"leader__route": [[-8.5, -4.0], [1.2, -3.0]]}, "leader.route[1]", "inside an obstacle"),
        ({"leader__route": [[1, 2, 3]]}, "leader.route[0]", "[x, y]"),
        ({"recovery": "pray"}, "recovery", "unknown policy"),
        # the whole formation: BASE's followers would be refused first, against the edges' count
        ({"formation": {"edges": [[0, 1], [1, 0]]}}, "formation.edges", "contains a cycle"),
        ({"formation": {"edges": [[0, 1], [1, 1]]}}, "formation.edges[1]", "self-loop 1->1"),
        (
            {"formation": {"edges": [[0, 1], [2, 1]]}},
            "formation.edges",
            "exactly one predecessor: robot 1 has predecessors [0, 2]",
        ),
        (
            {"formation__edges": [[0, 1], [0, 2]]},
            "formation.followers",
            "is 1 but formation.edges gives 2 followers",
        ),
        ({"controller__preset": "fancy"}, "controller.preset", "unknown preset"),
        (  # at the default 45 degrees two siblings fit the 35 degree bound, not three
            {"formation__edges": [[0, 1], [0, 2], [0, 3]], "formation__followers": 3},
            "formation.edges",
            "outermost stand 45 degrees off its axis, beyond the controller's 35 degree bearing "
            "bound; give at most 2 followers per robot or a smaller sibling_spread_deg",
        ),
        (
            {
                "formation__edges": [[0, 1], [0, 2]],
                "formation__followers": 2,
                "formation__sibling_spread_deg": 80,
            },
            "formation.edges",
            "give at most 1 follower per robot or",
        ),
        # an angle of the wrong type gave neither the value nor the range
        ({"leader__start__yaw_deg": "90"}, "leader.start.yaw_deg", "in [-360, 360], got '90'"),
        ({"sensors__camera__half_fov_deg": True}, "half_fov_deg", "[0.0001, 180], got True"),
        ({"controller__alpha_od_deg": [1]}, "controller.alpha_od_deg", "], got [1]"),
        # an angle's condition in radians alone, where the file gives degrees
        (
            {"controller__alpha_od_deg": 80},
            "controller",
            "got 1.39626 >= 1.5708 rad (80 >= 90 deg)",
        ),
        # a long value was echoed whole
        ({"mode": "k" * 200}, "mode", f"dynamic or kinematic, got '{'k' * 76}..."),
        ({"recovery": "k" * 200}, "recovery", f"unknown policy '{'k' * 76}... (known: "),
        ({"safety": "k" * 200}, "safety", f"or a mapping, got '{'k' * 76}..."),
        ({"follower": {"fixes": ["k" * 200]}}, "follower.fixes", f"got ['{'k' * 75}..."),
        # a shipped world's name mistyped named neither the scenario nor its field
        ({"world": "two_room"}, "world", "no shipped world named 'two_room'; shipped worlds: "),
        # checked, then replaced by the formation's setpoint without a word
        (
            {"controller__alpha_d_deg": 10, "controller__k_alpha": 0.25},
            "controller.alpha_d_deg",
            "must be 0, got 10: the formation sets each follower's bearing",
        ),
    ],
)
def test_bad_scenarios_are_refused_naming_file_and_field(tmp_path, changes, field, reason):
    path = _write(tmp_path, _with(**changes))
    with pytest.raises(InputError) as e:
        load_scenario(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: "), msg
    assert field in msg and reason in msg, msg


@pytest.mark.parametrize(
    ("section", "listed", "unlisted"),
    [
        ("leader", {"start", "route", "v_max"}, set()),
        ("controller", {"preset", "tracking", "rho_d"}, set()),
        ("follower", {"fixes"}, {"tracking", "recovery"}),
    ],
)
def test_an_unknown_key_lists_the_keys_its_section_takes(tmp_path, section, listed, unlisted):
    """The list named keys the section's caller took out first as unknown (leader.start and
    route, controller.preset and tracking) and listed the follower's fields that are set
    elsewhere, and refused there (tracking, recovery)."""
    path = _write(tmp_path, _with(**{f"{section}__colour": 1}))
    with pytest.raises(InputError) as e:
        load_scenario(path)
    assert e.value.field == f"{section}.colour"
    reason = e.value.reason
    assert reason.startswith("unknown key (allowed: ") and reason.endswith(")"), reason
    allowed = set(reason.removeprefix("unknown key (allowed: ")[:-1].split(", "))
    assert listed <= allowed and not unlisted & allowed, allowed


def test_a_leader_faster_than_the_followers_are_designed_for_is_refused(tmp_path):
    path = _write(tmp_path, _with(leader__v_max=0.31))  # Theorem 1 assumes |v_L| <= v_L_bar
    with pytest.raises(InputError) as e:
        load_scenario(path)
    assert str(e.value) == (
        f"{path}: leader.v_max: 0.31 m/s is faster than controller.v_leader_max (0.3 m/s), the "
        "leader's speed the followers are designed for (pass --allow-unsafe-params to run anyway)"
    )
    assert load_scenario(_write(tmp_path, _with(leader__v_max=0.3))).leader.params.v_max == 0.3
    # a design for the faster leader: (10) then asks for lower gains
    known = {"v_leader_max": 0.35, "k_rho": 0.005, "k_alpha": 0.38}
    both = _with(leader__v_max=0.35, **{f"controller__{k}": v for k, v in known.items()})
    assert load_scenario(_write(tmp_path, both)).leader.params.v_max == 0.35
    allowed = _with(leader__v_max=0.6, allow_unsafe_params=True)
    assert load_scenario(_write(tmp_path, allowed)).leader.params.v_max == 0.6
    alone = _with(leader__v_max=0.6, formation__followers=0)  # no follower's design to break
    assert load_scenario(_write(tmp_path, alone)).leader.params.v_max == 0.6


def test_unsafe_parameters_run_when_allowed(tmp_path):
    sc = load_scenario(_write(tmp_path, _with(controller__k_rho=0.01, allow_unsafe_params=True)))
    assert sc.controller.k_rho == 0.01
    # ... but not parameters the laws are undefined for: a barrier divides by rho_d - rho_min
    bad = _write(
        tmp_path, _with(controller__rho_min=1.2, controller__rho_d=1.2, allow_unsafe_params=True)
    )
    with pytest.raises(InputError) as e:
        load_scenario(bad)
    assert str(e.value) == (
        f"{bad}: controller: parameters the laws are undefined for: rho_d_gt_rho_min: rho_d "
        "must exceed rho_min; got 1.2 > 1.2 false"
    )


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "snakeform.cli", *args],
        capture_output=True,
        text=True,
        check=False,
        cwd=REPO,
    )


@pytest.mark.parametrize(
    "make",
    [
        lambda tmp: _write(tmp, _with(seed="one")),
        lambda tmp: tmp / "missing.yaml",
        lambda tmp: (tmp / "bad.yaml").write_text("name: [unclosed\n") and tmp / "bad.yaml",
        lambda tmp: _write(tmp, {**_with(), "world": "nowhere"}),
    ],
)
def test_cli_reports_bad_files_in_one_line_with_status_2(tmp_path, make):
    path = make(tmp_path)
    res = _cli("run", str(path), "--duration", "1", "--out", str(tmp_path / "o.mcap"))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("snakeform run: error:")]
    assert len(lines) == 1, res.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["run"],
        ["run", "scenarios/paper_two_rooms.yaml", "--duration", "-1"],
        ["run", "scenarios/paper_two_rooms.yaml", "--followers", "two"],
        ["run", "scenarios/paper_two_rooms.yaml", "--mode", "fast"],
        ["run", "scenarios/paper_two_rooms.yaml", "--out", "x.txt"],
        ["fly"],
    ],
)
def test_cli_rejects_bad_arguments_with_status_2(args):
    res = _cli(*args)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert "error" in res.stderr


def test_gui_without_a_display_is_a_clear_error(tmp_path):
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakeform.cli",
            "run",
            "scenarios/paper_two_rooms.yaml",
            "--gui",
            "--duration",
            "1",
            "--out",
            str(tmp_path / "g.mcap"),
        ],
        capture_output=True,
        text=True,
        check=False,
        cwd=REPO,
        env=env,
    )
    assert res.returncode == 2
    assert "no display" in res.stderr and "Traceback" not in res.stderr


def test_the_key_reference_in_the_docs_is_current():
    sys.path.insert(0, str(REPO / "tools"))
    try:
        import gen_config_docs
    finally:
        sys.path.pop(0)
    text = gen_config_docs.DOC.read_text()
    assert gen_config_docs.render(text) == text, "run: python tools/gen_config_docs.py"
    # Every key says what it takes, in YAML's words: a row of fixed choices or a switch said
    # nothing, and a default left out read as Python's None.
    rows = [
        [cell.strip() for cell in line.strip("|").split("|")]
        for line in gen_config_docs.reference().splitlines()
        if line.startswith("| `")
    ]
    assert len(rows) > 100
    for key, *cells in rows:
        assert all(cells) and not {"None", "True", "False"} & set(cells), (key, cells)
    loaded = load_scenario(REPO / "scenarios" / "open_square.yaml")  # no timing of its own
    assert loaded.timing.substeps == 8 and "| `physics_substeps` | 8 (with no " in text


def test_the_shipped_scenarios_table_lists_every_scenario_as_it_is():
    """docs/scenarios.md's "Shipped scenarios": a row per file of scenarios/, with its world,
    mode, followers and simulated time."""
    repo = Path(__file__).resolve().parents[1]
    doc = (repo / "docs" / "scenarios.md").read_text()
    table = doc.split("## Shipped scenarios", 1)[1].split("\n\n", 2)[1]
    rows = {}
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = cells[1:5]
    files = sorted(p.relative_to(repo).as_posix() for p in (repo / "scenarios").glob("*.yaml"))
    assert sorted(rows) == files
    for name, (world, mode, followers, duration) in rows.items():
        sc = load_scenario(repo / name)
        got = [sc.world.name, sc.mode, str(sc.formation.followers), f"{sc.duration_s:g} s"]
        assert got == [world, mode, followers, duration], name


def test_a_bound_shown_in_degrees_is_one_the_range_takes(tmp_path):
    # 1 rad shown as 57.2958 degrees: the message refused the very value it named as a bound.
    path = REPO / "scenarios" / "paper_two_rooms.yaml"
    key = "sensors.odometry.heading_drift_deg"
    with pytest.raises(InputError) as e:
        load_scenario(path, {key: 57.2958})
    assert str(e.value).endswith(f"{key}: must be a number in [-57.2957, 57.2957], got 57.2958")
    for shown in (57.2957, -57.2957):
        assert load_scenario(path, {key: shown}).sensors.odometry is not None


def test_an_empty_world_is_named_with_its_file(tmp_path):
    path = _write(tmp_path, _with(world=""))
    with pytest.raises(InputError) as e:
        load_scenario(path)
    assert str(e.value) == f"{path}: world: is empty: give a world file or a shipped world's name"
