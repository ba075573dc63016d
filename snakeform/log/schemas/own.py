"""``snakeform.*`` schemas: what Foxglove has no schema for (ground truth, camera detections,
controller internals, commands, state-machine events)."""

from __future__ import annotations

from snakeform.log.schemas.blocks import (
    BOOL,
    NUMBER,
    STRING,
    JsonDict,
    described,
    obj,
    stamped,
)
from snakeform.types import DetectionReason

# The fields a message leaves out when they are absent (no obstacle, not tracking, ...).
CONTROLLER_OPTIONAL = (
    "rho_o",
    "alpha_o",
    "rho",
    "alpha",
    "b_rho",
    "b_alpha",
    "grad_b_rho",
    "grad_b_alpha",
    "path",
    "recovery_phase",
)
EVENT_OPTIONAL = ("robot", "from_state", "to_state")


def _twist(description: str) -> JsonDict:
    return obj(
        {
            "v": described(NUMBER, "forward speed, m/s"),
            "omega": described(NUMBER, "yaw rate, rad/s, counter-clockwise"),
        },
        title="snakeform.Twist",
        description=description,
    )


def robot_truth() -> JsonDict:
    return stamped(
        "Simulated time of the state",
        {
            "robot": described(STRING, "Robot name, e.g. robot_1"),
            "frame_id": {"type": "string", "const": "world", "description": "Frame of the pose"},
            "pose": obj(
                {
                    "x": described(NUMBER, "m"),
                    "y": described(NUMBER, "m"),
                    "theta": described(NUMBER, "heading, rad, wrapped to (-pi, pi]"),
                },
                title="snakeform.Pose2D",
            ),
            "twist": _twist("Body-frame velocity (base_link)"),
        },
        title="snakeform.RobotTruth",
        description="Ground truth of one robot, from the physics engine; never fed to a controller",
    )


def detection() -> JsonDict:
    measured = ("rho", "alpha", "heading")
    return {
        **stamped(
            "Simulated time of the camera frame",
            {
                "robot": described(STRING, "The observing follower"),
                "target": described(STRING, "The predecessor it tracks"),
                "visible": BOOL,
                "reason": {"type": "string", "enum": [r.value for r in DetectionReason]},
                "rho": described(NUMBER, "distance, m; absent when not visible"),
                "alpha": described(NUMBER, "bearing in base_link, rad; absent when not visible"),
                "heading": described(NUMBER, "theta_L - theta_F, rad; absent when not visible"),
                "true_rho": described(NUMBER, "noise-free rho, m"),
                "true_alpha": described(NUMBER, "noise-free alpha, rad"),
                "true_heading": described(NUMBER, "noise-free heading, rad"),
            },
            optional=measured,
            title="snakeform.Detection",
            description="The follower camera's report of its predecessor (paper eq. 2)",
        ),
        # Measured values are present exactly when the target is visible.
        "if": {"properties": {"visible": {"const": True}}},
        "then": {"required": list(measured)},
        "else": {"not": {"anyOf": [{"required": [k]} for k in measured]}},
    }


def controller_debug() -> JsonDict:
    def nn(text: str) -> JsonDict:
        return described(NUMBER, text)

    path = obj(
        {
            "vx": described(NUMBER, "follower x in the virtual-target frame {V}, m"),
            "vy": described(NUMBER, "follower y in {V}, m"),
            "vtheta": described(NUMBER, "follower heading in {V}, rad"),
            "delta": described(NUMBER, "approach angle delta of (12), rad"),
            "l": described(NUMBER, "virtual target's arc length along the path, m"),
            "l_dot": described(NUMBER, "its rate (11), m/s"),
        },
        title="snakeform.PathErrors",
    )
    return stamped(
        "Simulated time of the control tick",
        {
            "robot": STRING,
            "leader": described(STRING, "the predecessor being tracked"),
            "state": {
                "type": "string",
                "enum": [
                    "acquiring",
                    "tracking",
                    "lost",
                    "path_following",
                    "recovery",
                    "gave_up",
                    "too_close",
                ],
                "description": "State machine state at the end of the tick",
            },
            "region": {
                "type": "string",
                "enum": ["none", "tf", "tb", "sf", "sb"],
                "description": "Obstacle region of Algorithm 1",
            },
            "rho_o": nn("nearest obstacle distance from the centre, m; absent: no obstacle"),
            "alpha_o": nn("nearest obstacle bearing in base_link, rad; absent: no obstacle"),
            "rho": nn("leader distance fed to law (9), m; absent when not tracking"),
            "alpha": nn("leader bearing fed to law (9), rad; absent when not tracking"),
            "b_rho": nn("barrier B_rho (7)"),
            "b_alpha": nn("barrier B_alpha (8)"),
            "grad_b_rho": nn("gradient of B_rho, 1/m"),
            "grad_b_alpha": nn("gradient of B_alpha, 1/rad"),
            "path": described(path, "path-following errors; absent when not following a path"),
            "missed_frames": {"type": "integer", "minimum": 0},
            "recovery_phase": described(
                STRING,
                "absent outside recovery; look_back while a trail follower that gave up turns "
                "to its predecessor's last sighting (paper note 80)",
            ),
            "nominal": _twist("Tracking or path-following command before Algorithm 1"),
            "raw": _twist("Command before saturation"),
            "saturated": _twist("Command after saturation"),
        },
        optional=CONTROLLER_OPTIONAL,
        title="snakeform.ControllerDebug",
        description="A follower controller's internals at one control tick",
    )


def command() -> JsonDict:
    return stamped(
        "Simulated time of the command",
        {
            "robot": STRING,
            "raw": _twist("Command before saturation"),
            "saturated": _twist("Command applied to the wheels"),
        },
        title="snakeform.Command",
        description="The velocity command of one robot, before and after saturation",
    )


def event() -> JsonDict:
    return stamped(
        "Simulated time of the event",
        {
            "kind": {
                "type": "string",
                "minLength": 1,
                "description": "e.g. state_change, collision, run_end",
            },
            "robot": described(STRING, "absent for run-wide events"),
            "from_state": STRING,
            "to_state": STRING,
            "reason": STRING,
            "details": {
                "type": "object",
                "properties": {},
                "description": "Free-form, strict JSON",
            },
        },
        optional=EVENT_OPTIONAL,
        title="snakeform.Event",
        description="A discrete event: state transition, collision, end of run, ...",
    )


def sonar() -> JsonDict:
    numbers = {"type": "array", "items": NUMBER}
    return stamped(
        "Simulated time of the ping",
        {
            "robot": described(STRING, "Robot name, e.g. robot_1"),
            "frame_id": described(STRING, "robot_K/base_link: the frame of x, y and bearing"),
            "range_min": described(NUMBER, "m; echoes nearer are misses"),
            "range_max": described(NUMBER, "m; a miss reads this"),
            "cone": described(NUMBER, "full width of each transducer's cone, rad"),
            "x": described(numbers, "each transducer's position, m, in frame_id"),
            "y": described(numbers, "each transducer's position, m, in frame_id"),
            "bearing": described(numbers, "each transducer's axis, rad, in frame_id"),
            "ranges": described(numbers, "each transducer's echo from the transducer, m"),
            "hit": described({"type": "array", "items": BOOL}, "false: no echo in range"),
        },
        title="snakeform.Sonar",
        description="One ping of a robot's sonar rings (ARIA p3at.p transducers 0-15)",
    )
