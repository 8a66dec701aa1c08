"""Start poses: deterministic start nodes of a motion graph for evaluation runs.

node = start_node(graph)          # the first branch node of a walking clip
nodes = start_nodes(graph, 5)     # that one and 4 more of its clip kind, spread over the clips
"""

from __future__ import annotations

import numpy as np

from mocap.errors import ConfigError


def node_kinds(graph) -> np.ndarray | None:
    """(V,) str clip kind of every node, or None when the graph does not know them."""
    kinds = getattr(graph, "node_kind", None)  # a SimGraph
    if kinds is None and getattr(graph, "clip_kinds", None) is not None:  # a MotionGraph
        kinds = np.asarray(graph.clip_kinds)[np.asarray(graph.node_clip)]
    return None if kinds is None else np.asarray(kinds)


def start_node(graph, kinds: tuple[str, ...] = ("walk", "standing")) -> int:
    """A deterministic start node: the first branch node of a clip of the first kind in `kinds`
    the graph has (walking, then standing), else the first branch node, else node 0. Walking
    first: standing stretches of a motion graph are often loops a short look-ahead cannot
    leave (every alternative predicts the root staying put).

    graph: a MotionGraph, or a SimGraph (the same node when made by SimGraph.from_graph; the first
    branch node when it knows no clip kinds)."""
    branch = np.asarray(graph.branch_nodes, dtype=np.int64)
    if len(branch) == 0:
        return 0
    node_kind = node_kinds(graph)
    if node_kind is not None:
        for kind in kinds:
            hit = np.flatnonzero(node_kind[branch] == kind)
            if len(hit):
                return int(branch[hit[0]])
    return int(branch[0])


def start_nodes(graph, n: int = 1, kinds: tuple[str, ...] = ("walk", "standing")) -> list[int]:
    """n deterministic start nodes (start poses): `start_node(graph, kinds)` first, then n - 1
    other branch nodes of its clip kind, evenly spaced over them in node order (so over the
    clips). For how much a result owes to the one start pose a single run uses."""
    if n < 1:
        raise ConfigError(f"need at least one start node, got {n}")
    first = start_node(graph, kinds)
    if n == 1:
        return [first]
    pool = np.asarray(graph.branch_nodes, dtype=np.int64)
    node_kind = node_kinds(graph)
    if node_kind is not None:
        pool = pool[node_kind[pool] == node_kind[first]]
    pool = pool[pool != first]
    if len(pool) < n - 1:
        raise ConfigError(f"the graph has only {len(pool) + 1} start nodes of that kind, not {n}")
    pick = ((np.arange(n - 1) + 0.5) * len(pool) / (n - 1)).astype(np.int64)
    return [first, *(int(v) for v in pool[pick])]
