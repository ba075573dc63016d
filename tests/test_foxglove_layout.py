"""docs/foxglove/snakeform-layout.json: it parses, its panel tree names only configured panels,
and every topic and message path it names exists in a real log (the demo's shape: 3
followers)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from snakeform.config import load_scenario
from snakeform.log.reader import read_summary_info
from snakeform.log.schemas.catalogue import schema
from snakeform.sim import RunOptions, run

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / "docs" / "foxglove" / "snakeform-layout.json"


@pytest.fixture(scope="module")
def channels(tmp_path_factory) -> dict[str, str]:
    sc = load_scenario(
        REPO / "scenarios" / "paper_two_rooms.yaml",
        {
            "mode": "kinematic",
            "duration_s": 0.6,
            "formation.followers": 3,
            "sensors.lidar.beams": 91,
        },
    )
    log = tmp_path_factory.mktemp("layout") / "demo.mcap"
    run(sc, RunOptions(out=log))
    return {c.topic: c.schema_name for c in read_summary_info(log).channels if c.message_count}


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def _field(sch: dict, path: list[str]) -> dict:
    for name in path:
        if "oneOf" in sch:
            sch = next(s for s in sch["oneOf"] if s.get("type") == "object")
        sch = sch["properties"][name]
    return sch


def test_layout_names_only_topics_and_fields_a_real_log_has(channels):
    doc = json.loads(LAYOUT.read_text())
    config = doc["configById"]
    panels = _panels(doc["layout"])
    assert sorted(panels) == sorted(config)
    kinds = {p.split("!")[0] for p in panels}
    assert kinds == {"3D", "Plot", "RosOut", "StateTransitions"}
    paths, topics = [], []
    for pid, cfg in config.items():
        kind = pid.split("!")[0]
        if kind == "3D":
            assert cfg["followTf"] == "world"
            topics += list(cfg["topics"])
        elif kind == "RosOut":
            topics.append(cfg["topicToRender"])
        else:
            paths += [p["value"] for p in cfg["paths"]]
    for value in paths:
        topic, *fields = value.split(".")
        topics.append(topic)
        assert topic in channels, value
        _field(schema(channels[topic]), fields)  # KeyError if the field does not exist
    for topic in topics:
        assert topic in channels, topic
    # The 3D panel shows every scan, the fields of view (on /robots), the sonar and the
    # followers' trails.
    shown = set(config["3D!world"]["topics"])
    assert {f"/robot_{k}/scan" for k in range(4)} | {"/robots", "/sonar", "/world"} <= shown
    assert {f"/robot_{k}/trail" for k in range(1, 4)} <= shown
    assert channels["/events"] == "foxglove.Log"
    plotted = {v.split("/")[1] for v in paths}
    assert plotted == {"robot_1", "robot_2", "robot_3"}
    fields = {v.split(".", 1)[1] for v in paths}
    assert fields == {"rho", "alpha", "saturated.v", "saturated.omega", "state"}
