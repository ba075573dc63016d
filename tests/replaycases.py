"""A replay case built by hand: one follower's measurements, chosen so that what a changed
controller does differently can be told without running anything (tests/test_replay.py).

Ticks (dt = 0.03 s), the follower still at the odometry origin, nothing in range:

- 0-9: the predecessor seen at rho = rho_d = 1.5 m, alpha = 0: the gradient of B_rho is 0, so
  law (9) commands v = 0 whatever k_rho is;
- 10-19: seen at rho = 2.0 m, alpha = 0: v = k_rho gB_rho(2.0) + ..., so k_rho shows from tick
  10 on; omega = 0 (alpha = alpha_d = 0);
- 20-39: not seen (occluded): tick 20 declares the loss (debounce 1), tick 21 starts path
  following (or, for a policy that skips it, recovery).

The "logged" side is what the current controller commands on them, written as a run writes it.
"""

from __future__ import annotations

import math
from pathlib import Path

import snakeform.log.metadata as md
from snakeform.agents.follower import FollowerMemory, follower_step
from snakeform.agents.follower_config import FollowerConfig
from snakeform.agents.params import FollowerParams
from snakeform.log.messages import controller_msg
from snakeform.log.schemas import payloads as S
from snakeform.log.schemas.measurement import measurement_msg
from snakeform.log.topics import robot_topic
from snakeform.log.writer import Recorder
from snakeform.types import NO_OBSTACLE, Detection, DetectionReason, Measurement, Pose2D

DT = 0.03
TICKS = 40
RHO_STEP_TICK = 10
LOSS_TICK = 20
FAR_RHO = 2.0


def detection_at(tick: int, rho_d: float) -> Detection:
    if tick >= LOSS_TICK:
        return Detection(False, DetectionReason.OCCLUDED, None, None, None, FAR_RHO, 0.0, 0.0)
    rho = rho_d if tick < RHO_STEP_TICK else FAR_RHO
    return Detection(True, DetectionReason.OK, rho, 0.0, 0.0, rho, 0.0, 0.0)


def write_constructed_log(path: Path, measurements: bool = True, commands: bool = True) -> None:
    """The case's log at path: robot_1 following robot_0 with the paper's parameters and the
    default follower settings but the paper's one-frame loss debounce (measurements False:
    without its measurement topic, as a log of an older snakeform; commands False: its
    controller topic without a message)."""
    p, cfg = FollowerParams.paper(), FollowerConfig(loss_debounce=1)
    meta = {
        md.CONTROLLERS: md.controllers_metadata({1: p}),
        md.FOLLOWER: md.follower_metadata(cfg, FollowerMemory.initial()),
        md.RUN: md.run_metadata(
            seed=0, pybullet_version="none", mode="kinematic", robots=2, control_period_s=DT
        ),
    }
    rec = Recorder(path, metadata=meta, attachments=[], overwrite=True)
    topics = {
        "measurement": robot_topic("robot_1", "measurement"),
        "controller": robot_topic("robot_1", "controller"),
    }
    if measurements:
        rec.register(topics["measurement"], "snakeform.Measurement")
    rec.register(topics["controller"], "snakeform.ControllerDebug")
    rec.register("/events/typed", "snakeform.Event")
    memory = FollowerMemory.initial()
    for tick in range(TICKS):
        t_s = tick * DT
        meas = Measurement(t_s, detection_at(tick, p.rho_d), NO_OBSTACLE, Pose2D(0, 0, 0), math.inf)
        out = follower_step(meas, memory, p, cfg, DT)
        memory = out.memory
        debug = controller_msg("robot_1", "robot_0", out.debug, out.command, out.command)
        msgs = [(topics["controller"], debug)] if commands else []
        if measurements:
            msgs.append((topics["measurement"], measurement_msg("robot_1", meas, DT)))
        for ev in out.events:
            msgs.append(
                (
                    "/events/typed",
                    S.event_msg(
                        ev.kind.value,
                        robot="robot_1",
                        from_state=ev.from_state.value,
                        to_state=ev.to_state.value,
                        reason=ev.reason,
                    ),
                )
            )
        rec.write_many(round(t_s * 1e9), msgs)
    rec.close()
