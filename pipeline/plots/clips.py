"""The ingest picture: every clip's root path on the ground, with skeleton snapshots every second.

Layout: each clip keeps its recorded path and heading but is moved (translated on the ground
only, never rotated) into its own place, shelf-packed in reading order, so paths never overlap
and the turns and speeds stay as captured. Paths are colored by motion kind (the clip name
without its trailing take number, e.g. "walk_normal_003" -> "walk_normal").
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mocap.skeleton import Clip, end_site_positions, forward_kinematics
from pipeline.plots import new_plotter, save_png

_PALETTE = [
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
]
_MAX_KINDS = len(_PALETTE)
_GAP = 1.0  # meters between packed clips


def motion_kind(name: str) -> str:
    """A clip's kind: its name without a trailing take number ("run_normal_012" -> "run_normal")."""
    kind = re.sub(r"[_\-.]?\d+$", "", name)
    # Names that are only numbers (CMU "07_03": subject_trial) carry no kind.
    return kind if re.search(r"[A-Za-z]", kind) else name


def _skeleton_segments(clip: Clip, frames: np.ndarray) -> np.ndarray:
    """(S, 2, 3) bone segments (parent to joint, joint to End Site) of the clip at `frames`."""
    sk = clip.skeleton
    rot, pos = forward_kinematics(sk, clip.positions[frames], clip.rotations[frames])
    # Bones of the body only: a ground-level root above the pelvis (Bandai's joint_Root) would
    # draw a line from the capture origin to the hips.
    child = np.flatnonzero(sk.parents >= sk.pelvis)
    segs = [np.stack([pos[:, sk.parents[child]], pos[:, child]], axis=2)]
    if len(sk.end_sites):
        ends = end_site_positions(sk, rot, pos)
        segs.append(np.stack([pos[:, sk.end_sites], ends], axis=2))
    s = np.concatenate(segs, axis=1).reshape(-1, 2, 3)
    keep = np.linalg.norm(s[:, 1] - s[:, 0], axis=1) > 1e-6  # zero-length End Sites (Bandai)
    return s[keep]


def _pack(extents: list[np.ndarray]) -> list[np.ndarray]:
    """Ground offsets (x, z) placing boxes of the given (width, depth) in shelves, row by row."""
    total = sum(float((w + _GAP) * (d + _GAP)) for w, d in extents)
    row_width = max(max(float(w) for w, _ in extents), 1.4 * np.sqrt(total))
    offsets, x, z, row_depth = [], 0.0, 0.0, 0.0
    for w, d in extents:
        if x > 0 and x + w > row_width:
            x, z, row_depth = 0.0, z + row_depth + _GAP, 0.0
        offsets.append(np.array([x, z]))
        x += w + _GAP
        row_depth = max(row_depth, float(d))
    return offsets


def _lines_mesh(segments: np.ndarray):
    import pyvista as pv

    n = len(segments)
    points = segments.reshape(-1, 3)
    cells = np.column_stack([np.full(n, 2), 2 * np.arange(n), 2 * np.arange(n) + 1]).ravel()
    return pv.PolyData(points, lines=cells)


def _polyline(points: np.ndarray):
    import pyvista as pv

    n = len(points)
    return pv.PolyData(points, lines=np.concatenate([[n], np.arange(n)]))


def _place_camera(plotter, lo: np.ndarray, hi: np.ndarray, window: tuple[int, int]) -> None:
    """Parallel view from 55 degrees above the ground, looking toward -z; the ground box
    (lo..hi in x, z) fills the left 72% of the picture so the legend on the right never covers it.
    """
    elevation = np.radians(55.0)
    aspect = window[0] / window[1]
    width = float(hi[0] - lo[0])
    # Screen height of the ground box seen from above at this elevation, plus a standing figure.
    height = float(hi[1] - lo[1]) * np.sin(elevation) + 1.8 * np.cos(elevation)
    share = 0.7
    half_h = max(height / 2 / 0.8, width / (2 * aspect * share * 0.85))
    center = np.array([(lo[0] + hi[0]) / 2, 0.9, (lo[1] + hi[1]) / 2])
    # Shift the view right so the box sits in the left part of the picture.
    dx = half_h * aspect * (1 - share) * 0.9
    focal = center + np.array([dx, 0.0, 0.0])
    direction = np.array([0.0, np.sin(elevation), np.cos(elevation)])
    cam = plotter.camera
    cam.focal_point = focal
    cam.position = focal + 10 * max(width, height, 1.0) * direction
    cam.up = (0.0, np.cos(elevation), -np.sin(elevation))
    plotter.enable_parallel_projection()
    cam.parallel_scale = half_h
    plotter.renderer.ResetCameraClippingRange()


def _ground_grid(plotter, lo: np.ndarray, hi: np.ndarray) -> None:
    """Grid lines on the ground at round meter spacings, labelled in meters along two edges."""
    span = float(max(hi - lo))
    step = next(s for s in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1e9) if span / s <= 8)
    xs = np.arange(np.ceil(lo[0] / step), np.floor(hi[0] / step) + 1) * step
    zs = np.arange(np.ceil(lo[1] / step), np.floor(hi[1] / step) + 1) * step
    y = 0.002
    segs = [[[x, y, lo[1]], [x, y, hi[1]]] for x in xs]
    segs += [[[lo[0], y, z], [hi[0], y, z]] for z in zs]
    plotter.add_mesh(_lines_mesh(np.array(segs, dtype=float)), color="#bbbbbb", line_width=1)
    # x labels along the near edge (largest z, at the bottom of the picture), z labels on the left.
    near = hi[1] + 0.04 * span
    left = lo[0] - 0.03 * span
    points = [[x, 0.0, near] for x in xs] + [[left, 0.0, z] for z in zs]
    text = [f"{x + 0.0:g}" for x in xs] + [f"{z + 0.0:g}" for z in zs]  # + 0.0: no "-0"
    points += [
        [(lo[0] + hi[0]) / 2, 0.0, near + 0.05 * span],
        [left - 0.03 * span, 0.0, (lo[1] + hi[1]) / 2],
    ]
    text += ["x (m)", "z (m)"]
    plotter.add_point_labels(
        np.array(points),
        text,
        font_size=14,
        shape=None,
        show_points=False,
        always_visible=True,
        text_color="black",
        justification_horizontal="center",
    )


def _short_labels(kinds: list[str]) -> list[str]:
    """Kinds without their common prefix ("dataset-2_walk_normal" -> "walk_normal")."""
    prefix = os.path.commonprefix(kinds) if len(kinds) > 1 else ""
    cut = max(prefix.rfind("_"), prefix.rfind("-")) + 1
    return [k[cut:] or k for k in kinds]


def plot_clips(
    clips: Sequence[Clip],
    path: str | os.PathLike,
    snapshot_every: float = 1.0,
    title: str | None = None,
) -> Path:
    """Render the clips' root (pelvis) paths on the ground with a skeleton every `snapshot_every`
    seconds to the PNG at `path`; returns the path. Meters, Y up; see the module docstring."""
    import pyvista as pv

    if not clips:
        raise ValueError("no clips to plot")
    placed = []
    extents = []
    for clip in clips:
        step = max(1, int(round(snapshot_every * clip.fps)))
        frames = np.arange(0, clip.n_frames, step)
        segs = _skeleton_segments(clip, frames)
        root = clip.root_positions
        ground = np.concatenate([segs.reshape(-1, 3)[:, [0, 2]], root[:, [0, 2]]])
        lo, hi = ground.min(axis=0), ground.max(axis=0)
        placed.append((clip, segs, root, lo))
        extents.append(hi - lo)
    offsets = _pack(extents)

    kinds = [motion_kind(c.name) for c in clips]
    unique = list(dict.fromkeys(kinds))
    labels = _short_labels(unique)
    by_kind = len(unique) <= _MAX_KINDS
    window = (1600, 1200)
    plotter = new_plotter(window)
    all_bones = []
    starts = []
    lo_all, hi_all = np.full(2, np.inf), np.full(2, -np.inf)
    paths_by_color: dict[str, list[np.ndarray]] = {}
    for i, ((_, segs, root, lo), off) in enumerate(zip(placed, offsets, strict=True)):
        shift = np.array([off[0] - lo[0], 0.0, off[1] - lo[1]])
        bones = segs + shift
        all_bones.append(bones)
        path_pts = root * np.array([1.0, 0.0, 1.0]) + shift + np.array([0.0, 0.005, 0.0])
        color = _PALETTE[unique.index(kinds[i])] if by_kind else _PALETTE[i % len(_PALETTE)]
        paths_by_color.setdefault(color, []).append(path_pts)
        starts.append(path_pts[0])
        lo_all = np.minimum(lo_all, off)
        hi_all = np.maximum(hi_all, off + extents[i])

    pad = 1.0
    (x0, z0), (x1, z1) = lo_all - pad, hi_all + pad
    quad = np.array([[x0, 0.0, z0], [x1, 0.0, z0], [x1, 0.0, z1], [x0, 0.0, z1]])
    ground = pv.PolyData(quad, faces=[4, 0, 1, 2, 3])
    plotter.add_mesh(ground, color="#eeeeee")
    for k, (color, paths) in enumerate(paths_by_color.items()):
        if by_kind:
            label = labels[_PALETTE.index(color)]
        else:
            label = "root paths, a color per clip" if k == 0 else None
        mesh = pv.merge([_polyline(p) for p in paths]) if len(paths) > 1 else _polyline(paths[0])
        plotter.add_mesh(mesh, color=color, line_width=4, render_lines_as_tubes=True, label=label)
    plotter.add_mesh(
        _lines_mesh(np.concatenate(all_bones)),
        color="#333333",
        line_width=2,
        render_lines_as_tubes=True,
        label=f"skeleton every {snapshot_every:g} s",
    )
    plotter.add_mesh(
        pv.PolyData(np.array(starts)),
        color="black",
        point_size=9,
        render_points_as_spheres=True,
        label="start of clip",
    )
    if len(clips) <= 40:
        plotter.add_point_labels(
            np.array(starts) + np.array([0.0, 0.0, -0.3]),
            [c.name for c in clips],
            font_size=10,
            shape=None,
            show_points=False,
            always_visible=True,
        )
    _ground_grid(plotter, lo_all - pad, hi_all + pad)
    n_entries = (len(unique) if by_kind else 1) + 2
    legend = plotter.add_legend(bcolor="white", face="line", size=(0.2, 0.04 * n_entries))
    height = min(0.6, 0.035 * n_entries)
    legend.SetPosition(0.77, 0.92 - height)
    legend.SetPosition2(0.21, height)
    n_frames = sum(c.n_frames for c in clips)
    seconds = sum(c.duration for c in clips)
    plotter.add_title(
        title
        or f"{len(clips)} clips, {n_frames} frames, {seconds:.0f} s: root paths on the ground",
        font_size=12,
        color="black",
    )
    _place_camera(plotter, lo_all - pad, hi_all + pad, window)
    return save_png(plotter, path)
