"""A log whose messages are JSON of the wrong shape is refused by the commands that read them,
in one line naming the file, the topic, the field and the reason (snakeform/log/shapes.py).

Each case edits one field in every message of a topic of a real short run. Before the check,
these stopped export, report or replay with a Python traceback (found by a probe that edited
every field of every topic), or turned into silent nulls in the tables.
"""

from __future__ import annotations

from pathlib import Path

import orjson
import pytest
from hardening_cases import with_duration
from logfixtures import rewritten

from snakeform.cli import main as cli
from snakeform.log.reader import iter_messages


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("shapes")
    scenario = folder / "s.yaml"
    scenario.write_text(with_duration(duration="0.5"))
    out = folder / "run.mcap"
    assert cli(["run", str(scenario), "--out", str(out)]) == 0
    return out


def _set(path: str, value):
    def edit(d: dict) -> dict:
        *parents, last = path.split(".")
        node = d
        for key in parents:
            node = node[key]
        node[last] = value
        return d

    return edit


def _spoilt(log: Path, out: Path, topic: str, edit) -> Path:
    """A copy of log with ``edit`` applied to the payload of every message on ``topic``."""

    def spoil(t: str, _: int, data: bytes) -> bytes:
        return orjson.dumps(edit(orjson.loads(data))) if t == topic else data

    return rewritten(log, out, edit_payload=spoil)


def _drop(key: str):
    def edit(d: dict) -> dict:
        del d[key]
        return d

    return edit


# name -> (topic, edit of each of its payloads, the words of the refusal after the topic (or
# those and words further on), the commands that read the topic)
CASES = {
    "a log message that is a number": (
        "/events",
        _set("message", -1),
        'message: -1 is not of type "string"',
        {"export"},
    ),
    "a pose coordinate that is a list": (
        "/robot_0/truth",
        _set("pose.x", []),
        'pose.x: [] is not of type "number"',
        {"export", "report"},
    ),
    "a count past int64": (
        "/robot_1/controller",
        _set("missed_frames", 1e308),
        ("missed_frames: 10000000000000000", "is greater than the maximum of 9223372036854775807"),
        {"export", "report", "replay"},
    ),
    "a controller message without its raw command": (
        "/robot_1/controller",
        _drop("raw"),
        '"raw" is a required property',
        {"export", "report", "replay"},
    ),
    "an odometry heading that is text": (
        "/robot_1/measurement",
        _set("odom.theta", "north"),
        'odom.theta: "north" is not of type "number"',
        {"export", "replay"},
    ),
    "a measurement without its odometry heading": (
        "/robot_1/measurement",
        lambda d: {**d, "odom": {k: v for k, v in d["odom"].items() if k != "theta"}},
        'odom: "theta" is a required property',
        {"export", "replay"},
    ),
    "an event that is no object": (
        "/events/typed",
        lambda d: [],
        '[] is not of type "object"',
        {"export", "report", "replay"},
    ),
}


def _argv(command: str, log: Path, out: Path) -> list[str]:
    tail = {
        "report": ["--out", str(out)],
        "export": ["--format", "csv", "--out", str(out)],
        "replay": ["--out", str(out)],
    }[command]
    return [command, str(log), *tail]


@pytest.mark.parametrize("name", CASES)
def test_a_wrong_shape_is_refused_in_one_line_by_each_command_reading_it(
    name, log, tmp_path, capsys
):
    topic, edit, words, readers = CASES[name]
    words, *also = (words,) if isinstance(words, str) else words

    bad = _spoilt(log, tmp_path / "bad.mcap", topic, edit)
    for command in ("export", "report", "replay"):
        out = tmp_path / command
        code = cli(_argv(command, bad, out))
        err = capsys.readouterr().err.strip().splitlines()
        assert "Traceback" not in "\n".join(err), (command, err)
        if command in readers:
            assert code == 2 and len(err) == 1, (command, code, err)
            assert err[0].startswith(f"snakeform {command}: error: {bad}: {topic}: {words}"), err
            assert all(w in err[0] for w in also), err
            assert len(err[0]) < 400 and "(the message at 0.0" in err[0] and not out.exists(), err
        else:  # a topic it does not read does not stop it
            assert code in (0, 1), (command, code, err)


def test_the_checked_payloads_are_the_logged_ones(log):
    """The check hands each message on as it was logged: a run's log holds no null to drop."""
    with open(log, "rb") as f:
        from mcap.reader import make_reader

        logged = [
            orjson.loads(m.data)
            for _, c, m in make_reader(f).iter_messages()
            if c.message_encoding == "json"
        ]
    read = [m.data for m in iter_messages(log) if not m.topic.endswith("/scan")]
    assert len(read) == len(logged) > 20 and read == logged


def _renamed_in_scan_schema(log: Path, out: Path, old: bytes, new: bytes) -> Path:
    """A copy of log whose scans' FileDescriptorSet (each copy of the schema record) names a
    field ``new`` instead of ``old`` (of the same length)."""
    data = bytearray(log.read_bytes())
    marker = b"foxglove/LaserScan.proto"
    at = data.find(marker)
    while at >= 0:
        end = at + 2000
        data[at:end] = data[at:end].replace(old, new)
        at = data.find(marker, at + 1)
    out.write_bytes(bytes(data))
    return out


def test_a_scan_schema_of_other_fields_is_one_line(log, tmp_path, capsys):
    bad = _renamed_in_scan_schema(log, tmp_path / "bad.mcap", b"ranges", b"rangez")
    assert cli(_argv("export", bad, tmp_path / "e")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert f"{bad}: /robot_0/scan: message at 0.000 s is not a foxglove.LaserScan message" in err[0]
    assert "its schema's fields are not foxglove.LaserScan's" in err[0] and "ranges" in err[0]
    assert not (tmp_path / "e").exists()


@pytest.mark.parametrize(
    ("command", "topic", "edit", "figure"),
    [
        ("report", "/robot_0/truth", _set("pose.y", 1e308), "trajectories.png"),
        ("replay", "/robot_1/controller", _set("raw.v", 1e308), "replay.png"),
    ],
)
def test_values_no_figure_can_show_are_one_line_and_leave_no_files(
    command, topic, edit, figure, log, tmp_path, capsys
):
    """A number its schema allows but no figure can show (a pose of 1e308 m) stopped the
    report inside matplotlib, and made replay's figure warn over two more lines."""

    bad = _spoilt(log, tmp_path / "bad.mcap", topic, edit)
    out = tmp_path / "out"
    assert cli(_argv(command, bad, out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith(f"snakeform {command}: error: {bad}: {figure}: cannot be drawn: "), err
    assert "overflow" in err[0] and not out.exists(), err


def test_an_input_error_survives_the_figure_workers_pipe():
    import pickle

    from snakeform.errors import InputError

    error = pickle.loads(pickle.dumps(InputError("run.mcap", "replay.png", "cannot be drawn")))
    assert isinstance(error, InputError) and str(error) == "run.mcap: replay.png: cannot be drawn"
    assert (error.source, error.field, error.reason) == (
        "run.mcap",
        "replay.png",
        "cannot be drawn",
    )
