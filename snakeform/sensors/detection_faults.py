"""The camera's detection failures that do not come from geometry: light and motion blur.

Both are failure *processes* over the camera's frames, one per camera. Each frame the camera
works out the miss probability p that the conditions of that frame call for, and the process
turns it into a hit or a miss:

- ``bursty`` (the default): a Gilbert-Elliott two-state chain whose stationary probability of
  the bad (missing) state is p and whose bad state lasts ``burst_length`` frames on average, as
  :class:`~snakeform.sensors.dropout.GilbertElliott` does for ``dropout_rate``, but with p
  allowed to change from frame to frame (it follows the range and the motion). From the good
  state a burst starts with probability p_gb = p / (burst_length (1 - p)), clipped to 1, so
  bursts start more often as p grows and the stationary miss rate is p (up to
  burst_length / (burst_length + 1), where p_gb reaches 1); from the bad state the burst ends
  with probability 1 / burst_length whatever p is (p = 1 holds it bad), so a burst that began
  in a dim zone may last a few frames beyond its edge.
- ``memoryless``: each frame misses independently with probability p (the model before issue
  14; its single-frame flicker is what the paper reproduction used to count as losses).

Why bursts. Consecutive frames at 30 Hz see nearly the same image: a detector that misses a
dim, small target in one frame misses it in the next few too, until the view has changed.
Motion blur lasts as long as the turn that causes it.

Miss probabilities:

- light: a zone factor f (the product of the light zones at the follower's position) is the
  detection probability at ``light_ref_range`` from the camera; the miss probability grows with
  the square of the range (``light_range_exponent``), as the target's image area shrinks:
  p_light = min(1, (1 - f) (r / light_ref_range)^light_range_exponent). Outside every zone f = 1
  and p_light = 0;
- blur: p_blur = min(blur_max, blur_omega_gain |omega_F| + blur_relative_gain |d alpha / dt|).

Every draw is a uniform number the camera takes from its own seeded Generator, one per process
per frame whatever the outcome (see :mod:`snakeform.sensors.camera`).
"""

from __future__ import annotations

from typing import Literal

FailureProcess = Literal["bursty", "memoryless"]


class BurstProcess:
    """One failure process (see the module docstring): ``bursty`` or ``memoryless``, with a
    mean burst length in frames (>= 1; unused when memoryless). Starts in the good state."""

    __slots__ = ("kind", "p_bg", "bad")

    def __init__(self, kind: FailureProcess, burst_length: float):
        if kind not in ("bursty", "memoryless"):
            raise ValueError(f"failure_process: must be bursty or memoryless, got {kind!r}")
        if not burst_length >= 1.0:
            raise ValueError(f"burst_length: must be >= 1 frame, got {burst_length:g}")
        self.kind = kind
        self.p_bg = 1.0 / burst_length
        self.bad = False

    def step_u(self, u: float, p: float) -> bool:
        """Advance one frame with a uniform draw u in [0, 1) at miss probability p in [0, 1];
        return True for a miss."""
        if self.kind == "memoryless":
            self.bad = u < p
        elif p >= 1.0:
            self.bad = True
        elif self.bad:
            self.bad = u >= self.p_bg
        else:
            self.bad = u < p * self.p_bg / (1.0 - p)
        return self.bad

    @staticmethod
    def peek(u: float, p: float) -> bool:
        """A miss at probability p for one frame taken outside the sequence (the probe's),
        leaving every process as it is."""
        return u < p


def light_miss_probability(factor: float, range_m: float, ref_m: float, exponent: float) -> float:
    """p_light (see the module docstring) for the zone factor ``factor`` in [0, 1] at range
    ``range_m`` (m) from the camera, with ``ref_m`` (m) the range where the factor holds."""
    if factor >= 1.0:
        return 0.0
    return min(1.0, (1.0 - factor) * (max(range_m, 0.0) / ref_m) ** exponent)


def blur_probability(
    omega_gain: float, relative_gain: float, blur_max: float, omega: float, alpha_dot: float
) -> float:
    """p_blur for the follower's yaw rate ``omega`` and the bearing rate ``alpha_dot`` (rad/s)."""
    return min(blur_max, omega_gain * abs(omega) + relative_gain * abs(alpha_dot))
