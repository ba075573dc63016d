"""The one catalogue of the topics a run writes, with their schemas.

Per robot K (``robot_0`` is the leader): ``/robot_K/truth``, ``/robot_K/odom``,
``/robot_K/scan``, ``/robot_K/cmd`` and ``/robot_K/sonar`` for every robot,
``/robot_K/detection``, ``/robot_K/controller``, ``/robot_K/measurement`` and
``/robot_K/trail`` for the followers only. Run-wide: ``/tf``,
``/world``, ``/robots``, ``/events``, ``/events/typed`` and ``/sonar`` (the sonar cones).
:mod:`snakeform.log.runlog` describes what each one holds.
"""

from __future__ import annotations

import re
from typing import NamedTuple


class RobotTopic(NamedTuple):
    """A topic every robot (or, with ``followers_only``, every follower) has:
    ``/robot_K/<suffix>``."""

    suffix: str
    schema: str
    followers_only: bool


ROBOT_TOPICS: tuple[RobotTopic, ...] = (
    RobotTopic("truth", "snakeform.RobotTruth", False),
    RobotTopic("odom", "foxglove.PoseInFrame", False),
    RobotTopic("scan", "foxglove.LaserScan", False),
    RobotTopic("cmd", "snakeform.Command", False),
    RobotTopic("detection", "snakeform.Detection", True),
    RobotTopic("controller", "snakeform.ControllerDebug", True),
    RobotTopic("sonar", "snakeform.Sonar", False),
    RobotTopic("measurement", "snakeform.Measurement", True),
    RobotTopic("trail", "foxglove.SceneUpdate", True),
)
"""The per-robot topics, in the order a run registers them for each robot."""

RUN_TOPICS: tuple[tuple[str, str], ...] = (
    ("/tf", "foxglove.FrameTransforms"),
    ("/world", "foxglove.SceneUpdate"),
    ("/robots", "foxglove.SceneUpdate"),
    ("/events", "foxglove.Log"),
    ("/events/typed", "snakeform.Event"),
    ("/sonar", "foxglove.SceneUpdate"),
)
"""The run-wide topics (topic, schema), registered after every robot's."""

_BY_SUFFIX = {t.suffix: t.schema for t in ROBOT_TOPICS}
_BY_TOPIC = dict(RUN_TOPICS)
_ROBOT_TOPIC = re.compile(r"/robot_\d+/(\w+)")
_ROBOT_PREFIX = re.compile(r"/(robot_\d+)/")
_ROBOT_NAME = re.compile(r"robot_(\d+)")


def robot_name(index: int) -> str:
    """``robot_<index>``: the name of robot ``index`` (0 is the leader)."""
    return f"robot_{index}"


def robot_index(name: str) -> int:
    """The index K of a robot name ``robot_K``; ValueError for anything else."""
    m = _ROBOT_NAME.fullmatch(name)
    if m is None:
        raise ValueError(f"not a robot name: {name!r}")
    return int(m.group(1))


def robot_topic(robot: str, suffix: str) -> str:
    """``/<robot>/<suffix>``, e.g. ``robot_topic("robot_1", "truth") == "/robot_1/truth"``."""
    return f"/{robot}/{suffix}"


def robot_of_topic(topic: str) -> str | None:
    """The robot a topic ``/robot_K/...`` belongs to (``robot_K``); None for a run-wide one."""
    m = _ROBOT_PREFIX.match(topic)
    return m.group(1) if m else None


METRICS_ROBOT_TOPICS = ("detection", "controller")
METRICS_LEADER_TOPICS = ("truth",)
METRICS_RUN_TOPICS = ("/events/typed",)
"""What a log of ``content`` ``metrics`` holds (:func:`run_topics`): all that
:func:`snakeform.analysis.run_metrics` reads, a sweep's log that is read once and deleted: the
followers' :data:`METRICS_ROBOT_TOPICS`, the leader's :data:`METRICS_LEADER_TOPICS` (whether it
stalled) and the run-wide :data:`METRICS_RUN_TOPICS`."""


def run_topics(n_robots: int, scans: bool = True, content: str = "full") -> list[tuple[str, str]]:
    """Every (topic, schema) of a run of ``n_robots`` robots, in the order it registers them:
    each robot's topics in turn, then the run-wide ones; without ``/robot_K/scan`` when not
    ``scans``; only :data:`METRICS_ROBOT_TOPICS`, the leader's :data:`METRICS_LEADER_TOPICS`
    and :data:`METRICS_RUN_TOPICS` when ``content`` is ``metrics`` (``full``: every topic)."""
    lean = content == "metrics"
    out = []
    for k in range(n_robots):
        name = robot_name(k)
        lean_topics = METRICS_ROBOT_TOPICS if k else METRICS_LEADER_TOPICS
        out += [
            (robot_topic(name, t.suffix), t.schema)
            for t in ROBOT_TOPICS
            if (k > 0 or not t.followers_only)
            and (scans or t.suffix != "scan")
            and (not lean or t.suffix in lean_topics)
        ]
    return out + [t for t in RUN_TOPICS if not lean or t[0] in METRICS_RUN_TOPICS]


def schema_of(topic: str) -> str | None:
    """The schema a run writes on ``topic``, told by its name alone; None for a topic a run
    does not write."""
    if topic in _BY_TOPIC:
        return _BY_TOPIC[topic]
    m = _ROBOT_TOPIC.fullmatch(topic)
    return _BY_SUFFIX.get(m.group(1)) if m else None
