"""The `graph.npz` artifact: one writer and one validating loader for MotionGraph."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mocap.artifacts import load_npz, save_npz
from mocap.errors import ArtifactError
from mocap.skeleton import Skeleton, skeleton_problem

from .motion_graph import SEGMENT, TRANSITION, MotionGraph

KIND = "graph"
VERSION = 1

# name -> (numpy dtype kind letters allowed, shape in symbols); J joints, S end sites, N frames,
# E edges, V nodes, C clips, B branch nodes, V1 = V + 1.
_SCHEMA: dict[str, tuple[str, tuple]] = {
    "fps": ("f", ()),
    "window": ("iu", ()),
    "threshold": ("f", ()),
    "forward": ("f", (3,)),
    "skel_names": ("U", ("J",)),
    "skel_parents": ("iu", ("J",)),
    "skel_offsets": ("f", ("J", 3)),
    "skel_channels": ("U", ("J",)),
    "skel_end_sites": ("iu", ("S",)),
    "skel_end_offsets": ("f", ("S", 3)),
    "positions": ("f", ("N", "J", 3)),
    "rotations": ("f", ("N", "J", 4)),
    "frame_delta": ("f", ("N", 3)),
    "frame_edge": ("iu", ("N",)),
    "frame_clip": ("iu", ("N",)),
    "frame_clip_frame": ("iu", ("N",)),
    "edge_src": ("iu", ("E",)),
    "edge_dst": ("iu", ("E",)),
    "edge_start": ("iu", ("E",)),
    "edge_len": ("iu", ("E",)),
    "edge_kind": ("iu", ("E",)),
    "edge_cost": ("f", ("E",)),
    "edge_offset_1s": ("f", ("E", 3)),
    "edge_align": ("f", ("E", 3)),
    "node_clip": ("iu", ("V",)),
    "node_frame": ("iu", ("V",)),
    "node_out_ptr": ("iu", ("V1",)),
    "node_out_edges": ("iu", ("E",)),
    "node_default_edge": ("iu", ("V",)),
    "branch_nodes": ("iu", ("B",)),
    "clip_names": ("U", ("C",)),
    "clip_kinds": ("U", ("C",)),
    "clip_frames": ("iu", ("C",)),
    "info_keys": ("U", ("I",)),
    "info_values": ("f", ("I",)),
}
_FIELDS = [k for k in _SCHEMA if not k.startswith(("skel_", "info_"))]


def save_graph(path: str | os.PathLike, g: MotionGraph) -> Path:
    """Write `g` to `path` atomically as a version-1 "graph" artifact."""
    arrays = {k: np.asarray(getattr(g, k)) for k in _FIELDS if k != "edge_align"}
    align = g.edge_align if g.edge_align is not None else np.zeros((g.n_edges, 3))
    arrays["edge_align"] = np.asarray(align, dtype=float)
    s = g.skeleton
    arrays.update(
        skel_names=np.array(s.names, dtype=str),
        skel_parents=np.asarray(s.parents, dtype=np.int64),
        skel_offsets=np.asarray(s.offsets, dtype=float),
        skel_channels=np.array([" ".join(c) for c in s.channels], dtype=str),
        skel_end_sites=np.asarray(s.end_sites, dtype=np.int64),
        skel_end_offsets=np.asarray(s.end_offsets, dtype=float).reshape(-1, 3),
        info_keys=np.array(list(g.info), dtype=str).reshape(-1),
        info_values=np.array([float(v) for v in g.info.values()], dtype=float).reshape(-1),
    )
    _validate(str(path), arrays)
    return save_npz(path, KIND, VERSION, arrays)


def load_graph(path: str | os.PathLike) -> MotionGraph:
    """Read a graph artifact, checking keys, shapes, dtypes, index ranges and the stored skeleton
    (ArtifactError naming the file)."""
    data = load_npz(path, KIND, VERSION, required=tuple(_SCHEMA), optional=())
    _validate(str(path), data)
    skeleton = Skeleton(
        names=tuple(str(n) for n in data["skel_names"]),
        parents=data["skel_parents"].astype(np.int64),
        offsets=data["skel_offsets"].astype(float),
        channels=tuple(tuple(str(c).split()) for c in data["skel_channels"]),
        end_sites=data["skel_end_sites"].astype(np.int64),
        end_offsets=data["skel_end_offsets"].astype(float),
    )
    kw = {k: data[k] for k in _FIELDS}
    for k in ("fps", "threshold"):
        kw[k] = float(kw[k])
    kw["window"] = int(kw["window"])
    info = {str(k): float(v) for k, v in zip(data["info_keys"], data["info_values"], strict=True)}
    return MotionGraph(skeleton=skeleton, info=info, **kw)


def _validate(path: str, d: dict[str, np.ndarray]) -> None:
    sizes: dict[str, int] = {}
    for name, (kinds, shape) in _SCHEMA.items():
        a = np.asarray(d[name])
        if a.dtype.kind not in kinds:
            raise ArtifactError(
                path, f"graph array {name!r} has dtype {a.dtype}, expected kind {kinds!r}"
            )
        if a.ndim != len(shape):
            raise ArtifactError(
                path, f"graph array {name!r} has shape {a.shape}, expected {len(shape)} axes"
            )
        for axis, (want, got) in enumerate(zip(shape, a.shape, strict=True)):
            if isinstance(want, int):
                if got != want:
                    raise ArtifactError(
                        path, f"graph array {name!r} axis {axis} is {got}, expected {want}"
                    )
            elif sizes.setdefault(want, got) != got:
                raise ArtifactError(
                    path,
                    f"graph array {name!r} axis {axis} is {got}, expected {want}={sizes[want]}",
                )
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise ArtifactError(path, f"graph array {name!r} holds NaN or infinity")
    if sizes["V1"] != sizes["V"] + 1:
        raise ArtifactError(path, "node_out_ptr must have one entry more than there are nodes")
    n, e, v = sizes["N"], sizes["E"], sizes["V"]
    ptr = np.asarray(d["node_out_ptr"])
    index_arrays = (
        "edge_src",
        "edge_dst",
        "edge_start",
        "node_out_edges",
        "node_default_edge",
        "frame_edge",
        "frame_clip",
        "branch_nodes",
        "node_clip",
        "node_frame",
        "node_out_ptr",
        "edge_len",
    )
    checks = [
        (all(np.all(np.asarray(d[k]) >= 0) for k in index_arrays), "a negative index"),
        (
            np.all((d["edge_src"] < v) & (d["edge_dst"] < v)),
            "edge_src/edge_dst name a missing node",
        ),
        (np.all(d["edge_len"] >= 1), "an edge has no frames"),
        (np.all(d["edge_start"] + d["edge_len"] <= n), "an edge runs past the frame store"),
        (
            ptr[0] == 0 and ptr[-1] == e and np.all(np.diff(ptr) >= 0),
            "node_out_ptr is not a CSR index",
        ),
        (np.all(d["node_out_edges"] < e), "node_out_edges names a missing edge"),
        (np.all(d["node_default_edge"] < e), "node_default_edge names a missing edge"),
        (np.all(d["frame_edge"] < e), "frame_edge names a missing edge"),
        (np.all(d["branch_nodes"] < v), "branch_nodes names a missing node"),
        (np.all(d["node_clip"] < sizes["C"]), "node_clip names a missing clip"),
        (np.all(d["frame_clip"] < sizes["C"]), "frame_clip names a missing clip"),
        (np.all(np.isin(d["edge_kind"], (SEGMENT, TRANSITION))), "edge_kind is not 0 or 1"),
        (float(np.asarray(d["fps"])) > 0, "fps must be positive"),
        (int(np.asarray(d["window"])) >= 1, "window must be at least 1 frame"),
    ]
    for ok, problem in checks:
        if not ok:
            raise ArtifactError(path, f"corrupt graph: {problem}")
    # Frame indices inside their clips (needs node_clip / frame_clip checked above).
    clip_frames = np.asarray(d["clip_frames"])
    if np.any(d["node_frame"] >= clip_frames[d["node_clip"]]):
        raise ArtifactError(path, "corrupt graph: node_frame runs past its clip's frames")
    fcf = np.asarray(d["frame_clip_frame"])
    if np.any(fcf < -1) or np.any(fcf >= clip_frames[d["frame_clip"]]):
        raise ArtifactError(path, "corrupt graph: frame_clip_frame runs past its clip's frames")
    problem = skeleton_problem(
        d["skel_parents"], d["skel_names"], d["skel_channels"], d["skel_end_sites"]
    )
    if problem is not None:
        raise ArtifactError(path, f"corrupt graph: skeleton {problem}")


DISTANCES_KIND = "distances"
DISTANCES_VERSION = 1
_DIST_KEYS = (
    "fps",
    "window",
    "ceiling",
    "threshold",
    "clip_names",
    "clip_frames",
    "window_clip",
    "window_start",
    "minima_src",
    "minima_dst",
    "minima_dist",
    "small",
    "small_step",
)


def save_distances(path: str | os.PathLike, d, clip_names, clip_frames, fps: float) -> Path:
    """Write the distance stage (a graph.build.Distances) without any N x N array: the windows'
    clip/start, candidate minima, the (C, C) default thresholds and the sampled matrix."""
    return save_npz(
        path,
        DISTANCES_KIND,
        DISTANCES_VERSION,
        {
            "fps": np.float64(fps),
            "window": np.int64(d.win.k),
            "ceiling": np.asarray(d.ceiling, dtype=float),
            "threshold": np.asarray(d.threshold, dtype=float),
            "clip_names": np.array(clip_names, dtype=str),
            "clip_frames": np.asarray(clip_frames, dtype=np.int64),
            "window_clip": d.win.clip,
            "window_start": d.win.start,
            "minima_src": d.minima.src,
            "minima_dst": d.minima.dst,
            "minima_dist": d.minima.dist,
            "small": d.minima.small,
            "small_step": np.int64(d.minima.step),
        },
    )


def load_distances(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a distances artifact (ArtifactError when wrong, stale or inconsistent)."""
    d = load_npz(path, DISTANCES_KIND, DISTANCES_VERSION, required=_DIST_KEYS, optional=())
    n = d["window_clip"].shape[0]
    c = d["clip_names"].shape[0]
    ok = (
        d["window_start"].shape == (n,)
        and d["threshold"].shape == (c, c)
        and d["ceiling"].shape == (c, c)
        and d["minima_src"].shape == d["minima_dst"].shape == d["minima_dist"].shape
        and np.all((d["minima_src"] >= 0) & (d["minima_src"] < n))
        and np.all((d["minima_dst"] >= 0) & (d["minima_dst"] < n))
        and d["small"].ndim == 2
    )
    if not ok:
        raise ArtifactError(str(path), "corrupt distances artifact: inconsistent shapes or indices")
    return d
