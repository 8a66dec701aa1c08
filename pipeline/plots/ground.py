"""Drawing on the ground plane: (x, z) points lifted to 3D, polygons, lines and the meter grid.

Shared by the scene, evaluation and live pictures, which all look down on the same ground.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def xyz(points2: np.ndarray, y: float = 0.0) -> np.ndarray:
    """Ground points (..., 2) in (x, z) meters to 3D (..., 3) at height y."""
    p = np.asarray(points2, dtype=float)
    return np.stack([p[..., 0], np.full(p.shape[:-1], y), p[..., 1]], axis=-1)


def polygons(rings: Sequence[np.ndarray], y: float):
    """A PolyData of filled polygons from rings (K_i, 2) at height y."""
    import pyvista as pv

    pts, faces, n = [], [], 0
    for ring in rings:
        pts.append(xyz(ring, y))
        faces += [len(ring), *range(n, n + len(ring))]
        n += len(ring)
    return pv.PolyData(np.vstack(pts), faces=np.array(faces))


def polyline(points2: np.ndarray, y: float, closed: bool = False):
    """A PolyData line through ground points (K, 2) at height y."""
    import pyvista as pv

    p = xyz(points2, y)
    if closed:
        p = np.vstack([p, p[:1]])
    return pv.lines_from_points(p)


def segments(segs: np.ndarray):
    """PolyData of S separate 3D segments (S, 2, 3)."""
    import pyvista as pv

    segs = np.asarray(segs, dtype=float).reshape(-1, 2, 3)
    n = len(segs)
    lines = np.column_stack([np.full(n, 2), 2 * np.arange(n), 2 * np.arange(n) + 1]).ravel()
    return pv.PolyData(segs.reshape(-1, 3), lines=lines)


def grid_lines(plotter, extent, labels: bool = True) -> None:
    """Meter grid on the ground over extent (x0, x1, z0, z1), labelled along the bottom and left."""
    x0, x1, z0, z1 = extent
    span = max(x1 - x0, z1 - z0)
    step = next(s for s in (0.5, 1, 2, 5, 10, 20, 50, 1e9) if span / s <= 12)
    xs = np.arange(math.ceil(x0 / step), math.floor(x1 / step) + 1) * step
    zs = np.arange(math.ceil(z0 / step), math.floor(z1 / step) + 1) * step
    segs = [[[x, 0.002, z0], [x, 0.002, z1]] for x in xs]
    segs += [[[x0, 0.002, z], [x1, 0.002, z]] for z in zs]
    plotter.add_mesh(segments(np.array(segs)), color="#d0d0d0", line_width=1)
    if not labels:
        return
    # x labels under the bottom edge (largest z: z grows down the page), z labels on the left.
    bottom, left = z1 + 0.03 * span, x0 - 0.03 * span
    pts = [[x, 0.1, bottom] for x in xs] + [[left, 0.1, z] for z in zs]
    text = [f"{x + 0.0:g}" for x in xs] + [f"{z + 0.0:g}" for z in zs]
    pts += [[(x0 + x1) / 2, 0.1, bottom + 0.035 * span], [left - 0.035 * span, 0.1, (z0 + z1) / 2]]
    text += ["x (m)", "z (m)"]
    plotter.add_point_labels(
        np.array(pts),
        text,
        font_size=14,
        shape=None,
        show_points=False,
        always_visible=True,
        text_color="black",
        justification_horizontal="center",
    )


def top_camera(plotter, frame, window, share: float = 0.75) -> None:
    """Parallel camera straight above the ground: x to the right, z down the page.

    frame: visible (xmin, xmax, top, bottom) in meters; window: (width, height) pixels; the frame
    fills the left `share` of the picture (the legend takes the rest).
    """
    fx0, fx1, top, bottom = frame
    aspect = window[0] / window[1]
    w, h = fx1 - fx0, bottom - top
    half_h = max(h / 2, w / (2 * aspect * share))
    focal = np.array([(fx0 + fx1) / 2 + half_h * aspect * (1 - share), 0.0, (top + bottom) / 2])
    cam = plotter.camera
    cam.focal_point = focal
    cam.position = focal + np.array([0.0, 100.0, 0.0])
    cam.up = (0.0, 0.0, -1.0)
    plotter.enable_parallel_projection()
    cam.parallel_scale = half_h
    plotter.renderer.ResetCameraClippingRange()
