"""Pruning to the largest strongly connected component (scipy.sparse.csgraph)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def largest_scc(
    n_nodes: int,
    src: np.ndarray,
    dst: np.ndarray,
    size: np.ndarray,
    node_clip: np.ndarray | None = None,
) -> np.ndarray:
    """(V,) bool mask of the largest strongly connected component.

    src, dst: (E,) edge end nodes; size: (E,) what an edge is worth (e.g. its clip frames), an
    edge counting for a component when both its ends are in it. With `node_clip` (V,), the
    component spanning the most clips wins and size breaks ties: one long clip looping on
    itself must not beat a web of many clips (CMU's 20 s laugh against its short walks).
    """
    if n_nodes == 0:
        return np.zeros(0, dtype=bool)
    m = coo_matrix((np.ones(len(src)), (src, dst)), shape=(n_nodes, n_nodes)).tocsr()
    n_comp, labels = connected_components(m, directed=True, connection="strong")
    inside = labels[src] == labels[dst]
    worth = np.bincount(labels[src[inside]], weights=size[inside], minlength=n_comp)
    if not worth.any():
        return np.zeros(n_nodes, dtype=bool)
    score = worth / (worth.max() + 1.0)
    if node_clip is not None:
        # Distinct clips with at least one edge inside the component.
        comp = labels[src[inside]]
        pairs = np.unique(comp * (int(node_clip.max()) + 1) + node_clip[src[inside]])
        score = score + np.bincount(pairs // (int(node_clip.max()) + 1), minlength=n_comp)
    return labels == int(np.argmax(score))
