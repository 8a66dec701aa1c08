"""Building a motion graph from clips: distances, transitions, blends, pruning, annotation."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from mocap.errors import ConfigError
from mocap.skeleton import Clip, forward_kinematics

from . import branches
from .blend import KovarBlend, ease, move_frames
from .contacts import clip_contacts
from .distance import Windows, align_2d_batch, default_weights, make_windows
from .motion_graph import SEGMENT, TRANSITION, MotionGraph, relative_delta, root_state
from .prune import largest_scc
from .quality import store_source_figures, transition_quality
from .root import bake_root, forward_axis, motion_group, motion_kind
from .transitions import (
    CELL_SECONDS,
    THRESHOLD_FACTOR,
    THRESHOLD_FLOOR,
    Minima,
    clip_scales,
    default_threshold,
    find_minima,
    select_transitions,
)

WINDOW_SECONDS = 1.0 / 3.0
# A blend whose largest joint jump between frames exceeds JUMP_LIMIT x the larger of its two
# clips' largest natural one, or the largest natural jump of all the clips, is dropped after
# blending (then the graph is pruned again): the threshold bounds a window distance, this bounds
# what a viewer sees. Measured: CMU's laugh and hop clips give a few such blends (up to 3.8x)
# once arms weigh a quarter; Bandai's over the clips' largest are runs left mid-stride for a walk
# (the swing foot already at the runs' top speed, the blend adding its pull toward the walk).
JUMP_LIMIT = 1.5
# Jumps under this (m in a frame, 0.3 m/s at 30 fps) never count against the clips' largest: a
# still figure's clips change by a millimetre a frame, and no blend of them would be kept.
JUMP_FLOOR = 0.01
JUMP_ROUNDS = 3  # blend, drop, prune again at most this many times (the frame before may change)
CEILING_FACTOR = 1.25  # candidate minima are kept up to this times the threshold (for re-use)


@dataclass
class Distances:
    """What the distance stage found: windows, candidate minima, the default threshold.

    win: Windows (feature arrays dropped after the scan, index arrays kept); minima: candidate
    local minima up to `ceiling` (C, C) (RMS m, per source and target clip); threshold: (C, C)
    default transition thresholds per source and target clip (RMS m).
    """

    win: Windows
    minima: Minima
    threshold: np.ndarray
    ceiling: np.ndarray
    weights: np.ndarray


@dataclass
class Transitions:
    """Chosen transitions, one per row: leave clip src_clip at frame src_frame (the node's frame),
    blend window frames src_frame+1 .. +k with target frames dst_frame-k .. dst_frame-1, arrive
    at frame dst_frame of dst_clip. cost: window distance (RMS m)."""

    src_clip: np.ndarray
    src_frame: np.ndarray
    dst_clip: np.ndarray
    dst_frame: np.ndarray
    cost: np.ndarray

    def take(self, mask: np.ndarray) -> Transitions:
        return Transitions(*(a[mask] for a in self.__dict__.values()))

    def __len__(self) -> int:
        return int(self.cost.shape[0])


def check_clips(clips: list[Clip]) -> None:
    """Raise ConfigError unless the clips share one skeleton and one frame rate."""
    if not clips:
        raise ConfigError("no clips to build a graph from")
    ref = clips[0]
    for c in clips[1:]:
        if not c.skeleton.same_as(ref.skeleton):
            raise ConfigError(f"clip {c.name!r} has another skeleton than {ref.name!r}")
        if abs(c.fps - ref.fps) > 1e-3 * ref.fps:
            raise ConfigError(
                f"clip {c.name!r} is at {c.fps:.3f} fps, {ref.name!r} at {ref.fps:.3f}"
            )


def window_frames(fps: float, seconds: float = WINDOW_SECONDS) -> int:
    """k: frames per comparison window and blend (1/3 s -> 10 frames at 30 fps), at least 2."""
    return max(2, int(round(seconds * fps)))


def compute_distances(
    clips: list[Clip],
    k: int,
    weights: np.ndarray | None = None,
    threshold: float | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> Distances:
    """Windows of the (baked) clips and their local minima up to CEILING_FACTOR x threshold."""
    weights = default_weights(clips[0].skeleton) if weights is None else np.asarray(weights, float)
    if (
        weights.shape != (clips[0].skeleton.n_joints,)
        or not np.all(weights >= 0)
        or not weights.any()
    ):
        raise ConfigError(
            f"joint weights must be {clips[0].skeleton.n_joints} numbers >= 0, not all 0"
        )
    world = [c.world()[1] for c in clips]
    win = make_windows(world, k, weights, pad=2)
    minima, default, ceiling = scan(win, len(clips), threshold, progress)
    # The feature arrays are only needed for the scan; keep the index arrays.
    win.xz = win.xz[:0]
    win.y = win.y[:0]
    return Distances(win, minima, default, ceiling, weights)


def scan(
    win: Windows,
    n_clips: int,
    threshold: float | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> tuple[Minima, np.ndarray, np.ndarray]:
    """Minima of padded windows under per clip pair ceilings: (minima, default thresholds (C, C),
    ceilings (C, C)); a ceiling is CEILING_FACTOR x the larger of the default and `threshold`."""
    default = default_threshold(win, n_clips)
    scale = clip_scales(win, n_clips)
    ceiling = CEILING_FACTOR * np.maximum(default, threshold or 0.0)
    per_clip = CEILING_FACTOR * np.maximum(
        np.maximum(THRESHOLD_FACTOR * scale, THRESHOLD_FLOOR), threshold or 0.0
    )
    per_window = np.where(win.clip >= 0, per_clip[np.maximum(win.clip, 0)], 0.0)
    minima = find_minima(
        win, float(ceiling.max(initial=0.0)), progress=progress, window_ceiling=per_window
    )
    return minima, default, ceiling


def choose_transitions(
    d: Distances,
    threshold: float | np.ndarray,
    clip_frames: np.ndarray,
    fps: float,
    clip_group: np.ndarray | None = None,
) -> Transitions:
    """The candidate minima at or under `threshold` (m, or (C, C) per clip pair) as Transitions."""
    if np.any(np.asarray(threshold) > d.ceiling * (1 + 1e-9)):
        raise ConfigError(f"threshold {np.max(threshold):g} m is above the distances' ceiling")
    cell = max(1, int(round(CELL_SECONDS * fps)))
    a, b, cost = select_transitions(d.win, d.minima, threshold, clip_frames, cell, clip_group)
    k = d.win.k
    return Transitions(
        src_clip=d.win.clip[a],
        src_frame=d.win.start[a] - 1,
        dst_clip=d.win.clip[b],
        dst_frame=d.win.start[b] + k,
        cost=cost,
    )


def jumpy_transitions(g: MotionGraph, cand: Transitions, quality: dict | None = None) -> np.ndarray:
    """(len(cand),) bool: candidates whose blend in `g` jumps more than JUMP_LIMIT x their clips'
    natural largest jump, or more than both the natural largest of all clips and JUMP_FLOOR
    (graph.quality.transition_quality, `quality` if already measured); candidates pruned away
    are False."""
    q = transition_quality(g) if quality is None else quality
    over = (q["jump_ratio"] > JUMP_LIMIT) | (q["jump"] > max(q["natural_jump_max"], JUMP_FLOOR))
    bad = q["edges"][over]
    span = int(max(g.clip_frames.max(), 1)) + 1

    def key(sc, sf, dc, df):
        pair = len(g.clip_names) * span
        return (np.asarray(sc) * span + sf) * pair + np.asarray(dc) * span + df

    src, dst = g.edge_src[bad], g.edge_dst[bad]
    bad_keys = key(g.node_clip[src], g.node_frame[src], g.node_clip[dst], g.node_frame[dst])
    return np.isin(key(cand.src_clip, cand.src_frame, cand.dst_clip, cand.dst_frame), bad_keys)


def _structure(clip_frames: np.ndarray, t: Transitions):
    """Nodes at every cut of every clip (clip starts, ends, departures, arrivals) and the edges."""
    n_clips = len(clip_frames)
    cut_clip = np.concatenate([np.arange(n_clips), np.arange(n_clips), t.src_clip, t.dst_clip])
    cut_frame = np.concatenate([np.zeros(n_clips, np.int64), clip_frames, t.src_frame, t.dst_frame])
    span = int(clip_frames.max()) + 1
    keys = np.unique(cut_clip * span + cut_frame)
    node_clip, node_frame = keys // span, keys % span
    same = node_clip[1:] == node_clip[:-1]
    seg_src = np.flatnonzero(same)
    seg_dst = seg_src + 1
    tr_src = np.searchsorted(keys, t.src_clip * span + t.src_frame)
    tr_dst = np.searchsorted(keys, t.dst_clip * span + t.dst_frame)
    return node_clip, node_frame, seg_src, seg_dst, tr_src, tr_dst


def prune(clip_frames: np.ndarray, t: Transitions) -> tuple[Transitions, tuple]:
    """Transitions inside the largest strongly connected component (by clip frames covered) and
    the final structure (node_clip, node_frame, seg_src, seg_dst, tr_src, tr_dst, node mask)."""
    keep = np.ones(len(t), dtype=bool)
    while True:
        tk = t.take(keep)
        node_clip, node_frame, seg_src, seg_dst, tr_src, tr_dst = _structure(clip_frames, tk)
        src = np.concatenate([seg_src, tr_src])
        dst = np.concatenate([seg_dst, tr_dst])
        size = np.concatenate([node_frame[seg_dst] - node_frame[seg_src], np.zeros(len(tk))])
        mask = largest_scc(len(node_clip), src, dst, size, node_clip)
        inside = mask[tr_src] & mask[tr_dst]
        if inside.all():
            return tk, (node_clip, node_frame, seg_src, seg_dst, tr_src, tr_dst, mask)
        keep[np.flatnonzero(keep)[~inside]] = False


def _clip_store(clips: list[Clip]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All clip frames: positions (F, J, 3), rotations (F, J, 4), clip offsets (C + 1,)."""
    offsets = np.concatenate([[0], np.cumsum([c.n_frames for c in clips])]).astype(np.int64)
    pos = np.concatenate([c.positions for c in clips]).astype(float)
    rot = np.concatenate([c.rotations for c in clips]).astype(float)
    return pos, rot, offsets


def assemble(
    clips: list[Clip],
    t: Transitions,
    k: int,
    forward: np.ndarray,
    weights: np.ndarray,
    threshold: float,
    transition=KovarBlend(),  # noqa: B008 (frozen dataclass)
) -> MotionGraph:
    """The pruned MotionGraph of baked `clips` joined by transitions `t`, whose frames
    `transition` makes (graph.blend.KovarBlend or Inertialize)."""
    skeleton = clips[0].skeleton
    pelvis = skeleton.pelvis
    clip_frames = np.array([c.n_frames for c in clips], dtype=np.int64)
    t, (node_clip, node_frame, seg_src, seg_dst, tr_src, tr_dst, mask) = prune(clip_frames, t)
    if len(t) == 0 or not mask.any():
        raise ConfigError(
            f"no transitions form a cycle under threshold {threshold:g} m, so every walk would "
            "dead-end; raise --threshold or add clips"
        )
    cpos, crot, coff = _clip_store(clips)

    seg_ok = mask[seg_src] & mask[seg_dst]
    seg_src, seg_dst = seg_src[seg_ok], seg_dst[seg_ok]
    new_id = np.cumsum(mask) - 1
    node_clip, node_frame = node_clip[mask], node_frame[mask]
    # Edges: segments first, then transitions by cost; ordered by source node for the CSR.
    n_seg, n_tr = len(seg_src), len(t)
    e_src = np.concatenate([new_id[seg_src], new_id[tr_src]])
    e_dst = np.concatenate([new_id[seg_dst], new_id[tr_dst]])
    e_kind = np.concatenate([np.full(n_seg, SEGMENT), np.full(n_tr, TRANSITION)]).astype(np.int8)
    e_cost = np.concatenate([np.zeros(n_seg), t.cost])
    order = np.lexsort((e_cost, e_kind, e_src))
    e_src, e_dst, e_kind, e_cost = e_src[order], e_dst[order], e_kind[order], e_cost[order]
    which = order  # < n_seg: segment index, else transition index + n_seg
    e_len = np.where(e_kind == SEGMENT, node_frame[e_dst] - node_frame[e_src], k + 1)
    n_edges = len(e_src)

    # Blends of the kept transitions, target aligned onto the source window (weights as D).
    src_abs = coff[t.src_clip] + t.src_frame + 1  # first frame of the source window
    dst_abs = coff[t.dst_clip] + t.dst_frame - k  # first frame of the target window
    win_idx = np.arange(k)
    s_pos, s_rot = cpos[src_abs[:, None] + win_idx], crot[src_abs[:, None] + win_idx]
    d_pos, d_rot = cpos[dst_abs[:, None] + win_idx], crot[dst_abs[:, None] + win_idx]
    joints = np.flatnonzero(weights > 0)
    s_world = forward_kinematics(skeleton, s_pos, s_rot)[1][..., joints, :].reshape(n_tr, -1, 3)
    d_world = forward_kinematics(skeleton, d_pos, d_rot)[1][..., joints, :].reshape(n_tr, -1, 3)
    align = align_2d_batch(s_world, d_world, np.tile(weights[joints], k))  # (T, 3)
    d_pos, d_rot = move_frames(d_pos, d_rot, pelvis, align[:, None, :])
    b_pos, b_rot = transition.frames(s_pos, s_rot, d_pos, d_rot, float(clips[0].fps))

    # Frame store.
    e_start = np.concatenate([[0], np.cumsum(e_len)[:-1]]).astype(np.int64)
    n = int(e_len.sum())
    j = skeleton.n_joints
    pos = np.empty((n, j, 3))
    rot = np.empty((n, j, 4))
    frame_edge = np.repeat(np.arange(n_edges), e_len)
    frame_clip = np.empty(n, dtype=np.int64)
    frame_clip_frame = np.full(n, -1, dtype=np.int64)
    tr_e = np.flatnonzero(e_kind == TRANSITION)
    # Segments: copy clip frames (one gather for all of them).
    seg_frames = np.flatnonzero(e_kind[frame_edge] == SEGMENT)
    fe = frame_edge[seg_frames]
    local = seg_frames - e_start[fe]
    cf = node_frame[e_src[fe]] + local
    cc = node_clip[e_src[fe]]
    pos[seg_frames] = cpos[coff[cc] + cf]
    rot[seg_frames] = crot[coff[cc] + cf]
    frame_clip[seg_frames] = cc
    frame_clip_frame[seg_frames] = cf
    # Transitions: the departure frame, then the blend.
    ti = which[tr_e] - n_seg
    first = e_start[tr_e]
    dep = coff[t.src_clip[ti]] + t.src_frame[ti]
    pos[first], rot[first] = cpos[dep], crot[dep]
    frame_clip[first] = t.src_clip[ti]
    frame_clip_frame[first] = t.src_frame[ti]
    blend_idx = first[:, None] + 1 + win_idx
    pos[blend_idx] = b_pos[ti]
    rot[blend_idx] = b_rot[ti]
    frame_clip[blend_idx] = t.src_clip[ti][:, None]
    # Contacts from the clips: a blended frame takes the one of its two clip frames that weighs
    # more in the blend.
    clip_contact, ground = clip_contacts(skeleton, cpos, crot, coff[:-1], float(clips[0].fps))
    contact = np.empty((n,) + clip_contact.shape[1:], dtype=bool)
    contact[seg_frames] = clip_contact[coff[cc] + cf]
    contact[first] = clip_contact[dep]
    from_src = ease(k) >= 0.5
    contact[blend_idx] = np.where(
        from_src[None, :, None, None],
        clip_contact[src_abs[ti][:, None] + win_idx],
        clip_contact[dst_abs[ti][:, None] + win_idx],
    )

    # Root motion: within edges from the stored frames; after an edge's last frame, to the next
    # node's clip frame expressed in the edge's coordinates (moved by the alignment for blends).
    state = root_state(pos[:, pelvis], rot[:, pelvis], forward)
    nxt = np.empty((n, 3))
    nxt[:-1] = state[1:]
    last = e_start + e_len - 1
    dst_abs_frame = coff[node_clip[e_dst]] + node_frame[e_dst]
    arrive = root_state(cpos[dst_abs_frame, pelvis], crot[dst_abs_frame, pelvis], forward)
    tr_align = np.zeros((n_edges, 3))
    tr_align[tr_e] = align[ti]
    th, x0, z0 = tr_align[:, 0], tr_align[:, 1], tr_align[:, 2]
    c, s = np.cos(th), np.sin(th)
    moved = np.stack(
        [
            c * arrive[:, 0] + s * arrive[:, 1] + x0,
            -s * arrive[:, 0] + c * arrive[:, 1] + z0,
            arrive[:, 2] + th,
        ],
        axis=-1,
    )
    nxt[last] = moved
    frame_delta = relative_delta(state, nxt)

    ptr = np.searchsorted(e_src, np.arange(len(node_clip) + 1)).astype(np.int64)
    g = MotionGraph(
        fps=float(clips[0].fps),
        skeleton=skeleton,
        forward=np.asarray(forward, dtype=float),
        window=int(k),
        threshold=float(threshold),
        positions=pos.astype(np.float32),
        rotations=rot.astype(np.float32),
        frame_delta=frame_delta,
        frame_edge=frame_edge.astype(np.int64),
        frame_clip=frame_clip,
        frame_clip_frame=frame_clip_frame,
        edge_src=e_src.astype(np.int64),
        edge_dst=e_dst.astype(np.int64),
        edge_start=e_start,
        edge_len=e_len.astype(np.int64),
        edge_kind=e_kind,
        edge_cost=e_cost.astype(float),
        edge_offset=np.zeros((n_edges, 3)),
        node_clip=node_clip.astype(np.int64),
        node_frame=node_frame.astype(np.int64),
        node_out_ptr=ptr,
        node_out_edges=np.arange(n_edges, dtype=np.int64),
        node_default_edge=np.zeros(len(node_clip), dtype=np.int64),
        branch_nodes=np.zeros(0, dtype=np.int64),
        clip_names=np.array([c.name for c in clips], dtype=str),
        clip_kinds=np.array([motion_kind(c, forward) for c in clips], dtype=str),
        clip_frames=clip_frames,
    )
    g.edge_align = tr_align
    g.frame_contact, g.contact_ground = contact, ground
    # Target windows per transition edge (edge order), for run-time inertialization.
    g.target_positions = d_pos[ti].astype(np.float32)
    g.target_rotations = d_rot[ti].astype(np.float32)
    g.target_contact = clip_contact[dst_abs[ti][:, None] + win_idx]
    return branches.annotate(g)


@dataclass
class BuildResult:
    """A built graph and what was found on the way (for reports and pictures)."""

    graph: MotionGraph
    distances: Distances
    candidates: Transitions  # all transitions under the threshold, before pruning
    threshold: float | np.ndarray  # as used: a number, or (C, C) per clip pair
    quality: dict | None = None  # transition_quality(graph) when the build measured it already


def prepare(clips: list[Clip]) -> tuple[list[Clip], np.ndarray]:
    """Checked, pelvis-baked clips and their facing axis."""
    check_clips(clips)
    baked = [bake_root(c) for c in clips]
    return baked, forward_axis(baked)


def build_graph(
    clips: list[Clip],
    threshold: float | None = None,
    window_seconds: float = WINDOW_SECONDS,
    weights: np.ndarray | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    transition=KovarBlend(),  # noqa: B008 (frozen dataclass)
) -> BuildResult:
    """Distances, transitions under `threshold` (RMS m; default: see default_threshold), their
    frames (`transition`: graph.blend.KovarBlend or Inertialize), pruning to the largest
    strongly connected component and branch annotation."""
    if threshold is not None and not (np.isfinite(threshold) and threshold > 0):
        raise ConfigError(f"threshold must be a positive number of meters, got {threshold}")
    baked, forward = prepare(clips)
    k = window_frames(baked[0].fps, window_seconds)
    d = compute_distances(baked, k, weights, threshold, progress)
    thr = d.threshold if threshold is None else float(threshold)
    clip_frames = np.array([c.n_frames for c in baked], dtype=np.int64)
    groups = np.unique([motion_group(c, forward) for c in baked], return_inverse=True)[1]
    cand = choose_transitions(d, thr, clip_frames, baked[0].fps, groups)
    g = assemble(baked, cand, k, forward, d.weights, float(np.max(thr)), transition)
    quality = transition_quality(g)
    dropped = 0
    for _ in range(JUMP_ROUNDS):
        jumpy = jumpy_transitions(g, cand, quality)
        if not jumpy.any():
            break
        dropped += int(jumpy.sum())
        cand = cand.take(~jumpy)
        g = assemble(baked, cand, k, forward, d.weights, float(np.max(thr)), transition)
        quality = transition_quality(g)
    g.info.update(
        threshold_min=float(np.min(thr)),
        threshold_median=float(np.median(thr)),
        threshold_fixed=float(threshold is not None),
        candidates=float(len(cand)),
        dropped_jumpy=float(dropped),
        minima=float(len(d.minima.src)),
        inertialized=float(transition.name == "inertialize"),
    )
    store_source_figures(g)
    return BuildResult(g, d, cand, thr, quality)
