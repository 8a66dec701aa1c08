"""The motion graph: one frame store, edges as contiguous frame ranges, CSR adjacency, root motion.

Data layout (numpy arrays; N frames, J joints, V nodes, E edges, C source clips):

- Frame store `positions (N, J, 3)` local joint translations in meters and `rotations (N, J, 4)`
  local unit quaternions (w, x, y, z), float32. The pelvis is stored "baked": its local transform
  is its world transform and every joint above it (e.g. Bandai's ground-level `joint_Root`) is
  zero / identity, so a rigid 2D move of a frame is a move of the pelvis alone.
- Edge e plays frames `edge_start[e] : edge_start[e] + edge_len[e]` of the store, then arrives at
  node `edge_dst[e]`. `edge_kind` is 0 for a clip segment (frames copied from one clip) and 1 for a
  transition: its first frame is the departure clip frame itself, then the k blended frames
  (Kovar et al. 2002). Every out-edge of a node starts with exactly the same pose (clip frame
  `node_frame[v]` of clip `node_clip[v]`), so the frame played after an edge never depends on the
  choice made at its end node.
- Out-edges of node v: `node_out_edges[node_out_ptr[v] : node_out_ptr[v + 1]]` (CSR).
  `node_default_edge[v]` is the clip continuation when it survived pruning, else the first
  out-edge. After pruning the graph is one strongly connected component: no walk dead-ends.
- Root motion without FK: `frame_delta (N, 3)` = (dx, dz, dyaw) of the ground-projected pelvis
  from frame f to the next frame played (the next frame of the edge; after an edge's last frame,
  the first frame of any out-edge of `edge_dst`), in the local heading frame of frame f: dz along
  the facing direction, dx along the heading-rotated +X axis, (cos h, -sin h) in (x, z), which
  is the character's left in this right-handed Y-up frame; dyaw in radians. Heading:
  0 faces +Z, positive turns +Z toward +X, forward = (sin h, cos h).
  Compose with `apply_delta`; doing so along any walk reproduces the FK root path.
- Branch annotations: `lookahead` seconds (graph.branches.LOOKAHEAD = 2 s by default, the
  paper's is 1 s; None before graph.branches.annotate) and `edge_offset (E, 3)`, (dx, dz, dyaw)
  of the root `lookahead` seconds after the first frame of edge e (following e, then default
  successors), in the local frame of e's first frame; all alternatives at a node share that
  frame. `branch_nodes`: nodes with 2+ out-edges.
- `edge_align (E, 3)`: (theta, x0, z0) of each transition's target alignment (0 for segments).
- Per frame: `frame_edge`, `frame_clip`, `frame_clip_frame` (-1 for blended frames).
- Per clip: `clip_names`, `clip_kinds` (standing, walk, turn, run, other), `clip_frames`.
- Foot contacts (graph.contacts): `frame_contact (N, L, 2)` bool, heel and toe of each of the L
  legs (graph.contacts.find_legs of the skeleton: 2, or 0 when it has no recognizable legs)
  planted in the source clip frame played (for a blended frame: the clip frame of larger blend
  weight); `contact_ground (L, 2)` each point's floor height in meters.
- Transition targets (graph.inertia): `target_positions (T, k, J, 3)`, `target_rotations
  (T, k, J, 4)` float32 and `target_contact (T, k, L, 2)` bool, per transition edge in edge
  order, the k target clip frames its blend ends on (the ones before its arrival frame), moved
  by `edge_align` into the edge's coordinates: what a run-time inertialized transition plays
  instead of the stored blend. None on graphs made by hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocap import quat
from mocap.skeleton import Skeleton

SEGMENT = 0
TRANSITION = 1
# Slower than this (root speed over the ground, m/s) a character stands: walks dip to ~0.4 m/s
# mid-stride, standing clips move ~0.02 m/s. Shared by graph.report and control.agent.state.
STANDING_SPEED = 0.3


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles (...) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def root_state(pelvis_pos: np.ndarray, pelvis_rot: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Ground-projected root (x, z, heading) (..., 3) of the pelvis.

    pelvis_pos: (..., 3) world meters; pelvis_rot: (..., 4) world; forward: (3,) pelvis-local axis.
    """
    h = quat.heading(pelvis_rot, forward)
    return np.stack([pelvis_pos[..., 0], pelvis_pos[..., 2], h], axis=-1)


def relative_delta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(dx, dz, dyaw) (..., 3) taking root state a (..., 3) to b (..., 3), in a's heading frame."""
    wx = b[..., 0] - a[..., 0]
    wz = b[..., 1] - a[..., 1]
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([wx * c - wz * s, wx * s + wz * c, wrap_angle(b[..., 2] - a[..., 2])], axis=-1)


def apply_delta(state: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Root state (..., 3) = (x, z, heading) moved by a local delta (..., 3) = (dx, dz, dyaw).

    The heading is not wrapped, so summed turns stay continuous.
    """
    x, z, h = state[..., 0], state[..., 1], state[..., 2]
    c, s = np.cos(h), np.sin(h)
    dx, dz = delta[..., 0], delta[..., 1]
    return np.stack([x + dx * c + dz * s, z - dx * s + dz * c, h + delta[..., 2]], axis=-1)


def compose_deltas(deltas: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """Root states (T + 1, 3) visited from `start` (3,) (default: origin, heading 0) by (T, 3)."""
    out = np.zeros((len(deltas) + 1, 3))
    out[0] = np.zeros(3) if start is None else start
    for t in range(len(deltas)):  # sequential by nature; T is a walk's length, not a hot path
        out[t + 1] = apply_delta(out[t], deltas[t])
    return out


@dataclass(eq=False)
class MotionGraph:
    """A pruned motion graph; see the module docstring for the layout of every array."""

    fps: float
    skeleton: Skeleton
    forward: np.ndarray  # (3,) pelvis-local axis whose ground projection is the facing direction
    window: int  # k, frames per comparison window and per blend
    threshold: float  # transition threshold used (RMS meters over the window's points)
    positions: np.ndarray  # (N, J, 3) float32
    rotations: np.ndarray  # (N, J, 4) float32
    frame_delta: np.ndarray  # (N, 3) float64
    frame_edge: np.ndarray  # (N,) int64 edge playing each frame
    frame_clip: np.ndarray  # (N,) int64 source clip (departure clip for blended frames)
    frame_clip_frame: np.ndarray  # (N,) int64 source clip frame, -1 for blended frames
    edge_src: np.ndarray  # (E,) int64
    edge_dst: np.ndarray  # (E,) int64
    edge_start: np.ndarray  # (E,) int64
    edge_len: np.ndarray  # (E,) int64
    edge_kind: np.ndarray  # (E,) int8, SEGMENT or TRANSITION
    edge_cost: np.ndarray  # (E,) float64 window distance of a transition (RMS m), 0 for segments
    edge_offset: np.ndarray  # (E, 3) float64 root at the look-ahead (zeros before annotation)
    node_clip: np.ndarray  # (V,) int64
    node_frame: np.ndarray  # (V,) int64 clip frame every out-edge starts with
    node_out_ptr: np.ndarray  # (V + 1,) int64
    node_out_edges: np.ndarray  # (E,) int64
    node_default_edge: np.ndarray  # (V,) int64
    branch_nodes: np.ndarray  # (B,) int64
    clip_names: np.ndarray  # (C,) str
    clip_kinds: np.ndarray  # (C,) str
    clip_frames: np.ndarray  # (C,) int64 frames of each source clip (after resampling)
    # (E, 3) (theta rad, x0 m, z0 m) moving a transition's target clip onto its source window;
    # zeros for segments. None on graphs made by hand (saved as zeros).
    edge_align: np.ndarray | None = None
    lookahead: float | None = None  # seconds edge_offset looks ahead; None: not annotated
    info: dict = field(default_factory=dict)  # scalar build facts (float), saved with the graph
    frame_contact: np.ndarray | None = None  # (N, L, 2) bool; None on graphs made by hand
    contact_ground: np.ndarray | None = None  # (L, 2) float64 meters
    target_positions: np.ndarray | None = None  # (T, k, J, 3) float32
    target_rotations: np.ndarray | None = None  # (T, k, J, 4) float32
    target_contact: np.ndarray | None = None  # (T, k, L, 2) bool

    def contacts(self) -> np.ndarray:
        """(N, L, 2) planted flags of heel and toe per stored frame (no legs: L = 0)."""
        if self.frame_contact is None:
            return np.zeros((self.n_frames, 0, 2), dtype=bool)
        return self.frame_contact

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.node_clip.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edge_src.shape[0])

    def motion_summary(self) -> str:
        """How much source motion the graph holds, for reports: e.g. "654 s of clip motion (83% of
        the clips' 788 s)". The frame store is longer: it also holds every blended transition."""
        kept = float((self.edge_kind[self.frame_edge] == SEGMENT).sum()) / self.fps
        total = float(np.sum(self.clip_frames)) / self.fps
        share = f" ({100.0 * kept / total:.0f}% of the clips' {total:.0f} s)" if total > 0 else ""
        return f"{kept:.0f} s of clip motion{share}"

    def out_edges(self, v: int) -> np.ndarray:
        """Edge ids leaving node v."""
        return self.node_out_edges[self.node_out_ptr[v] : self.node_out_ptr[v + 1]]

    def edge_frames(self, e: int) -> np.ndarray:
        """Store indices of the frames edge e plays."""
        return np.arange(self.edge_start[e], self.edge_start[e] + self.edge_len[e])

    def root_states(self) -> np.ndarray:
        """(N, 3) (x, z, heading) of every stored frame in its own (edge) coordinates."""
        p = self.skeleton.pelvis
        return root_state(
            self.positions[:, p].astype(float), self.rotations[:, p].astype(float), self.forward
        )

    def walk_frames(self, edges: np.ndarray) -> np.ndarray:
        """Store indices (T,) played by a walk over the edge ids `edges`, in order."""
        edges = np.asarray(edges, dtype=np.int64)
        lens = self.edge_len[edges]
        first = np.concatenate([[0], np.cumsum(lens)[:-1]])
        offsets = np.repeat(self.edge_start[edges] - first, lens)
        return np.arange(int(lens.sum())) + offsets
