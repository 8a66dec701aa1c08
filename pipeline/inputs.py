"""Checks of input files the commands share: one line naming the file and what is wrong."""

from __future__ import annotations

import os
from pathlib import Path

from mocap.errors import ConfigError, not_a_file


def decision_graph(path: str | os.PathLike):
    """The motion graph at `path`, refused (ConfigError) when it has no branch points: a
    controller trained, evaluated or played on it would never decide anything."""
    from graph.io import load_graph

    return with_decisions(load_graph(path), path)


def with_decisions(graph, where: str | os.PathLike, hint: str = ""):
    """`graph`, refused (ConfigError naming `where`, then the `hint`) when it has no branch
    points: nothing for a controller to decide."""
    if len(graph.branch_nodes) == 0:
        raise ConfigError(
            f"{where}: the motion graph has no branch points: nothing to decide{hint}"
        )
    return graph


def start_nodes_of(graph, starts: int, path: str | os.PathLike) -> list[int]:
    """control.evaluate.starts.start_nodes for --starts, a shortage named by the flag and the
    file."""
    from control.evaluate.starts import start_nodes

    try:
        return start_nodes(graph, starts)
    except ConfigError as exc:
        raise ConfigError(f"--starts {starts}: {path}: {exc}") from None


def input_file(path: str | os.PathLike, what: str, hint: str = "") -> None:
    """ConfigError unless `path` is a file: it is a folder, a broken link or nothing (then
    "no such {what} file" and the `hint`)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: {not_a_file(p, what, f'no such {what} file{hint}')}")
