"""The hardening corpus: every malformed input of issue 15, as YAML text, with the dotted field
and the words its one-line refusal must hold. Shared by tests/test_hardening.py (the input
layer) and tests/test_fuzz.py (a sample through ``snakeform run``)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
OPEN_WORLD = REPO / "worlds" / "open.yaml"


def scenario(body: str = "", *, world: str | None = None, head: str = "") -> str:
    """A small valid scenario on the open floor (kinematic, one follower, 1 s), with ``body``
    appended (later keys are refused as duplicates, so a case changes a section it adds)."""
    return (
        f"{head}world: {world or OPEN_WORLD}\n"
        "mode: kinematic\n"
        "leader:\n  start: {x: 0.0, y: 0.0}\n  route: [[3.0, 0.0]]\n"
        f"{body}"
    )


def with_duration(body: str = "", duration: str = "1", world: str | None = None) -> str:
    return scenario(f"duration_s: {duration}\n{body}", world=world)


def bomb(levels: int = 9, width: int = 9) -> str:
    """A billion-laughs alias bomb: ``width ** levels`` values from a few hundred bytes."""
    lines = [f"a0: &a0 [{', '.join(['1'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


# name -> (scenario text, dotted field ('' for the whole file), words of the reason); a case
# whose fault is in the world it names is refused naming that world file instead
SCENARIO_CASES: dict[str, tuple[str, str, str]] = {
    # accepted nonsense
    "leader.v_max nan": (
        with_duration().replace("]]\n", "]]\n  v_max: .nan\n", 1),
        "leader.v_max",
        "finite number in (0, 20]",
    ),
    "leader.v_max inf": (
        with_duration().replace("]]\n", "]]\n  v_max: .inf\n", 1),
        "leader.v_max",
        "finite number",
    ),
    "leader.v_max -1": (
        with_duration().replace("]]\n", "]]\n  v_max: -1\n", 1),
        "leader.v_max",
        "in (0, 20], got -1",
    ),
    "leader.v_max 0": (
        with_duration().replace("]]\n", "]]\n  v_max: 0\n", 1),
        "leader.v_max",
        "in (0, 20], got 0",
    ),
    "drive.accel_max nan": (
        with_duration("drive: {accel_max: .nan}\n"),
        "drive.accel_max",
        "finite number in (0, 100]",
    ),
    "drive.accel_max -1": (
        with_duration("drive: {accel_max: -1}\n"),
        "drive.accel_max",
        "in (0, 100], got -1",
    ),
    "leader.omega_max 0": (
        with_duration().replace("]]\n", "]]\n  omega_max: 0\n", 1),
        "leader.omega_max",
        "in (0, 50], got 0",
    ),
    "leader.waypoint_tolerance -1": (
        with_duration().replace("]]\n", "]]\n  waypoint_tolerance: -1\n", 1),
        "leader.waypoint_tolerance",
        "in (0, 10000], got -1",
    ),
    "leader.lookahead 0": (
        with_duration().replace("]]\n", "]]\n  lookahead: 0\n", 1),
        "leader.lookahead",
        "got 0",
    ),
    "controller.k_rho -inf": (
        with_duration("controller: {k_rho: -.inf}\nallow_unsafe_params: true\n"),
        "controller.k_rho",
        "finite number in (0, 10000], got -inf",
    ),
    "drive.wheel_friction -1": (
        with_duration("drive: {wheel_friction: -1}\n"),
        "drive.wheel_friction",
        "in [0, 10], got -1",
    ),
    "lidar.num_threads 1e6": (
        with_duration("sensors: {lidar: {num_threads: 1000000}}\n"),
        "sensors.lidar.num_threads",
        "in [0, 256], got 1000000",
    ),
    "odometry.slip_sigma 1e12": (
        with_duration("sensors: {odometry: {slip_sigma: 1e12}}\n"),
        "sensors.odometry.slip_sigma",
        "in [0, 1], got 1000000000000.0",
    ),
    "lidar.range_max 1e308": (
        with_duration("sensors: {lidar: {range_max: 1e308}}\n"),
        "sensors.lidar.range_max",
        "in (0, 10000], got 1e+308",
    ),
    "sibling_spread_deg -400": (
        with_duration("formation: {sibling_spread_deg: -400}\n"),
        "formation.sibling_spread_deg",
        "in [0.0001, 180], got -400",
    ),
    "control_period_s 1000 (zero ticks)": (
        with_duration("timing: {control_period_s: 1000}\n"),
        "timing.control_period_s",
        "in [0.0001, 10], got 1000",
    ),
    "duration_s 1e-9 (empty log)": (
        with_duration(duration="1e-9"),
        "duration_s",
        "at least one control period (0.03 s)",
    ),
    # tracebacks
    "seed beyond 64 bits": (  # named by its line and column alone
        with_duration("seed: 18446744073709551616\n"),
        "seed",
        "integer 18446744073709551616 does not fit in 64 bits (line 7, column 7)",
    ),
    "seed 2^63": (with_duration("seed: 9223372036854775808\n"), "seed", "does not fit in 64 bits"),
    "duration_s inf": (with_duration(duration=".inf"), "duration_s", "finite number"),
    "duration_s 1e308": (
        with_duration(duration="1e308"),
        "duration_s",
        "in (0, 86400], got 1e+308",
    ),
    "control_period_s inf": (
        with_duration("timing: {control_period_s: .inf}\n"),
        "timing.control_period_s",
        "finite number",
    ),
    "yaw_deg inf": (
        with_duration().replace("y: 0.0}", "y: 0.0, yaw_deg: .inf}"),
        "leader.start.yaw_deg",
        "finite number in [-360, 360], got inf",
    ),
    "controller a list": (
        with_duration("controller: [1, 2]\n"),
        "controller",
        "must be a mapping of keys, got a list",
    ),
    "controller a string": (
        with_duration("controller: paper\n"),
        "controller",
        "must be a mapping of keys, got a str",
    ),
    "drive.effective_track 0": (
        with_duration("drive: {effective_track: 0}\n"),
        "drive.effective_track",
        "in (0, 10000], got 0",
    ),
    "lidar.beams 10**30": (
        with_duration("sensors: {lidar: {beams: " + "1" + "0" * 30 + "}}\n"),
        "sensors.lidar.beams",
        "does not fit in 64 bits",
    ),
    "lidar.beams 1e6": (
        with_duration("sensors: {lidar: {beams: 1000000}}\n"),
        "sensors.lidar.beams",
        "in [2, 20000], got 1000000",
    ),
    "nesting 5k deep": (
        with_duration("x: " + "[" * 5000 + "]" * 5000 + "\n"),
        "",
        "nested more than 64 levels deep",
    ),
    "nesting 100k deep": (
        with_duration("x: " + "{a: " * 100_000 + "1" + "}" * 100_000 + "\n"),
        "",
        "nested more than 64 levels deep",
    ),
    # hangs and unbounded use
    "300k plain values, no alias": (  # 22 s of parsing for a 1 MB file, then blamed on aliases
        with_duration("x: [" + ",".join(["0"] * 300_000) + "]\n"),
        "",
        "line 7: the document holds more than 200000 values (the limit)",
    ),
    "alias bomb in leader.route": (
        bomb() + with_duration().replace("[[3.0, 0.0]]", "*a8"),
        "",
        "aliases expand to more than 200000 values",
    ),
    "alias bomb in formation.edges": (
        bomb() + with_duration("formation: {edges: *a8}\n"),
        "",
        "aliases expand",
    ),
    "alias bomb in camera.blackouts": (
        bomb() + with_duration("sensors: {camera: {blackouts: *a8}}\n"),
        "",
        "aliases expand",
    ),
    "world /dev/zero": (with_duration(world="/dev/zero"), "", "/dev/zero: is a device or special"),
    "world /dev/urandom": (with_duration(world="/dev/urandom"), "", "/dev/urandom: is a device"),
    # the scenario's field names the missing file (it was named as the file's own error)
    "world missing": (with_duration(world="open.yml"), "world", "open.yml: world file not found ("),
    "duration_s 1e12": (with_duration(duration="1e12"), "duration_s", "in (0, 86400]"),
    "duration_s 86400 at 1e-4 s": (
        with_duration("timing: {control_period_s: 0.0001}\n", duration="86400"),
        "duration_s",
        "is 864000000 ticks, more than the limit of 2000000",
    ),
    # just past the limit, said as 2e+06 ticks: 'more than 2000000'
    "duration_s 60001 at 0.03 s": (
        with_duration(duration="60001"),
        "duration_s",
        "60001 s at 0.03 s a tick is 2000033 ticks, more than the limit of 2000000",
    ),
    "control_period_s 1e-7": (
        with_duration("timing: {control_period_s: 1e-7}\n"),
        "timing.control_period_s",
        "in [0.0001, 10], got 1e-07",
    ),
    "rays per tick": (
        with_duration("formation: {followers: 100}\nsensors: {lidar: {beams: 20000}}\n"),
        "sensors.lidar.beams",
        "rays per tick, more than the limit of 500000",
    ),
    # messages
    "edges [] with followers 1": (
        with_duration("formation: {followers: 1, edges: []}\n"),
        "formation.edges",
        "must list at least one edge",
    ),
    "edges disagree with followers": (
        with_duration("formation: {followers: 3, edges: [[0, 1]]}\n"),
        "formation.followers",
        "is 3 but formation.edges gives 1 followers",
    ),
    "59 siblings": (
        with_duration(
            "formation: {edges: [" + ", ".join(f"[0, {k}]" for k in range(1, 60)) + "]}\n"
        ),
        "formation.edges",
        "robot_0 has 59 followers",
    ),
    "seed 1:30 (sexagesimal)": (
        with_duration("seed: 1:30\n"),
        "seed",
        "must be an integer in [0, 9223372036854775807], got '1:30'",
    ),
    "followers 1_000": (
        with_duration("formation: {followers: 1_000}\n"),
        "formation.followers",
        "got '1_000'",
    ),
    "a long value is cut": (
        with_duration("sensors: {lidar: {backend: " + "m" * 300 + "}}\n"),
        "sensors.lidar.backend",
        "got 'mmmmmmmmmm",
    ),
    "route coordinate 1e300": (
        with_duration().replace("[[3.0, 0.0]]", "[[1e300, 0.0]]"),
        "leader.route[0]",
        "in [-10000, 10000] m",
    ),
}

WORLD_CASES: dict[str, tuple[str, str, str]] = {
    "random density 1e308": (
        "floor: {size: [20, 20]}\nrandom_obstacles: {seed: 1, density: 1e308, "
        "region: [[-5, -5], [5, 5]], size_range: [0.2, 0.5]}\n",
        "random_obstacles.density",
        "in [0, 10], got 1e+308",
    ),
    "random seed beyond 64 bits": (
        "floor: {size: [20, 20]}\nrandom_obstacles: {seed: 99999999999999999999, density: 0.1, "
        "region: [[-5, -5], [5, 5]], size_range: [0.2, 0.5]}\n",
        "random_obstacles.seed",
        "does not fit in 64 bits",
    ),
    "alias bomb in boxes": (bomb() + "floor: {size: [20, 20]}\nboxes: *a8\n", "", "aliases expand"),
    "floor size 1e12": ("floor: {size: [1e12, 20]}\n", "floor.size[0]", "in [0.001, 10000]"),
    "yaw_deg nan": (
        "floor: {size: [20, 20]}\nboxes: [{center: [1, 1], size: [1, 1, 1], yaw_deg: .nan}]\n",
        "boxes[0].yaw_deg",
        "finite number",
    ),
}
