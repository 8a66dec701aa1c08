"""Pictures of motion played from the graph: a random walk, one transition up close."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import new_plotter, save_png
from .graph import nice_step


def plot_walk(
    g, edges: np.ndarray, path: str | os.PathLike, snapshots: int = 8, inertial: bool = False
) -> Path:
    """A walk seen from above (x right, z down the page, meters): the root path colored by time,
    numbered marks where `snapshots` poses are taken, and below it those poses seen from the
    character's left side (enlarged, facing right), each with its number and time; planted
    feet locked (and transitions inertialized when `inertial`) as in `pipeline walk`'s BVH."""
    import pyvista as pv

    from graph.walk import play, synthesized
    from mocap.skeleton import forward_kinematics

    from .ground import grid_lines, segments, top_camera, xyz

    frames, states, pos, rot = play(g, edges)
    pos, rot = synthesized(g, frames, pos, rot, inertial=inertial)
    _, world = forward_kinematics(g.skeleton, pos, rot)
    times = np.arange(len(states)) / g.fps
    xz = states[:, :2]
    lo, hi = xz.min(0) - 1.0, xz.max(0) + 1.0
    side = max(hi[0] - lo[0], hi[1] - lo[1], 6.0)
    mid = (lo + hi) / 2
    ext = (mid[0] - side / 2, mid[0] + side / 2, mid[1] - side / 2, mid[1] + side / 2)
    x0, x1, z0, z1 = ext
    window = (1300, 1300)
    p = new_plotter(window)
    ground = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
    p.add_mesh(
        pv.PolyData(xyz(ground, -0.01), faces=[4, 0, 1, 2, 3]), color="#f4f4f0", lighting=False
    )
    grid_lines(p, ext)
    line = pv.lines_from_points(xyz(xz, 0.02))
    line.point_data["time (s)"] = times
    lut = pv.LookupTable(cmap="plasma")
    # The scale ends on the round time nearest the walk's end, so its labels are round times
    # (0, 5, 10, ... s); the last fraction of a step, if any, takes the scale's last colour.
    span = float(times[-1]) if len(times) > 1 else 1.0
    step = nice_step(span, 5)
    ticks = max(1, round(span / step))
    lut.scalar_range = (0.0, ticks * step)
    bar = {"title": "root path: time (s)", "vertical": True, "position_x": 0.86,
           "position_y": 0.45, "width": 0.04, "height": 0.4, "color": "black",
           "n_labels": ticks + 1, "fmt": "%.0f" if step >= 1 else "%.1f"}  # fmt: skip
    p.add_mesh(line, scalars="time (s)", cmap=lut, line_width=5, scalar_bar_args=bar)
    idx = np.linspace(0, len(frames) - 1, snapshots).round().astype(int)
    p.add_point_labels(
        xyz(xz[idx], 0.05), [str(k + 1) for k in range(len(idx))], font_size=14,
        text_color="black", shape="rounded_rect", shape_color="white", shape_opacity=0.85,
        point_size=10, point_color="black", render_points_as_spheres=True, always_visible=True,
    )  # fmt: skip
    # The poses from the side, in a strip under the ground: each in its slot, facing right.
    slot = (x1 - x0) / len(idx)
    k = min(slot / 1.2, 3.0)  # enlargement: a pose about as tall as its slot is wide
    base = z1 + 0.12 * side + 1.9 * k
    parents = np.asarray(g.skeleton.parents)
    bones = _bones_below_pelvis(g.skeleton)
    segs = []
    for n, t in enumerate(idx):
        x, z, h = states[t]
        rel = world[t] - np.array([x, 0.0, z])
        fwd = rel[:, 0] * np.sin(h) + rel[:, 2] * np.cos(h)
        flat = np.column_stack([x0 + (n + 0.5) * slot + k * fwd, base - k * rel[:, 1]])
        col = lut.map_value(float(times[t]))[:3]
        pts = np.stack([xyz(flat[bones], 0.03), xyz(flat[parents[bones]], 0.03)], axis=1)
        p.add_mesh(segments(pts), color=col, line_width=4)
        segs.append([[x0 + n * slot + 0.1 * slot, 0.02, base], [x0 + (n + 0.9) * slot, 0.02, base]])
    p.add_mesh(segments(np.array(segs)), color="#b0b0b0", line_width=2)
    labels = [f"{n + 1}: {times[t]:.1f} s" for n, t in enumerate(idx)]
    at = np.array([[x0 + (n + 0.5) * slot, 0.1, base + 0.35 * k] for n in range(len(idx))])
    p.add_point_labels(
        at, labels, font_size=14, text_color="black", shape=None, show_points=False,
        always_visible=True, justification_horizontal="center", justification_vertical="top",
    )  # fmt: skip
    p.add_text(
        f"Random walk: {len(frames) / g.fps:.0f} s, {len(edges)} edges, top view; below, poses "
        "1-{0} from the side".format(len(idx)),
        position=(10, window[1] - 35),
        font_size=12,
        color="black",
    )
    top_camera(
        p, (x0 - 0.08 * side, x1 + 0.02 * side, z0 - 0.06 * side, base + 0.9 * k), window, 0.82
    )
    return save_png(p, path)


def _bones_below_pelvis(skeleton) -> np.ndarray:
    """(B,) child joints of the bones from the pelvis down its subtree (not the root's)."""
    parents = np.asarray(skeleton.parents)
    body = np.zeros(len(parents), dtype=bool)
    body[skeleton.pelvis] = True
    for j in range(len(parents)):  # parents precede children (BVH depth-first order)
        if parents[j] >= 0 and body[parents[j]]:
            body[j] = True
    body[skeleton.pelvis] = False
    return np.flatnonzero(body)


def plot_blend(g, edge: int, path: str | os.PathLike, spread: float = 0.35) -> Path:
    """One transition up close: its frames' skeletons side by side (spread meters apart along
    the character's left), colored from the source clip (blue) to the target (red)."""
    import pyvista as pv

    from graph.blend import ease
    from graph.walk import play
    from mocap.skeleton import forward_kinematics

    frames, states, pos, rot = play(g, np.array([edge]), start=np.zeros(3))
    _, world = forward_kinematics(g.skeleton, pos, rot)
    parents = g.skeleton.parents
    body = np.zeros(len(parents), dtype=bool)
    body[g.skeleton.pelvis] = True
    for j in range(len(parents)):
        if parents[j] >= 0 and body[parents[j]]:
            body[j] = True
    weights = np.concatenate([[1.0], ease(len(frames) - 1)])  # source share per frame
    p = new_plotter((1300, 800))
    for t in range(len(frames)):
        shift = np.array([spread * t, 0.0, -states[t, 1]])  # side by side, forward motion removed
        pts = []
        for j in np.flatnonzero(body):
            if j != g.skeleton.pelvis:
                pts += [world[t, parents[j]] + shift, world[t, j] + shift]
        color = (1.0 - weights[t], 0.1, weights[t])
        label = None
        if t == 0:
            label = "departure frame (source clip)"
        elif t == len(frames) - 1:
            label = "last blend frame (aligned target)"
        p.add_mesh(
            pv.line_segments_from_points(np.array(pts)), color=color, line_width=3, label=label
        )
    p.add_legend(bcolor="white", size=(0.42, 0.1), loc="lower right")
    a, b = g.clip_names[g.node_clip[g.edge_src[edge]]], g.clip_names[g.node_clip[g.edge_dst[edge]]]
    p.add_text(
        f"Transition {edge}: {a} -> {b}, cost {g.edge_cost[edge]:.3f} m",
        font_size=11,
        color="black",
    )
    p.show_bounds(
        xtitle="x (m)",
        ytitle="y (m)",
        ztitle="z (m)",
        color="black",
        location="outer",
        font_size=10,
    )
    p.view_vector((0.0, 0.15, -1.0), viewup=(0.0, 1.0, 0.0))
    p.reset_camera()
    return save_png(p, path)
