"""The schemas snakeform writes, by name, as the bytes stored in the MCAP Schema records, and
each schema's encodings.

Every schema has a JSON schema (:func:`schema`, :func:`json_schema_bytes`): it describes a
message's decoded form and validates it. Most messages are JSON (message encoding ``json``,
schema encoding ``jsonschema``); the scans, ``foxglove.LaserScan``, are protobuf (both
encodings ``protobuf``, the schema record holding the FileDescriptorSet; :mod:`.laser`). Logs
written before hold JSON scans and read as before. Schemas are built on demand by pure functions
(cached); nothing is computed at import.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

import orjson

import snakeform.log.schemas.foxglove as foxglove
import snakeform.log.schemas.laser as laser
import snakeform.log.schemas.measurement as measurement
import snakeform.log.schemas.own as own
from snakeform.log.format import LANE_RECORDS, LANE_SCANS
from snakeform.log.schemas.blocks import JsonDict

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
PROTOBUF = "protobuf"
# The schemas written in protobuf; every other one is JSON.
_PROTOBUF = {"foxglove.LaserScan": (laser.file_descriptor_set, laser.encode_laser_scan)}

_BUILDERS = {
    "foxglove.LaserScan": foxglove.laser_scan,
    "foxglove.FrameTransform": foxglove.frame_transform,
    "foxglove.FrameTransforms": foxglove.frame_transforms,
    "foxglove.PoseInFrame": foxglove.pose_in_frame,
    "foxglove.PosesInFrame": foxglove.poses_in_frame,
    "foxglove.SceneUpdate": foxglove.scene_update,
    "foxglove.Log": foxglove.log,
    "snakeform.RobotTruth": own.robot_truth,
    "snakeform.Detection": own.detection,
    "snakeform.ControllerDebug": own.controller_debug,
    "snakeform.Command": own.command,
    "snakeform.Event": own.event,
    "snakeform.Sonar": own.sonar,
    "snakeform.Measurement": measurement.measurement,
}

SCHEMA_NAMES: tuple[str, ...] = tuple(_BUILDERS)


def schema(name: str) -> JsonDict:
    """The JSON schema called ``name`` (a fresh copy). Unknown names raise ValueError."""
    return orjson.loads(json_schema_bytes(name))


@cache
def json_schema_bytes(name: str) -> bytes:
    """The JSON schema called ``name`` as bytes: what a decoded message of it matches."""
    try:
        build = _BUILDERS[name]
    except KeyError:
        raise ValueError(f"unknown schema {name!r}; known: {', '.join(SCHEMA_NAMES)}") from None
    return orjson.dumps(build())


def encodings(name: str) -> tuple[str, str]:
    """(message encoding, schema encoding) of the messages snakeform writes with schema
    ``name``."""
    return (PROTOBUF, PROTOBUF) if name in _PROTOBUF else (MESSAGE_ENCODING, SCHEMA_ENCODING)


@cache
def schema_bytes(name: str) -> bytes:
    """The schema called ``name`` as the bytes stored in the MCAP Schema record: its JSON
    schema, or a FileDescriptorSet for a protobuf one. Unknown names raise ValueError."""
    data = json_schema_bytes(name)
    return _PROTOBUF[name][0]() if name in _PROTOBUF else data


def chunk_lane(name: str) -> int:
    """The lane of :class:`~snakeform.log.mcap_writer.McapWriter` whose chunks hold the
    messages of schema ``name``: the scans' own, or the one of every other message."""
    return LANE_SCANS if name == "foxglove.LaserScan" else LANE_RECORDS


def payload_encoder(name: str) -> Callable[[Mapping[str, Any]], bytes] | None:
    """The function writing a payload mapping of schema ``name`` as protobuf bytes; None for a
    JSON schema (the recorder writes those with orjson)."""
    entry = _PROTOBUF.get(name)
    return None if entry is None else entry[1]


def has_top_level_timestamp(name: str) -> bool:
    """Whether messages of schema ``name`` carry their own ``timestamp`` field."""
    return "timestamp" in schema(name)["properties"]
