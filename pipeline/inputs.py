"""Checks of input files the commands share: one line naming the file and what is wrong."""

from __future__ import annotations

import os
from pathlib import Path

from mocap.errors import ConfigError, absent


def decision_graph(path: str | os.PathLike):
    """The motion graph at `path`, refused (ConfigError) when it has no branch points: a
    controller trained, evaluated or played on it would never decide anything."""
    from graph.io import load_graph

    graph = load_graph(path)
    if len(graph.branch_nodes) == 0:
        raise ConfigError(f"{path}: the motion graph has no branch points: nothing to decide")
    return graph


def start_nodes_of(graph, starts: int, path: str | os.PathLike) -> list[int]:
    """control.evaluation.start_nodes for --starts, a shortage named by the flag and the file."""
    from control.evaluation import start_nodes

    try:
        return start_nodes(graph, starts)
    except ConfigError as exc:
        raise ConfigError(f"--starts {starts}: {path}: {exc}") from None


def input_file(path: str | os.PathLike, what: str, hint: str = "") -> None:
    """ConfigError unless `path` is a file: it is a folder, a broken link or nothing (then
    "no such {what} file" and the `hint`)."""
    p = Path(path)
    if p.is_file():
        return
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, expected a {what} file")
    raise ConfigError(f"{p}: {absent(p, f'no such {what} file{hint}')}")
