"""Checks of output paths before a command does its work: a bad -o fails at once, in one line,
instead of after minutes of work or halfway through writing several files."""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Iterable
from pathlib import Path

from mocap.artifacts import write_atomic
from mocap.errors import ConfigError


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute().parent
    while not p.exists():
        p = p.parent
    return p


def writable_folder(folder: Path, what: Path) -> None:
    """Raise ConfigError (naming `what`) unless `folder` is a folder a file can be created in."""
    if not folder.is_dir():
        raise ConfigError(f"{what}: {folder} is not a folder")
    # Tried, not asked: permission bits do not tell for root, read-only mounts or /proc.
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".skulk-", suffix=".try"):
            pass
    except OSError as exc:
        raise ConfigError(f"{what}: cannot write in {folder} ({exc.strerror or exc})") from None


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether paths `a` and `b` name one file (through links, `..` or another spelling; for a
    path that does not exist yet: the same absolute path once links are followed)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return Path(a).resolve() == Path(b).resolve()


def output_file(
    path: str | os.PathLike | None,
    suffix: str | None = None,
    inputs: Iterable[str | os.PathLike | None] = (),
) -> None:
    """Raise ConfigError unless a file can be written at `path` (None: nothing to check), named
    with `suffix` (".npz", ".png", ...) when given, and not one of the command's `inputs` (None
    entries are skipped); missing parent folders are fine when they can be made."""
    if path is None:
        return
    p = Path(path)
    _writable_name(p, suffix, inputs)
    writable_folder(_existing_ancestor(p), p)


def _writable_name(p: Path, suffix: str | None, inputs: Iterable) -> None:
    """output_file's checks of the file itself (its folder aside)."""
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, expected a file name")
    if suffix is not None and p.suffix.lower() != suffix:
        raise ConfigError(f"{p}: expected a {suffix} file name")
    for source in inputs:
        if source is not None and same_file(p, source):
            raise ConfigError(
                f"{p}: the output would overwrite the input {source}: give another name"
            )
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{p}: cannot overwrite (permission denied)")


def output_folder(path: str | os.PathLike | None) -> None:
    """Raise ConfigError unless `path` is, or can be made as, a folder we can write in."""
    if path is None:
        return
    p = Path(path)
    if p.exists():
        writable_folder(p, p)
    else:
        writable_folder(_existing_ancestor(p), p)


def output_files(
    folder: str | os.PathLike | None,
    names: Iterable[str],
    inputs: Iterable[str | os.PathLike | None] = (),
) -> None:
    """output_folder(folder), and output_file's checks of every file `names` in it, all before
    the first is written: one blocked name must not fail a command halfway through its files."""
    if folder is None:
        return
    output_folder(folder)
    inputs = list(inputs)
    for name in names:
        _writable_name(Path(folder) / name, None, inputs)


# What a file name made from data may hold: scene, controller and clip names come from files a
# user did not necessarily write, and must never reach outside the output folder.
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
MAX_NAME = 64


def safe_name(text: str, fallback: str = "unnamed") -> str:
    """`text` as a file name of at most 64 safe characters (letters, digits, `.`, `_`, `-`):
    no separators, no leading dot, no `..`; `fallback` when nothing is left."""
    slug = _UNSAFE.sub("-", str(text)).strip(".-")
    slug = re.sub(r"\.{2,}", ".", slug)[:MAX_NAME].strip(".-")
    return slug or fallback


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write `text` to `path` atomically (a temporary file in the same folder, then a rename
    that replaces a link at `path` rather than the file it points to)."""
    return write_atomic(path, lambda fh: fh.write(text), text=True)


def write_csv(table, path: str | os.PathLike) -> Path:
    """A pandas table as CSV at `path`, atomically (see write_text)."""
    return write_text(path, table.to_csv(index=False))
