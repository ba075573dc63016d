"""Logs the open-source Foxglove viewers can decode: every JSON schema follows their reader's
rule (snakeform.log.schemas.viewer), no message writes null, and logs written before with
nulls read the same."""

from __future__ import annotations

import math

import numpy as np
import orjson
import pytest
from logfixtures import LogBuilder, real_log
from mcap.reader import make_reader

from snakeform import analysis as A
from snakeform.log.reader import iter_messages
from snakeform.log.schemas.catalogue import SCHEMA_ENCODING, SCHEMA_NAMES, schema
from snakeform.log.schemas.viewer import viewer_problems


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return real_log(tmp_path_factory)


def test_the_rule_refuses_what_the_viewers_parser_throws_on():
    ok = {"type": "object", "properties": {"x": {"type": "number"}}}
    assert viewer_problems(ok) == []
    bad = {
        "n": {"type": ["number", "null"]},
        "o": {"oneOf": [{"type": "null"}, ok]},
        "e": {"enum": ["a", "b"]},
        "c": {"const": "world"},
        "free": {"type": "object"},
        "arr": {"type": "array", "items": {"type": ["number", "null"]}},
        "deep": {"type": "object", "properties": {"z": {"type": "null"}}},
    }
    got = viewer_problems({"type": "object", "properties": bad})
    assert [p.split(":")[0] for p in got] == ["n", "o", "e", "c", "free", "arr", "deep.z"]
    enum = {"oneOf": [{"title": "A", "const": 0}, {"title": "B", "const": 1}]}
    assert viewer_problems({"type": "object", "properties": {"level": enum}}) == []
    assert viewer_problems({"type": "array"}) != []  # the root must be an object


@pytest.mark.parametrize("name", SCHEMA_NAMES)
def test_every_catalogue_schema_follows_the_viewers_rule(name):
    assert viewer_problems(schema(name)) == []


def _nulls(x, where=""):
    if x is None:
        return [where]
    if isinstance(x, dict):
        return [p for k, v in x.items() for p in _nulls(v, f"{where}.{k}")]
    if isinstance(x, list):
        return [p for v in x for p in _nulls(v, f"{where}[]")]
    return []


def test_a_real_logs_schemas_follow_the_rule_and_its_messages_hold_no_null(log):
    checked, absent = set(), 0
    with open(log, "rb") as f:
        for sch, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            if sch.encoding != SCHEMA_ENCODING:
                continue  # the protobuf scans
            if channel.topic not in checked:
                checked.add(channel.topic)
                assert viewer_problems(orjson.loads(sch.data)) == [], channel.topic
            data = orjson.loads(msg.data)
            assert _nulls(data) == [], channel.topic
            absent += channel.topic.endswith("/detection") and "rho" not in data
    assert {"/robot_1/controller", "/robot_2/measurement", "/events/typed"} <= checked
    assert "/robot_1/detection" in checked and absent > 0  # misses were left out, not null


def _constructed() -> LogBuilder:
    b = LogBuilder([(0, 1)], period_s=0.5)
    for k in range(6):
        t = 0.5 * k
        seen = k not in (2, 3)
        b.detection(t, "robot_1", "robot_0", seen, "ok" if seen else "occluded", 1.2, 0.1)
        b.controller(t, "robot_1", "robot_0", rho_o=1.0 if k == 4 else None, rho=1.2, alpha=0.1)
    b.event(1.0, "state_change", "robot_1", from_state="tracking", to_state="lost")
    b.event(3.0, "run_end", None)
    return b


def test_an_old_log_with_nulls_gives_the_same_tables(tmp_path):
    new = _constructed().write(tmp_path / "new.mcap")
    old = _constructed().write(tmp_path / "old.mcap", nulls=True)
    topics = ["/robot_1/detection", "/robot_1/controller", "/events/typed"]
    with open(old, "rb") as f:
        nulls = sum(
            bool(_nulls(orjson.loads(m.data))) for _, _, m in make_reader(f).iter_messages()
        )
    assert nulls >= 8  # the old-style messages do hold nulls
    # the readers' check takes each null as absent and hands the message on without it
    read = list(iter_messages(old))
    assert len(read) >= 8 and not any(_nulls(m.data) for m in read)
    a, b = A.read_tables(new, topics), A.read_tables(old, topics)
    for topic in topics:
        assert a[topic].names == b[topic].names
        for col in a[topic].names:
            x, y = a[topic][col], b[topic][col]
            if x.dtype.kind == "f":
                np.testing.assert_array_equal(x, y, err_msg=f"{topic} {col}")
            else:
                assert list(x) == list(y), f"{topic} {col}"
    det = a["/robot_1/detection"]
    assert np.isnan(det["rho"]).tolist() == [False, False, True, True, False, False]
    ctrl = a["/robot_1/controller"]
    assert [math.isnan(v) for v in ctrl["rho_o"]] == [True] * 4 + [False, True]
    assert list(a["/events/typed"]["robot"]) == ["robot_1", None]
