"""No transition jumps more than the clips' largest natural frame-to-frame change: on real runs
and walks whose blends would (runs left mid-stride), measured by playing every transition."""

from __future__ import annotations

import numpy as np

from graph.build import build_graph
from graph.motion_graph import SEGMENT, TRANSITION
from graph.quality import natural_steps
from graph.walk import play
from mocap.bvh import read_bvh
from mocap.resample import resample
from mocap.skeleton import forward_kinematics

# A run whose fastest strides match three walks: its Kovar blends into them jump over the
# largest natural change of the four clips (0.355 m against 0.286 m before the jump rule).
RUN_WALKS = (
    "dataset-2_run_normal_001",
    "dataset-2_walk_normal_007",
    "dataset-2_walk-turn-left_normal_021",
    "dataset-2_walk-turn-right_normal_021",
)


def _transition_step(g, before: list[int], e: int) -> float:
    """Largest joint displacement (m) between consecutive frames from the last frame of the
    edges `before` through transition e to the first frame after it, played as a walk."""
    edges = [*before, e, int(g.node_default_edge[g.edge_dst[e]])]
    _, _, pos, rot = play(g, np.asarray(edges))
    _, world = forward_kinematics(g.skeleton, pos, rot)
    start = int(g.edge_len[before].sum()) - 1 if before else 0
    part = world[start : int(g.edge_len[[*before, e]].sum()) + 1]
    return float(np.linalg.norm(np.diff(part, axis=0), axis=-1).max())


def test_no_transition_jumps_more_than_the_clips_largest_natural_change(bandai_dir):
    clips = [resample(read_bvh(bandai_dir / f"{n}.bvh"), 30.0) for n in RUN_WALKS]
    r = build_graph(clips)
    g = r.graph
    assert g.info["dropped_jumpy"] >= 1  # the rule had blends to drop
    _, world = forward_kinematics(g.skeleton, g.positions.astype(float), g.rotations.astype(float))
    natural = np.linalg.norm(np.diff(world, axis=0), axis=-1).max(-1)[natural_steps(g)].max()
    # Every transition played from the segment before it to the segment after it.
    worst = 0.0
    for e in np.flatnonzero(g.edge_kind == TRANSITION):
        before = np.flatnonzero((g.edge_dst == g.edge_src[e]) & (g.edge_kind == SEGMENT))
        worst = max(worst, _transition_step(g, [int(b) for b in before[:1]], int(e)))
    assert 0.2 < worst <= natural
