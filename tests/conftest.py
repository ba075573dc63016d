"""Shared fixtures: scenarios and worlds built in code, headless and cleaned up by pytest.

``make_scenario(**sections)`` builds a :class:`~snakeform.config.Scenario` through
:func:`snakeform.config.scenario_from_mapping`, so every scenario a test builds is validated
exactly as a YAML file would be. Its defaults: the open world (40 x 40 m, no obstacles), the
kinematic mode, the paper's gains (``controller.preset: paper``; the collision monitor and the
loss-handling fixes stay on, as the top-level ``preset: paper`` would not) and a light lidar
(271 beams over 270 degrees, 4 m range, 10 Hz) that keeps runs cheap on a floor without
obstacles; the camera and
the odometry keep their realistic defaults. Keyword arguments are merged into the mapping,
nested mappings key by key (``sensors={"camera": {...}}`` keeps the light lidar).

``make_world(mapping)`` writes a world mapping (see docs/worlds.md) to a YAML file under the
test's tmp_path and returns its path, for ``make_scenario(world=str(path))``.

``keep_figures(owner, name)`` keeps the matplotlib figures a savefig-like call is given, so a
test can read the curves a plot drew.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest
import yaml

from snakeform.config import Scenario, scenario_from_mapping

LIGHT_LIDAR: dict[str, Any] = {
    "beams": 271,
    "range_max": 4.0,
    "scan_every_tick": False,
    "rate_hz": 10.0,
    "num_threads": 1,
}


def base_mapping() -> dict[str, Any]:
    """A scenario mapping with the fixtures' defaults (the leader drives 10 m along x)."""
    return {
        "name": "test",
        "world": "open",
        "seed": 0,
        "duration_s": 10.0,
        "mode": "kinematic",
        "leader": {"start": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}, "route": [[10.0, 0.0]]},
        "formation": {"followers": 1},
        "controller": {"preset": "paper"},
        "sensors": {"lidar": dict(LIGHT_LIDAR)},
    }


def merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """base updated with extra, nested mappings merged key by key (both left unchanged)."""
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


@pytest.fixture
def make_scenario() -> Callable[..., Scenario]:
    def build(**sections: Any) -> Scenario:
        return scenario_from_mapping(merge(base_mapping(), sections), None)

    return build


@pytest.fixture
def make_world(tmp_path: Path) -> Callable[[Mapping[str, Any]], Path]:
    def write(mapping: Mapping[str, Any]) -> Path:
        name = str(mapping.get("name", "world"))
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(dict(mapping), sort_keys=False))
        return path

    return write


@pytest.fixture
def keep_figures(monkeypatch) -> Callable[[Any, str], list]:
    """keep_figures(owner, name): wrap owner.name, a call whose first argument is a matplotlib
    figure (a savefig, a save_png), so that each figure it is given is kept; the list of
    them, in order."""

    def keep(owner: Any, name: str) -> list:
        drawn: list = []
        original = getattr(owner, name)

        def wrapper(fig, *args, **kwargs):
            drawn.append(fig)
            return original(fig, *args, **kwargs)

        monkeypatch.setattr(owner, name, wrapper)
        return drawn

    return keep
