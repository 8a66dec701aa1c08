"""Pruning to the largest strongly connected component (scipy.sparse.csgraph)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def largest_scc(n_nodes: int, src: np.ndarray, dst: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(V,) bool mask of the strongly connected component holding the most `size`.

    src, dst: (E,) edge end nodes; size: (E,) what an edge is worth (e.g. its clip frames); an
    edge counts for a component when both its ends are in it.
    """
    if n_nodes == 0:
        return np.zeros(0, dtype=bool)
    m = coo_matrix((np.ones(len(src)), (src, dst)), shape=(n_nodes, n_nodes)).tocsr()
    _, labels = connected_components(m, directed=True, connection="strong")
    inside = labels[src] == labels[dst]
    worth = np.bincount(labels[src[inside]], weights=size[inside], minlength=labels.max() + 1)
    if not worth.any():
        return np.zeros(n_nodes, dtype=bool)
    return labels == int(np.argmax(worth))
