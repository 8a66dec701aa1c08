"""A procedural toy motion graph without mocap, for tests, benchmarks and notebooks.

g = toy_graph()                  # MotionGraph: one node per gait of TOY_GAITS, all edges
sim = SimGraph.from_graph(g)     # control.sim.simgraph
"""

from __future__ import annotations

import numpy as np

from .simgraph import _move

# Gaits of the procedural toy graph: name, speed m/s (negative: backwards), turn rate rad/s.
TOY_GAITS = (
    ("stand", 0.0, 0.0),
    ("walk", 1.4, 0.0),
    ("walk-left", 1.2, 0.9),
    ("walk-right", 1.2, -0.9),
    ("run", 3.5, 0.0),
    ("turn-left", 0.0, 1.6),
    ("turn-right", 0.0, -1.6),
    ("step-back", -0.7, 0.0),
)


def toy_graph(edge_frames: int = 15, fps: float = 30.0, gaits=TOY_GAITS):
    """A procedural MotionGraph without mocap, for tests and demos: one node per gait (G nodes),
    an edge from every node to every node (G * G) playing `edge_frames` frames of the target gait
    at constant speed and turn rate, branch offsets annotated. Skeleton: pelvis and two legs."""
    from graph.branches import annotate
    from graph.motion_graph import SEGMENT, TRANSITION, MotionGraph
    from mocap import quat
    from mocap.skeleton import Skeleton

    n_g = len(gaits)
    L = int(edge_frames)
    src = np.repeat(np.arange(n_g), n_g)
    dst = np.tile(np.arange(n_g), n_g)
    e = n_g * n_g
    n = e * L
    gait_of_frame = np.repeat(dst, L)
    speed = np.array([g[1] for g in gaits])[gait_of_frame]
    turn = np.array([g[2] for g in gaits])[gait_of_frame]
    delta = np.stack([np.zeros(n), speed / fps, turn / fps], axis=1)
    # Each edge in its own coordinates, starting at the origin facing +Z.
    heading = np.zeros(n)
    pos = np.zeros((n, 2))
    for k in range(1, L):  # L steps, vectorized over edges
        prev = np.arange(e) * L + k - 1
        nxt = prev + 1
        pos[nxt] = _move(np.column_stack([pos[prev], heading[prev]]), delta[prev])[:, :2]
        heading[nxt] = heading[prev] + delta[prev, 2]
    skel = Skeleton(
        names=("Hips", "LeftLeg", "RightLeg"),
        parents=np.array([-1, 0, 0]),
        offsets=np.array([[0.0, 0.0, 0.0], [0.1, -0.5, 0.0], [-0.1, -0.5, 0.0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ),
        end_sites=np.array([1, 2]),
        end_offsets=np.array([[0.0, -0.5, 0.0], [0.0, -0.5, 0.0]]),
    )
    positions = np.zeros((n, 3, 3), dtype=np.float32)
    positions[:, 0] = np.column_stack([pos[:, 0], np.full(n, 1.0), pos[:, 1]])
    positions[:, 1:] = skel.offsets[1:]
    rotations = np.zeros((n, 3, 4), dtype=np.float32)
    rotations[:] = quat.identity()
    rotations[:, 0] = quat.from_angle_y(heading)
    ptr = np.arange(0, e + 1, n_g, dtype=np.int64)
    g = MotionGraph(
        fps=float(fps),
        skeleton=skel,
        forward=np.array([0.0, 0.0, 1.0]),
        window=5,
        threshold=0.1,
        positions=positions,
        rotations=rotations,
        frame_delta=delta,
        frame_edge=np.repeat(np.arange(e), L).astype(np.int64),
        frame_clip=gait_of_frame.astype(np.int64),
        frame_clip_frame=np.tile(np.arange(L), e).astype(np.int64),
        edge_src=src.astype(np.int64),
        edge_dst=dst.astype(np.int64),
        edge_start=(np.arange(e) * L).astype(np.int64),
        edge_len=np.full(e, L, dtype=np.int64),
        edge_kind=np.where(src == dst, SEGMENT, TRANSITION).astype(np.int8),
        edge_cost=np.where(src == dst, 0.0, 0.05),
        edge_offset=np.zeros((e, 3)),
        node_clip=np.arange(n_g, dtype=np.int64),
        node_frame=np.zeros(n_g, dtype=np.int64),
        node_out_ptr=ptr,
        node_out_edges=np.arange(e, dtype=np.int64),
        node_default_edge=np.zeros(n_g, dtype=np.int64),
        branch_nodes=np.zeros(0, dtype=np.int64),
        clip_names=np.array([f"toy_{g[0]}" for g in gaits]),
        clip_kinds=np.array(["standing" if g[1] == 0 else "walk" for g in gaits]),
        clip_frames=np.full(n_g, L, dtype=np.int64),
    )
    return annotate(g)
