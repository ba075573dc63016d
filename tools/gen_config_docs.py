"""Regenerate the key reference of docs/scenarios.md from the configuration dataclasses.

Every section's keys, YAML names (angles as ``<name>_deg``) and defaults come from the frozen
dataclasses that consume them, so the reference cannot drift from the code; tests/test_config.py
checks that the file is current. Run: python tools/gen_config_docs.py [--check]
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path

from snakeform.agents.follower_config import FIXES, FollowerConfig
from snakeform.agents.params import FollowerParams
from snakeform.agents.recovery import policy_names
from snakeform.config import SECTIONS, RunLength
from snakeform.presets import PRESETS
from snakeform.ranges import describe
from snakeform.scenario_checks import SPAWN_MODES
from snakeform.sections import angle_fields

DOC = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"
BEGIN = "<!-- BEGIN GENERATED KEY REFERENCE (tools/gen_config_docs.py) -->"
END = "<!-- END GENERATED KEY REFERENCE -->"


# What a field left out (None) means, where the code fills it in.
NONE_MEANS = {
    ("timing", "physics_substeps"): "8 (with no physics_dt_s)",
    ("timing", "physics_dt_s"): "none (control_period_s / physics_substeps)",
    ("formation", "edges"): "none (a chain of `followers`)",
    ("formation", "spawn_path"): "none (the route, extended backwards)",
}


# The string fields whose values a check outside the field's type holds to a list.
CHOICES = {
    ("formation", "spawn"): ", ".join(SPAWN_MODES),
    ("follower", "fixes"): "a list of: " + ", ".join(FIXES),
}


def _default(prefix: str, cls, f: dataclasses.Field, angle: bool) -> str:
    if cls is FollowerParams:
        value = getattr(FollowerParams.paper(), f.name)
    elif f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if angle and isinstance(value, float) and math.isfinite(value):
        value = round(math.degrees(value), 6)
    if value is None:
        return NONE_MEANS.get((prefix, f.name), "none")
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple) and all(isinstance(v, str) for v in value):
        return f"[{', '.join(value)}]"
    if isinstance(value, float):
        return f"{value:.6g}"
    return repr(value) if not isinstance(value, str) else value


def _accepted(hint, scale: float) -> str:
    """The declared range of a field (snakeform.ranges), or its element's for a list."""
    while typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = [a for a in typing.get_args(hint) if a is not type(None)][0]
    if typing.get_origin(hint) is tuple:
        inner = _accepted(typing.get_args(hint)[0], scale)
        return f"list; each {inner}" if inner else "list"
    if typing.get_origin(hint) is typing.Literal:
        return ", ".join(map(str, typing.get_args(hint)))
    if hint is bool:
        return "true, false"
    text = describe(getattr(hint, "__metadata__", ()), scale)
    return text.replace("in ", "", 1) if text.startswith("in ") else text


def _top_level() -> list[str]:
    """The top-level keys that are no section: their defaults and accepted values."""
    hints = typing.get_type_hints(RunLength, include_extras=True)
    policies = ", ".join(policy_names())
    rows = [
        ("name", "the file name without .yaml", "a non-empty string"),
        ("world", "required", "a world file, or a shipped world's name (`two_rooms`)"),
        ("seed", RunLength(duration_s=1.0).seed, _accepted(hints["seed"], 1.0)),
        ("duration_s", "required", _accepted(hints["duration_s"], 1.0)),
        ("mode", "dynamic", "dynamic, kinematic"),
        ("recovery", FollowerConfig().recovery, policies),
        ("allow_unsafe_params", "false", "true, false"),
        ("preset", "default", ", ".join(PRESETS)),
    ]
    lines = ["### Top level", "", "| key | default | accepted |", "|---|---|---|"]
    lines += [f"| `{k}` | {d} | {a} |" for k, d, a in rows]
    return lines + [""]


def reference() -> str:
    lines = [BEGIN, "", *_top_level()]
    lines += ["### `preset` (top level)", "", "| preset | sets |", "|---|---|"]
    for name, keys in PRESETS.items():
        sets = ", ".join(f"`{k}: {v!r}`".replace("'", "") for k, v in keys.items()) or "nothing"
        lines.append(f"| `{name}`{' (default)' if name == 'default' else ''} | {sets} |")
    lines.append("")
    for prefix, cls in SECTIONS:
        angles = angle_fields(cls)
        note = " (defaults: `preset: paper`)" if cls is FollowerParams else ""
        lines += [f"### `{prefix}`{note}", "", "| key | default | accepted |", "|---|---|---|"]
        hints = typing.get_type_hints(cls, include_extras=True)
        if cls is FollowerParams:
            # The values the other keys start from (presets.py's are the top-level `preset`).
            lines.append("| `preset` | paper | paper |")
            # Read into FollowerConfig.tracking; the scenario sets it beside the paper's gains.
            lines.append(f"| `tracking` | {FollowerConfig().tracking} | paper, trail |")
        for f in dataclasses.fields(cls):
            if prefix == "leader" and f.name in ("start", "route"):
                continue
            if cls is FollowerConfig and f.name in ("tracking", "recovery"):
                continue  # set as controller.tracking and the top-level recovery
            angle = f.name in angles
            key = f"{f.name}_deg" if angle else f.name
            accepted = CHOICES.get((prefix, f.name)) or _accepted(
                hints[f.name], math.degrees(1.0) if angle else 1.0
            )
            lines.append(f"| `{key}` | {_default(prefix, cls, f, angle)} | {accepted} |")
        lines.append("")
    lines.append(END)
    return "\n".join(lines)


def render(text: str) -> str:
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    return head + reference() + tail


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--check",
        action="store_true",
        help="only say whether the reference is current (exit 1 if not)",
    )
    args = p.parse_args(argv)
    text = DOC.read_text()
    if args.check:
        current = render(text) == text
        print(f"{DOC}: {'current' if current else 'out of date: run tools/gen_config_docs.py'}")
        return 0 if current else 1
    DOC.write_text(render(text))
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
