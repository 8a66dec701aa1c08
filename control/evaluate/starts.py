"""Start poses: deterministic start nodes of a motion graph for evaluation runs.

node = start_node(sim)          # the first branch node of a walking clip (sim: a SimGraph)
nodes = start_nodes(sim, 5)     # that one and 4 more of its clip kind, spread over the clips
"""

from __future__ import annotations

import numpy as np

from mocap.errors import ConfigError

from ..sim.simgraph import SimGraph


def start_node(sim: SimGraph, kinds: tuple[str, ...] = ("walk", "standing")) -> int:
    """A deterministic start node: the first branch node of a clip of the first kind in `kinds`
    the graph has (walking, then standing), else the first branch node, else node 0. Walking
    first: standing stretches of a motion graph are often loops a short look-ahead cannot
    leave (every alternative predicts the root staying put)."""
    branch = np.asarray(sim.branch_nodes, dtype=np.int64)
    if len(branch) == 0:
        return 0
    for kind in kinds:
        hit = np.flatnonzero(sim.node_kind[branch] == kind)
        if len(hit):
            return int(branch[hit[0]])
    return int(branch[0])


def start_nodes(
    sim: SimGraph, n: int = 1, kinds: tuple[str, ...] = ("walk", "standing")
) -> list[int]:
    """n deterministic start nodes (start poses): `start_node(sim, kinds)` first, then n - 1
    other branch nodes of its clip kind, evenly spaced over them in node order (so over the
    clips). For how much a result owes to the one start pose a single run uses."""
    if n < 1:
        raise ConfigError(f"need at least one start node, got {n}")
    first = start_node(sim, kinds)
    if n == 1:
        return [first]
    pool = np.asarray(sim.branch_nodes, dtype=np.int64)
    pool = pool[sim.node_kind[pool] == sim.node_kind[first]]
    pool = pool[pool != first]
    if len(pool) < n - 1:
        raise ConfigError(f"the graph has only {len(pool) + 1} start nodes of that kind, not {n}")
    pick = ((np.arange(n - 1) + 0.5) * len(pool) / (n - 1)).astype(np.int64)
    return [first, *(int(v) for v in pool[pick])]
