"""Checks of input files the commands share: one line naming the file and what is wrong."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from mocap.errors import ConfigError, not_a_file

if TYPE_CHECKING:
    from control.sim.simgraph import SimGraph


def decision_graph(path: str | os.PathLike) -> SimGraph:
    """The motion graph at `path` as the simulation sees it (its MotionGraph: `.motion`), refused
    (ConfigError naming the file) when it has no branch points, and so nothing for a controller
    to decide, or no look-ahead to predict the alternatives over."""
    from control.sim.simgraph import SimGraph
    from graph.io import load_graph

    graph = with_decisions(load_graph(path), path)
    try:
        return SimGraph.from_graph(graph)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def with_decisions(graph, where: str | os.PathLike, hint: str = ""):
    """`graph`, refused (ConfigError naming `where`, then the `hint`) when it has no branch
    points: nothing for a controller to decide."""
    if len(graph.branch_nodes) == 0:
        raise ConfigError(
            f"{where}: the motion graph has no branch points: nothing to decide{hint}"
        )
    return graph


def start_nodes_of(sim: SimGraph, starts: int, path: str | os.PathLike) -> list[int]:
    """control.evaluate.starts.start_nodes for --starts, a shortage named by the flag and the
    file."""
    from control.evaluate.starts import start_nodes

    try:
        return start_nodes(sim, starts)
    except ConfigError as exc:
        raise ConfigError(f"--starts {starts}: {path}: {exc}") from None


def input_file(path: str | os.PathLike, what: str, hint: str = "") -> None:
    """ConfigError unless `path` is a file: it is a folder, a broken link or nothing (then
    "no such {what} file" and the `hint`)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: {not_a_file(p, what, f'no such {what} file{hint}')}")
