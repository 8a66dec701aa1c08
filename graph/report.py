"""Tables (pandas) describing a built graph: what was kept, transitions by kind, branch points."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .motion_graph import SEGMENT, STANDING_SPEED, TRANSITION, MotionGraph

KIND_ORDER = ["standing", "walk", "turn", "run", "other"]
# Local motion where a transition leaves and arrives (`motion_table`): clip kinds say nothing about
# the standing starts and stops inside CMU's clips. Root speed and turning rate over the first and
# last END_SECONDS of the blend, where the ease weight is near 1 (source) or 0 (target).
MOTION_ORDER = ["standing", "walk", "turn", "run"]
END_SECONDS = 0.1
RUN_SPEED = 2.0  # m/s
TURN_RATE = np.radians(30.0)  # rad/s


def summary_table(g: MotionGraph) -> pd.DataFrame:
    """One row of totals: nodes, edges, transitions, branch points, seconds and fraction kept."""
    seg = g.edge_kind == SEGMENT
    tr = g.edge_kind == TRANSITION
    kept = int(g.edge_len[seg].sum())
    total = int(g.clip_frames.sum())
    sc, dc = g.node_clip[g.edge_src[tr]], g.node_clip[g.edge_dst[tr]]
    return pd.DataFrame(
        [
            {
                "nodes": g.n_nodes,
                "edges": g.n_edges,
                "transitions": int(tr.sum()),
                "cross_clip": int((sc != dc).sum()),
                "self_clip": int((sc == dc).sum()),
                "branch_nodes": int(len(g.branch_nodes)),
                "clips_kept": int(len(np.unique(g.node_clip))),
                "clips": int(len(g.clip_names)),
                "kept_s": round(kept / g.fps, 1),
                "total_s": round(total / g.fps, 1),
                "kept_fraction": round(kept / max(total, 1), 3),
                "store_frames": g.n_frames,
            }
        ]
    )


def clip_table(g: MotionGraph) -> pd.DataFrame:
    """Per source clip: kind, frames, frames kept in clip segments, fraction, transitions out/in."""
    seg = g.edge_kind == SEGMENT
    tr = g.edge_kind == TRANSITION
    c = len(g.clip_names)
    kept = np.bincount(g.node_clip[g.edge_src[seg]], weights=g.edge_len[seg], minlength=c)
    out = np.bincount(g.node_clip[g.edge_src[tr]], minlength=c)
    inc = np.bincount(g.node_clip[g.edge_dst[tr]], minlength=c)
    return pd.DataFrame(
        {
            "clip": g.clip_names,
            "kind": g.clip_kinds,
            "frames": g.clip_frames,
            "kept_frames": kept.astype(int),
            "kept_fraction": np.round(kept / np.maximum(g.clip_frames, 1), 3),
            "transitions_out": out,
            "transitions_in": inc,
        }
    )


def kind_table(g: MotionGraph) -> pd.DataFrame:
    """Transitions counted by source kind (rows) and target kind (columns), cross-clip only,
    with a `self` column for transitions from a clip into itself."""
    tr = g.edge_kind == TRANSITION
    sc, dc = g.node_clip[g.edge_src[tr]], g.node_clip[g.edge_dst[tr]]
    kinds = [k for k in KIND_ORDER if k in set(g.clip_kinds)]
    table = pd.DataFrame(0, index=pd.Index(kinds, name="from \\ to"), columns=kinds + ["self"])
    sk, dk = g.clip_kinds[sc], g.clip_kinds[dc]
    cross = sc != dc
    for a, b in zip(sk[cross], dk[cross], strict=True):
        table.loc[a, b] += 1
    for a in sk[~cross]:
        table.loc[a, "self"] += 1
    return table


def classify_motion(speed: np.ndarray, turn_rate: np.ndarray) -> np.ndarray:
    """(...) "standing" below STANDING_SPEED (m/s), "run" from RUN_SPEED, else "turn" from
    TURN_RATE (|rad/s|), else "walk"."""
    out = np.where(np.abs(turn_rate) >= TURN_RATE, "turn", "walk").astype("<U8")
    out[speed >= RUN_SPEED] = "run"
    out[speed < STANDING_SPEED] = "standing"
    return out


def transition_motion(g: MotionGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transition edges (T,) and their local motion (`classify_motion`) where they leave (the
    first END_SECONDS of the edge) and where they arrive (its last END_SECONDS)."""
    tr = np.flatnonzero(g.edge_kind == TRANSITION)
    m = max(1, int(round(END_SECONDS * g.fps)))
    offs = np.arange(m)

    def motion(first: np.ndarray) -> np.ndarray:
        d = g.frame_delta[first[:, None] + offs].astype(float)  # (T, m, 3)
        speed = np.hypot(d[..., 0], d[..., 1]).mean(axis=1) * g.fps
        return classify_motion(speed, d[..., 2].mean(axis=1) * g.fps)

    start = g.edge_start[tr]
    # The last m steps between frames of the edge itself (a transition has k + 1 frames).
    return tr, motion(start), motion(start + np.maximum(g.edge_len[tr] - 1 - m, 0))


def motion_table(g: MotionGraph) -> pd.DataFrame:
    """Transitions counted by the local motion where they leave (rows) and where they arrive
    (columns), any clips (`transition_motion`)."""
    _, src, dst = transition_motion(g)
    code = {name: i for i, name in enumerate(MOTION_ORDER)}
    counts = np.zeros((len(MOTION_ORDER),) * 2, dtype=np.int64)
    np.add.at(counts, ([code[m] for m in src], [code[m] for m in dst]), 1)
    return pd.DataFrame(
        counts, index=pd.Index(MOTION_ORDER, name="from \\ to"), columns=MOTION_ORDER
    )


def branch_table(g: MotionGraph) -> pd.DataFrame:
    """One row per alternative at every branch node: where it takes the root at the look-ahead."""
    rows = []
    ptr = g.node_out_ptr
    for v in g.branch_nodes:
        for e in g.node_out_edges[ptr[v] : ptr[v + 1]]:
            dx, dz, dyaw = g.edge_offset[e]
            rows.append(
                (
                    int(v),
                    int(e),
                    "transition" if g.edge_kind[e] == TRANSITION else "clip",
                    g.clip_names[g.node_clip[v]],
                    g.clip_kinds[g.node_clip[g.edge_dst[e]]],
                    round(float(g.edge_cost[e]), 4),
                    round(float(dx), 3),
                    round(float(dz), 3),
                    round(float(np.degrees(dyaw)), 1),
                )
            )
    return pd.DataFrame(
        rows,
        columns=[
            "node",
            "edge",
            "kind",
            "at_clip",
            "to_kind",
            "cost_m",
            "dx_m",
            "dz_m",
            "dyaw_deg",
        ],
    )


def node_table(g: MotionGraph) -> pd.DataFrame:
    """One row per node: clip, frame, kind, out-degree, in-degree."""
    return pd.DataFrame(
        {
            "clip": g.clip_names[g.node_clip],
            "frame": g.node_frame,
            "kind": g.clip_kinds[g.node_clip],
            "out": np.diff(g.node_out_ptr),
            "in": np.bincount(g.edge_dst, minlength=g.n_nodes),
        }
    )


def edge_table(g: MotionGraph) -> pd.DataFrame:
    """One row per edge: ends, kind, frames, seconds, cost, offset at the look-ahead."""
    return pd.DataFrame(
        {
            "src": g.edge_src,
            "dst": g.edge_dst,
            "kind": np.where(g.edge_kind == TRANSITION, "transition", "clip"),
            "from_clip": g.clip_names[g.node_clip[g.edge_src]],
            "to_clip": g.clip_names[g.node_clip[g.edge_dst]],
            "start": g.edge_start,
            "frames": g.edge_len,
            "seconds": np.round(g.edge_len / g.fps, 3),
            "cost_m": np.round(g.edge_cost, 4),
            "dx_lookahead": np.round(g.edge_offset[:, 0], 3),
            "dz_lookahead": np.round(g.edge_offset[:, 1], 3),
            "dyaw_lookahead_deg": np.round(np.degrees(g.edge_offset[:, 2]), 1),
        }
    )
