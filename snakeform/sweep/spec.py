"""The sweep file: validation into a :class:`Sweep`, its expansion into :class:`RunSpec` runs
and their stable run ids (the format is in :mod:`snakeform.sweep`)."""

from __future__ import annotations

import hashlib
import itertools
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import orjson
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from tqdm import tqdm

from snakeform.config import Scenario, scenario_from_mapping
from snakeform.errors import InputError
from snakeform.input_errors import validation_error
from snakeform.inputs import (
    check_kind,
    named_path,
    parse_yaml,
    read_text,
    read_yaml,
    require_mapping,
)
from snakeform.ranges import INT_MAX, Seconds
from snakeform.world.load import resolve_world

FOLLOWERS_AXIS = "formation.followers"
# The runs fill the cores, so each simulation casts its lidar rays on one thread (the scans do
# not depend on the thread count); a sweep's overrides or grid may set it otherwise.
LIDAR_THREADS = "sensors.lidar.num_threads"
MAX_SEEDS = 100_000
# A grid's combinations are each loaded before the sweep starts (about 6 ms each: 10^4 take a
# minute), and its runs are each held in memory (about 0.5 kB): a grid of 10^6 combinations
# checked for an hour in silence, and 10^8 runs would have needed 46 GB.
MAX_COMBINATIONS = 10_000
MAX_RUNS = 1_000_000


class _SweepFile(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)

    name: str | None = None
    base: str
    duration_s: Seconds | None = None
    seeds: Annotated[int, Field(ge=1, le=MAX_SEEDS)]
    seed_base: Annotated[int, Field(ge=0, le=INT_MAX - MAX_SEEDS)] = 0
    window_s: Seconds = 5.0
    overrides: dict[str, Any] = {}
    grid: dict[str, list[Any] | dict[str, dict[str, Any]]]


@dataclass(frozen=True, slots=True)
class Sweep:
    """A validated sweep file.

    path: the sweep file; base: the base scenario (absolute); base_text: its text, read once
    (every run uses this text, so editing the file during a sweep changes nothing);
    base_sha: the SHA-256 of that text; duration_s (s): the duration override or None; seeds:
    the seeds of every combination; window_s (s): the cascade window; overrides: fixed dotted
    overrides, in file order; axes: (dotted path, values) in file order.
    """

    path: Path
    name: str
    base: Path
    base_text: str
    base_sha: str
    duration_s: float | None
    seeds: tuple[int, ...]
    window_s: float
    overrides: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    variants: tuple[tuple[str, tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]], ...] = ()

    @property
    def seed_base(self) -> int:
        """The first seed: it also seeds the statistics' resampling."""
        return self.seeds[0]

    def variant(self, axis: str, name: Any) -> tuple[tuple[str, Any], ...] | None:
        """The dotted overrides of variant ``name`` of the named axis ``axis`` (None when
        ``axis`` is a dotted path)."""
        for a, options in self.variants:
            if a == axis:
                return dict(options)[name]
        return None

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(a for a, _ in self.axes)

    @property
    def combinations(self) -> int:
        return math.prod(len(v) for _, v in self.axes)

    @property
    def size(self) -> int:
        return self.combinations * len(self.seeds)


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a sweep (picklable; crosses process and node boundaries).

    scenario: the base scenario's path (it names the scenario in errors; the world file is found
    relative to it); scenario_text: the base scenario's YAML text, as read when the sweep was
    loaded; overrides: every dotted override of this run (fixed
    ones, the axis values, the seed and the duration), in application order; axes: the axis
    values, for the row; seed; duration_s (s) or None for the scenario's; window_s (s): the
    cascade window; log_path: where to write the MCAP log (None: a temporary file);
    keep_log: keep the log after computing the metrics (otherwise it is deleted, and written
    without the scans); scan_rate_hz: the scans' rate in a kept log (Hz; None: every scan).
    """

    run_id: str
    scenario: str
    scenario_text: str
    overrides: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, Any], ...]
    seed: int
    duration_s: float | None
    window_s: float = 5.0
    log_path: str | None = None
    keep_log: bool = False
    scan_rate_hz: float | None = None


def _json(value: Any) -> bytes:
    try:
        return orjson.dumps(value, option=orjson.OPT_SORT_KEYS | orjson.OPT_NON_STR_KEYS)
    except TypeError as e:
        raise ValueError(f"not a plain YAML value: {e}") from None


def _overlap(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _concerns(dotted: str, field: str) -> bool:
    """Whether an error on ``field`` is about what ``dotted`` sets (an item of its list too)."""
    return _overlap(dotted, field) or field.startswith(dotted + "[")


_DOTTED = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def _variants(
    path: Path, axis: str, values: dict[str, dict[str, Any]], duration_s: float | None
) -> tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]:
    """A named axis: ``{variant name: {dotted path: value}}``, e.g. a ``policy`` axis whose
    ``trail`` variant sets both ``recovery`` and ``controller.tracking``; duration_s: the
    sweep's own (s), which a variant may not set too."""
    where = f"grid.{axis}"
    if "." in axis or not _DOTTED.fullmatch(axis):
        raise InputError(path, where, "a named axis (a mapping of variants) needs a plain name")
    if not values:
        raise InputError(path, where, "has no values")
    out = []
    for name, sets in values.items():
        if not isinstance(sets, dict) or not sets:
            raise InputError(path, f"{where}.{name}", "must map dotted paths to values")
        for dotted, value in sets.items():
            if not _DOTTED.fullmatch(dotted):
                raise InputError(path, f"{where}.{name}.{dotted}", "must be a dotted path")
            if dotted == "seed":
                raise InputError(path, f"{where}.{name}.{dotted}", "is set by the sweep")
            if dotted == "duration_s" and duration_s is not None:
                why = "duration_s is set by the sweep's `duration_s`"
                raise InputError(path, f"{where}.{name}.{dotted}", why)
            try:
                _json(value)
            except ValueError as e:
                raise InputError(path, f"{where}.{name}.{dotted}", str(e)) from None
        out.append((name, tuple(sets.items())))
    return tuple(out)


def load_sweep(path: str | Path, check: bool = True, progress: bool = False) -> Sweep:
    """Read and validate a sweep file; with ``check``, also load every combination's scenario
    (``progress``: with a bar on stderr for a grid of CHECK_BAR_FROM combinations or more).

    Raises InputError(sweep file, field, reason) for a missing or unknown key, seeds < 1, an
    empty grid or axis, a duplicate value, an overlapping or reserved axis, a missing base, or a
    combination that makes the scenario invalid (an unknown dotted path included).
    """
    path = Path(path)
    data = require_mapping(read_yaml(path), path, "a sweep")
    check_kind(data, path, "sweep")
    try:
        f = _SweepFile.model_validate(data)
    except ValidationError as e:
        raise validation_error(path, e, _SweepFile) from None
    base = named_path(f.base, path, "base", lambda text: path.parent / text)
    try:
        base_text = read_text(base, missing="scenario file not found")
    except InputError as exc:
        raise InputError(path, "base", f"{f.base}: {exc.reason} ({base})") from None
    if not f.grid:
        raise InputError(path, "grid", "is empty: give at least one dotted path with values")
    axes: list[tuple[str, tuple[Any, ...]]] = []
    variants: list[tuple[str, tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]]] = []
    set_paths: list[tuple[str, str]] = []  # (dotted path a grid axis sets, its axis)
    for axis, values in f.grid.items():
        where = f"grid.{axis}"
        if isinstance(values, dict):
            options = _variants(path, axis, values, f.duration_s)
            variants.append((axis, options))
            paths = sorted({k for _, o in options for k, _ in o})
            values = list(values)
        else:
            if not _DOTTED.fullmatch(axis):
                raise InputError(path, where, "must be a dotted path such as sensors.camera.noise")
            paths = [axis]
        if axis == "seed":
            raise InputError(path, where, "the seeds come from `seeds` (and `seed_base`)")
        if axis == "duration_s" and f.duration_s is not None:
            raise InputError(path, where, "duration_s is set by the sweep's `duration_s`")
        if not values:
            raise InputError(path, where, "has no values")
        try:
            keys = [_json(v) for v in values]
        except ValueError as e:
            raise InputError(path, where, str(e)) from None
        # a value given twice, or 0 and 0.0, 1 and true: two run ids, one cell once read back
        for i, (v, k) in enumerate(zip(values, keys, strict=True)):
            twin = next((j for j in range(i) if keys[j] == k or values[j] == v), None)
            if twin is not None:
                equal = "" if keys[twin] == k else f" (equal to {values[twin]!r})"
                raise InputError(path, where, f"duplicate value {v!r}{equal}")
        for p in paths:
            for q, other in set_paths:
                if _overlap(p, q):
                    raise InputError(path, where, f"overlaps grid.{other}")
            for fixed in f.overrides:
                if _overlap(p, fixed):
                    raise InputError(path, where, f"overlaps overrides.{fixed}")
        set_paths.extend((p, axis) for p in paths)
        axes.append((axis, tuple(values)))
    if f.name is not None and not f.name.strip():  # it was the file's name, or ' ' as given
        raise InputError(path, "name", "is blank: give a name, or leave name out for the file's")
    for fixed, value in f.overrides.items():
        if fixed == "seed":
            raise InputError(path, f"overrides.{fixed}", "the seeds come from `seeds`")
        if fixed == "duration_s" and f.duration_s is not None:  # one of the two would be lost
            raise InputError(
                path, f"overrides.{fixed}", "duration_s is set by the sweep's `duration_s`"
            )
        try:
            _json(value)
        except ValueError as e:
            raise InputError(path, f"overrides.{fixed}", str(e)) from None
    sweep = Sweep(
        path=path,
        name=path.stem if f.name is None else f.name,
        base=base,
        base_text=base_text,
        base_sha=hashlib.sha256(base_text.encode()).hexdigest(),
        duration_s=f.duration_s,
        seeds=tuple(range(f.seed_base, f.seed_base + f.seeds)),
        window_s=f.window_s,
        overrides=tuple(f.overrides.items()),
        axes=tuple(axes),
        variants=tuple(variants),
    )
    if sweep.combinations > MAX_COMBINATIONS:
        sizes = " x ".join(str(len(v)) for _, v in sweep.axes)
        raise InputError(
            path,
            "grid",
            f"has {sweep.combinations} combinations ({sizes}); at most {MAX_COMBINATIONS} are "
            "supported",
        )
    if sweep.size > MAX_RUNS:
        raise InputError(
            path,
            "seeds",
            f"{f.seeds} seeds x {sweep.combinations} combinations make {sweep.size} runs; "
            f"at most {MAX_RUNS} are supported",
        )
    if check:
        check_sweep(sweep, progress)
    return sweep


def _combos(sweep: Sweep) -> Iterator[tuple[tuple[str, Any], ...]]:
    names = sweep.axis_names
    for values in itertools.product(*(v for _, v in sweep.axes)):
        yield tuple(zip(names, values, strict=True))


def _overrides(sweep: Sweep, combo: Sequence[tuple[str, Any]], seed: int):
    out = list(sweep.overrides)
    for axis, value in combo:
        sets = sweep.variant(axis, value)
        out.extend(sets if sets is not None else [(axis, value)])
    keys = {k for k, _ in out}
    if FOLLOWERS_AXIS in keys and "formation.edges" not in keys:
        out.append(("formation.edges", None))
    edges = dict(out).get("formation.edges")
    if isinstance(edges, list) and FOLLOWERS_AXIS not in keys:  # a tree's size is its edges'
        out.append((FOLLOWERS_AXIS, len(edges)))
    if not any(_overlap(k, LIDAR_THREADS) for k in keys):
        out.append((LIDAR_THREADS, 1))
    if sweep.duration_s is not None:
        out.append(("duration_s", sweep.duration_s))
    out.append(("seed", seed))
    return tuple(out)


def scenario_of(path: str, text: str, overrides: Sequence[tuple[str, Any]]) -> Scenario:
    """The scenario from its YAML text, as if read from path, with the overrides applied."""
    data = require_mapping(parse_yaml(text, path), path, "a scenario")
    return scenario_from_mapping(data, Path(path), dict(overrides))


CHECK_BAR_FROM = 200  # combinations: about a second of checks (5 ms each)


def check_sweep(sweep: Sweep, progress: bool = False) -> None:
    """Load every combination's scenario (with the first seed) and turn any InputError into one
    naming the sweep file and the axis at fault (or the whole combination); ``progress``: as
    for :func:`load_sweep`."""
    _check_tree_base(sweep)
    total = sweep.combinations
    with tqdm(
        _combos(sweep),
        total=total,
        unit="combination",
        desc=f"{sweep.name}: checking the grid",
        disable=not progress or total < CHECK_BAR_FROM,
        leave=False,
        dynamic_ncols=True,
    ) as bar:
        for combo in bar:
            _check_combination(sweep, combo)


def _check_tree_base(sweep: Sweep) -> None:
    """A sweep that sets formation.followers, and not formation.edges, runs chains of that
    length: over a base scenario whose edges give a tree that is not what it reads as, and is
    refused (as ``snakeform run --followers`` refuses it), naming where the count is set."""
    base = parse_yaml(sweep.base_text, sweep.base)
    formation = base.get("formation") if isinstance(base, dict) else None
    if not (isinstance(formation, dict) and formation.get("edges")):
        return
    sets = [(f"overrides.{k}", k) for k, _ in sweep.overrides]
    for axis, values in sweep.axes:
        for value in values:
            sets += [(f"grid.{axis}", k) for k, _ in sweep.variant(axis, value) or ((axis, 0),)]
    if any(k == "formation.edges" for _, k in sets):
        return
    for where, k in sets:
        if k == FOLLOWERS_AXIS:
            raise InputError(
                sweep.path,
                where,
                "sets a chain's length, and the base scenario's formation.edges give a tree: "
                "add formation.edges: null to the overrides to sweep chains",
            )


def _check_combination(sweep: Sweep, combo: tuple[tuple[str, Any], ...]) -> None:
    """check_sweep's check of one combination ((axis, value) pairs)."""
    try:
        scenario_of(str(sweep.base), sweep.base_text, _overrides(sweep, combo, sweep.seeds[0]))
    except InputError as e:
        # A fault of the whole section (the parameters' conditions) that two axes set: theirs.
        both = [(a, v) for a, v in combo if not sweep.variant(a, v) and _concerns(a, e.field)]
        if len(both) > 1 and e.field:
            desc = ", ".join(f"{a}={v!r}" for a, v in both)
            why = f"the combination {desc} is refused: {e.field}: {e.reason}"
            raise InputError(sweep.path, "grid", why) from None
        for axis, value in combo:
            for dotted, v in sweep.variant(axis, value) or ():
                if _concerns(dotted, e.field):
                    raise InputError(
                        sweep.path, f"grid.{axis}.{value}.{dotted}", f"{v!r}: {e.reason}"
                    ) from None
            if _concerns(axis, e.field):
                unknown = e.reason.startswith("unknown key")
                reason = f"not in the scenario: {e.reason}" if unknown else e.reason
                if not unknown and f"got {value!r}" not in reason:
                    reason = f"{value!r}: {reason}"
                raise InputError(sweep.path, f"grid.{axis}", reason) from None
        for fixed, value in sweep.overrides:
            if _concerns(fixed, e.field):
                raise InputError(
                    sweep.path, f"overrides.{fixed}", f"{value!r}: {e.reason}"
                ) from None
        if _base_fault(sweep, e):
            raise InputError(sweep.path, "base", str(e)) from None
        desc = ", ".join(f"{a}={v!r}" for a, v in combo)
        raise InputError(
            sweep.path, "grid", f"the combination {desc} makes an invalid scenario: {e}"
        ) from None


def _base_fault(sweep: Sweep, e: InputError) -> bool:
    """Whether the base scenario with the sweep's own settings alone (no axis) fails as e
    does: a fault of the base, not of the combination that met it first."""
    try:
        scenario_of(str(sweep.base), sweep.base_text, _overrides(sweep, (), sweep.seeds[0]))
    except InputError as again:
        return (again.source, again.field, again.reason) == (e.source, e.field, e.reason)
    return False


def _short(value: Any) -> str:
    if isinstance(value, bool | int | float | str) or value is None:
        text = str(value)
    else:
        text = hashlib.sha1(_json(value)).hexdigest()[:6]
    text = re.sub(r"[^A-Za-z0-9.+-]+", "-", text).strip("-")
    return text[:24] or "x"


class WorldHashes:
    """The SHA-256 of the world file each combination of a sweep loads: the base scenario's
    world, or the one the sweep sets; each file read once."""

    def __init__(self, sweep: Sweep) -> None:
        self.sweep = sweep
        base = parse_yaml(sweep.base_text, sweep.base)
        self._base = base.get("world") if isinstance(base, dict) else None
        self._seen: dict[Path, str] = {}

    def of(self, combo: Sequence[tuple[str, Any]]) -> str:
        """The combination's world's hash; "" when it cannot be read (its runs fail, saying
        why)."""
        sweep = self.sweep
        ref = dict(_overrides(sweep, combo, 0)).get("world", self._base)
        if not isinstance(ref, str):
            return ""
        try:
            path = named_path(
                ref, sweep.base, "world", lambda t: resolve_world(t, sweep.base.parent, sweep.base)
            )
            if path not in self._seen:
                self._seen[path] = hashlib.sha256(path.read_bytes()).hexdigest()
        except (InputError, OSError):
            return ""
        return self._seen[path]


def run_id_for(sweep: Sweep, combo: Sequence[tuple[str, Any]], seed: int, world: str) -> str:
    """A stable id: readable axis values and seed, then a hash of everything defining the run:
    the base scenario's name and text, the world file's text (``world``: its SHA-256,
    :class:`WorldHashes`), the overrides, the duration, the axis values and the seed."""
    key = {
        "base": sweep.base.name,
        "base_sha": sweep.base_sha,
        "world_sha": world,
        "duration_s": sweep.duration_s,
        "overrides": [[k, v] for k, v in sweep.overrides],
        "axes": [[k, v] for k, v in combo],
        "seed": seed,
    }
    named = [[k, v, list(map(list, sets))] for k, v in combo if (sets := sweep.variant(k, v))]
    if named:  # only then, so the ids of sweeps without named axes stay as they were
        key["variants"] = named
    digest = hashlib.sha1(_json(key)).hexdigest()[:10]
    readable = "_".join(f"{a.rsplit('.', 1)[-1]}={_short(v)}" for a, v in combo)
    return f"{readable}_seed={seed}_{digest}"


def expand(sweep: Sweep) -> list[RunSpec]:
    """Every run of the sweep, in grid order (last axis fastest, then seeds fastest of all)."""
    out = []
    worlds = WorldHashes(sweep)
    for combo in _combos(sweep):
        world = worlds.of(combo)
        for seed in sweep.seeds:
            out.append(
                RunSpec(
                    run_id=run_id_for(sweep, combo, seed, world),
                    scenario=str(sweep.base),
                    scenario_text=sweep.base_text,
                    overrides=_overrides(sweep, combo, seed),
                    axes=combo,
                    seed=seed,
                    duration_s=sweep.duration_s,
                    window_s=sweep.window_s,
                )
            )
    return out
