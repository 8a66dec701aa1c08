"""Branch points: where each alternative takes the root LOOKAHEAD seconds later (local frame).

The paper looks one second ahead. Its graph could turn sharply within that second; ours (Bandai
Namco's walks and turns) steers at about 30 degrees a second, so one second ahead the alternatives
of a branch point differ by a median 8.8 degrees and an agent cannot turn away from a crate or a
line of sight it only sees 1.3 m ahead. Measured on the paper's scenes (154-clip graph): at one
second 1 of 5 learned controllers and none of 32 constant alphas reach the crate-push target;
at two seconds 5 of 5 learned ones do, without touching a crate (docs/results).
`pipeline annotate --seconds 1` gives the paper's setting.
"""

from __future__ import annotations

import numpy as np

from mocap.errors import ConfigError

from .motion_graph import SEGMENT, MotionGraph, apply_delta

LOOKAHEAD = 2.0  # seconds; see the module docstring
MAX_LOOKAHEAD = 30.0  # seconds: the longest look-ahead a graph is annotated with


def default_edges(g: MotionGraph) -> np.ndarray:
    """(V,) per node the clip-continuation out-edge when there is one, else its first out-edge."""
    ptr = g.node_out_ptr
    has_out = ptr[1:] > ptr[:-1]
    out = np.full(g.n_nodes, -1, dtype=np.int64)
    out[has_out] = g.node_out_edges[ptr[:-1][has_out]]
    seg = np.flatnonzero(g.edge_kind == SEGMENT)
    out[g.edge_src[seg]] = seg  # a node has at most one clip-continuation out-edge
    return out


def next_default_frame(g: MotionGraph) -> np.ndarray:
    """(N,) store index of the frame played after each frame when every choice is the default."""
    nxt = np.arange(1, g.n_frames + 1, dtype=np.int64)
    last = g.edge_start + g.edge_len - 1
    nxt[last] = g.edge_start[g.node_default_edge[g.edge_dst]]
    return nxt


def offsets_after(g: MotionGraph, seconds: float = LOOKAHEAD) -> np.ndarray:
    """(E, 3) (dx, dz, dyaw) after `seconds` from each edge's first frame, in its local frame."""
    steps = int(round(seconds * g.fps))
    nxt = next_default_frame(g)
    f = g.edge_start.copy()
    state = np.zeros((g.n_edges, 3))
    for _ in range(steps):  # vectorized over edges; the loop is over the second's frames
        state = apply_delta(state, g.frame_delta[f])
        f = nxt[f]
    return state


def annotate(g: MotionGraph, seconds: float = LOOKAHEAD) -> MotionGraph:
    """Fill node_default_edge, branch_nodes, lookahead = `seconds` (in (0, MAX_LOOKAHEAD]) and
    edge_offset of `g` (in place; returns g)."""
    if not 0.0 < seconds <= MAX_LOOKAHEAD:  # False for NaN
        raise ConfigError(f"look-ahead {seconds:g} s is outside (0, {MAX_LOOKAHEAD:g}] s")
    g.node_default_edge = default_edges(g)
    g.edge_offset = offsets_after(g, seconds)
    g.branch_nodes = np.flatnonzero(np.diff(g.node_out_ptr) >= 2).astype(np.int64)
    g.lookahead = float(seconds)  # the look-ahead a controller predicts over
    return g
