"""The package's shape: small modules, no import circles, and docstrings whose cross-references
resolve.

Every import statement in snakeform/ counts, wherever it stands: at the top, inside a function
(a lazy import) or under ``if TYPE_CHECKING``. ``from snakeform.a import b`` is an edge to the
submodule snakeform.a.b when that file exists, and to snakeform.a otherwise.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import networkx as nx

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "snakeform"
MAX_LINES = 500


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(name: str, known: dict[str, Path]) -> str | None:
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> nx.DiGraph:
    known = modules()
    g = nx.DiGraph()
    g.add_nodes_from(known)
    for mod, path in known.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
                ]
            for t in targets:
                if t.split(".")[0] != "snakeform":
                    continue
                target = _resolve(t, known)
                if target is not None and target != mod:
                    g.add_edge(mod, target)
    return g


def test_no_module_over_the_line_limit():
    # the package's modules, and the scripts beside it (benchmarks, tools) too
    files = [
        *modules().values(),
        *(REPO / "benchmarks").glob("*.py"),
        *(REPO / "tools").glob("*.py"),
    ]
    lines = {str(p.relative_to(REPO)): len(p.read_text().splitlines()) for p in files}
    assert len(lines) > 100
    assert {m: n for m, n in lines.items() if n > MAX_LINES} == {}


def test_no_import_circles():
    cycles = list(nx.simple_cycles(import_graph()))
    assert cycles == []


def test_the_graph_sees_imports():
    # The check is only worth its silence if it finds the edges, the lazy ones included: the run
    # command reaches the controllers, and they reach the shared types.
    g = import_graph()
    assert nx.has_path(g, "snakeform.commands.run", "snakeform.agents.follower")
    assert g.has_edge("snakeform.agents.tracking", "snakeform.types")


XREF = re.compile(r":(?:mod|func|class|meth|data|attr):`~?(snakeform(?:\.\w+)+)`")


def _resolves(name: str) -> bool:
    """Whether the dotted name is a module, or an attribute path from the longest module."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_every_cross_reference_in_a_docstring_resolves():
    """``:mod:`snakeform.x``` and the like name a module or object that exists (docstrings once
    named snakeform.runlog and snakeform.replay, moved long before)."""
    missing = sorted(
        f"{module}: {name}"
        for module, path in modules().items()
        for name in XREF.findall(path.read_text(encoding="utf-8"))
        if not _resolves(name)
    )
    assert not missing, missing
    assert _resolves("snakeform.log.runlog.RunLog.open") and not _resolves("snakeform.runlog")
