"""The `graph.npz` artifact: one writer and one validating loader for MotionGraph."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mocap.artifacts import load_npz, save_npz
from mocap.errors import ArtifactError
from mocap.skeleton import Skeleton, skeleton_problem

from .branches import MAX_LOOKAHEAD
from .contacts import find_legs
from .motion_graph import SEGMENT, TRANSITION, MotionGraph

KIND = "graph"
VERSION = 4
# The advice the loader gives with a file of an older version (nothing here reads one).
OLDER = "rebuild it with `pipeline build-graph` (then `pipeline annotate` for another look-ahead)"

# name -> (numpy dtype kind letters allowed, shape in symbols); J joints, S end sites, N frames,
# E edges, V nodes, C clips, B branch nodes, V1 = V + 1, A = 1 look-ahead (0: not annotated),
# L legs with foot contacts (2, or 0 for a skeleton without recognizable legs), T transitions
# whose target windows are stored (all of them, or 0), K frames per window (the graph's window).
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
    "edge_offset": ("f", ("E", 3)),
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
    "lookahead": ("f", ("A",)),
    "info_keys": ("U", ("I",)),
    "info_values": ("f", ("I",)),
    "frame_contact": ("b", ("N", "L", 2)),
    "contact_ground": ("f", ("L", 2)),
    "target_positions": ("f", ("T", "K", "J", 3)),
    "target_rotations": ("f", ("T", "K", "J", 4)),
    "target_contact": ("b", ("T", "K", "L", 2)),
}
_TARGETS = ("target_positions", "target_rotations", "target_contact")
_FIELDS = [
    k
    for k in _SCHEMA
    if not k.startswith(("skel_", "info_"))
    and k not in ("lookahead", "frame_contact", "contact_ground", *_TARGETS)
]


def save_graph(path: str | os.PathLike, g: MotionGraph) -> Path:
    """Write `g` to `path` atomically as a version-4 "graph" artifact."""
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
        lookahead=np.array([] if g.lookahead is None else [g.lookahead], dtype=float),
        info_keys=np.array(list(g.info), dtype=str).reshape(-1),
        info_values=np.array([float(v) for v in g.info.values()], dtype=float).reshape(-1),
        frame_contact=np.asarray(g.contacts(), dtype=bool),
        contact_ground=np.zeros((0, 2))
        if g.contact_ground is None
        else np.asarray(g.contact_ground, dtype=float).reshape(-1, 2),
    )
    arrays.update(_targets_of(g))
    _validate(str(path), arrays)
    return save_npz(path, KIND, VERSION, arrays)


def _targets_of(g: MotionGraph) -> dict[str, np.ndarray]:
    """The transitions' target windows as stored: none (T = 0) when the graph has none."""
    j, k, legs = g.skeleton.n_joints, g.window, g.contacts().shape[1]
    if g.target_positions is None:
        return {
            "target_positions": np.zeros((0, k, j, 3), np.float32),
            "target_rotations": np.zeros((0, k, j, 4), np.float32),
            "target_contact": np.zeros((0, k, legs, 2), bool),
        }
    contact = g.target_contact
    if contact is None:
        contact = np.zeros(g.target_positions.shape[:2] + (legs, 2), bool)
    return {
        "target_positions": np.asarray(g.target_positions, dtype=np.float32),
        "target_rotations": np.asarray(g.target_rotations, dtype=np.float32),
        "target_contact": np.asarray(contact, dtype=bool),
    }


# Bounds of a plausible graph: a rate between 1 and 1000 fps; nobody moves faster than 100 m/s,
# so one frame's root step is at most MAX_SPEED / fps; no stored position, offset or branch
# offset is farther than MAX_METERS (or, for angles, larger than MAX_METERS radians).
MIN_FPS, MAX_FPS = 1.0, 1000.0
MAX_SPEED = 100.0  # m/s
MAX_METERS = 1e4
_INT64 = np.iinfo(np.int64).max
# The dtypes MotionGraph documents; arrays read are converted to them after their checks.
_FLOAT32 = ("positions", "rotations")
_INT8 = ("edge_kind",)


def load_graph(path: str | os.PathLike) -> MotionGraph:
    """Read a graph artifact, checking keys, shapes, dtypes, bounds, index ranges, the CSR
    adjacency, default edges, branch nodes, the look-ahead and the stored skeleton (ArtifactError
    naming the file, the field and the bound; an older version: rebuild it)."""
    data = load_npz(path, KIND, VERSION, required=tuple(_SCHEMA), optional=(), remake=OLDER)
    _validate(str(path), data)
    data = _converted(data)
    skeleton = Skeleton(
        names=tuple(str(n) for n in data["skel_names"]),
        parents=data["skel_parents"],
        offsets=data["skel_offsets"],
        channels=tuple(tuple(str(c).split()) for c in data["skel_channels"]),
        end_sites=data["skel_end_sites"],
        end_offsets=data["skel_end_offsets"],
    )
    kw = {k: data[k] for k in _FIELDS}
    for k in ("fps", "threshold"):
        kw[k] = float(kw[k])
    kw["window"] = int(kw["window"])
    lookahead = float(data["lookahead"][0]) if len(data["lookahead"]) else None
    info = {str(k): float(v) for k, v in zip(data["info_keys"], data["info_values"], strict=True)}
    targets = {k: data[k] if len(data[k]) else None for k in _TARGETS}
    return MotionGraph(
        skeleton=skeleton,
        lookahead=lookahead,
        info=info,
        frame_contact=data["frame_contact"],
        contact_ground=data["contact_ground"],
        **targets,
        **kw,
    )


def _converted(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The checked arrays in MotionGraph's dtypes: int64 (int8 edge kinds), float32 frames,
    float64 otherwise, text as it is."""
    out = {}
    for name, (kinds, _shape) in _SCHEMA.items():
        a = np.asarray(d[name])
        if "f" in kinds:
            out[name] = a.astype(
                np.float32 if name in _FLOAT32 + _TARGETS else np.float64, copy=False
            )
        elif kinds == "b":
            out[name] = a.astype(bool, copy=False)
        elif "i" in kinds:
            out[name] = a.astype(np.int8 if name in _INT8 else np.int64, copy=False)
        else:
            out[name] = a
    return out


def _validate(path: str, d: dict[str, np.ndarray]) -> None:
    """Raise ArtifactError naming `path`, the field and the bound at the first inconsistency."""

    def bad(problem: str) -> ArtifactError:
        return ArtifactError(path, f"corrupt graph: {problem}")

    sizes = _check_layout(path, d)
    n, e, v, c = sizes["N"], sizes["E"], sizes["V"], sizes["C"]
    if v == 0 or e == 0 or n == 0:
        raise bad(f"{v} nodes, {e} edges, {n} frames (a graph needs at least one of each)")
    # Integers: in range before any of them is used as an index.
    ints = {
        k: np.asarray(d[k]).astype(np.int64) for k, (kinds, _) in _SCHEMA.items() if "i" in kinds
    }
    # name -> (lowest, one past the highest, what the values index)
    ranges = {
        "edge_src": (0, v, "node"),
        "edge_dst": (0, v, "node"),
        "node_out_edges": (0, e, "edge"),
        "node_default_edge": (0, e, "edge"),
        "frame_edge": (0, e, "edge"),
        "branch_nodes": (0, v, "node"),
        "node_clip": (0, c, "clip"),
        "frame_clip": (0, c, "clip"),
        "edge_start": (0, n, "frame"),
        "node_out_ptr": (0, e + 1, "edge"),
        "edge_len": (1, n + 1, None),
        "window": (1, n + 1, None),
        "edge_kind": (SEGMENT, TRANSITION + 1, None),
        "frame_clip_frame": (-1, _INT64, None),
        "node_frame": (0, _INT64, None),
        "clip_frames": (0, _INT64, None),
    }
    for name, (lo, top, what) in ranges.items():
        a = np.asarray(d[name])
        if a.dtype.kind == "u" and a.size and int(a.max()) > _INT64:
            raise bad(f"{name} holds {int(a.max())}, past the int64 range")
        x = ints[name]
        if not x.size:
            continue
        small, big = int(x.min()), int(x.max())
        if name == "edge_kind" and (small < lo or big >= top):
            raise bad(f"edge_kind is not 0 or 1 (found {small if small < lo else big})")
        if small < lo:
            if name in ("window", "edge_len"):
                raise bad(f"{name} must be at least 1 frame (found {small})")
            below = "a negative index" if lo == 0 else f"a value below {lo}"
            raise bad(f"{name} holds {below} ({small})")
        if big >= top:
            if what is not None:
                raise bad(f"{name} names a missing {what} ({big}; there are {top})")
            raise bad(f"{name} {big} is longer than the {n}-frame store")
    _check_numbers(path, d)
    ptr = ints["node_out_ptr"]
    if ptr[0] != 0 or ptr[-1] != e or np.any(np.diff(ptr) < 0):
        raise bad(f"node_out_ptr is not a CSR index (must rise from 0 to the {e} edges)")
    n_out = np.diff(ptr)
    if np.any(n_out < 1):
        raise bad(f"node {int(np.argmax(n_out < 1))} has no out-edge (a walk would dead-end)")
    slot_node = np.repeat(np.arange(v), n_out)
    out = ints["node_out_edges"]
    if np.any(ints["edge_src"][out] != slot_node):
        slot = int(np.argmax(ints["edge_src"][out] != slot_node))
        raise bad(
            f"node_out_edges lists edge {int(out[slot])} among the out-edges of node "
            f"{int(slot_node[slot])}, but it leaves node {int(ints['edge_src'][out[slot]])}"
        )
    if np.any(np.bincount(out, minlength=e) != 1):
        raise bad("node_out_edges must list every edge exactly once")
    default = ints["node_default_edge"]
    if np.any(ints["edge_src"][default] != np.arange(v)):
        node = int(np.argmax(ints["edge_src"][default] != np.arange(v)))
        raise bad(
            f"node_default_edge of node {node} is edge {int(default[node])}, which leaves "
            f"node {int(ints['edge_src'][default[node]])}"
        )
    branch = np.flatnonzero(n_out >= 2)
    if not np.array_equal(ints["branch_nodes"], branch):
        raise bad(
            f"branch_nodes must be the {len(branch)} nodes with 2 or more out-edges, in order "
            f"(found {len(ints['branch_nodes'])})"
        )
    # Edges tile the frame store in edge order; frame_edge says which edge plays each frame.
    start, length = ints["edge_start"], ints["edge_len"]
    if (
        start[0] != 0
        or np.any(start[1:] != start[:-1] + length[:-1])
        or start[-1] + length[-1] != n
    ):
        raise bad("edges must play consecutive ranges of the frame store, from frame 0 to its end")
    if np.any(ints["frame_edge"] != np.repeat(np.arange(e), length)):
        raise bad("frame_edge does not name the edge playing each frame")
    clip_frames = ints["clip_frames"]
    if np.any(ints["node_frame"] >= clip_frames[ints["node_clip"]]):
        raise bad("node_frame runs past its clip's frames")
    if np.any(ints["frame_clip_frame"] >= clip_frames[ints["frame_clip"]]):
        raise bad("frame_clip_frame runs past its clip's frames")
    problem = skeleton_problem(
        d["skel_parents"], d["skel_names"], d["skel_channels"], d["skel_end_sites"]
    )
    if problem is not None:
        raise bad(f"skeleton {problem}")
    legs = _legs_of(d)
    if sizes["L"] not in (0, legs):  # 0: a graph made without contacts
        raise bad(f"frame_contact has {sizes['L']} legs, the skeleton has {legs}")
    n_tr = int((ints["edge_kind"] == TRANSITION).sum())
    if sizes["T"] not in (0, n_tr):
        raise bad(f"target windows of {sizes['T']} transitions, the graph has {n_tr}")
    if sizes["T"] and sizes["K"] != int(ints["window"]):
        window = int(ints["window"])
        raise bad(f"target windows of {sizes['K']} frames, the graph's window is {window}")


def _legs_of(d: dict[str, np.ndarray]) -> int:
    """How many legs graph.contacts.find_legs finds in the stored skeleton (0 or 2)."""
    skeleton = Skeleton(
        names=tuple(str(n) for n in d["skel_names"]),
        parents=np.asarray(d["skel_parents"]).astype(np.int64),
        offsets=np.asarray(d["skel_offsets"], dtype=float),
        channels=tuple(tuple(str(c).split()) for c in d["skel_channels"]),
        end_sites=np.asarray(d["skel_end_sites"]).astype(np.int64),
        end_offsets=np.asarray(d["skel_end_offsets"], dtype=float),
    )
    return find_legs(skeleton).n_legs


def _check_layout(path: str, d: dict[str, np.ndarray]) -> dict[str, int]:
    """Every array's dtype kind and shape against _SCHEMA; returns the sizes (N, E, V, ...)."""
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
    return sizes


def _check_numbers(path: str, d: dict[str, np.ndarray]) -> None:
    """Scalars and float arrays within their plausible bounds (all finite already)."""

    def bad(problem: str) -> ArtifactError:
        return ArtifactError(path, f"corrupt graph: {problem}")

    fps = float(d["fps"])
    if not MIN_FPS <= fps <= MAX_FPS:
        raise bad(f"fps {fps:g} is outside [{MIN_FPS:g}, {MAX_FPS:g}]")
    if not 0.0 <= float(d["threshold"]) <= MAX_METERS:
        raise bad(f"threshold {float(d['threshold']):g} is outside [0, {MAX_METERS:g}] m")
    for name in (
        "positions",
        "skel_offsets",
        "skel_end_offsets",
        "edge_offset",
        "edge_align",
        "contact_ground",
        "target_positions",
    ):
        a = np.asarray(d[name])
        if a.size and float(np.abs(a).max()) > MAX_METERS:
            raise bad(f"{name} holds {float(np.abs(a).max()):g}, over {MAX_METERS:g} (m or rad)")
    cost = np.asarray(d["edge_cost"])
    if cost.size and not (float(cost.min()) >= 0 and float(cost.max()) <= MAX_METERS):
        raise bad(f"edge_cost must lie in [0, {MAX_METERS:g}] m")
    step = np.hypot(d["frame_delta"][:, 0], d["frame_delta"][:, 1])
    if float(step.max()) > MAX_SPEED / fps:
        raise bad(
            f"frame_delta moves {float(step.max()):g} m in one frame, over {MAX_SPEED:g} m/s "
            f"at {fps:g} fps"
        )
    turn = float(np.abs(d["frame_delta"][:, 2]).max())
    if turn > np.pi + 1e-6:
        raise bad(f"frame_delta turns {turn:g} rad in one frame, over pi")
    for name in ("rotations", "target_rotations"):
        rot = np.asarray(d[name])
        squared = np.einsum("...k,...k->...", rot, rot)  # stored precision: no float64 copy
        if squared.size and float(np.abs(squared - 1.0).max()) > 2e-3:
            raise bad(f"{name} are not unit quaternions (|q| off 1 by over 1e-3)")
    lookahead = np.asarray(d["lookahead"])
    if len(lookahead) > 1:
        raise bad(f"lookahead holds {len(lookahead)} values, expected 1 (or 0: not annotated)")
    if len(lookahead) and not 0.0 < float(lookahead[0]) <= MAX_LOOKAHEAD:
        raise bad(f"lookahead {float(lookahead[0]):g} s is outside (0, {MAX_LOOKAHEAD:g}] s")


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
_DIST_INTS = frozenset(
    (
        "window",
        "clip_frames",
        "window_clip",
        "window_start",
        "minima_src",
        "minima_dst",
        "small_step",
    )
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
    for key in _DIST_KEYS:
        a = d[key]
        kinds = "U" if key == "clip_names" else ("iu" if key in _DIST_INTS else "f")
        if a.dtype.kind not in kinds:  # (the sampled matrix `small` holds NaN where unsampled)
            raise ArtifactError(
                str(path),
                f"corrupt distances artifact: {key} has dtype {a.dtype}, expected kind {kinds!r}",
            )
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
