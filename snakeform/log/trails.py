"""``/robot_K/trail``: each follower's remembered trail as a Foxglove scene, when it changes.

A follower that keeps a trail (trail tracking, or law (9) with the ``corner_trail`` fix: the
memory's :class:`~snakeform.agents.trail.Trail`) remembers where it saw its predecessor, in its
own odometry frame. The scene draws those points as one LINE_STRIP in ``robot_K/odom``,
frame-locked: composed with ``/tf``'s ``world -> robot_K/odom`` the strip lands where the
follower *believes* its predecessor drove, so its offset from the predecessor's true path is
the follower's own odometry drift. When the tick's command followed the trail, a sphere marks
the virtual target of (12) on it (``FollowerDebug.trail_target``). Colours are the follower's
in the report (:func:`snakeform.log.scene.follower_colour`).

A message is written only when the trail's points change (a point added or dropped, a new
trail begun), not every tick; the target is the one of that tick. A trail that goes away
(None) gets a message deleting the entity. Lengths in m, points rounded to 1 mm.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from snakeform.agents.trail import Point, Trail
from snakeform.log.format import encode_payload
from snakeform.log.scene import follower_colour
from snakeform.log.schemas import payloads as S
from snakeform.log.schemas.templates import marks, template, texts

TRAIL_Z = 0.02  # m above the odometry frame's plane, clear of the floor's top face (z = 0)
TRAIL_THICKNESS = 0.03  # m, in world units (not scale invariant)
TARGET_DIAMETER = 0.12  # m
TRAIL_ALPHA = 0.9
MATCHING_ID = 0  # foxglove.SceneEntityDeletionType


def entity_id(name: str) -> str:
    """The scene entity of robot ``name``'s trail: ``robot_K/trail``."""
    return f"{name}/trail"


def _rgba(index: int) -> dict[str, float]:
    h = follower_colour(index).lstrip("#")
    r, g, b = (int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    return {"r": r, "g": g, "b": b, "a": TRAIL_ALPHA}


def _pose(x: float, y: float, z: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": S.yaw_quaternion_msg(0.0)}


def trail_scene(
    t_ns: int, name: str, index: int, points: Sequence[Point], target: Point | None
) -> dict[str, Any]:
    """The foxglove.SceneUpdate of follower ``name`` (robot index ``index``) at time t_ns (ns):
    its trail ``points`` (x, y in ``robot_K/odom``, m, oldest first) as one LINE_STRIP, and a
    sphere at ``target`` (odom, m) unless None."""
    colour = _rgba(index)
    strip = {
        "type": 0,  # LINE_STRIP
        "pose": _pose(0.0, 0.0, 0.0),
        "thickness": TRAIL_THICKNESS,
        "scale_invariant": False,
        "points": [{"x": round(x, 3), "y": round(y, 3), "z": TRAIL_Z} for x, y in points],
        "color": colour,
        "colors": [],
        "indices": [],
    }
    spheres = []
    if target is not None:
        d = TARGET_DIAMETER
        spheres.append(
            {
                "pose": _pose(round(target[0], 3), round(target[1], 3), TRAIL_Z),
                "size": {"x": d, "y": d, "z": d},
                "color": colour,
            }
        )
    entity = {
        "timestamp": S.stamp(t_ns),
        "frame_id": f"{name}/odom",
        "id": entity_id(name),
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [],
        "arrows": [],
        "cubes": [],
        "spheres": spheres,
        "cylinders": [],
        "lines": [strip],
        "triangles": [],
        "texts": [],
        "models": [],
    }
    return {"deletions": [], "entities": [entity]}


def trail_deletion(t_ns: int, name: str) -> dict[str, Any]:
    """The foxglove.SceneUpdate that deletes follower ``name``'s trail at time t_ns (ns)."""
    deletion = {"timestamp": S.stamp(t_ns), "type": MATCHING_ID, "id": entity_id(name)}
    return {"deletions": [deletion], "entities": []}


def _common_run(last: tuple[Point, ...], points: tuple[Point, ...]) -> tuple[int, int]:
    """(i, m): the run ``points[:m] == last[i : i + m]`` that a trail keeps from its last
    message, i the points dropped behind (0, m = 0 when ``points`` starts elsewhere)."""
    first = points[0]
    i = next((j for j, p in enumerate(last) if p is first or p == first), None)
    if i is None:
        return 0, 0
    lo, hi = 1, min(len(last) - i, len(points))  # points[:lo] matches; find the longest
    if points[:hi] == last[i : i + hi]:
        return i, hi  # the usual change: points dropped behind, points added ahead
    hi -= 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if points[:mid] == last[i : i + mid]:
            lo = mid
        else:
            hi = mid - 1
    return i, lo


class TrailPublisher:
    """Decides, per follower and tick, whether ``/robot_K/trail`` gets a message, and makes its
    bytes: exactly :func:`encode_payload` of :func:`trail_scene` (or :func:`trail_deletion`),
    from a byte template per follower. The points the last message wrote keep their texts: a
    trail changes by a few points dropped behind and added (or taken back) ahead. names: the robots'
    names (``robot_K``, robot_0 first)."""

    def __init__(self, names: Sequence[str]) -> None:
        self._names = list(names)
        self._last: list[tuple[Point, ...] | None] = [None] * len(self._names)
        self._parts: list[list[bytes] | None] = [None] * len(self._names)  # last points' texts
        self._templates: dict[int, tuple[bytes, bytes]] = {}

    def _template(self, index: int) -> tuple[bytes, bytes]:
        """(the message's template: sec, nsec, the spheres, the points; a sphere's: x, y)."""
        got = self._templates.get(index)
        if got is None:
            m = marks(4)
            doc = trail_scene(0, self._names[index], index, [], None)
            entity = doc["entities"][0]
            entity["timestamp"] = {"sec": m[0], "nsec": m[1]}
            entity["spheres"] = [m[2]]
            entity["lines"][0]["points"] = [m[3]]
            sphere = trail_scene(0, "", index, [], (0.0, 0.0))["entities"][0]["spheres"][0]
            sphere["pose"]["position"].update(x=m[0], y=m[1])
            got = self._templates[index] = (template(doc, 4), template(sphere, 2))
        return got

    def update(
        self, t_ns: int, index: int, trail: Trail | None, target: Point | None
    ) -> bytes | None:
        """The message of follower ``index`` at t_ns (ns) for its remembered ``trail`` after
        the tick (None or no points: it keeps none) and the tick's ``target`` (odom, m; None:
        none): the scene when the points differ from the last written, a deletion when the
        trail went away, else None."""
        last = self._last[index]
        if trail is None or not trail.points:
            if last is None:
                return None
            self._last[index] = self._parts[index] = None
            return encode_payload(trail_deletion(t_ns, self._names[index]))
        points = trail.points
        if points is last or points == last:
            return None
        self._last[index] = points
        message, sphere = self._template(index)
        i, m = _common_run(last or (), points)
        strip = self._parts[index][i : i + m] if m else []
        for x, y in points[m:]:
            strip.append(encode_payload({"x": round(x, 3), "y": round(y, 3), "z": TRAIL_Z}))
        self._parts[index] = strip
        spheres = b""
        if target is not None:
            spheres = sphere % tuple(texts([round(target[0], 3), round(target[1], 3)]))
        sec, nsec = (b"%d" % v for v in divmod(int(t_ns), 1_000_000_000))
        return message % (sec, nsec, spheres, b",".join(strip))
