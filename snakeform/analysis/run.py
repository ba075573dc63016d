"""A run's log opened as typed objects: its metadata decoded (scenario, run, formation,
parameters, result), its world rebuilt from the log's ``world.yaml``, and its tables read on
demand."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import snakeform.log.metadata as md
from snakeform.agents.params import FollowerParams
from snakeform.analysis.tables import Table, read_tables, select_topics, snakeform_topics
from snakeform.errors import InputError
from snakeform.formation import Formation, chain
from snakeform.inputs import parse_yaml
from snakeform.log.reader import iter_messages, read_summary_info
from snakeform.log.salvage import SALVAGE as md_salvage
from snakeform.log.salvage import LostSpan, lost_spans
from snakeform.log.topics import robot_index, robot_name, robot_of_topic, schema_of
from snakeform.world import WorldSpec, load_world, world_from_mapping

# The Pioneer 3-AT's footprint (length, width, m) when a log has no /robots message to read it
# from; the simulator measures it from the URDF (snakeform.robots.pioneer3at.RobotGeometry).
DEFAULT_FOOTPRINT = (0.508, 0.489)

T = TypeVar("T")


class Run:
    """One run's log, opened for analysis.

    Reading the head is cheap; tables are read on demand (:meth:`tables` reads several topics
    in one pass and caches them, without array columns). Works on a cut file: ``complete`` is
    False, ``result`` is None, and each pass over the messages warns TruncatedMcapWarning.
    InputError for a file that is not MCAP or has no snakeform topic.
    """

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        self.head = read_summary_info(self.path, scan_cut=False)
        self.topics: dict[str, str] = snakeform_topics(self.head)
        self._tables: dict[str, Table] = {}
        self._cache: dict[str, Any] = {}
        self._damaged: dict[LostSpan, None] = {}

    # -- metadata --------------------------------------------------------------------------

    @property
    def complete(self) -> bool:
        return self.head.complete

    @property
    def metadata(self) -> Mapping[str, Mapping[str, str]]:
        return self.head.metadata

    @property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario (SI units, radians): each metadata value parsed from JSON."""
        if "scenario" not in self._cache:
            meta = self.metadata.get(md.SCENARIO, {})
            self._cache["scenario"] = md.scenario_from_metadata(meta, self.path)
        return self._cache["scenario"]

    @property
    def run_record(self) -> md.RunRecord:
        """The ``run`` metadata: seed, versions, mode, control period."""
        return md.run_from_metadata(self.metadata.get(md.RUN, {}))

    @property
    def result(self) -> dict[str, Any] | None:
        """wall_s and sim_s (s) and interrupted (signal number or None); None when the run did
        not finish its log (a cut file)."""
        r = self.metadata.get(md.RESULT)
        return None if r is None else dataclasses.asdict(md.result_from_metadata(r))

    @property
    def lost(self) -> tuple[LostSpan, ...]:
        """The spans whose messages a salvage of this file could not keep (damaged chunks;
        none for a file not salvaged, or salvaged from a cut alone)."""
        try:
            return lost_spans(self.metadata)
        except ValueError as exc:
            raise InputError(self.path, md_salvage, str(exc)) from None

    @property
    def damaged(self) -> tuple[LostSpan, ...]:
        """The spans of the damaged chunks that the tables read so far skipped, in log time
        (this file's own damage, not yet salvaged: :attr:`lost` has a salvage's)."""
        return tuple(sorted(self._damaged, key=lambda span: (span.start_s, span.end_s)))

    @property
    def formation(self) -> Formation:
        """The formation from the ``formation`` metadata; a chain over the robots found in the
        topics when the log has none."""
        if "formation" not in self._cache:
            meta = self.metadata.get(md.FORMATION)
            if meta is not None and meta.get("edges", "").strip():
                f = Formation.from_metadata(meta, str(self.path))
            else:
                ks = sorted(
                    {robot_index(r) for t in self.topics if (r := robot_of_topic(t)) is not None}
                )
                n = (max(ks) + 1) if ks else 1
                f = chain(n - 1)
            self._cache["formation"] = f
        return self._cache["formation"]

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(robot_name(k) for k in range(self.formation.size))

    @property
    def followers(self) -> tuple[str, ...]:
        return self.robots[1:]

    def predecessor(self, robot: str) -> str | None:
        p = self.formation.predecessor[robot_index(robot)]
        return None if p is None else robot_name(p)

    def successors(self, robot: str) -> tuple[str, ...]:
        return tuple(robot_name(k) for k in self.formation.followers_of(robot_index(robot)))

    @property
    def params(self) -> FollowerParams:
        """The scenario's follower :class:`~snakeform.agents.params.FollowerParams` (the
        paper's values, with a warning, when the log has none). Followers may differ from it
        (siblings get their own alpha_d): see :meth:`params_of`."""
        if "params" not in self._cache:
            p = FollowerParams.from_fields(self.scenario.get("controller"))
            if p is None:
                warnings.warn(
                    f"{self.path}: no controller parameters in the metadata; using the paper's",
                    stacklevel=2,
                )
                p = FollowerParams.paper()
            else:
                p = md.checked_params(p, self.path, "metadata.scenario.controller")
            self._cache["params"] = p
        return self._cache["params"]

    def params_of(self, robot: str) -> FollowerParams:
        """The parameters follower ``robot`` ran with: its entry of the ``controllers``
        metadata, else :attr:`params`."""
        key = f"params:{robot}"
        if key not in self._cache:
            meta = self.metadata.get(md.CONTROLLERS, {})
            p = md.controller_from_metadata(meta, robot, self.path)
            self._cache[key] = p if p is not None else self.params
        return self._cache[key]

    @property
    def control_period_s(self) -> float:
        """The control period (s): from the run metadata, else the scenario, else 0.03."""
        period = self.run_record.control_period_s
        if period is not None:
            return period
        timing = self.scenario.get("timing") or {}
        value = timing.get("control_period_s") if isinstance(timing, Mapping) else None
        return float(value) if isinstance(value, int | float) else 0.03

    def attachment(self, name: str) -> bytes | None:
        return self.head.attachment_data.get(name)

    @property
    def world(self) -> WorldSpec | None:
        """The world from the ``world.yaml`` attachment,
        so that a log is self-contained; else from the scenario's world path when that file
        exists; else None."""
        if "world" not in self._cache:
            spec = None
            data = self.attachment("world.yaml")
            if data is not None:
                source = f"{self.path}: world.yaml"
                try:
                    text = data.decode("utf-8")
                except UnicodeDecodeError:
                    raise InputError(source, "", "not UTF-8 text") from None
                spec = world_from_mapping(parse_yaml(text, source), source)
            else:
                ref = self.scenario.get("world")
                if isinstance(ref, str) and Path(ref).is_file():
                    spec = load_world(ref)
            self._cache["world"] = spec
        return self._cache["world"]

    def cached(self, key: Any, make: Callable[[], T]) -> T:
        """The value kept under ``key`` for this run, made by ``make()`` the first time: what
        several readers of one run compute alike (each follower's clearance: the summary and
        its figure), made once."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    # -- tables ----------------------------------------------------------------------------

    def tables(self, topics: Iterable[str]) -> dict[str, Table]:
        """The whole tables of ``topics`` (arrays dropped), read in one pass for those not yet
        cached. A topic the log does not declare gives an empty table of its schema when the
        name tells the schema (``/robot_K/truth``, ...), else InputError."""
        want = list(dict.fromkeys(topics))
        missing = [t for t in want if t not in self._tables and t in self.topics]
        if missing:
            lost: list[LostSpan] = []
            tables = read_tables(self.path, missing, arrays="drop", head=self.head, lost=lost)
            self._tables.update(tables)
            self._damaged.update(dict.fromkeys(lost))
        out = {}
        for t in want:
            if t not in self._tables:
                schema_name = schema_of(t)
                if schema_name is None:
                    select_topics(self.head, [t])  # raises the unknown-topic error
                self._tables[t] = Table.empty(t, schema_name)
            out[t] = self._tables[t]
        return out

    def table(self, topic: str) -> Table:
        return self.tables([topic])[topic]

    def load(self) -> None:
        """Read every topic the report and the metrics need, in one pass."""
        need = [f"/{r}/truth" for r in self.robots]
        for r in self.followers:
            need += [f"/{r}/controller", f"/{r}/detection", f"/{r}/cmd"]
        need.append("/events/typed")
        self.tables(need)

    @property
    def events(self) -> Table:
        return self.table("/events/typed")

    @property
    def footprint(self) -> tuple[float, float]:
        """Robot (length, width), m: the box of robot_0 in the first ``/robots`` message, else
        :data:`DEFAULT_FOOTPRINT`."""
        if "footprint" not in self._cache:
            fp = DEFAULT_FOOTPRINT
            # The first message only: a 100-chain's scene is 0.2 MB a message, and its whole
            # table took seconds to read for one box.
            entities = []
            if "/robots" in self.topics:
                with contextlib.closing(iter_messages(self.path, "/robots")) as messages:
                    first = next(messages, None)
                entities = first.data.get("entities", []) if first is not None else []
            for ent in entities:
                cubes = ent.get("cubes") or []
                if ent.get("id") == "robot_0" and cubes:
                    size = cubes[0].get("size", {})
                    fp = (float(size.get("x", fp[0])), float(size.get("y", fp[1])))
                    break
            self._cache["footprint"] = fp
        return self._cache["footprint"]

    @property
    def end_time_s(self) -> float:
        """The last log time of the truth topics (s), 0 for an empty log."""
        ends = [
            float(t["time_s"][-1])
            for t in self.tables([f"/{r}/truth" for r in self.robots]).values()
            if len(t)
        ]
        return max(ends, default=0.0)

    def tables_end_s(self) -> float:
        """The last log time (s) of the tables read so far, 0 when none has a row."""
        ends = [float(t["time_s"][-1]) for t in self._tables.values() if len(t)]
        return max(ends, default=0.0)


def as_run(run: Run | str | os.PathLike[str]) -> Run:
    """``run`` itself, or the log at that path opened as a :class:`Run`."""
    return run if isinstance(run, Run) else Run(run)
