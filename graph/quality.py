"""Quality of transitions and walks: joint jumps and foot sliding against the source clips."""

from __future__ import annotations

import numpy as np

from mocap.skeleton import forward_kinematics

from .motion_graph import SEGMENT, TRANSITION, MotionGraph
from .walk import place_frames, root_path

CONTACT_MARGIN = 0.03  # m above a foot joint's low height that still counts as planted


def foot_joints(g: MotionGraph) -> np.ndarray:
    """Indices of the joints named like feet or toes (the contact points)."""
    names = [n.lower() for n in g.skeleton.names]
    return np.array([j for j, n in enumerate(names) if "foot" in n or "toe" in n], dtype=np.int64)


def jumps(world: np.ndarray) -> np.ndarray:
    """(..., T-1) largest joint displacement (m) between consecutive frames of (..., T, J, 3)."""
    return np.linalg.norm(np.diff(world, axis=-3), axis=-1).max(axis=-1)


def planted_speed(world: np.ndarray, feet: np.ndarray, ground: np.ndarray, fps: float):
    """Horizontal foot speeds (m/s) where a foot is planted at both ends of a step.

    world: (..., T, J, 3); ground: (F,) low height per foot joint. Returns (speeds, mask) of shape
    (..., T-1, F).
    """
    f = world[..., feet, :]
    low = f[..., 1] < ground + CONTACT_MARGIN
    both = low[..., 1:, :] & low[..., :-1, :]
    step = np.linalg.norm(np.diff(f[..., [0, 2]], axis=-3), axis=-1) * fps
    return step, both


def _segment_world(g: MotionGraph) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions of every stored frame in its own coordinates and a (N-1,) mask of
    consecutive pairs that are natural clip motion (inside one segment edge)."""
    _, world = forward_kinematics(g.skeleton, g.positions.astype(float), g.rotations.astype(float))
    same = g.frame_edge[1:] == g.frame_edge[:-1]
    natural = same & (g.edge_kind[g.frame_edge[:-1]] == SEGMENT)
    return world, natural


def transition_quality(g: MotionGraph) -> dict[str, np.ndarray | float]:
    """Per transition edge and overall: joint jumps and foot sliding vs natural clip motion.

    Each transition is played with the frame before it (the end of its source segment) and the
    frame after it, root composed from frame_delta, so its junctions count. Natural statistics
    come from consecutive frames inside clip segments of the graph (original clip motion).
    """
    world, natural = _segment_world(g)
    nat_jump = jumps(world)[natural[: len(world) - 1]] if len(world) > 1 else np.zeros(0)
    feet = foot_joints(g)
    ground = np.percentile(world[:, feet, 1], 5, axis=0) if feet.size else np.zeros(0)
    tr = np.flatnonzero(g.edge_kind == TRANSITION)
    # Frame before: last frame of the segment ending at the source node (any in-edge if none).
    last = g.edge_start + g.edge_len - 1
    prev_edge = np.full(g.n_nodes, -1, dtype=np.int64)
    prev_edge[g.edge_dst] = np.arange(g.n_edges)
    seg = np.flatnonzero(g.edge_kind == SEGMENT)
    prev_edge[g.edge_dst[seg]] = seg
    k1 = int(g.edge_len[tr].max()) if tr.size else 0
    seqs = np.empty((tr.size, k1 + 2), dtype=np.int64)
    seqs[:, 0] = last[prev_edge[g.edge_src[tr]]]
    seqs[:, 1:-1] = g.edge_start[tr][:, None] + np.arange(k1)
    seqs[:, -1] = g.edge_start[g.node_default_edge[g.edge_dst[tr]]]
    states = root_path(g, seqs)
    pos, rot = place_frames(g, seqs, states)
    _, w = forward_kinematics(g.skeleton, pos, rot)
    tr_jump = jumps(w).max(axis=-1) if tr.size else np.zeros(0)
    # Natural reference per transition: the larger of its two clips' largest natural jump.
    clip_jump = np.zeros(len(g.clip_names))
    fc = g.frame_clip[:-1][natural[: len(world) - 1]]
    np.maximum.at(clip_jump, fc, nat_jump)
    ref = np.maximum(clip_jump[g.node_clip[g.edge_src[tr]]], clip_jump[g.node_clip[g.edge_dst[tr]]])
    out: dict[str, np.ndarray | float] = {
        "edges": tr,
        "jump": tr_jump,
        "jump_ratio": tr_jump / np.maximum(ref, 1e-9),
        "natural_jump_max": float(nat_jump.max(initial=0.0)),
        "transition_jump_max": float(tr_jump.max(initial=0.0)),
    }
    if feet.size:
        sp, planted = planted_speed(world, feet, ground, g.fps)
        src = sp[natural[: len(sp)]][planted[natural[: len(sp)]]]
        bsp, bpl = planted_speed(w, feet, ground, g.fps)
        blend = bsp[bpl]
        per = np.where(
            bpl.any(axis=(1, 2)), (bsp * bpl).sum((1, 2)) / np.maximum(bpl.sum((1, 2)), 1), 0
        )
        out.update(
            slide=per,
            source_slide_mean=float(src.mean()) if src.size else 0.0,
            blend_slide_mean=float(blend.mean()) if blend.size else 0.0,
        )
    return out


def walk_quality(g: MotionGraph, edges: np.ndarray) -> dict[str, float]:
    """Largest joint jump and mean planted-foot speed of a played walk, against the clips'."""
    from .walk import play

    _, _, pos, rot = play(g, edges)
    _, w = forward_kinematics(g.skeleton, pos, rot)
    world, natural = _segment_world(g)
    out = {
        "walk_jump_max": float(jumps(w).max(initial=0.0)),
        "natural_jump_max": float(jumps(world)[natural].max(initial=0.0)),
    }
    feet = foot_joints(g)
    if feet.size:
        ground = np.percentile(world[:, feet, 1], 5, axis=0)
        sp, pl = planted_speed(w, feet, ground, g.fps)
        ssp, spl = planted_speed(world, feet, ground, g.fps)
        out["walk_slide_mean"] = float(sp[pl].mean()) if pl.any() else 0.0
        out["source_slide_mean"] = float(ssp[natural][spl[natural]].mean()) if spl.any() else 0.0
    return out
