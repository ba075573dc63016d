"""Issue 15's corpus as regression tests: each malformed scenario or world is refused by the
input layer in one line naming the file, the field and the accepted range; the special files,
YAML 1.2 numbers and the CLI's own argument checks too."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from hardening_cases import SCENARIO_CASES, WORLD_CASES, scenario, with_duration

from snakeform.cli import main as cli
from snakeform.config import load_scenario
from snakeform.errors import InputError
from snakeform.inputs import MAX_FILE_BYTES, parse_yaml
from snakeform.world import load_world


def _refusal(loader, path: Path, source: str | None = None) -> str:
    with pytest.raises(InputError) as info:
        loader(path)
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 1000, msg
    assert msg.startswith(f"{source or path}: "), msg
    return msg


@pytest.mark.parametrize("case", sorted(SCENARIO_CASES))
def test_every_scenario_case_of_the_issue_is_refused_in_one_line(case, tmp_path):
    text, field, words = SCENARIO_CASES[case]
    path = tmp_path / "s.yaml"
    path.write_text(text)
    msg = _refusal(load_scenario, path, words.split(":")[0] if words.startswith("/dev/") else None)
    if field:
        assert msg.startswith(f"{path}: {field}: "), msg
    assert words in msg, msg


@pytest.mark.parametrize("case", sorted(WORLD_CASES))
def test_every_world_case_of_the_issue_is_refused_in_one_line(case, tmp_path):
    text, field, words = WORLD_CASES[case]
    path = tmp_path / "w.yaml"
    path.write_text(text)
    msg = _refusal(load_world, path)
    if field:
        assert msg.startswith(f"{path}: {field}: "), msg
    assert words in msg, msg


def test_the_base_of_the_corpus_is_valid(tmp_path):
    """Each case changes one thing in a scenario that loads: the refusal is that thing's."""
    path = tmp_path / "s.yaml"
    path.write_text(with_duration())
    s = load_scenario(path)
    assert s.duration_s == 1.0 and s.formation.followers == 1 and s.seed == 0


def test_leaving_out_the_controller_means_the_paper_preset(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(with_duration())
    assert load_scenario(path).controller.k_rho == 0.0068
    path.write_text(with_duration("controller: {k_alpha: 0.3}\n"))
    c = load_scenario(path).controller
    assert c.k_alpha == 0.3 and c.rho_d == 1.5  # the rest from the paper


def test_a_timeout_may_be_infinite_but_not_nan(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(with_duration("follower: {recovery_timeout_s: .inf}\n"))
    assert math.isinf(load_scenario(path).follower.recovery_timeout_s)
    path.write_text(with_duration("follower: {recovery_timeout_s: .nan}\n"))
    assert "follower.recovery_timeout_s" in _refusal(load_scenario, path)


def test_a_non_utf8_scenario_names_the_byte(tmp_path):
    path = tmp_path / "s.yaml"
    head = with_duration().encode() + b"name: caf"
    path.write_bytes(head + b"\xe9\n")
    msg = _refusal(load_scenario, path)
    assert msg.endswith(f"is not UTF-8 text (byte 0xe9 at offset {len(head)})")


def test_a_file_over_the_size_limit_is_refused_before_parsing(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(with_duration() + "#" * MAX_FILE_BYTES + "\n")
    assert "more than the limit of 1000000 bytes" in _refusal(load_scenario, path)


def test_a_fifo_world_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "w.yaml"
    os.mkfifo(fifo)
    assert _refusal(load_world, fifo).endswith("is a FIFO, not a regular file")
    path = tmp_path / "s.yaml"
    path.write_text(with_duration(world=str(fifo)))
    assert _refusal(load_scenario, path, str(fifo)).endswith("is a FIFO, not a regular file")


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1:30", "1:30"),  # YAML 1.1 read 90
        ("017", 17),  # YAML 1.1 read octal 15
        ("0o17", 15),
        ("0x1f", 31),
        ("1e3", 1000.0),  # YAML 1.1 read a string
        ("1_000", "1_000"),
        ("0b11", "0b11"),
        (".inf", math.inf),
        ("-.5", -0.5),
        ("off", False),  # booleans keep YAML 1.1's words (docs/scenarios.md)
        ("On", True),
        ("yes", True),
        ("false", False),
        ("~", None),
    ],
)
def test_yaml_numbers_follow_yaml_1_2(text, value):
    assert parse_yaml(f"v: {text}\n", "x.yaml") == {"v": value}


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("!!int 8.5", "'8.5' is not an integer"),  # PyYAML: a ValueError's traceback
        ("!!int \u0661\u0662", "is not an integer"),  # Arabic-Indic digits: int() read 12
        ("!!float 1s", "'1s' is not a number"),
        ("!!float 1:30", "'1:30' is not a number"),  # YAML 1.1's sexagesimal: read 90.0
        ("!!float 1_0", "'1_0' is not a number"),
        ("!!bool maybe", "'maybe' is not a boolean"),  # PyYAML: a KeyError
        ("!!timestamp 8", "'8' is not a date"),  # PyYAML: an AttributeError
    ],
)
def test_an_explicit_tag_on_a_value_it_does_not_fit_is_one_line(text, words, tmp_path):
    with pytest.raises(InputError) as info:
        parse_yaml(f"v: {text}\n", "x.yaml")
    # named by its field, where only its line and column were
    assert str(info.value).startswith("x.yaml: v: '"), str(info.value)
    assert str(info.value).endswith(f"{words} (line 1, column 4)"), str(info.value)
    assert parse_yaml("v: [!!int 8, !!float 2, !!bool yes, !!int 0x1F]\n", "x.yaml") == {
        "v": [8, 2.0, True, 31]
    }
    path = tmp_path / "s.yaml"
    path.write_text(with_duration(f"seed: {text}\n"))
    msg = _refusal(load_scenario, path)
    assert words in msg, msg


def test_a_large_but_honest_file_with_aliases_still_loads():
    text = "base: &b {x: 1, y: [1, 2, 3]}\n" + "".join(f"k{i}: *b\n" for i in range(1000))
    data = parse_yaml(text, "x.yaml")
    assert len(data) == 1001 and data["k999"] == {"x": 1, "y": [1, 2, 3]}


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["run", "S", "--seed", "99999999999999999999999"], "--seed: must be a whole number in"),
        (["run", "S", "--followers", "-3"], "--followers: must be a whole number in [0, 499], "),
        (["run", "S", "--followers", "500"], "--followers: must be a whole number in [0, 499], "),
        (["run", "S", "--duration", "inf"], "--duration: must be a number of seconds in (0, "),
        (["run", "S", "--duration", "nan"], "--duration: must be a number of seconds in (0, "),
        (["probe", "open", "--seed", "-1"], "--seed: must be a whole number in [0, "),
        (["probe", "open", "--at", "nan", "0", "0"], "--at: must be a finite number in"),
        (["run", "S", "--live", "--port", "65536"], "--port: must be a whole number in [0, 65535]"),
        (["run", "S", "--live", "--port", "x"], "--port: must be a whole number, got 'x'"),
        (["run", "S", "--scan-rate", "-1"], "--scan-rate: must be a rate in Hz in [0, "),
        (["run", "S", "--scan-rate", "nan"], "--scan-rate: must be a rate in Hz in [0, "),
        (["run", "S", "--scan-rate", "10x"], "--scan-rate: must be a rate in Hz, got '10x'"),
    ],
)
def test_cli_numbers_are_bounded_in_one_line(argv, words, tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(with_duration())
    argv = [str(path) if a == "S" else a for a in argv]
    with pytest.raises(SystemExit) as info:
        cli(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_probe_refuses_a_fifo_world(tmp_path, capsys):
    fifo = tmp_path / "w.yaml"
    os.mkfifo(fifo)
    assert cli(["probe", str(fifo), "--at", "0", "0", "0"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"snakeform probe: error: {fifo}: is a FIFO, not a regular file"
    )


def test_a_world_with_a_nul_byte_in_its_path_is_one_line(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(scenario("duration_s: 1\n", world='"a\\0b.yaml"'))
    msg = _refusal(load_scenario, path)
    assert msg.endswith(": world: 'a\\x00b.yaml' holds a NUL byte: not a file path"), msg


def test_a_path_with_a_newline_is_one_line(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(scenario("duration_s: 1\n", world='"a\\nb.yaml"'))
    msg = _refusal(load_scenario, path)
    assert msg.endswith("a\\nb.yaml: world file not found (" + f"{tmp_path}/a\\nb.yaml)"), msg
    assert cli(["run", str(tmp_path / "x\ny.yaml"), "--out", str(tmp_path / "o.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.rstrip().endswith("x\\ny.yaml: file not found"), err


def test_ctrl_c_while_the_commands_load_is_one_line(monkeypatch, capsys):
    import importlib

    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib, "import_module", interrupted)
    assert cli(["run", "s.yaml"]) == 130
    assert capsys.readouterr().err == "snakeform: interrupted\n"


def test_a_world_that_is_a_symlink_loop_is_one_line(tmp_path):
    (tmp_path / "loop.yaml").symlink_to("loop.yaml")
    path = tmp_path / "s.yaml"
    path.write_text(scenario("duration_s: 1\n", world="loop.yaml"))
    msg = _refusal(load_scenario, path, source=tmp_path / "loop.yaml")
    assert msg.endswith(": cannot read: too many levels of symbolic links"), msg
