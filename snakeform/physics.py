"""The physics session: the one owner of the PyBullet client.

Everything that touches PyBullet goes through a :class:`PhysicsSession`. It fixes the control
period and the physics substep, both in seconds, and refuses a ratio that is not a whole number.
Its constraint solver runs :data:`SOLVER_ITERATIONS` iterations a substep.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import socket
import sys
from dataclasses import dataclass
from pathlib import Path

from snakeform.errors import InputError, SnakeformError
from snakeform.inputs import is_decimal

_libc = ctypes.CDLL(None)
# Bullet's own default; PyBullet raises it to 50. The drive's calibration figures agree to
# 1e-3 (tools/calibrate_drive.py) and stepping costs 1.2x less (benchmarks/bench_body.py).
SOLVER_ITERATIONS = 10


@contextlib.contextmanager
def _quiet_stdout(fds: tuple[int, ...] = (1,)):
    """Silence C-level writes to stdout (PyBullet prints its build time on import and some
    loaders print warnings), so that machine-readable output such as ``--json`` stays clean.
    ``fds``: the file descriptors to silence (1 = stdout, 2 = stderr)."""
    streams = {1: sys.stdout, 2: sys.stderr}
    try:
        for fd in fds:
            if streams[fd].fileno() != fd:
                raise ValueError
    except (AttributeError, OSError, ValueError):
        yield
        return
    for fd in fds:
        streams[fd].flush()
    saved = {fd: os.dup(fd) for fd in fds}
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        _libc.fflush(None)  # C stdio buffers must drain into /dev/null, not after restoring
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with _quiet_stdout((1, 2)):
    import pybullet as _pb
    from pybullet_utils.bullet_client import BulletClient

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
# A wheel carries the URDF inside the package (setup.py), where an installed copy finds it.
if not URDF_DIR.is_dir():  # pragma: no cover - installed layout
    URDF_DIR = Path(__file__).resolve().parent / "urdf"

GRAVITY = 9.81  # m/s^2

# Fields of a contact point as getContactPoints() returns it (PyBullet's documented order).
CONTACT_BODY_A = 1  # bodyUniqueIdA
CONTACT_BODY_B = 2  # bodyUniqueIdB
CONTACT_DISTANCE = 8  # contactDistance, m: positive for a speculative contact, not a touch


@dataclass(frozen=True, slots=True)
class Timing:
    """The control period (s) and the physics substeps in it: control_period_s = substeps *
    physics_dt_s (s)."""

    control_period_s: float
    substeps: int

    @property
    def physics_dt_s(self) -> float:
        return self.control_period_s / self.substeps

    @staticmethod
    def from_rates(control_period_s: float, physics_dt_s: float, source: str = "timing") -> Timing:
        """Build a Timing from a control period and a physics step, both in seconds.

        Raises InputError when the control period is not a whole number of physics steps.
        """
        if not control_period_s > 0:
            why = f"must be > 0, got {control_period_s}"
            raise InputError(source, "timing.control_period_s", why)
        if not physics_dt_s > 0:
            raise InputError(source, "timing.physics_dt_s", f"must be > 0, got {physics_dt_s}")
        ratio = control_period_s / physics_dt_s
        n = round(ratio)
        if n < 1 or not math.isclose(ratio, n, rel_tol=0, abs_tol=1e-9):
            raise InputError(
                source,
                "timing.physics_dt_s",
                f"control period {control_period_s} s is {ratio:.6g} physics steps of "
                f"{physics_dt_s} s; it must be a whole number",
            )
        return Timing(control_period_s, n)


DEFAULT_TIMING = Timing(0.03, 8)
PYBULLET_API_VERSION = str(_pb.getAPIVersion())
"""The PyBullet API version a log names (YYYYMMDD)."""


def x_display_reachable(display: str, timeout_s: float = 1.0) -> bool:
    """Whether an X server answers at ``display`` (``:N``, ``unix:N`` or ``host:N``, an
    optional ``.screen``): its socket in /tmp/.X11-unix, or TCP port 6000 + N."""
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not is_decimal(number):
        return False
    if host in ("", "unix"):
        path = f"/tmp/.X11-unix/X{number}"
        for address in (path, "\0" + path):  # the socket file, then Linux's abstract one
            with contextlib.suppress(OSError), socket.socket(socket.AF_UNIX) as sock:
                sock.settimeout(timeout_s)
                sock.connect(address)
                return True
        return False
    try:
        with socket.create_connection((host, 6000 + int(number)), timeout=timeout_s):
            return True
    except OSError:
        return False


class PhysicsSession:
    """Owns one PyBullet client (DIRECT by default, GUI on request).

    ``bullet`` is the client; other modules call PyBullet only through it. Time is counted in
    whole control ticks so that it never drifts: ``time_s = tick * control_period_s``.
    """

    def __init__(self, timing: Timing = DEFAULT_TIMING, gui: bool = False):
        self.timing = timing
        self.gui = gui
        if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise SnakeformError(
                "--gui: no display found (DISPLAY is not set); run without --gui, "
                "or under a desktop session or xvfb-run"
            )
        if gui and not os.environ.get("WAYLAND_DISPLAY"):
            display = os.environ["DISPLAY"]
            if not x_display_reachable(display):  # PyBullet would exit(1) with its own words
                raise SnakeformError(
                    f"--gui: cannot reach the X display {display!r}; run without --gui, "
                    "or under a desktop session or xvfb-run"
                )
        mode = _pb.GUI if gui else _pb.DIRECT
        with _quiet_stdout():
            self.bullet = BulletClient(connection_mode=mode)
        if gui and not self.bullet.isConnected():  # pragma: no cover - needs a display
            raise SnakeformError("--gui: PyBullet could not open its window on this display")
        self.pb = _pb  # module constants (GEOM_BOX, VELOCITY_CONTROL, ...)
        self.tick = 0
        self.bullet.setGravity(0, 0, -GRAVITY)
        self.bullet.setPhysicsEngineParameter(
            fixedTimeStep=timing.physics_dt_s,
            numSubSteps=1,
            deterministicOverlappingPairs=1,
            numSolverIterations=SOLVER_ITERATIONS,
        )
        if gui:  # pragma: no cover - needs a display
            self.bullet.configureDebugVisualizer(_pb.COV_ENABLE_GUI, 0)
            self.bullet.configureDebugVisualizer(_pb.COV_ENABLE_SHADOWS, 0)

    @property
    def time_s(self) -> float:
        """Simulated time in seconds since the session started."""
        return self.tick * self.timing.control_period_s

    @property
    def time_ns(self) -> int:
        """Simulated time in integer nanoseconds (exact: the period is a whole number of ns)."""
        return self.tick * round(self.timing.control_period_s * 1e9)

    def step(self) -> None:
        """Advance one control period: ``substeps`` physics steps with the last commands held."""
        step = self.bullet.stepSimulation
        for _ in range(self.timing.substeps):
            step()
        self.tick += 1

    def advance_kinematic(self) -> None:
        """Advance one control period without integrating dynamics: bodies were teleported, so
        only contacts are refreshed."""
        self.bullet.performCollisionDetection()
        self.tick += 1

    def ignore_contacts(self, body_a: int, body_b: int) -> None:
        """Leave every pair of (body_a's base, a link of body_b) out of collision detection."""
        b = self.bullet
        for link in range(-1, b.getNumJoints(body_b)):
            b.setCollisionFilterPair(body_a, body_b, -1, link, 0)
        # The filter leaves body_b's bounding boxes stale until the next collision pass, and a
        # ray cast may come before it: place the body where it is.
        b.resetBasePositionAndOrientation(body_b, *b.getBasePositionAndOrientation(body_b))

    def load_urdf(self, path: str | Path, position, orientation, flags: int = 0) -> int:
        """Load a URDF with its base at position ((x, y, z), m, ``world``) and orientation (a
        unit quaternion (x, y, z, w)); PyBullet's load flags. Returns the body id."""
        with _quiet_stdout():
            return self.bullet.loadURDF(
                str(path), basePosition=position, baseOrientation=orientation, flags=flags
            )

    def close(self) -> None:
        if self.bullet is not None:
            with contextlib.suppress(Exception):
                self.bullet.disconnect()
            self.bullet = None

    def __enter__(self) -> PhysicsSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
