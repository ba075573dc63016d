"""One strict YAML reader and one error formatter for scenario, world and sweep files."""

from __future__ import annotations

from pathlib import Path

import pytest

from snakeform.analysis import Run
from snakeform.cli import main as cli
from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.inputs import dotted, is_decimal, parse_yaml
from snakeform.sweep import load_sweep
from snakeform.world import load_world

REPO = Path(__file__).resolve().parent.parent
WORLD = REPO / "worlds" / "open.yaml"
SCENARIO = REPO / "scenarios" / "open_square.yaml"


def scenario_text(extra: str = "", controller: str = "") -> str:
    return (
        f"world: {WORLD}\nduration_s: 5\n"
        "leader:\n  start: {x: 0.0, y: 0.0}\n  route: [[2.0, 0.0]]\n"
        f"controller:\n  preset: paper\n{controller}{extra}"
    )


WORLD_TEXT = "floor:\n  size: [10, 10]\n  friction: 0.8\n"
SWEEP_TEXT = f"base: {SCENARIO}\nseeds: 1\ngrid:\n  recovery: [paper]\n"
LOADERS = {
    "scenario": (load_scenario, scenario_text()),
    "world": (load_world, WORLD_TEXT),
    "sweep": (lambda p: load_sweep(p, check=False), SWEEP_TEXT),
}


def _error(kind: str, text: str, tmp_path: Path) -> tuple[Path, InputError]:
    path = tmp_path / f"{kind}.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        LOADERS[kind][0](path)
    return path, info.value


def test_the_files_used_here_load():
    assert load_world(WORLD).name
    assert load_sweep(SCENARIO.parent / "sweeps" / "smoke.yaml", check=False).seeds


DUPLICATES = {
    "scenario": (scenario_text(extra="duration_s: 7\n"), "duration_s", 2, 8),
    "world": (WORLD_TEXT + "  size: [4, 4]\n", "floor.size", 2, 4),
    "sweep": (SWEEP_TEXT + "  recovery: [stop]\n", "grid.recovery", 4, 5),
}


@pytest.mark.parametrize("kind", sorted(DUPLICATES))
def test_a_duplicate_key_is_refused_naming_the_field_and_both_lines(kind, tmp_path):
    text, field, first, second = DUPLICATES[kind]
    path, err = _error(kind, text, tmp_path)
    assert str(err) == f"{path}: {field}: duplicate key, at line {first} and again at line {second}"


def test_a_duplicate_inside_a_list_and_on_one_line():
    with pytest.raises(InputError) as info:
        parse_yaml("boxes:\n  - {center: [0, 0], center: [1, 1]}\n", "w.yaml")
    assert str(info.value) == "w.yaml: boxes[0].center: duplicate key, twice at line 2"


def test_merge_keys_and_anchors_are_not_duplicates():
    data = parse_yaml("a: &b {x: 1}\nc:\n  <<: *b\n  y: 2\nd: *b\n", "f.yaml")
    assert data == {"a": {"x": 1}, "c": {"x": 1, "y": 2}, "d": {"x": 1}}


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("k_rho: &a [*a]\n", 1),
        ("controller: &c\n  k_rho: *c\n", 1),
        ("a: 1\nb: &x [1, [2, {c: *x}]]\n", 2),
    ],
)
def test_a_recursive_alias_is_refused_in_one_line(text, line):
    with pytest.raises(InputError) as info:
        parse_yaml(text, "s.yaml")
    assert str(info.value) == f"s.yaml: line {line}: an alias refers to a node that holds it"


def test_a_recursive_alias_in_a_set_value_is_a_usage_error(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(scenario_text())
    with pytest.raises(SystemExit) as info:
        cli(["run", str(scenario), "--set", "controller.k_rho=&a [*a]"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "snakeform run: error: argument --set: line 1: an alias refers to a node that holds it "
        "(see snakeform run --help)"
    ]


@pytest.mark.parametrize(
    "duration, args, line",
    [
        (
            5,
            ["--set", "seed=abc"],
            "--set: seed: must be an integer in [0, 9223372036854775807], got 'abc'",
        ),
        (
            5,
            ["--set", "formation={followers: x}"],
            "--set: formation.followers: must be an integer",
        ),
        # an item of a list, and parameters the --set made unfit together
        (5, ["--set", "formation.edges=[[0, 600]]"], "--set: formation.edges[0][1]: must be"),
        (5, ["--set", "controller.rho_min=1.6"], "--set: controller: parameters the laws are"),
        # a key given by its flag and by --set: one of the two would be lost
        (5, ["--seed", "4", "--set", "seed=7"], "--set: seed: is given by --seed too: give one"),
        (5, ["--set", "duration_s=3", "--duration", "2"], "--set: duration_s: is given by --dur"),
        (5, ["--set", "seed=1", "--set", "seed=2"], "--set: seed: is given twice: give it once"),
        # the file's own bad value is still the file's, beside good --set values
        (-5, ["--set", "seed=3", "--set", "formation.followers=2"], "{file}: duration_s: must be"),
        # a flag's bad value is the flag's: it was blamed on the file's duration_s
        (5, ["--duration", "0.01"], "--duration: must be at least one control period (0.03 s)"),
        (-5, ["--duration", "0.01"], "{file}: duration_s: must be"),  # the file's, too
    ],
)
def test_a_bad_set_value_is_named_on_set_not_on_the_file(tmp_path, capsys, duration, args, line):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(scenario_text().replace("duration_s: 5", f"duration_s: {duration}"))
    code = cli(["run", str(scenario), "--out", str(tmp_path / "r.mcap"), *args])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("snakeform run: error: " + line.format(file=scenario)), err
    assert not (tmp_path / "r.mcap").exists()


def test_followers_on_a_tree_is_refused_not_turned_into_a_chain(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    tree = "formation:\n  edges: [[0, 1], [0, 2], [1, 3]]\n"
    scenario.write_text(scenario_text().replace("duration_s: 5", "duration_s: 0.1") + tree)
    out = tmp_path / "r.mcap"
    assert cli(["run", str(scenario), "--out", str(out), "--followers", "2"]) == 2
    assert capsys.readouterr().err == (
        "snakeform run: error: --followers: sets a chain's length, and the scenario's "
        "formation.edges give a tree: edit its edges, or add --set formation.edges=null to run "
        "a chain instead\n"
    )
    assert not out.exists()
    # the tree's own count runs the tree; with the edges dropped, --followers runs a chain
    for extra, kind in ((["--followers", "3"], "tree"), (["--followers", "2", "--set",
                        "formation.edges=null"], "chain")):  # fmt: skip
        assert cli(["run", str(scenario), "--out", str(out), "--force", *extra]) == 0
        assert Run(out).metadata["formation"]["kind"] == kind


def test_aliases_shared_by_siblings_are_no_recursion():
    data = parse_yaml("a: &s [1]\nb: [*s, *s, {c: *s}]\n", "f.yaml")
    assert data == {"a": [1], "b": [[1], [1], {"c": [1]}]}


SYNTAX = {
    "scenario": (scenario_text(extra="seed: 1: 2\n"), 8, 8, "mapping values are not allowed here"),
    "world": ("floor:\n  size: [10, 10\n", 3, 1, "expected ',' or ']', but got '<stream end>'"),
    "sweep": (SWEEP_TEXT + "   grid: {}\n", 5, 4, "expected <block end>, but found"),
}


@pytest.mark.parametrize("kind", sorted(SYNTAX))
def test_a_syntax_error_names_its_line_column_and_cause(kind, tmp_path):
    text, line, column, cause = SYNTAX[kind]
    path, err = _error(kind, text, tmp_path)
    assert err.field == ""
    assert str(err).startswith(f"{path}: line {line}, column {column}: {cause}")


BAD_FIELD = {
    "scenario": (scenario_text(controller="  k_rho: fast\n"), "controller.k_rho"),
    "world": (WORLD_TEXT.replace("0.8", "fast"), "floor.friction"),
    "sweep": (SWEEP_TEXT + "window_s: fast\n", "window_s"),
}


@pytest.mark.parametrize("kind", sorted(BAD_FIELD))
def test_one_formatter_words_a_bad_value_alike_in_every_file(kind, tmp_path):
    text, field = BAD_FIELD[kind]
    path, err = _error(kind, text, tmp_path)
    assert str(err).startswith(f"{path}: {field}: must be a number ")
    assert str(err).endswith(", got 'fast'")


def test_unknown_keys_list_the_allowed_ones(tmp_path):
    path, err = _error("sweep", SWEEP_TEXT + "seed: 3\n", tmp_path)
    assert str(err) == (
        f"{path}: seed: unknown key (allowed: base, duration_s, grid, name, overrides, "
        "seed_base, seeds, window_s)"
    )
    path, err = _error("world", WORLD_TEXT + "  colour: grey\n", tmp_path)
    assert str(err) == f"{path}: floor.colour: unknown key (allowed: friction, size)"


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_files_that_are_not_mappings_are_refused(kind, tmp_path):
    path, err = _error(kind, "- 1\n- 2\n", tmp_path)
    assert str(err) == f"{path}: a {kind} must be a mapping of keys, got a list"


def test_dotted_fields():
    assert dotted(("boxes", 2, "size", 1)) == "boxes[2].size[1]"
    assert dotted(("beams",), "sensors.lidar") == "sensors.lidar.beams"
    assert dotted((0,), "leader.route") == "leader.route[0]"


def test_a_text_parsed_again_is_a_fresh_copy():
    # parse_yaml keeps its parses (a sweep reads the same files once per combination): what a
    # caller changes must not reach the next caller of the same text.
    text = "leader: {route: [[1, 2]], start: {x: 0}}\nlist: &a [1, 2]\nsame: *a\n"
    first = parse_yaml(text, "a.yaml")
    first["leader"]["route"].append([3, 4])
    first["leader"].pop("start")
    second = parse_yaml(text, "a.yaml")
    assert second == {
        "leader": {"route": [[1, 2]], "start": {"x": 0}},
        "list": [1, 2],
        "same": [1, 2],
    }
    assert second["same"] is second["list"]  # an alias is still one object, as PyYAML makes it


@pytest.mark.parametrize(
    "argv, line",
    [
        (["run", "s.yaml", "--followrs", "2"], "snakeform run: error: unrecognized arguments: "
         "--followrs 2 (see snakeform run --help)"),
        (["report", "x.mcap", "extra"], "snakeform report: error: unrecognized arguments: extra "
         "(see snakeform report --help)"),
        (["--bogus", "run", "s.yaml"], "snakeform: error: unrecognized arguments: --bogus "
         "(see snakeform --help)"),
    ],
)  # fmt: skip
def test_an_unknown_argument_is_named_by_its_command(argv, line, capsys):
    with pytest.raises(SystemExit) as info:
        cli(argv)
    assert info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [line]


@pytest.mark.parametrize(
    "argv, reason",
    [
        (["run", "worlds/two_rooms.yaml"], "is a world file, not a scenario (no world: key)"),
        (
            ["run", "scenarios/sweeps/smoke.yaml"],
            "is a sweep file (snakeform sweep), not a scenario (no world: key)",
        ),
        (
            ["sweep", "scenarios/paper_two_rooms.yaml"],
            "is a scenario (snakeform run), not a sweep file (no base: key)",
        ),
        (["sweep", "worlds/two_rooms.yaml"], "is a world file, not a sweep file (no base: key)"),
    ],
)
def test_a_file_of_another_kind_is_named_as_such(argv, reason, capsys):
    assert cli(argv) == 2
    path = argv[1]
    assert capsys.readouterr().err.strip() == f"snakeform {argv[0]}: error: {path}: {reason}"


def test_a_scenario_read_as_a_world_is_named_as_such():
    with pytest.raises(InputError) as info:
        load_world("scenarios/paper_two_rooms.yaml")
    assert info.value.reason == "is a scenario (snakeform run), not a world file (no floor: key)"


def test_a_misspelt_key_is_named_before_the_key_it_leaves_missing(tmp_path):
    sweep = tmp_path / "s.yaml"
    sweep.write_text(f"base: {SCENARIO}\nseed: 2\ngrid: {{recovery: [stop]}}\n")
    with pytest.raises(InputError) as info:
        load_sweep(sweep)
    assert info.value.field == "seed"
    assert info.value.reason.startswith("unknown key (allowed: base, duration_s, grid, name, ")


@pytest.mark.parametrize(
    ("text", "decimal"),
    [
        ("0", True),
        ("2026", True),
        ("", False),
        ("-1", False),
        ("1.5", False),
        (" 7", False),
        ("\u00b2", False),
        ("\uff11\uff12", False),
        ("\u0661", False),
    ],  # fmt: skip
)
def test_a_decimal_is_ascii_digits_only(text, decimal):
    assert is_decimal(text) is decimal


@pytest.mark.parametrize(
    ("argv", "what"),
    [
        (["run", "s.yaml", "--out", ""], "argument --out"),
        (["report", ""], "argument log"),
        (["export", "x.mcap", "--format", "csv", "--out", ""], "argument --out"),
        (["salvage", "x.mcap", ""], "argument out"),
        (["sweep", ""], "argument sweep"),
    ],
)
def test_an_empty_path_is_refused_as_one(argv, what, capsys):
    with pytest.raises(SystemExit) as info:
        cli(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"snakeform {argv[0]}: error: {what}: an empty path (see snakeform {argv[0]} --help)"
    ]


def test_a_tree_given_by_set_takes_its_size_from_its_edges(tmp_path, capsys):
    """--set formation.edges on a scenario file whose followers count is a chain's was refused
    ("is 1 but formation.edges gives 2 followers"), blamed on --set, with no way to give one
    of the two. Edges given now set the count, as a sweep's followers axis clears the edges."""
    scenario = tmp_path / "s.yaml"
    text = scenario_text("formation: {followers: 1}\n").replace("duration_s: 5", "duration_s: 0.03")
    scenario.write_text(text)
    argv = ["run", str(scenario), "--out", str(tmp_path / "r.mcap")]
    assert cli([*argv, "--set", "formation.edges=[[0, 1], [0, 2]]"]) == 0
    assert "3 robots (1 leader, 2 followers)" in capsys.readouterr().out
