"""The project's exceptions: raised where a problem is found, printed once by the command line."""

from __future__ import annotations

import os
from pathlib import Path


class SkulkError(Exception):
    """Base class of every error skulk reports to a user as one line."""


class BVHError(SkulkError):
    """A malformed BVH file: carries the file, the 1-based line (when known) and the problem."""

    def __init__(self, path: str, problem: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")


class ArtifactError(SkulkError):
    """A wrong, stale or corrupt `.npz` artifact."""

    def __init__(self, path: str, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class ConfigError(SkulkError, ValueError):
    """A bad scene file, option value or parameter (a ValueError too, as libraries expect)."""


def not_a_file(path: str | os.PathLike, what: str, nothing: str = "no such file") -> str:
    """What is at `path` where a `what` file was expected: a folder, a broken link, or `nothing`;
    for messages `f"{path}: {not_a_file(path, what)}"`."""
    if Path(path).is_dir():
        return f"is a folder, expected a {what} file"
    return absent(path, nothing)


def absent(path: str | os.PathLike, nothing: str = "no such file") -> str:
    """What is at `path`, where nothing can be read: a broken link (and where it points), or
    `nothing`; for messages `f"{path}: {absent(path)}"`."""
    p = Path(path)
    if p.is_symlink() and not p.exists():
        return f"a broken link (to {os.readlink(p)})"
    return nothing
