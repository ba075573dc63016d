"""The JSON bytes of every robot's fixed-shape messages of a tick, built from byte templates.

:class:`RobotMessageEncoder` writes, for each robot, exactly the bytes the recorder writes for
the dict payloads of :mod:`.payloads` (the test suite checks it): ``/robot_K/truth``
(snakeform.RobotTruth), ``/robot_K/odom`` (foxglove.PoseInFrame), ``/robot_K/cmd``
(snakeform.Command) and the robot's two entries of ``/tf`` (foxglove.FrameTransform:
``world -> robot_K/odom`` and ``robot_K/odom -> robot_K/base_link``). The numbers of all
robots go through one orjson call, so each text is orjson's own; the fixed parts of each
message (keys, names, frames, the constant zeros) are encoded once, when the encoder is made.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import orjson

from snakeform.log.format import ORJSON_OPTIONS
from snakeform.log.schemas.payloads import command_msg, frame_transform_msg, robot_truth_msg
from snakeform.log.schemas.templates import marks, template
from snakeform.types import Pose2D, RobotState, Twist, wrap_angle

_NUMBERS_PER_ROBOT = 17


def _pose(x, y, qz, qw, z: float = 0.0) -> dict:
    """pose_msg's shape, at height z (m), with its quaternion's z and w given."""
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": qz, "w": qw},
    }


class RobotMessageEncoder:
    """Encodes the per-robot messages of robots ``names`` (``robot_K``), frames ``robot_K/odom``
    and ``robot_K/base_link``. base_height (m): base_link's origin above the floor (the axle
    height), which the odometry pose and ``robot_K/odom -> robot_K/base_link`` carry as z: the
    odom frame lies on the floor, and base_link's static children (the laser, the camera) and
    the robots' boxes are placed from base_link's true height."""

    def __init__(self, names: Sequence[str], base_height: float = 0.0) -> None:
        base_z = float(base_height)
        m = marks(_NUMBERS_PER_ROBOT)
        stamp = {"sec": m[0], "nsec": m[1]}  # replaced by the tick's stamp
        self._templates = []
        for name in names:
            odom, base = f"{name}/odom", f"{name}/base_link"
            still = RobotState(Pose2D(0.0, 0.0, 0.0), Twist(0.0, 0.0))
            truth = {"timestamp": stamp, **robot_truth_msg(name, still)}
            truth["pose"] = {"x": m[2], "y": m[3], "theta": m[4]}
            truth["twist"] = {"v": m[5], "omega": m[6]}
            cmd = {"timestamp": stamp, **command_msg(name, still.twist, still.twist)}
            cmd["raw"], cmd["saturated"] = {"v": m[2], "omega": m[3]}, {"v": m[4], "omega": m[5]}
            odom_msg = {"timestamp": stamp, "frame_id": odom, "pose": _pose(*m[2:6], base_z)}
            tf = []
            for parent, child, z in (("world", odom, 0.0), (odom, base, base_z)):
                entry = frame_transform_msg(0, parent, child, 0.0, 0.0, 0.0)
                entry["timestamp"] = stamp
                p = _pose(*m[2:6], z)
                entry["translation"], entry["rotation"] = p["position"], p["orientation"]
                tf.append(entry)
            self._templates.append(
                tuple(template(x, 6 if x is not truth else 7) for x in (truth, odom_msg, cmd, *tf))
            )

    def encode(
        self,
        t_ns: int,
        states: Sequence[RobotState],
        odoms: Sequence[Pose2D],
        raw: Sequence[Twist],
        saturated: Sequence[Twist],
    ) -> list[tuple[bytes, bytes, bytes, bytes, bytes]]:
        """Per robot, robot_0 first, stamped t_ns (ns): the JSON bytes of its truth (true pose
        in ``world``, body twist), odom (the odometry pose in ``robot_K/odom``) and cmd (raw
        and saturated commands) messages and of its two /tf entries (the drift
        truth o odom^-1, then the odometry pose)."""
        sec, nsec = (b"%d" % v for v in divmod(int(t_ns), 1_000_000_000))
        numbers: list = []
        add = numbers.extend
        sin, cos = math.sin, math.cos
        for st, o, r, s in zip(states, odoms, raw, saturated, strict=True):
            p, tw = st.pose, st.twist
            # p.compose(o.inverse()), its arithmetic inlined (the same doubles)
            ox, oy, ot = o.x, o.y, o.theta
            c, s_ = cos(ot), sin(ot)
            ix, iy = -c * ox - s_ * oy, s_ * ox - c * oy
            px, py, pt = p.x, p.y, p.theta
            c, s_ = cos(pt), sin(pt)
            dx, dy = px + c * ix - s_ * iy, py + s_ * ix + c * iy
            ho, hd = 0.5 * ot, 0.5 * wrap_angle(pt + wrap_angle(-ot))  # the half angles
            # fmt: off
            add((
                float(px), float(py), float(pt), float(tw.v), float(tw.omega),
                ox, oy, sin(ho), cos(ho),
                float(r.v), float(r.omega), float(s.v), float(s.omega),
                dx, dy, sin(hd), cos(hd),
            ))
            # fmt: on
        texts = orjson.dumps(numbers, option=ORJSON_OPTIONS)[1:-1].split(b",")
        out = []
        for k, (truth, odom, cmd, tf_world, tf_odom) in enumerate(self._templates):
            n = texts[_NUMBERS_PER_ROBOT * k : _NUMBERS_PER_ROBOT * (k + 1)]
            out.append(
                (
                    truth % (sec, nsec, *n[0:5]),
                    odom % (sec, nsec, *n[5:9]),
                    cmd % (sec, nsec, *n[9:13]),
                    tf_world % (sec, nsec, *n[13:17]),
                    tf_odom % (sec, nsec, *n[5:9]),
                )
            )
        return out
