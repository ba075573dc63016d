"""The log's scene markers (foxglove.SceneUpdate): the world's static geometry, a box per robot
coloured by its state, each follower's camera field-of-view wedge; and the state palette.

Frames: the world scene is in ``world``; a robot's box in ``robot_K/base_link`` and its wedge in
``robot_K/camera``. Lengths in m, angles in rad, colours as RGBA in [0, 1].
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import orjson
import shapely

from snakeform.agents.follower import FollowerState
from snakeform.log.format import encode_payload
from snakeform.log.schemas import payloads as S
from snakeform.log.schemas.templates import marks, template
from snakeform.world import WorldSpec

# The one palette of robot states: the GUI, the log's scene markers and the report use it.
STATE_RGB = {
    "leader": (0.1, 0.6, 0.1),
    FollowerState.ACQUIRING.value: (0.55, 0.55, 0.6),
    FollowerState.TRACKING.value: (0.15, 0.35, 0.9),
    FollowerState.LOST.value: (0.95, 0.75, 0.1),
    FollowerState.PATH_FOLLOWING.value: (0.95, 0.55, 0.1),
    FollowerState.RECOVERY.value: (0.85, 0.3, 0.1),
    FollowerState.GAVE_UP.value: (0.75, 0.05, 0.05),
    FollowerState.TOO_CLOSE.value: (0.55, 0.2, 0.75),
}
STATE_COLOURS = {k: (*rgb, 0.9) for k, rgb in STATE_RGB.items()}

# The one palette of robots: the report's lines and the log's trails (snakeform.log.trails).
LEADER_COLOUR = "#2ca02c"
FOLLOWER_COLOURS = (
    "#d62728",
    "#1f77b4",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#7f7f7f",
    "#bcbd22",
)


def follower_colour(index: int) -> str:
    """Colour of follower robot_<index> (index >= 1), as hex RGB: red first, as in the paper."""
    return FOLLOWER_COLOURS[(index - 1) % len(FOLLOWER_COLOURS)]


def _colour(rgba) -> dict[str, float]:
    r, g, b, a = rgba
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(t_ns: int, frame: str, ident: str, **prims) -> dict[str, Any]:
    ent = {
        "timestamp": S.stamp(t_ns),
        "frame_id": frame,
        "id": ident,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [],
    }
    for kind in (
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ):
        ent[kind] = prims.get(kind, [])
    return ent


def _pose3(x: float, y: float, z: float, yaw: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": S.yaw_quaternion_msg(yaw)}


def _extruded(points, height: float, rgba) -> dict[str, Any]:
    """A prism over a (possibly non-convex) polygon, as a triangle list."""
    poly = shapely.Polygon(points)
    tris = shapely.constrained_delaunay_triangles(poly)
    pts: list[dict[str, float]] = []
    for tri in shapely.get_parts(tris):
        coords = list(tri.exterior.coords)[:3]
        for z in (height,):
            pts.extend({"x": x, "y": y, "z": z} for x, y in coords)
    ring = list(poly.exterior.coords)
    for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True):
        a, b = {"x": x0, "y": y0, "z": 0.0}, {"x": x1, "y": y1, "z": 0.0}
        c, d = {"x": x1, "y": y1, "z": height}, {"x": x0, "y": y0, "z": height}
        pts.extend([a, b, c, a, c, d])
    return {
        "pose": _pose3(0, 0, 0),
        "points": pts,
        "color": _colour(rgba),
        "colors": [],
        "indices": [],
    }


def world_scene(w: WorldSpec, t_ns: int) -> dict[str, Any]:
    """The static geometry of world w as one foxglove.SceneUpdate."""
    grey, wall, obst = (0.55, 0.55, 0.55, 1.0), (0.7, 0.7, 0.72, 1.0), (0.55, 0.4, 0.25, 1.0)
    fx, fy = w.floor_size
    cubes = [
        {
            "pose": _pose3(0, 0, -0.005),
            "size": {"x": fx, "y": fy, "z": 0.01},
            "color": _colour((0.9, 0.9, 0.88, 1.0)),
        }
    ]
    for wl in w.walls:
        (cx, cy) = wl.center
        cubes.append(
            {
                "pose": _pose3(cx, cy, wl.height / 2, wl.yaw),
                "size": {"x": wl.length, "y": wl.thickness, "z": wl.height},
                "color": _colour(wall),
            }
        )
    for b in w.boxes:
        cubes.append(
            {
                "pose": _pose3(b.center[0], b.center[1], b.size[2] / 2, b.yaw),
                "size": {"x": b.size[0], "y": b.size[1], "z": b.size[2]},
                "color": _colour(obst),
            }
        )
    cylinders = [
        {
            "pose": _pose3(c.center[0], c.center[1], c.height / 2),
            "size": {"x": 2 * c.radius, "y": 2 * c.radius, "z": c.height},
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": _colour(obst),
        }
        for c in w.cylinders
    ]
    triangles = [_extruded(p.points, p.height, grey) for p in w.polygons]
    triangles += [_extruded(z.polygon, 0.01, (1.0, 0.9, 0.2, 0.25)) for z in w.light_zones]
    ent = _entity(t_ns, "world", "world", cubes=cubes, cylinders=cylinders, triangles=triangles)
    ent["frame_locked"] = False
    return {"deletions": [], "entities": [ent]}


def world_scene_encoder(w: WorldSpec) -> Callable[[int], bytes]:
    """The bytes of :func:`world_scene` (w, t) as a function of t (ns), from a byte template
    made once: the geometry does not change, only its timestamp."""
    m = marks(2)
    doc = world_scene(w, 0)
    doc["entities"][0]["timestamp"] = {"sec": m[0], "nsec": m[1]}
    tmpl = template(doc, 2)

    def encode(t_ns: int) -> bytes:
        return tmpl % tuple(b"%d" % v for v in divmod(int(t_ns), 1_000_000_000))

    return encode


@functools.lru_cache(maxsize=8)
def _fov_wedge(half_fov: float, d_min: float, d_max: float) -> list[dict[str, float]]:
    """The wedge's outline (camera frame, m); shared by every message that draws it, so never
    modify it."""
    pts = []
    steps = 12
    for i in range(steps + 1):
        a = -half_fov + 2 * half_fov * i / steps
        pts.append({"x": d_max * math.cos(a), "y": d_max * math.sin(a), "z": 0.0})
    for i in range(steps, -1, -1):
        a = -half_fov + 2 * half_fov * i / steps
        pts.append({"x": d_min * math.cos(a), "y": d_min * math.sin(a), "z": 0.0})
    pts.append(pts[0])
    return pts


def robots_scene(
    t: int,
    names: Sequence[str],
    states: Sequence[str],
    body: tuple[float, float, float, float],
    fov: tuple[float, float, float],
) -> dict[str, Any]:
    """The robots at time t (ns): each one's box, coloured by its state (``STATE_RGB``'s keys)
    and labelled, and each follower's camera wedge. body: (length, width, height, axle height)
    of a robot (m); fov: the camera's (half_fov rad, d_min m, d_max m)."""
    ts = S.stamp(t)
    ents = []
    for k, name in enumerate(names):
        # Only the stamps change between messages: the rest is made once and shared.
        ents.append({**_robot_entity(name, states[k], body), "timestamp": ts})
        if k > 0:
            ents.append({**_wedge_entity(name, fov), "timestamp": ts})
    return {"deletions": [], "entities": ents}


@functools.lru_cache(maxsize=4096)
def _robot_entity(name: str, state: str, body: tuple[float, float, float, float]) -> dict[str, Any]:
    """A robot's labelled box at time 0, in its state's colour (never modify it)."""
    length, width, height, axle_height = body
    cube = {
        "pose": _pose3(0, 0, height / 2 - axle_height),
        "size": {"x": length, "y": width, "z": height},
        "color": _colour(STATE_COLOURS[state]),
    }
    text = {
        "pose": _pose3(0, 0, height + 0.2),
        "billboard": True,
        "font_size": 14.0,
        "scale_invariant": True,
        "color": _colour((0, 0, 0, 1)),
        "text": f"{name} {state}",
    }
    return _entity(0, f"{name}/base_link", name, cubes=[cube], texts=[text])


@functools.lru_cache(maxsize=1024)
def _wedge_entity(name: str, fov: tuple[float, float, float]) -> dict[str, Any]:
    """A follower's camera wedge at time 0 (never modify it)."""
    wedge = {
        "type": 0,
        "pose": _pose3(0, 0, 0),
        "thickness": 0.02,
        "scale_invariant": False,
        "points": _fov_wedge(*fov),
        "color": _colour((0.2, 0.5, 1.0, 0.8)),
        "colors": [],
        "indices": [],
    }
    return _entity(0, f"{name}/camera", f"{name}/fov", lines=[wedge])


SONAR_HIT_RGBA = (1.0, 0.55, 0.1, 0.35)
SONAR_MISS_RGBA = (0.5, 0.5, 0.5, 0.12)
SONAR_MISS_STUB = 0.3  # m: how long a cone that heard nothing is drawn


def sonar_scene(
    t: int,
    names: Sequence[str],
    readings: Sequence,
    mounts: Sequence[tuple[float, float, float]],
    cone: float,
    z: float,
) -> dict[str, Any]:
    """Each robot's sonar cones at time t (ns), in ``robot_K/base_link``: one triangle per
    transducer from its mount (x, y m, bearing rad) out to its echo's range, orange for an echo
    and a short grey stub for none. readings: per robot, a SonarReading (None: none drawn);
    cone (rad): full width; z (m): the height drawn at, in base_link."""
    ents = []
    for name, r in zip(names, readings, strict=True):
        if r is None:
            continue
        hits: list[dict[str, float]] = []
        misses: list[dict[str, float]] = []
        for (mx, my, b), rng, hit in zip(mounts, r.ranges.tolist(), r.hit.tolist(), strict=True):
            d = rng if hit else SONAR_MISS_STUB
            out = hits if hit else misses
            out.append({"x": mx, "y": my, "z": z})
            for a in (b - 0.5 * cone, b + 0.5 * cone):
                x, y = round(mx + d * math.cos(a), 3), round(my + d * math.sin(a), 3)
                out.append({"x": x, "y": y, "z": z})
        tris = [
            {
                "pose": _pose3(0, 0, 0),
                "points": pts,
                "color": _colour(rgba),
                "colors": [],
                "indices": [],
            }
            for pts, rgba in ((hits, SONAR_HIT_RGBA), (misses, SONAR_MISS_RGBA))
            if pts
        ]
        ents.append(_entity(t, f"{name}/base_link", f"{name}/sonar", triangles=tris))
    return {"deletions": [], "entities": ents}


class SonarSceneEncoder:
    """The JSON bytes of :func:`sonar_scene` (exactly what the recorder writes for its dict),
    from byte templates: the entities, the cones' colours and poses, each transducer's mount
    point and its grey stub are encoded once; a tick computes every echo's cone in one numpy
    pass (rounded as Python's ``round``, :func:`round_as_python`) and writes each robot's
    points with one orjson call. Arguments as :func:`sonar_scene`'s."""

    def __init__(
        self,
        names: Sequence[str],
        mounts: Sequence[tuple[float, float, float]],
        cone: float,
        z: float,
    ) -> None:
        self._names = list(names)
        self._args = (list(mounts), cone, z)
        edges = [(b - 0.5 * cone, b + 0.5 * cone) for _, _, b in mounts]
        self._xy = np.array([(mx, my) for mx, my, _ in mounts], dtype=np.float64).reshape(-1, 2)
        self._cos = np.array([[math.cos(a) for a in e] for e in edges]).reshape(-1, 2)
        self._sin = np.array([[math.sin(a) for a in e] for e in edges]).reshape(-1, 2)
        # A point's text between its x and y, and after its y (the points are {"x","y","z"}).
        self._mid, self._end = encode_payload({"x": 0, "y": 0, "z": z})[6:-1].split(b"0", 1)
        stubs = self._cones(np.full((1, len(mounts)), SONAR_MISS_STUB))[0]
        self._stubs = [self._text(points) for points in stubs]
        # The mounts' numbers must be floats for an array of them to write as they do.
        self._exact = all(isinstance(v, float) for m in mounts for v in m[:2])
        m = marks(3)
        self._tris = [
            template(
                {
                    "pose": _pose3(0, 0, 0),
                    "points": [m[0]],
                    "color": _colour(rgba),
                    "colors": [],
                    "indices": [],
                },
                1,
            )
            for rgba in (SONAR_HIT_RGBA, SONAR_MISS_RGBA)
        ]
        self._entities = []
        for name in names:
            ent = _entity(0, f"{name}/base_link", f"{name}/sonar", triangles=[m[2]])
            ent["timestamp"] = {"sec": m[0], "nsec": m[1]}
            self._entities.append(template(ent, 3))

    def _cones(self, ranges: np.ndarray) -> np.ndarray:
        """Per robot (a row of ranges, m), per transducer: its cone's mount and two far corners
        (x, y), rounded to 1 mm as sonar_scene rounds them."""
        pts = np.empty((len(ranges), len(self._xy), 3, 2))
        pts[:, :, 0] = self._xy
        far = ranges[:, :, None]
        pts[:, :, 1:, 0] = round_as_python(self._xy[:, :1] + far * self._cos, 3)
        pts[:, :, 1:, 1] = round_as_python(self._xy[:, 1:] + far * self._sin, 3)
        return pts

    def _text(self, pairs: np.ndarray) -> bytes:
        """The JSON text of points (x, y) at the scene's z, comma-separated: one orjson call,
        its pairs' brackets and commas turned into the points' keys by bytes replaces."""
        raw = orjson.dumps(pairs.tolist())[2:-2]
        sep = self._end + b'},{"x":'
        raw = raw.replace(b"],[", b"\0").replace(b",", self._mid).replace(b"\0", sep)
        return b'{"x":' + raw + self._end + b"}"

    def encode(self, t: int, readings: Sequence) -> bytes:
        """The scene's bytes at time t (ns); readings: per robot, a SonarReading or None."""
        present = [(k, r) for k, r in enumerate(readings) if r is not None]
        n = len(self._xy)
        shapes = {(n,)} | {r.ranges.shape for _, r in present} | {r.hit.shape for _, r in present}
        if not self._exact or len(shapes) > 1:
            return encode_payload(sonar_scene(t, self._names, readings, *self._args))
        sec, nsec = (b"%d" % v for v in divmod(int(t), 1_000_000_000))
        ents = []
        if present:
            ranges = np.array([r.ranges for _, r in present], dtype=np.float64)
            hits = np.array([r.hit for _, r in present], dtype=bool)
            stubs, (hit_tri, miss_tri) = self._stubs, self._tris
            for (k, _), row, hit in zip(present, self._cones(ranges), hits, strict=True):
                tris = []
                flags = hit.tolist()
                if True in flags:
                    tris.append(hit_tri % (self._text(row[hit].reshape(-1, 2)),))
                if False in flags:
                    points = b",".join(s for s, h in zip(stubs, flags, strict=True) if not h)
                    tris.append(miss_tri % (points,))
                ents.append(self._entities[k] % (sec, nsec, b",".join(tris)))
        return b'{"deletions":[],"entities":[' + b",".join(ents) + b"]}"


def round_as_python(a: np.ndarray, ndigits: int) -> np.ndarray:
    """Each element as Python's ``round(x, ndigits)`` rounds it (the double nearest the exact
    value rounded half to even in decimal), in numpy where the scaled value is clear of a
    tie, and by ``round`` itself where it is within a few ulps of one."""
    scale = 10.0**ndigits
    y = a * scale
    n = np.rint(y)
    out = n / scale
    with np.errstate(invalid="ignore"):
        near = np.abs(np.abs(y - np.floor(y)) - 0.5) <= 1e-12 * np.maximum(np.abs(y), 1.0)
    near |= ~np.isfinite(out)
    if near.any():
        flat, src = out.reshape(-1), np.broadcast_to(a, out.shape).reshape(-1)
        for i in np.flatnonzero(near.reshape(-1)).tolist():
            flat[i] = round(float(src[i]), ndigits)
    return out
