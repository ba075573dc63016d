"""The docs point at things that exist: repository paths and links in README.md and docs/*.md,
the shipped files the README's commands name, the tests they name (`tests/test_x.py::test_y`),
and every "paper note N" cited in the code, the docs and the tests (docs/paper-notes.md must
have it)."""

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
PAPER_NOTES = ROOT / "docs" / "paper-notes.md"

# Top-level folders whose paths a doc may name; a named path under one of them must exist.
SHIPPED = ("snakeform", "scenarios", "worlds", "docs", "benchmarks", "tools", "tests", "urdf")
# What the benchmarks write, named in the docs also by pattern (`benchmarks/out/<name>.json`):
# their results are committed, but each is rewritten by its benchmark, so none is checked here.
OUTPUT = ("benchmarks/out/",)
# The placeholder file names of the error-message examples (docs/scenarios.md, docs/worlds.md).
PLACEHOLDERS = frozenset({"scenarios/x.yaml", "worlds/x.yaml"})
PATH_RE = re.compile(r"(?<![\w./~-])((?:" + "|".join(SHIPPED) + r")/[\w.*/-]*[\w*/])")
LINK_RE = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FENCE_RE = re.compile(r"^```[^\n]*\n(.*?)^```", re.M | re.S)
NOTE_RE = re.compile(r"paper\s+notes?\s+(\d+(?:\s*(?:-|,|and)\s*\d+)*)", re.I)
NOTE_HEADING_RE = re.compile(r"^#{2,4} (\d+)\. ", re.M)
NOTE_ANCHOR_RE = re.compile(r'<a id="(note-\d+)"></a>')


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _exists(rel: str, base: Path = ROOT) -> bool:
    rel = rel.rstrip("/")
    if any(c in rel for c in "*?["):
        return any(base.glob(rel))
    return (base / rel).exists()


def named_paths(text: str) -> set[str]:
    """Repository paths under SHIPPED named in text (backticked or bare), less output paths."""
    found = set()
    for m in PATH_RE.finditer(text):
        path = m.group(1).rstrip(".")
        if not path.startswith(OUTPUT) and path not in PLACEHOLDERS:
            found.add(path)
    return found


def local_links(text: str) -> set[str]:
    """Markdown link targets that are files of the repository (no URL), without the anchor."""
    out = set()
    for target in LINK_RE.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        out.add(target.split("#", 1)[0])
    return out


def readme_commands() -> list[str]:
    """The shell commands of the README's code blocks: lines starting with `$ ` or `make `."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = []
    for block in FENCE_RE.findall(text):
        for line in block.splitlines():
            line = line.strip()
            if line.startswith("$ "):
                lines.append(line[2:])
            elif line.startswith("make "):
                lines.append(line.split("#", 1)[0].strip())
    return lines


def command_files(command: str) -> set[str]:
    """What a command needs to find: the shipped paths it names, the world it gives to probe
    (as worlds/NAME.yaml) and the targets it gives to make (as Makefile:NAME)."""
    words = shlex.split(command.replace("[", " ").replace("]", " "))
    needed = {w for w in words if w.startswith(tuple(f"{d}/" for d in SHIPPED))}
    needed = {w for w in needed if not w.startswith(OUTPUT)}
    if words[:1] == ["make"]:
        needed |= {f"Makefile:{w}" for w in words[1:] if not w.startswith("-")}
    if "probe" in words:
        rest = [w for w in words[words.index("probe") + 1 :] if not w.startswith("-")]
        if rest and "/" not in rest[0] and not rest[0].endswith(".yaml"):
            needed.add(f"worlds/{rest[0]}.yaml")
    return needed


def _make_targets() -> set[str]:
    text = (ROOT / "Makefile").read_text(encoding="utf-8")
    return set(re.findall(r"^([\w.-]+):", text, re.M))


def cited_notes(text: str) -> set[int]:
    """Every note number of "paper note N", "paper notes N-M", "paper notes N, M" in text."""
    out: set[int] = set()
    for m in NOTE_RE.finditer(text):
        for part in re.split(r"\s*(?:,|and)\s*", m.group(1)):
            lo, _, hi = part.partition("-")
            out.update(range(int(lo), int(hi or lo) + 1))
    return out


def defined_notes() -> set[int]:
    text = PAPER_NOTES.read_text(encoding="utf-8")
    return {int(n) for n in NOTE_HEADING_RE.findall(text)}


@pytest.mark.parametrize("doc", DOCS, ids=_rel)
def test_every_path_a_doc_names_exists(doc):
    text = doc.read_text(encoding="utf-8")
    missing = sorted(p for p in named_paths(text) if not _exists(p))
    assert not missing, f"{_rel(doc)} names paths that do not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=_rel)
def test_every_link_of_a_doc_resolves(doc):
    text = doc.read_text(encoding="utf-8")
    missing = sorted(t for t in local_links(text) if not _exists(t, doc.parent))
    assert not missing, f"{_rel(doc)} links to files that do not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=_rel)
def test_every_link_to_a_paper_note_has_its_anchor(doc):
    anchors = set(NOTE_ANCHOR_RE.findall(PAPER_NOTES.read_text(encoding="utf-8")))
    links = re.findall(r"paper-notes\.md#([\w-]+)", doc.read_text(encoding="utf-8"))
    missing = sorted(set(links) - anchors)
    assert not missing, f"{_rel(doc)} links to anchors paper-notes.md lacks: {missing}"


TEST_REF_RE = re.compile(r"tests/(test_\w+\.py)::(\w+)")


def functions_of(path: Path) -> set[str]:
    """The names of the functions a test module defines."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}


@pytest.mark.parametrize("doc", DOCS, ids=_rel)
def test_every_test_a_doc_names_exists(doc):
    """``tests/test_x.py::test_y``, as docs/reliability.md's "Tested by" lines name them."""
    missing = sorted(
        f"{module}::{name}"
        for module, name in TEST_REF_RE.findall(doc.read_text(encoding="utf-8"))
        if not (ROOT / "tests" / module).exists()
        or name not in functions_of(ROOT / "tests" / module)
    )
    assert not missing, f"{_rel(doc)} names tests that do not exist: {missing}"


def test_the_readme_commands_find_their_files():
    commands = readme_commands()
    assert any(c.startswith("snakeform run scenarios/") for c in commands)
    assert any("probe" in c for c in commands) and any(c.startswith("make ") for c in commands)
    targets = _make_targets()
    missing = []
    for command in commands:
        for need in sorted(command_files(command)):
            if need.startswith("Makefile:"):
                if need.partition(":")[2] not in targets:
                    missing.append((command, need))
            elif not _exists(need):
                missing.append((command, need))
    assert not missing, f"README commands name files that do not exist: {missing}"


def test_every_cited_paper_note_is_in_paper_notes():
    defined = defined_notes()
    assert set(range(1, 18)) <= defined  # the paper's corrections and the experiment's values
    # Notes 1 to 39 run without a gap; from 40 on, each piece of work numbers its notes in blocks of
    # five (40-44, 45-49, ...), each without a gap from its first number (a block given to a
    # helper may start inside the five, as 76-79 does).
    core = {n for n in defined if n < 40}
    assert core == set(range(1, max(core) + 1)), "paper-notes.md skips a number"
    for start in {40 + 5 * ((n - 40) // 5) for n in defined if n >= 40}:
        block = {n for n in defined if start <= n < start + 5}
        assert block == set(range(min(block), max(block) + 1)), f"notes {start}-: a number skipped"
    anchors = {int(a.split("-")[1]) for a in NOTE_ANCHOR_RE.findall(PAPER_NOTES.read_text())}
    assert anchors == defined
    missing = {}
    files = [*(ROOT / "snakeform").rglob("*.py"), *(ROOT / "tests").rglob("*.py"), *DOCS]
    for path in files:
        text = path.read_text(encoding="utf-8")
        absent = cited_notes(text) - defined
        if absent:
            missing[_rel(path)] = sorted(absent)
    assert not missing, f"cited paper notes that docs/paper-notes.md does not have: {missing}"


def test_the_repository_does_not_point_outside_itself():
    """A clone has no shared paper folder and no list of the paper's corrections beside the
    notes: docs/paper-notes.md is the account, in any case of the words."""
    files = [
        p
        for d in ("snakeform", "tests", "docs", "scenarios", "worlds", "tools", "benchmarks")
        for p in (ROOT / d).rglob("*")
        if p.suffix in {".py", ".md", ".yaml"}
    ]
    files.append(ROOT / "README.md")
    # Spelled in pieces so that this file does not match itself.
    pattern = re.compile("shared" + "/paper|" + "err" + "ata", re.IGNORECASE)
    bad = [_rel(p) for p in files if pattern.search(p.read_text("utf-8"))]
    assert not bad, bad


# --- the checkers themselves ------------------------------------------------------------------


def test_the_checkers_see_what_they_should():
    text = (
        "Run `scenarios/nope.yaml` or tools/run_chains.py; output goes to logs/x.mcap and "
        "benchmarks/out/figures.json. See [the notes](paper-notes.md#note-3)."
    )
    assert named_paths(text) == {"scenarios/nope.yaml", "tools/run_chains.py"}
    assert local_links(text) == {"paper-notes.md"}
    assert not _exists("scenarios/nope.yaml") and _exists("tools/run_chains.py")
    assert command_files("snakeform probe two_rooms --at 1 2 3 [--json]") == {
        "worlds/two_rooms.yaml"
    }
    assert command_files("snakeform probe no_such_world --at 1 2 3") == {
        "worlds/no_such_world.yaml"
    }
    assert not _exists("worlds/no_such_world.yaml")
    assert command_files("snakeform run scenarios/corridor.yaml --out logs/a.mcap") == {
        "scenarios/corridor.yaml"
    }
    assert command_files("make demo") == {"Makefile:demo"}
    refs = "`tests/test_docs.py::test_every_test_a_doc_names_exists` and tests/test_x.py::test_y"
    assert TEST_REF_RE.findall(refs) == [
        ("test_docs.py", "test_every_test_a_doc_names_exists"),
        ("test_x.py", "test_y"),
    ]
    assert "test_every_test_a_doc_names_exists" in functions_of(Path(__file__))
    assert cited_notes("paper notes 1-3, paper note 9 and paper notes 10, 12") == {
        1,
        2,
        3,
        9,
        10,
        12,
    }
