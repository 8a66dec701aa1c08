"""The arrays of a motion graph that a simulation needs (`SimGraph`), its checksum, root motion.

sim = SimGraph.from_graph(load_graph("graph.npz"))   # checksum: graph_checksum(graph)
offsets, still = sim.prediction_offsets(("stop",))   # (V, K, 1 + C, 3), (V, K, 1 + C)
roots = _move(roots, sim.frame_delta[frames])        # (..., 3) (x, z, heading) m / rad
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from graph.branches import next_default_frame
from graph.motion_graph import STANDING_SPEED, MotionGraph
from mocap.errors import ConfigError


@dataclass(frozen=True, eq=False)
class SimGraph:
    """The arrays of a motion graph a rollout needs (N frames, V nodes, K = max out-degree).

    frame_delta (N, 3) (dx, dz, dyaw) to the next frame played, in the frame's heading frame;
    frame_next (N,) next store frame of the same edge, -1 after an edge's last frame;
    frame_node (N,) the node the frame's edge arrives at; alt_edge (V, K) out-edges padded with -1;
    alt_start (V, K) their first store frame; alt_offset (V, K, 3) root at the look-ahead along each
    (MotionGraph.edge_offset); n_alts (V,); branch_nodes (B,); checksum of the source graph;
    lookahead: the seconds those offsets look ahead (MotionGraph.lookahead; graph.branches.LOOKAHEAD
    = 2 s by default, 1 s in the paper), over which crates and enemies are extrapolated too;
    node_kind (V,) str: the kind of each node's clip ("walk", "standing", ...);
    motion: the MotionGraph it was made from, for poses (None in the copy rollout workers get).
    frame_default (N,): the next store frame played when every later choice is the default one
    (graph.branches.next_default_frame: the annotated way).
    alt_still (V, K): the alternative stands (travels under STANDING_SPEED x lookahead);
    frame_speed (N,) root speed m/s from each frame to the next (both derived, not checksummed).
    """

    fps: float
    frame_delta: np.ndarray
    frame_next: np.ndarray
    frame_node: np.ndarray
    alt_edge: np.ndarray
    alt_start: np.ndarray
    alt_offset: np.ndarray
    n_alts: np.ndarray
    branch_nodes: np.ndarray
    checksum: str
    lookahead: float
    node_kind: np.ndarray
    motion: MotionGraph | None = field(default=None, repr=False)
    frame_default: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "alt_still", self._stands(_ground_length(self.alt_offset)))
        speed = np.hypot(self.frame_delta[:, 0], self.frame_delta[:, 1]) * self.fps
        object.__setattr__(self, "frame_speed", speed)
        object.__setattr__(self, "_predictions", {})

    def prediction_offsets(self, rules: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
        """(V, K, 1 + C, 3) roots at the look-ahead along each alternative, in the node's frame:
        [..., 0, :] the annotated one (alt_offset), [..., 1 + c, :] the one where every later
        branch point on the way takes the alternative of rule c
        (control.agent.layout.CONTINUATIONS); zeros for padding. And (V, K, 1 + C) whether each
        stands there. Once per rule set."""
        return self._prediction(rules)[:2]

    def prediction_lengths(self, rules: tuple[str, ...] = ()) -> np.ndarray:
        """(V, K, 1 + C) m: how far each prediction of `prediction_offsets(rules)` is from the
        root where its agent waits (the ground length of its offset). Once per rule set."""
        return self._prediction(rules)[2]

    def prediction_stops(self, rules: tuple[str, ...] = ()) -> np.ndarray:
        """(V, K, 1 + C) bool: each prediction of `prediction_offsets(rules)` ends standing (the
        annotated one: it stands, as alt_still; a continuation: its root is slower than
        STANDING_SPEED on the frame it ends on, however far it went before). Once per rule set."""
        return self._prediction(rules)[3]

    def _prediction(self, rules: tuple[str, ...]) -> tuple[np.ndarray, ...]:
        """The offsets, standing flags, lengths and end stops of `prediction_offsets`,
        `prediction_lengths` and `prediction_stops`, made together once per rule set."""
        rules = tuple(rules)
        if rules not in self._predictions:
            more, slow = _continuation_offsets(self, rules)
            off = np.concatenate([self.alt_offset[:, :, None, :], more], axis=2)
            lengths = _ground_length(off)
            still = self._stands(lengths)
            stops = np.concatenate([still[:, :, :1], still[:, :, 1:] | slow], axis=2)
            self._predictions[rules] = (off, still, lengths, stops)
        return self._predictions[rules]

    def prediction_via(self, rules: tuple[str, ...] = (), n: int = 1) -> np.ndarray:
        """(V, K, 1 + C, n, 3) roots along each way of `prediction_offsets(rules)`, in the node's
        frame, at k / (n + 1) of the look-ahead (k = 1..n); zeros for padding. Once per rule set
        and n."""
        key = ("via", tuple(rules), int(n))
        if key not in self._predictions:
            if self.frame_default is None:
                raise ConfigError("this SimGraph has no default frames: make it with from_graph")
            self._predictions[key] = _via_offsets(self, tuple(rules), int(n))
        return self._predictions[key]

    def _stands(self, lengths: np.ndarray) -> np.ndarray:
        """(...) bool: roots `lengths` (...) m away at the look-ahead travel under standing
        speed."""
        return lengths < STANDING_SPEED * self.lookahead

    def standing_at(self, nodes: np.ndarray) -> np.ndarray:
        """(...) bool: an agent waiting at nodes (...) stands (its first alternative does)."""
        return self.alt_still[nodes, 0]

    @property
    def n_nodes(self) -> int:
        return int(self.alt_edge.shape[0])

    @property
    def n_frames(self) -> int:
        return int(self.frame_delta.shape[0])

    @property
    def max_alternatives(self) -> int:
        return int(self.alt_edge.shape[1])

    @classmethod
    def from_graph(cls, g: MotionGraph) -> SimGraph:
        """The simulation's view of `g` (checksum: `graph_checksum(g)`); ConfigError when `g`
        has no look-ahead or a node without out-edges."""
        if g.lookahead is None:
            raise ConfigError(
                "the motion graph has no look-ahead: annotate it (`pipeline annotate`)"
            )
        frame_delta = np.asarray(g.frame_delta, dtype=float)
        edge_start = np.asarray(g.edge_start, dtype=np.int64)
        edge_len = np.asarray(g.edge_len, dtype=np.int64)
        edge_dst = np.asarray(g.edge_dst, dtype=np.int64)
        ptr = np.asarray(g.node_out_ptr, dtype=np.int64)
        out = np.asarray(g.node_out_edges, dtype=np.int64)
        n = len(frame_delta)
        v = len(ptr) - 1
        n_alts = np.diff(ptr)
        if v < 1 or n_alts.min() < 1:
            raise ConfigError("motion graph: every node needs an out-edge (prune the graph first)")
        frame_next = np.arange(1, n + 1, dtype=np.int64)
        frame_node = np.full(n, -1, dtype=np.int64)
        last = edge_start + edge_len - 1
        frame_next[last] = -1
        for e in range(len(edge_start)):  # once per graph, E small
            frame_node[edge_start[e] : last[e] + 1] = edge_dst[e]
        k = int(n_alts.max())
        col = np.arange(k)
        valid = col[None, :] < n_alts[:, None]
        pos = np.minimum(ptr[:-1, None] + col[None, :], len(out) - 1)
        alt_edge = np.where(valid, out[pos], -1)
        safe = np.maximum(alt_edge, 0)
        alt_start = np.where(valid, edge_start[safe], -1)
        alt_offset = np.where(valid[..., None], np.asarray(g.edge_offset, dtype=float)[safe], 0.0)
        return cls(
            float(g.fps),
            frame_delta,
            frame_next,
            frame_node,
            alt_edge,
            alt_start,
            alt_offset,
            n_alts,
            np.flatnonzero(n_alts >= 2),
            graph_checksum(g),
            float(g.lookahead),
            np.asarray(g.clip_kinds)[np.asarray(g.node_clip)],
            g,
            next_default_frame(g),
        )


def _continuation_offsets(sim: SimGraph, rules: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(V, K, C, 3) the continuations of SimGraph.prediction_offsets: every alternative walked
    over the look-ahead by each rule (`_walk`); and (V, K, C) bool: slower than STANDING_SPEED on
    the last frame (padding: False)."""
    steps = max(1, int(round(sim.lookahead * sim.fps)))
    nodes, cols = np.nonzero(sim.alt_edge >= 0)
    out = np.zeros(sim.alt_offset.shape[:2] + (len(rules), 3))
    slow = np.zeros(sim.alt_offset.shape[:2] + (len(rules),), dtype=bool)
    for c, rule in enumerate(rules):
        roots, f = _walk(sim, nodes, cols, rule, [steps])
        out[nodes, cols, c] = roots[:, 0]
        slow[nodes, cols, c] = sim.frame_speed[f] < STANDING_SPEED
    return out, slow


def _via_offsets(sim: SimGraph, rules: tuple[str, ...], n: int) -> np.ndarray:
    """SimGraph.prediction_via: every real alternative walked (`_walk`), the annotated way and
    then each continuation."""
    steps = max(1, int(round(sim.lookahead * sim.fps)))
    at = [int(round(k * steps / (n + 1))) for k in range(1, n + 1)]
    nodes, cols = np.nonzero(sim.alt_edge >= 0)
    out = np.zeros(sim.alt_offset.shape[:2] + (1 + len(rules), n, 3))
    for c, rule in enumerate((None, *rules)):
        out[nodes, cols, c] = _walk(sim, nodes, cols, rule, at)[0]
    return out


def _walk(
    sim: SimGraph, nodes: np.ndarray, cols: np.ndarray, rule: str | None, at: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """Alternatives cols (M,) of nodes (M,) walked frame by frame in lock step: the annotated
    way (rule None: the default frames) or taking the alternative of continuation `rule` at every
    edge's end. Returns the roots (M, len(at), 3) after each of the frame counts `at` (ascending)
    in the node's frame, and the store frames (M,) next after the last."""
    pick = None if rule is None else _rule_start(sim, rule)
    root = np.zeros((len(nodes), 3))
    out = np.zeros((len(nodes), len(at), 3))
    f = sim.alt_start[nodes, cols]
    for step in range(1, at[-1] + 1):
        root = _move(root, sim.frame_delta[f])
        for k in [k for k, a in enumerate(at) if a == step]:
            out[:, k] = root
        if rule is None:
            f = sim.frame_default[f]
        else:
            nxt = sim.frame_next[f]
            end = nxt < 0
            nxt[end] = pick[sim.frame_node[f[end]]]
            f = nxt
    return out, f


def _rule_start(sim: SimGraph, rule: str) -> np.ndarray:
    """(V,) the first store frame of the alternative each node's continuation rule takes."""
    off, valid = sim.alt_offset, sim.alt_edge >= 0
    score = {
        "stop": -np.hypot(off[..., 0], off[..., 1]),
        "left": off[..., 2],  # headings grow from +Z toward +X: to the character's left
        "right": -off[..., 2],
    }
    if rule not in score:
        raise ConfigError(f"unknown continuation rule {rule!r}")
    best = np.where(valid, score[rule], -np.inf).argmax(axis=1)
    return sim.alt_start[np.arange(sim.n_nodes), best]


def graph_checksum(g: MotionGraph) -> str:
    """sha256 hex digest of a MotionGraph's arrays and look-ahead (what a controller was trained
    on)."""
    h = hashlib.sha256()
    for name in (
        "frame_delta",
        "edge_src",
        "edge_dst",
        "edge_start",
        "edge_len",
        "edge_offset",
        "node_out_ptr",
        "node_out_edges",
        "node_default_edge",
        "positions",
        "rotations",
    ):
        a = np.ascontiguousarray(getattr(g, name))
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    h.update(repr(float(g.fps)).encode())
    h.update(repr(g.lookahead).encode())
    return h.hexdigest()


def _ground_length(offsets: np.ndarray) -> np.ndarray:
    """(...) m: the ground length of root offsets (..., 3) (x, z, heading)."""
    return np.hypot(offsets[..., 0], offsets[..., 1])


def _move(root: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """graph.motion_graph.apply_delta for (..., 3) roots and deltas, inlined for the hot path."""
    h = root[..., 2]
    c, s = np.cos(h), np.sin(h)
    dx, dz = delta[..., 0], delta[..., 1]
    x = root[..., 0] + dx * c + dz * s
    out = np.empty(x.shape + (3,))
    out[..., 0] = x
    out[..., 1] = root[..., 1] - dx * s + dz * c
    out[..., 2] = h + delta[..., 2]
    return out
