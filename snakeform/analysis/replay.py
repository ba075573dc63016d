"""Open-loop replay: a log's logged measurements fed, tick by tick, into the current follower
controller, with changed parameters or settings, and compared with the logged commands.

Open-loop: the world does not react. Each follower gets, at every tick, the Measurement its
controller received in the run (``/robot_K/measurement``), whatever the replayed controller
commands; what a change would have done to the run itself needs a new run. It starts from the
logged initial memory and steps with the logged parameters (``controllers`` metadata), the
logged follower settings (``follower`` metadata) and dt, each possibly overridden.

With no override, on the same code, the replay reproduces the logged raw commands exactly:
the measurement is logged at full precision and :func:`~snakeform.agents.follower.follower_step`
is a pure function.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import snakeform.log.metadata as md
from snakeform.agents.follower import EventKind, FollowerMemory, follower_step
from snakeform.agents.follower_config import ELSEWHERE, TRACKING_LAWS, FollowerConfig
from snakeform.agents.params import FollowerParams, check_design, listed
from snakeform.agents.recovery import policy_names
from snakeform.analysis.run import Run
from snakeform.config import FormationConfig
from snakeform.errors import InputError, counted
from snakeform.formation import follower_params, setpoints
from snakeform.inputs import parse_yaml
from snakeform.log.reader import iter_messages
from snakeform.log.schemas.measurement import measurement_from_msg
from snakeform.log.topics import robot_index, robot_topic
from snakeform.scenario_checks import check_bearing
from snakeform.sections import build_dataclass

DEFAULT_TOL = 1e-9
"""The tolerance on |dv| (m/s) and |d omega| (rad/s) under which two commands agree."""
_FOLLOWER_EVENTS = frozenset(k.value for k in EventKind)


@dataclass(frozen=True)
class ReplaySetup:
    """What each follower is replayed with: params by robot name, the follower settings, the
    initial memory; changes: the overrides applied (``key=value`` strings, for the report)."""

    params: Mapping[str, FollowerParams]
    config: FollowerConfig
    memory: FollowerMemory
    changes: tuple[str, ...]


@dataclass(frozen=True)
class Transition:
    """A state transition or a region entry (kind: an event kind, or ``region:<name>``), the
    n-th of its kind (from 1), at logged and replayed times (s; None: absent on that side)."""

    kind: str
    n: int
    logged_s: float | None
    replayed_s: float | None

    def describe(self) -> str:
        def at(t):
            return "absent" if t is None else f"{t:.3f} s"

        return f"{self.kind} #{self.n}: logged {at(self.logged_s)}, replayed {at(self.replayed_s)}"


@dataclass(frozen=True)
class FollowerReplay:
    """One follower replayed: per tick (arrays of the same length) the time t_s (s), the
    logged and replayed raw commands (v m/s, w rad/s), states and regions; transitions: those
    that differ; tol: the command tolerance."""

    robot: str
    t_s: np.ndarray
    logged_v: np.ndarray
    logged_w: np.ndarray
    replayed_v: np.ndarray
    replayed_w: np.ndarray
    logged_state: tuple[str, ...]
    replayed_state: tuple[str, ...]
    logged_region: tuple[str, ...]
    replayed_region: tuple[str, ...]
    transitions: tuple[Transition, ...]
    tol: float

    @property
    def dv(self) -> np.ndarray:
        return self.replayed_v - self.logged_v

    @property
    def dw(self) -> np.ndarray:
        return self.replayed_w - self.logged_w

    @property
    def differs(self) -> np.ndarray:
        """Per tick: the commands differ by more than tol (in v or w)."""
        return (np.abs(self.dv) > self.tol) | (np.abs(self.dw) > self.tol)

    @property
    def first_differing(self) -> int | None:
        """The index of the first differing tick; None when every tick agrees."""
        idx = np.flatnonzero(self.differs)
        return int(idx[0]) if len(idx) else None

    @property
    def agree_share(self) -> float:
        return 1.0 - float(self.differs.mean()) if len(self.t_s) else 1.0

    @property
    def agrees(self) -> bool:
        return self.first_differing is None and not self.transitions


def replay_setup(
    run: Run,
    overrides: Sequence[str] = (),
    policy: str | None = None,
    tracking: str | None = None,
) -> ReplaySetup:
    """The logged parameters, settings and initial memory, with ``overrides`` applied:
    ``controller.<field>=<value>`` (every follower's FollowerParams; angles as ``_deg``),
    ``controller.tracking=paper|trail``, ``follower.<field>=<value>``, ``recovery=<policy>``;
    then ``policy`` and ``tracking``. InputError (flag ``--set``) for an unknown key, a value
    out of its range or parameters the laws are undefined for (the design conditions may
    break, as with --allow-unsafe-params), or for a log without the ``follower`` record."""
    meta = run.metadata.get(md.FOLLOWER)
    if meta is None:
        raise InputError(
            run.path, f"metadata.{md.FOLLOWER}", "missing: written before replay was possible"
        )
    config, memory = md.follower_from_metadata(meta, run.path)
    params = {r: run.params_of(r) for r in run.followers}
    ctrl: dict = {}
    foll: dict = {}
    seen: set[str] = set()
    flags = {"recovery": ("--policy", policy), "controller.tracking": ("--tracking", tracking)}
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise InputError("--set", item, "must be KEY=VALUE")
        # one of the two would be lost, and nothing said which
        if key in seen:
            raise InputError("--set", key, "is given twice: give it once")
        seen.add(key)
        flag, given = flags.get(key, ("", None))
        if given is not None:
            raise InputError("--set", key, f"is given by {flag} too: give one of the two")
        value = parse_yaml(text, "--set")
        section, _, name = key.partition(".")
        if key == "controller.tracking":
            foll["tracking"] = value
        elif key == "recovery":
            foll["recovery"] = value
        elif section == "controller" and name:
            ctrl[name] = value
        elif key in ("follower.recovery", "follower.tracking"):  # as a scenario refuses them
            where = "recovery" if name == "recovery" else "controller.tracking"
            raise InputError("--set", key, f"is set as {where}")
        elif section == "follower" and name:
            foll[name] = value
        else:
            raise InputError(
                "--set", key, "unknown key (replay takes controller.*, follower.*, recovery)"
            )
    known = ", ".join(policy_names())
    if "recovery" in foll and foll["recovery"] not in policy_names():
        raise InputError(
            "--set", "recovery", f"unknown policy {foll['recovery']!r} (known: {known})"
        )
    if policy is not None:
        if policy not in policy_names():
            raise InputError("--policy", "", f"unknown policy {policy!r} (known: {known})")
        foll["recovery"] = policy
    if tracking is not None:
        foll["tracking"] = tracking
    if "tracking" in foll and foll["tracking"] not in TRACKING_LAWS:
        where = ("--tracking", "") if tracking is not None else ("--set", "controller.tracking")
        raise InputError(*where, f"must be {' | '.join(TRACKING_LAWS)}")
    if ctrl:
        params = _overridden(run, params, ctrl)
        _warn_unsafe(params)
    if foll:
        config = build_dataclass(
            FollowerConfig, foll, "--set", "follower", base=config, elsewhere=ELSEWHERE
        )
    changes = tuple(overrides) + tuple(
        f"{k}={v}" for k, v in (("recovery", policy), ("tracking", tracking)) if v is not None
    )
    return ReplaySetup(params, config, memory, changes)


def _warn_unsafe(params: Mapping[str, FollowerParams]) -> None:
    """Warn, once, when overridden parameters break the design conditions: replay runs them
    all the same, as ``run --allow-unsafe-params`` would (what would the change have done?)."""
    broken = {r: v for r, p in params.items() if (v := check_design(p))}
    if broken:
        robot, violations = next(iter(broken.items()))
        also = f" (and {counted(len(broken) - 1, 'more follower')})" if len(broken) > 1 else ""
        warnings.warn(
            f"the overrides break the design conditions of {robot}{also}: {listed(violations)}; "
            "replayed all the same, as run --allow-unsafe-params would run them",
            stacklevel=3,
        )


def _overridden(
    run: Run, logged: Mapping[str, FollowerParams], ctrl: Mapping[str, Any]
) -> dict[str, FollowerParams]:
    """Each follower's parameters with the ``controller.*`` overrides, as the run derives
    them: the scenario's controller overridden, then each follower's setpoint (a sibling's
    own rho_d, alpha_d and k_alpha; overridden on each follower's logged parameters, a
    sibling lost its offset setpoint). A log without the scenario's controller: each
    follower's logged parameters, overridden."""

    def over(p: FollowerParams) -> FollowerParams:
        return build_dataclass(FollowerParams, ctrl, "--set", "controller", base=p)

    def checked(p: FollowerParams) -> FollowerParams:
        return md.checked_params(p, "--set", "controller")

    if run.scenario.get("controller") is None:
        return {r: checked(over(p)) for r, p in logged.items()}
    base = over(run.params)
    check_bearing(base, "--set")
    spread = (run.scenario.get("formation") or {}).get("sibling_spread")
    spread = FormationConfig().sibling_spread if spread is None else float(spread)
    sps = setpoints(run.formation, base.rho_d, spread)
    return {r: checked(follower_params(base, sps[robot_index(r)])) for r in run.followers}


def _pair(kind: str, logged: list[float], replayed: list[float]) -> list[Transition]:
    out = []
    for n in range(max(len(logged), len(replayed))):
        a = logged[n] if n < len(logged) else None
        b = replayed[n] if n < len(replayed) else None
        if a != b:
            out.append(Transition(kind, n + 1, a, b))
    return out


def _entries(t_s: np.ndarray, regions: Sequence[str]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    prev = "none"
    for t, r in zip(t_s.tolist(), regions, strict=True):
        if r != prev and r != "none":
            out.setdefault(f"region:{r}", []).append(t)
        prev = r
    return out


def _transitions(logged_events, replayed_events, t_s, logged_region, replayed_region):
    kinds_l: dict[str, list[float]] = {}
    kinds_r: dict[str, list[float]] = {}
    for kind, t in logged_events:
        kinds_l.setdefault(kind, []).append(t)
    for kind, t in replayed_events:
        kinds_r.setdefault(kind, []).append(t)
    kinds_l.update(_entries(t_s, logged_region))
    kinds_r.update(_entries(t_s, replayed_region))
    out: list[Transition] = []
    for kind in sorted(set(kinds_l) | set(kinds_r)):
        out += _pair(kind, kinds_l.get(kind, []), kinds_r.get(kind, []))
    return tuple(
        sorted(out, key=lambda tr: min(x for x in (tr.logged_s, tr.replayed_s) if x is not None))
    )


def replay(run: Run, setup: ReplaySetup, tol: float = DEFAULT_TOL) -> list[FollowerReplay]:
    """Every follower of ``run`` replayed with ``setup`` (open-loop; see the module). InputError
    for a log without measurements (written by an older snakeform, cut before their channels,
    or none recorded: a log of no tick), without a follower, or with a bad one."""
    followers = run.followers
    if not followers:
        raise InputError(
            run.path, "", "no follower: the run had only its leader, nothing to replay"
        )
    meas_topics = {robot_topic(r, "measurement"): r for r in followers}
    ctrl_topics = {robot_topic(r, "controller"): r for r in followers}
    missing = [t for t in meas_topics if t not in run.topics]
    if missing and not run.complete:  # the measurement channels follow the run's metadata
        raise InputError(run.path, "", f"cut before its {missing[0]} channel: nothing to replay")
    if missing and len(missing) < len(meas_topics):  # not an older snakeform's log
        raise InputError(run.path, missing[0], "no channel, where its other followers have one")
    if missing:
        raise InputError(
            run.path, missing[0], "no measurements: the log was written before replay (re-run it)"
        )
    if "/events/typed" not in run.topics:  # every log has it: the transitions compared
        raise InputError(run.path, "/events/typed", "no channel: no transition to compare with")
    logged: dict[str, dict[int, tuple]] = {r: {} for r in followers}
    measured: dict[str, list] = {r: [] for r in followers}
    events: dict[str, list[tuple[str, float]]] = {r: [] for r in followers}
    topics = [*meas_topics, *ctrl_topics, "/events/typed"]
    for m in iter_messages(run.path, topics):
        if m.topic in meas_topics:
            try:
                meas, dt = measurement_from_msg(m.data)
            except ValueError as exc:
                where = f"{m.topic} at {m.log_time_ns / 1e9:.3f} s"
                raise InputError(run.path, where, str(exc)) from None
            measured[meas_topics[m.topic]].append((m.log_time_ns, meas, dt))
        elif m.topic in ctrl_topics:
            d = m.data
            raw = d["raw"]
            logged[ctrl_topics[m.topic]][m.log_time_ns] = (
                raw["v"],
                raw["omega"],
                d["state"],
                d["region"],
            )
        else:
            d = m.data
            if d.get("robot") in events and d.get("kind") in _FOLLOWER_EVENTS:
                events[d["robot"]].append((d["kind"], m.log_time_ns / 1e9))
    if not any(measured.values()):
        raise InputError(run.path, "", "no messages: the log records no tick, nothing to replay")
    if not any(logged.values()):  # each follower 'agreed' on 0 ticks, then 'differed'
        raise InputError(
            run.path,
            next(iter(ctrl_topics)),
            "no controller messages: no logged command to compare the replay with",
        )
    # one follower without them 'agreed' on 0 ticks too, and the replay was said to differ
    for topics, per_robot, what in (
        (meas_topics, measured, "measurement messages: nothing of it to replay"),
        (ctrl_topics, logged, "controller messages: no logged command to compare it with"),
    ):
        silent = next((t for t, r in topics.items() if not per_robot[r]), None)
        if silent is not None:
            raise InputError(run.path, silent, f"no {what}, where its other followers have")
    out = []
    for r in followers:
        memory = setup.memory
        p = setup.params[r]
        rows, replayed_events = [], []
        for t_ns, meas, dt in measured[r]:
            if t_ns not in logged[r]:
                continue  # a cut log: the measurement's controller message was lost with it
            step = follower_step(meas, memory, p, setup.config, dt)
            memory = step.memory
            lv, lw, ls, lr = logged[r][t_ns]
            rows.append(
                (
                    meas.t_s,
                    lv,
                    lw,
                    step.command.v,
                    step.command.omega,
                    ls,
                    step.debug.state.value,
                    lr,
                    step.debug.region.value,
                )
            )
            replayed_events += [(e.kind.value, e.t_s) for e in step.events]
        cols = list(zip(*rows, strict=True)) if rows else [()] * 9
        t_s = np.array(cols[0], dtype=float)
        logged_events = [(k, _tick_time(t, t_s)) for k, t in events[r]]
        out.append(
            FollowerReplay(
                r,
                t_s,
                *(np.array(c, dtype=float) for c in cols[1:5]),
                tuple(cols[5]),
                tuple(cols[6]),
                tuple(cols[7]),
                tuple(cols[8]),
                _transitions(logged_events, replayed_events, t_s, cols[7], cols[8]),
                tol,
            )
        )
    return out


def _tick_time(t: float, t_s: np.ndarray) -> float:
    """The measurement time of the tick logged at t (s): the log's ns stamp read back as the
    tick's own t_s, so that logged and replayed event times compare exactly."""
    if not len(t_s):
        return t
    i = int(np.argmin(np.abs(t_s - t)))
    return float(t_s[i])
