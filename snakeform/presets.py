"""Scenario presets: named sets of scenario keys, chosen by the top-level ``preset`` key.

A preset fills in keys the scenario does not give; any key the file (or a ``--set`` override)
gives explicitly still wins. ``default`` sets nothing. ``paper`` is the paper's controller taken
literally: no collision monitor (docs/safety.md), none of the departures of ``follower.fixes``
(docs/controller.md), the paper's law (9) in TRACKING, and a loss declared on the first missed
camera frame (the default waits for 3, paper note 60).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from snakeform.errors import InputError, cut

PRESETS: Mapping[str, Mapping[str, Any]] = {
    "default": {},
    "paper": {
        "safety.enabled": False,
        "follower.fixes": [],
        "controller.tracking": "paper",
        "follower.loss_debounce": 1,
    },
}
"""Each preset's dotted scenario keys and their values."""


def _given(data: Mapping[str, Any], dotted: str) -> bool:
    """Whether the mapping sets ``dotted`` itself; a switch in place of a section (``safety:
    off``) sets every key under it."""
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, Mapping):
            return True
        if node.get(part) is None:
            return False
        node = node[part]
    return True


def apply_preset(data: dict[str, Any], src: str) -> None:
    """Pop the scenario mapping's ``preset`` key (default ``default``) and fill in, in place, the
    preset's keys that data does not give. An unknown name raises InputError naming ``preset``."""
    name = data.pop("preset", "default")
    if not isinstance(name, str) or name not in PRESETS:
        known = ", ".join(PRESETS)
        raise InputError(src, "preset", f"unknown preset {cut(name)} (known: {known})")
    for dotted, value in PRESETS[name].items():
        if not _given(data, dotted):
            node = data
            *parents, leaf = dotted.split(".")
            for part in parents:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]
            node[leaf] = list(value) if isinstance(value, list) else value
