"""Fuzzing the input layer: hypothesis generates scenarios and worlds from the schema (keys
dropped, wrong types, non-finite and extreme numbers, huge integers, deep nesting, aliases, bad
encodings, special paths). Every one is either refused in one line (InputError) or accepted
with nothing but finite, in-range values; a sample goes through ``snakeform run``, which exits
0 with a log that validates, or 2 with one line: never a traceback or a hang.

The profile is fixed (derandomize=True, no example database), so CI sees the same inputs.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import subprocess
import sys
import types
import typing
from pathlib import Path

import pytest
import yaml
from hardening_cases import SCENARIO_CASES, bomb, with_duration
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from snakeform.config import SECTIONS, TOP_KEYS, load_scenario
from snakeform.errors import InputError
from snakeform.log.validate import validate_log
from snakeform.ranges import MAX_TICKS, bounds_of
from snakeform.sections import angle_fields
from snakeform.world import load_world

REPO = Path(__file__).resolve().parent.parent
BASE = yaml.safe_load(with_duration())
WORLD_BASE = {
    "floor": {"size": [20, 20], "friction": 0.8},
    "boxes": [{"center": [5, 5], "size": [1, 1, 1], "yaw_deg": 10}],
    "cylinders": [{"center": [-5, 5], "radius": 0.4, "height": 1}],
    "walls": [{"from": [-9, -9], "to": [-9, 9]}],
    "random_obstacles": {
        "seed": 3,
        "density": 0.05,
        "region": [[2, -8], [8, -2]],
        "size_range": [0.2, 0.4],
    },
}
PROFILE = dict(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _keys() -> list[tuple[str, ...]]:
    """Every dotted key of a scenario, as the YAML names it (angles with _deg)."""
    out = [(k,) for k in TOP_KEYS]
    for prefix, cls in SECTIONS:
        for f in dataclasses.fields(cls):
            name = f"{f.name}_deg" if f.name in angle_fields(cls) else f.name
            out.append((*prefix.split("."), name))
    return out


KEYS = _keys()
WORLD_KEYS = [
    ("floor", "size"),
    ("floor", "friction"),
    ("boxes",),
    ("boxes", 0, "center"),
    ("boxes", 0, "size"),
    ("boxes", 0, "yaw_deg"),
    ("cylinders", 0, "radius"),
    ("walls", 0, "from"),
    ("walls", 0, "thickness"),
    ("random_obstacles", "density"),
    ("random_obstacles", "seed"),
    ("random_obstacles", "region"),
    ("random_obstacles", "size_range"),
    ("light_zones",),
    ("name",),
]

NASTY_NUMBERS = st.sampled_from(
    [
        math.nan,
        math.inf,
        -math.inf,
        0,
        -1,
        -0.0,
        1e-300,
        1e308,
        -1e308,
        1e12,
        2**63,
        2**64,
        -(2**70),
        10**30,
        0.5,
        1,
        3,
        1000000,
    ]
)
SCALARS = st.one_of(
    NASTY_NUMBERS,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**80), max_value=2**80),
    st.booleans(),
    st.none(),
    st.text(max_size=12),
    st.sampled_from(["1:30", "0x10", "1_000", "off", "paper", "../../evil", "/dev/zero", "\x00"]),
)


def _deep(depth: int) -> object:
    node: object = 1
    for _ in range(depth):
        node = [node]
    return node


VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.dictionaries(st.text(max_size=6), SCALARS, max_size=3),
    st.integers(min_value=60, max_value=400).map(_deep),
    st.lists(st.lists(NASTY_NUMBERS, min_size=2, max_size=2), min_size=1, max_size=3),
)


def _set(data: dict, path: tuple, value: object) -> None:
    node = data
    for part in path[:-1]:
        if isinstance(part, int):
            if not isinstance(node, list) or len(node) <= part:
                return
            node = node[part]
        else:
            if not isinstance(node, dict):
                return
            node = node.setdefault(part, {})
            if not isinstance(node, dict | list):
                return
    if isinstance(node, dict) and not isinstance(path[-1], int):
        node[path[-1]] = value
    elif isinstance(node, list) and isinstance(path[-1], int) and len(node) > path[-1]:
        node[path[-1]] = value


def _drop(data: dict, path: tuple) -> None:
    node = data
    for part in path[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(path[-1], None)


@st.composite
def documents(draw, base: dict, keys: list[tuple]) -> bytes:
    """A YAML document: ``base`` with a few keys set to nasty values or dropped, and sometimes
    spoilt as text (an alias bomb, a bad byte, YAML 1.1 numbers)."""
    data = yaml.safe_load(yaml.safe_dump(base))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(keys))
        if draw(st.integers(0, 5)) == 0:
            _drop(data, path)
        else:
            _set(data, path, draw(VALUES))
    text = yaml.safe_dump(data, allow_unicode=True).encode()
    spoil = draw(st.integers(0, 9))
    if spoil == 0:
        text = bomb().encode() + text.replace(b"route:", b"route: *a8\n  old_route:", 1)
    elif spoil == 1:
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + b"\xff\xfe" + text[cut:]
    elif spoil == 2:
        text = text + b"seed: 1:30\n"
    return text


_HOLDS = {"gt": operator.gt, "ge": operator.ge, "lt": operator.lt, "le": operator.le}


def _bounds(hint) -> list[tuple[str, float]]:
    """The (kind, bound) pairs (snakeform.ranges.bounds_of) of a field's Annotated hint, or of
    the Annotated member of an optional one."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next((a for a in typing.get_args(hint) if a is not type(None)), hint)
    if typing.get_origin(hint) is not typing.Annotated:
        return []
    return [pair for m in typing.get_args(hint)[1:] for pair in bounds_of(m)]


def _out_of_range(obj, where: str, seen: set) -> list[str]:
    """The numeric fields of obj's config dataclasses, nested ones included, outside the
    range their type declares (snakeform.ranges)."""
    if id(obj) in seen or not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return []
    seen.add(id(obj))
    hints = typing.get_type_hints(type(obj), include_extras=True)
    out = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, int | float) and not isinstance(v, bool):
            out += [
                f"{where}.{f.name} = {v!r}"
                for kind, bound in _bounds(hints.get(f.name))
                if not _HOLDS[kind](v, bound)
            ]
        for x in v if isinstance(v, tuple | list) else (v,):
            out += _out_of_range(x, f"{where}.{f.name}", seen)
    return out


def test_the_range_check_sees_the_declared_ranges(make_scenario):
    sc = make_scenario()
    bounded = [
        f
        for f in dataclasses.fields(sc.controller)
        if _bounds(typing.get_type_hints(type(sc.controller), include_extras=True)[f.name])
    ]
    assert len(bounded) > 10 and _out_of_range(sc, "s", set()) == []
    wrong = dataclasses.replace(sc, drive=dataclasses.replace(sc.drive, v_max=-5.0))
    assert _out_of_range(wrong, "s", set()) == ["s.drive.v_max = -5.0"]


def _check_accepted(s) -> None:
    """An accepted scenario holds no nonsense: finite numbers (a timeout may be .inf), every
    number in the range its field declares, a positive whole number of ticks under the
    ceiling."""
    assert _out_of_range(s, "scenario", set()) == []

    def walk(x, where):
        if isinstance(x, float):
            assert math.isfinite(x) or where.endswith("recovery_timeout_s"), where
        elif isinstance(x, dict):
            for k, v in x.items():
                walk(v, f"{where}.{k}")
        elif isinstance(x, list):
            for i, v in enumerate(x):
                walk(v, f"{where}[{i}]")

    walk(s.raw, "")
    ticks = s.duration_s / s.timing.control_period_s
    assert 1 <= ticks <= MAX_TICKS


def _one_line(exc: InputError) -> None:
    msg = str(exc)
    assert "\n" not in msg and len(msg) < 1000, msg


def _refused_or(loader, folder: Path, text: bytes, check) -> None:
    path = folder / "input.yaml"
    path.write_bytes(text)
    try:
        loaded = loader(path)
    except InputError as exc:
        _one_line(exc)
    else:
        check(loaded)


@settings(max_examples=800, **PROFILE)
@given(documents(BASE, KEYS))
def test_generated_scenarios_are_refused_in_one_line_or_sound(tmp_path_factory, text):
    _refused_or(load_scenario, tmp_path_factory.mktemp("fuzz"), text, _check_accepted)


def _check_world(w) -> None:
    assert all(math.isfinite(v) and 0 < v <= 1e4 for v in w.floor_size)


@settings(max_examples=300, **PROFILE)
@given(documents(WORLD_BASE, WORLD_KEYS))
def test_generated_worlds_are_refused_in_one_line_or_load(tmp_path_factory, text):
    _refused_or(load_world, tmp_path_factory.mktemp("fuzzw"), text, _check_world)


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null", "/", "/nonexistent/w.yaml"])
def test_special_world_paths_are_refused_in_one_line(special, tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(with_duration(world=special))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    _one_line(info.value)


def _cli_run(path: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "snakeform.cli",
            "run",
            str(path),
            "--duration",
            "0.3",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        check=False,
    )


def _assert_run_outcome(proc: subprocess.CompletedProcess, out: Path) -> None:
    assert "Traceback" not in proc.stderr, proc.stderr
    if proc.returncode == 0:
        assert validate_log(out, every=50) > 0
    else:
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("snakeform run: error: "), lines


@settings(max_examples=4, **PROFILE)
@given(documents(BASE, KEYS))
def test_a_sample_through_snakeform_run(tmp_path_factory, text):
    folder = tmp_path_factory.mktemp("fuzzrun")
    path = folder / "s.yaml"
    path.write_bytes(text)
    _assert_run_outcome(_cli_run(path, folder / "o.mcap"), folder / "o.mcap")


@pytest.mark.parametrize(
    "case",
    [
        "seed beyond 64 bits",
        "alias bomb in leader.route",
        "nesting 100k deep",
        "control_period_s inf",
        "world /dev/zero",
    ],
)
def test_corpus_cases_through_snakeform_run(case, tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO_CASES[case][0])
    proc = _cli_run(path, tmp_path / "o.mcap")
    assert proc.returncode == 2
    _assert_run_outcome(proc, tmp_path / "o.mcap")
    assert not (tmp_path / "o.mcap").exists()
