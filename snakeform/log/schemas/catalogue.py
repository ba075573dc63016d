"""The schemas snakeform writes, by name, as the bytes stored in the MCAP Schema records.

Schemas are built on demand by pure functions (cached); nothing is computed at import.
"""

from __future__ import annotations

from functools import cache

import orjson

import snakeform.log.schemas.foxglove as foxglove
import snakeform.log.schemas.measurement as measurement
import snakeform.log.schemas.own as own
from snakeform.log.schemas.blocks import JsonDict

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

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
    return orjson.loads(schema_bytes(name))


@cache
def schema_bytes(name: str) -> bytes:
    """The schema called ``name`` as the bytes stored in the MCAP Schema record."""
    try:
        build = _BUILDERS[name]
    except KeyError:
        raise ValueError(f"unknown schema {name!r}; known: {', '.join(SCHEMA_NAMES)}") from None
    return orjson.dumps(build())


def has_top_level_timestamp(name: str) -> bool:
    """Whether messages of schema ``name`` carry their own ``timestamp`` field."""
    return "timestamp" in schema(name)["properties"]
