"""Output paths, checked before any work: writable, not a directory or special file, never
overwritten without ``--force``; default names built from a sanitised name.

Every refusal is an :class:`~snakeform.errors.InputError` naming the flag (or the positional
argument) and the path, so the CLI prints it on one line and exits with status 2.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import os
import re
import stat
import tempfile
import unicodedata
from collections.abc import Iterator, Sequence
from pathlib import Path

from snakeform.errors import InputError, OutputError

MAX_NAME = 100
"""The longest sanitised name used in a default file name."""


def safe_name(name: str, fallback: str = "run") -> str:
    """``name`` as one harmless file-name component: letters, digits, ``.``, ``_`` and ``-``
    only (anything else, ``/`` and NUL included, becomes ``_``), no leading dot, at most
    MAX_NAME characters; ``fallback`` when nothing is left. ``../../evil`` -> ``evil``;
    accented letters lose their accents (``ünïcode run`` -> ``unicode_run``, not ``n_code_run``)."""
    text = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode()
    text = re.sub(r"[^A-Za-z0-9._-]+", "_", text)
    text = re.sub(r"\.{2,}", "_", text).strip("._-")[:MAX_NAME].rstrip("._-")
    return text or fallback


def _reason(exc: OSError) -> str:
    return (exc.strerror or str(exc)).lower()


def _first_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _check_folder(folder: Path, flag: str, path: Path) -> None:
    """``folder`` (or its nearest existing ancestor, where the folder would be made) is a
    directory this process can create files in: probed by creating and removing a file, which
    also catches what permissions do not tell (/proc, a read-only mount)."""
    base = _first_existing(folder)
    if not base.is_dir():
        raise InputError(flag, "", f"cannot write {path}: {base} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=base, prefix=".snakeform-probe-")
    except OSError as exc:
        raise InputError(flag, "", f"cannot write in {base}: {_reason(exc)}") from None
    os.close(fd)
    os.unlink(probe)


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether a and b are one file (the same path, a symbolic or a hard link); False when
    either is missing."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _refuse_inputs(flag: str, path: Path, inputs: Sequence[str | Path], inside: bool) -> None:
    """InputError if path is one of the command's input files (``inside``: or holds one, at
    any depth), which --force must not overwrite either."""
    real = os.path.realpath(path)
    for given in inputs:
        src = os.path.realpath(given)
        if inside and src.startswith(real.rstrip(os.sep) + os.sep):
            raise InputError(flag, "", f"{path} holds the input {given}; write elsewhere")
        if same_file(path, given):  # not the real paths: a hard link to the input is it too
            raise InputError(flag, "", f"{path} is the input {given}; write elsewhere")


def check_output_file(
    path: str | Path,
    flag: str,
    force: bool,
    suffix: str | None = None,
    inputs: Sequence[str | Path] = (),
) -> Path:
    """Check a file the command will write: ``suffix`` (e.g. ``.mcap``), its folder writable,
    the path not a directory or special file, not one of the command's ``inputs``, and not an
    existing file unless ``force``."""
    path = Path(path)
    if "\x00" in str(path):
        raise InputError(flag, "", "a path cannot contain a NUL byte")
    if suffix is not None and path.suffix != suffix:
        raise InputError(flag, "", f"must end in {suffix}, got {path}")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError(flag, "", f"cannot write {path}: {_reason(exc)}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise InputError(flag, "", f"{path} is a directory")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(flag, "", f"{path} is a special file, not a regular one")
        _refuse_inputs(flag, path, inputs, inside=False)
        if not force:
            raise InputError(flag, "", f"{path} exists; pass --force to overwrite it")
    elif os.path.islink(path):
        if not force:
            target = os.readlink(path)
            why = f"{path} is a link to a missing file ({target}); pass --force to write there"
            raise InputError(flag, "", why)
        _check_folder(_link_target(path).parent, flag, path)  # where the write will go
    _check_folder(path.parent if str(path.parent) else Path("."), flag, path)
    return path


def _link_target(path: Path) -> Path:
    """Where a symbolic link points (relative to its own folder)."""
    return path.parent / os.readlink(path)


def check_output_dir(
    path: str | Path,
    flag: str,
    force: bool,
    inputs: Sequence[str | Path] = (),
    names: Sequence[str] = (),
) -> Path:
    """Check a folder the command will write files into: not a file, creatable or writable,
    not holding one of the command's ``inputs`` (nor a link to one, which a write would go
    through), no directory or special file where it writes a file (``names``: the names, or
    glob patterns, of the files it writes), and not a folder that already holds files unless
    ``force``."""
    path = Path(path)
    if "\x00" in str(path):
        raise InputError(flag, "", "a path cannot contain a NUL byte")
    _refuse_inputs(flag, path, inputs, inside=True)
    if os.path.lexists(path) and not path.is_dir():
        raise InputError(flag, "", f"{path} exists and is not a directory")
    if path.is_dir():
        try:
            entries = list(os.scandir(path))
        except OSError as exc:
            raise InputError(flag, "", f"cannot read {path}: {_reason(exc)}") from None
        _refuse_entries(flag, path, entries, inputs, names)
        if entries and not force:
            raise InputError(
                flag, "", f"{path} already holds files; pass --force to overwrite them"
            )
    _check_folder(path, flag, path)
    return path


def _refuse_entries(
    flag: str,
    folder: Path,
    entries: Sequence[os.DirEntry],
    inputs: Sequence[str | Path],
    names: Sequence[str],
) -> None:
    """InputError for an entry of the folder that is one of the inputs (a symbolic or a hard
    link to it: --force would write through it into the input), or that is not a regular file
    where the command writes one of ``names``."""
    for entry in entries:
        here = folder / entry.name
        for given in inputs:
            if same_file(here, given):
                raise InputError(
                    flag, "", f"{here} is the input {given} (a link to it); write elsewhere"
                )
        if any(fnmatch.fnmatchcase(entry.name, name) for name in names):
            try:
                st = os.stat(here)
            except OSError:  # a dangling link: the write makes its target
                continue
            if not stat.S_ISREG(st.st_mode):
                kind = "a directory" if stat.S_ISDIR(st.st_mode) else "a special file"
                raise InputError(
                    flag, "", f"{here} is {kind}, where the command writes a file; remove it"
                )


def make_parent(path: Path, flag: str) -> list[Path]:
    """Create the folder of ``path`` (checked before), and of its target for a dangling link
    (written through), as a one-line error if that fails. Returns the folders it made,
    deepest first: for :func:`remove_empty`, when the command fails before writing there."""
    folders = [path.parent]
    if os.path.islink(path) and not path.exists():  # a dangling link: written through
        folders.append(_link_target(path).parent)
    made: list[Path] = []
    for folder in folders:
        made += [f for f in (folder, *folder.parents) if not os.path.lexists(f)]
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(flag, "", f"cannot create {folder}: {_reason(exc)}") from None
    return made


def remove_empty(folders: Sequence[Path]) -> None:
    """Remove each of folders (deepest first) that is still empty."""
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()


def _entries(folder: Path) -> set[Path]:
    return set(folder.rglob("*")) if folder.is_dir() else set()


@contextlib.contextmanager
def output_dir(out: Path) -> Iterator[Path]:
    """``out`` made (parents too) for the block. When the block raises (a failure, or a signal
    the command turned into an exception), what it added goes again: its new files and
    folders, and ``out`` itself if this made it. So a command that stops leaves no half
    written file (a parquet file without its footer, some of a report's figures); files that
    were there before, which --force let it overwrite, are not restored."""
    made = not out.exists()
    before = _entries(out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        yield out
    except BaseException:
        added = _entries(out) - before
        for path in sorted(added, key=lambda p: len(p.parts), reverse=True):  # deepest first
            with contextlib.suppress(OSError):
                path.rmdir() if path.is_dir() and not path.is_symlink() else path.unlink()
        if made:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise


# The errors of a write that found no room or no right to write: what a full disk gives.
WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})


@contextlib.contextmanager
def writing_to(path: Path) -> Iterator[None]:
    """A failed write inside the block that names no file (a full disk under a library's
    writer: parquet's, a figure's) as an OutputError naming ``path``, the command's output."""
    try:
        yield
    except OSError as exc:
        if exc.filename is not None or exc.errno not in WRITE_ERRNOS:
            raise
        raise OutputError(path, OSError(exc.errno, os.strerror(exc.errno)), None) from None


def default_log_path(folder: Path, name: str, seed: int) -> Path:
    """``folder/<safe name>-<seed>.mcap``, kept inside ``folder``."""
    return folder / f"{safe_name(name, 'scenario')}-{seed}.mcap"
