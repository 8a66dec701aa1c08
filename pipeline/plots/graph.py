"""Pictures of the motion graph: the distance matrix, clip timelines with transitions, foot
contacts.

A walk and a transition up close: pipeline/plots/motion.py.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import new_plotter, save_png

C_PRUNED, C_ARC = "#8c8c8c", "#f08c00"
KIND_COLORS = {
    "standing": "tab:green",
    "walk": "tab:blue",
    "turn": "tab:purple",
    "run": "tab:red",
    "other": "tab:gray",
}


def distance_labels(names, kinds, most: int = 16) -> list[str]:
    """Per clip, what plot_distances names it by: the clip (short name) when there are at most
    `most` clips, else its motion kind (consecutive clips of one kind then share one label)."""
    return _short_names(names) if len(names) <= most else [str(k) for k in kinds]


def plot_distances(
    small: np.ndarray,
    step: int,
    marks: tuple[np.ndarray, np.ndarray] | None,
    path: str | os.PathLike,
    clip_bounds: np.ndarray | None = None,
    fps: float = 30.0,
    clip_labels=None,
) -> Path:
    """The sampled distance matrix (RMS m, every `step` windows) as an image, chosen transitions
    (source window, target window) marked, clip boundaries as faint lines. The axes name the
    clips (`clip_labels`, one per clip; consecutive equal ones make one group, with its length
    in seconds); without labels, seconds of the concatenated clips."""
    import pyvista as pv

    n = small.shape[0]
    sec = step / fps
    img = pv.ImageData(dimensions=(n + 1, n + 1, 1), spacing=(sec, sec, 1.0))
    vals = np.where(np.isfinite(small), small, np.nan).astype(np.float32)
    vals = np.minimum(vals, np.nanpercentile(vals, 99) if np.isfinite(vals).any() else 1.0)
    # Cell (i, j): row i = source window (y axis, from the bottom), column j = target.
    img.cell_data["RMS distance (m)"] = vals.ravel(order="C")
    window = (1300, 1100)
    p = new_plotter(window)
    p.add_mesh(
        img,
        cmap="viridis",
        nan_color="white",
        scalar_bar_args={
            "title": "RMS distance (m)",
            "vertical": True,
            "position_x": 0.88,  # clear of the matrix: the title is wider than the bar
            "position_y": 0.25,
            "width": 0.05,
            "height": 0.5,
            "color": "black",
        },
    )
    end = n * sec
    bounds = None if clip_bounds is None else np.asarray(clip_bounds) / step * sec
    if bounds is not None and len(bounds):
        pts = []
        for b in bounds[1:]:
            pts += [[b, 0, 0.01], [b, end, 0.01], [0, b, 0.01], [end, b, 0.01]]
        if pts:
            lines = pv.line_segments_from_points(np.array(pts, dtype=float))
            p.add_mesh(lines, color="white", opacity=0.2, line_width=1)
    if marks is not None and len(marks[0]):
        xy = np.column_stack(
            [marks[1] * sec / step, marks[0] * sec / step, np.full(len(marks[0]), 0.02)]
        )
        size = 3 if len(xy) > 2000 else 5 if len(xy) > 200 else 9  # a few: big enough to see
        p.add_mesh(pv.PolyData(xy), color="red", point_size=size, render_points_as_spheres=True)
        leg = p.add_legend(
            labels=[[f"chosen transitions ({len(marks[0])})", "red", "circle"]],
            bcolor="white",
            size=(0.22, 0.03),
        )
        leg.SetPosition(0.55, 0.925)
    p.add_text(
        "Window distance matrix: source window (rows) to target window (columns)",
        position=(10, window[1] - 35),
        font_size=12,
        color="black",
    )
    if clip_labels is not None and bounds is not None and len(bounds) == len(clip_labels):
        _group_axes(p, bounds, end, list(clip_labels), fps)
    else:
        p.show_bounds(xtitle="target (s)", ytitle="source (s)", color="black", location="outer")
    p.view_xy()
    p.camera.parallel_projection = True
    # The matrix 60% of the width, in the middle: the names left of it, the bar right.
    w, h = window
    scale = end / (0.6 * w)
    cx = end / 2
    cam = p.camera
    cam.focal_point = (cx, end / 2 - 0.035 * h * scale, 0.0)
    cam.position = (cx, end / 2 - 0.035 * h * scale, 10 * end + 1)
    cam.up = (0.0, 1.0, 0.0)
    cam.parallel_scale = h / 2 * scale
    return save_png(p, path)


def _group_axes(p, bounds: np.ndarray, end: float, labels: list[str], fps: float) -> None:
    """Names of the runs of equal `labels` along both axes of the distance matrix, at their
    middle, with their length in seconds; a white line between two runs. Long names are given
    in full on the rows only, numbered, and the columns carry the numbers."""
    import pyvista as pv

    starts = [0] + [i for i in range(1, len(labels)) if labels[i] != labels[i - 1]]
    edges = [float(bounds[i]) for i in starts] + [end]
    numbered = len(starts) > 1 and max(len(labels[i]) for i in starts) > 10
    pts, xs, texts, columns = [], [], [], []
    for k, i in enumerate(starts):
        a, b = edges[k], edges[k + 1]
        count = (starts[k + 1] if k + 1 < len(starts) else len(labels)) - i
        what = labels[i] + (f" ({count} clips)" if count > 1 else "")
        sec = f"{b - a:.0f} s" if b - a >= 10 else f"{b - a:.1f} s"
        texts.append(f"{k + 1}: {what}, {sec}" if numbered else f"{what}, {sec}")
        columns.append(f"{k + 1}\n{sec}" if numbered else f"{what}\n{sec}")
        xs.append((a + b) / 2)
        if k:
            pts += [[a, 0, 0.03], [a, end, 0.03], [0, a, 0.03], [end, a, 0.03]]
    if pts:
        p.add_mesh(
            pv.line_segments_from_points(np.array(pts)), color="white", opacity=0.9, line_width=2
        )
    off = 0.012 * end
    size = 12 if len(texts) <= 8 else 9
    p.add_point_labels(
        np.column_stack([np.full(len(xs), -off), xs, np.zeros(len(xs))]), texts, font_size=size,
        bold=False, text_color="black", shape=None, show_points=False, always_visible=True,
        justification_horizontal="right", justification_vertical="center",
    )  # fmt: skip
    p.add_point_labels(
        np.column_stack([xs, np.full(len(xs), -off), np.zeros(len(xs))]),
        columns, font_size=size, bold=False, text_color="black",
        shape=None, show_points=False, always_visible=True, justification_horizontal="center",
        justification_vertical="top",
    )  # fmt: skip
    p.add_point_labels(
        np.array([[end / 2, -0.07 * end, 0.0], [-0.1 * end, end + 0.04 * end, 0.0]]),
        ["target clip (columns)", "source clip (rows)"], font_size=13, bold=False,
        text_color="black", shape=None, show_points=False, always_visible=True,
        justification_horizontal="center", justification_vertical="top",
    )  # fmt: skip


def _arc(x0, y0, x1, y1, bulge, n=12):
    """(n, 3) points of a quadratic arc from (x0, y0) to (x1, y1), bowed `bulge` to its left."""
    t = np.linspace(0, 1, n)[:, None]
    a, b = np.array([x0, y0]), np.array([x1, y1])
    d = b - a
    length = float(np.hypot(*d))
    normal = np.array([-d[1], d[0]]) / length if length > 0 else np.array([0.0, 1.0])
    mid = (a + b) / 2 + normal * bulge
    pts = (1 - t) ** 2 * a + 2 * (1 - t) * t * mid + t**2 * b
    return np.column_stack([pts, np.zeros(n)])


def _short_names(names) -> list[str]:
    """Clip names without the prefix they all share (dataset-2_run_001 -> run_001)."""
    names = [str(n) for n in names]
    cut = len(os.path.commonprefix(names)) if len(names) > 1 else 0
    return [n[cut:] or n for n in names]


def _line_face():
    """A legend face that reads as a line: a thin bar."""
    import pyvista as pv

    return pv.PolyData(
        np.array([[-1.0, -0.25, 0], [1.0, -0.25, 0], [1.0, 0.25, 0], [-1.0, 0.25, 0]]),
        faces=np.array([4, 0, 1, 2, 3]),
    )


ROW_PX = (12, 48)  # pixels per clip row in graph.png, least (many clips) and most (a few)
PLOT_PX = 900  # pixels of the time axis


def row_pixels(clips: int) -> int:
    """Pixels per clip row of graph.png: 12 (each row and its name readable) for 40 clips or
    more, up to 48 for a few."""
    return int(np.clip(480 // max(clips, 1), *ROW_PX))


def plot_graph(g, path: str | os.PathLike, max_arcs: int = 300, seed: int = 0) -> Path:
    """Clip timelines, one named row per clip (time in seconds; kept segments in their kind's
    color over the whole clip in gray, so pruned frames show gray), transition arcs (a sample
    when there are many) and branch points. The picture grows with the number of clips."""
    import pyvista as pv

    from graph.motion_graph import SEGMENT, TRANSITION

    fps = g.fps
    c = len(g.clip_names)
    span = float(g.clip_frames.max()) / fps  # s: the longest clip
    u = span / PLOT_PX  # time units per pixel (the view keeps x and y to scale)
    row = row_pixels(c) * u
    # Room above the top row for the arcs: of its own transitions (one clip), or of those bowing
    # up from it (at most 1.5 rows).
    above = 0.2 * span if c == 1 else 2 * row
    window = (1500, int(round(((c - 1) * row + above) / u)) + 210)
    p = new_plotter(window)
    node_y = (c - 1 - g.node_clip) * row  # the first clip on top
    gray = np.concatenate(
        [
            [[0, (c - 1 - i) * row, 0], [g.clip_frames[i] / fps, (c - 1 - i) * row, 0]]
            for i in range(c)
        ]
    )
    p.add_mesh(pv.line_segments_from_points(gray.astype(float)), color=C_PRUNED, line_width=5)
    items = [("pruned (not in the graph)", C_PRUNED, _line_face())]
    seg = np.flatnonzero(g.edge_kind == SEGMENT)
    sc = g.node_clip[g.edge_src[seg]]
    for kind, color in KIND_COLORS.items():
        sel = seg[g.clip_kinds[sc] == kind]
        if not sel.size:
            continue
        a = g.node_frame[g.edge_src[sel]] / fps
        b = a + g.edge_len[sel] / fps
        y = node_y[g.edge_src[sel]].astype(float)
        pts = np.stack(
            [np.column_stack([a, y, 0 * y + 0.001]), np.column_stack([b, y, 0 * y + 0.001])], 1
        )
        p.add_mesh(pv.line_segments_from_points(pts.reshape(-1, 3)), color=color, line_width=5)
        items.append((f"{kind} (kept)", color, _line_face()))
    tr = np.flatnonzero(g.edge_kind == TRANSITION)
    rng = np.random.default_rng(seed)
    shown = tr if tr.size <= max_arcs else np.sort(rng.choice(tr, max_arcs, replace=False))
    if shown.size:
        arcs = []
        for e in shown:
            s, d = g.edge_src[e], g.edge_dst[e]
            x0, y0 = g.node_frame[s] / fps, node_y[s]
            x1, y1 = g.node_frame[d] / fps, node_y[d]
            # Within one row an arc rises above it (by a share of its length); across rows it
            # bows a little to the side.
            length = float(np.hypot(x1 - x0, y1 - y0))
            if c == 1:
                bulge = 0.35 * length
            else:
                bulge = min(0.35 * length if y0 == y1 else 0.12 * length + 0.5 * row, 3 * row)
            arcs.append(_arc(x0, y0, x1, y1, bulge if x1 >= x0 else -bulge))
        pts = np.concatenate(arcs)
        n = arcs[0].shape[0]
        cells = np.concatenate([[n, *range(i * n, (i + 1) * n)] for i in range(len(arcs))])
        p.add_mesh(
            pv.PolyData(pts + [0, 0, 0.002], lines=cells),
            color=C_ARC,
            opacity=0.3 if shown.size > 60 else 0.9,
            line_width=1 if shown.size > 60 else 2,
        )
        label = (
            f"transitions ({shown.size} of {tr.size})"
            if shown.size < tr.size
            else f"transitions ({tr.size})"
        )
        items.append((label, C_ARC, _line_face()))
    bn = g.branch_nodes
    if bn.size:
        xy = np.column_stack([g.node_frame[bn] / fps, node_y[bn], np.full(bn.size, 0.003)])
        p.add_mesh(
            pv.PolyData(xy.astype(float)),
            color="#222222",
            point_size=3,
            render_points_as_spheres=True,
        )
        items.append((f"branch points ({bn.size})", "#222222", "circle"))
    names = _short_names(g.clip_names)
    at = np.column_stack([np.full(c, -0.01 * span), (c - 1 - np.arange(c)) * row, np.zeros(c)])
    p.add_point_labels(
        at, names, font_size=9 if c > 40 else 12, bold=False, text_color="black", shape=None,
        show_points=False, always_visible=True, justification_horizontal="right",
        justification_vertical="center",
    )  # fmt: skip
    leg = p.add_legend(
        labels=[list(i) for i in items],
        bcolor="white",
        size=(0.2, 32 * len(items) / window[1]),
    )
    leg.SetPosition(0.79, 1.0 - (50 + 32 * len(items)) / window[1])
    p.add_text(
        f"Motion graph: {c} clip{'s' if c > 1 else ''} (rows), {g.n_nodes} nodes, transitions, "
        "branch points",
        position=(10, window[1] - 35),
        font_size=12,
        color="black",
    )
    _time_axis(p, span, -0.4 * row - 6 * u, 5 * u)
    p.view_xy()
    _fit(
        p,
        window,
        (0.0, span, -row, (c - 1) * row + above),
        left=0.17,
        right=0.22,
    )
    return save_png(p, path)


def nice_step(span: float, most: int = 10) -> float:
    """The smallest of 1, 2, 5 x 10^k that cuts `span` into at most `most` steps."""
    for k in range(-3, 6):
        for m in (1, 2, 5):
            if span / (m * 10.0**k) <= most:
                return m * 10.0**k
    return 10.0**6


def _time_axis(p, span: float, y: float, tick: float) -> None:
    """An x axis at height y from 0 to `span` s: line, ticks at round seconds, their labels
    (screen-sized text, whatever the scale) and its title."""
    import pyvista as pv

    step = nice_step(span)
    at = np.arange(0.0, span + 1e-9, step)
    pts = [[0.0, y, 0.0], [span, y, 0.0]]
    for x in at:
        pts += [[x, y, 0.0], [x, y - tick, 0.0]]
    p.add_mesh(pv.line_segments_from_points(np.array(pts)), color="black", line_width=1.5)
    labels = [f"{x:g}" for x in at]
    p.add_point_labels(
        np.column_stack([at, np.full(len(at), y - 2 * tick), np.zeros(len(at))]), labels,
        font_size=13, bold=False, text_color="black", shape=None, show_points=False,
        always_visible=True, justification_horizontal="center", justification_vertical="top",
    )  # fmt: skip
    p.add_point_labels(
        np.array([[span / 2, y - 8 * tick, 0.0]]), ["time in clip (s)"], font_size=14,
        bold=False, text_color="black", shape=None, show_points=False, always_visible=True,
        justification_horizontal="center", justification_vertical="top",
    )  # fmt: skip


def _fit(p, window, box, left: float, right: float, bottom_px: int = 70, top_px: int = 50) -> None:
    """Parallel camera over `box` (x0, x1, y0, y1) leaving `left` and `right` shares of the width
    and some pixels below and above free (names, legend, axis)."""
    x0, x1, y0, y1 = box
    w, h = window
    plot_w = w * (1 - left - right)
    scale = (x1 - x0) / plot_w  # units per pixel
    cx = x0 + (w / 2 - w * left) * scale
    top = y1 + top_px * scale
    cy = top - h / 2 * scale
    cam = p.camera
    cam.parallel_projection = True
    cam.focal_point = (cx, cy, 0.0)
    cam.position = (cx, cy, 10.0 * (x1 - x0 + 1))
    cam.up = (0.0, 1.0, 0.0)
    cam.parallel_scale = h / 2 * scale


def plot_contacts(g, clip: int, path: str | os.PathLike, seconds: float = 6.0) -> Path:
    """Heel and toe heights above their floors (m) over the first `seconds` of a source clip's
    frames kept in the graph, each leg's planted frames (graph.contacts) drawn on its curves."""
    import pyvista as pv

    from graph.contacts import contact_points, find_legs
    from mocap.skeleton import forward_kinematics

    legs = find_legs(g.skeleton)
    seg = g.edge_kind[g.frame_edge] == 0
    keep = np.flatnonzero((g.frame_clip == clip) & (g.frame_clip_frame >= 0) & seg)
    keep = keep[np.unique(g.frame_clip_frame[keep], return_index=True)[1]]  # each clip frame once
    keep = keep[g.frame_clip_frame[keep] < seconds * g.fps]
    wrot, wpos = forward_kinematics(g.skeleton, g.positions[keep], g.rotations[keep])
    height = contact_points(legs, wrot, wpos)[..., 1] - g.contact_ground  # (T, L, 2)
    planted = g.contacts()[keep]
    t = g.frame_clip_frame[keep] / g.fps
    p = new_plotter((1300, 700))
    chart = pv.Chart2D(x_label="time (s)", y_label="height above the floor (m)")
    colors = [("tab:blue", "tab:cyan"), ("tab:red", "tab:orange")]
    for leg in range(legs.n_legs):
        side = g.skeleton.names[legs.chains[leg, 2]]
        for k, part in enumerate(("heel", "toe")):
            y = height[:, leg, k] + 0.3 * leg  # legs one above the other
            chart.line(t, y, color=colors[leg][k], width=2.0, label=f"{side} {part}")
            on = planted[:, leg, k]
            if on.any():
                chart.scatter(t[on], y[on], color=colors[leg][k], size=7, style="o")
    chart.title = f"Foot contacts of {g.clip_names[clip]} (dots: planted; right leg raised 0.3 m)"
    p.add_chart(chart)
    return save_png(p, path)
