"""Top-down pictures of a scene at a time t: crates, enemies and what they see, the planner's path,
the agent's shape-context bins.

Seen from above (Y up, camera looking down): x grows to the right, z grows downward on the page,
as in every 3D view of the project. Enemies' sight is shaded by sampling `enemy_sees` on a grid
(`sight_step` m), which is exactly the visibility region clipped by crates, range and field of view
up to the grid step. Crates that move draw the path their centre follows during the scene.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from control.agent.layout import StateSpec
from control.agent.state import occupancy
from control.world.geometry import box_corners
from control.world.planner import plan
from control.world.scenes import Scene
from control.world.sight import enemy_sees
from pipeline.plots import new_plotter, save_png
from pipeline.plots.ground import grid_lines, polygons, polyline, segments, top_camera, xyz

# Layer heights (m above the ground) so nothing hides what should lie on top of it.
_GROUND, _SIGHT, _TRACK, _CRATE, _BINS, _PATH, _MARK = 0.0, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05
MAX_SIGHT_CELLS = 1_000_000

COLORS = {
    "crate": "#a0703c",
    "sight": "#e8464a",
    "enemy": "#7a0d10",
    "absent": "#9a9a9a",
    "agent": "#1f5fbf",
    "path": "#ff8c00",
    "target": "#1a9641",
    "bins": "#7b3fa0",
    "track": "#6b4a2a",
}


def _disc(center, radius: float, y: float, n: int = 40) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([center[0] + radius * np.sin(a), center[1] + radius * np.cos(a)])


def _bin_rings(spec: StateSpec, position, heading: float) -> list[np.ndarray]:
    """Outline (K, 2) of every bin's annular sector, in the state's bin order."""
    rings = []
    half = math.pi / spec.sectors
    edges = spec.ring_edges
    for r in range(spec.rings):
        for s in range(spec.sectors):
            c = heading + spec.bin_angles[s]
            a = np.linspace(c - half, c + half, 9)
            outer = np.column_stack([np.sin(a), np.cos(a)]) * edges[r + 1]
            inner = (np.column_stack([np.sin(a), np.cos(a)]) * edges[r])[::-1]
            rings.append(np.asarray(position) + np.vstack([outer, inner]))
    return rings


def plot_scene(
    scene: Scene,
    t: float,
    path: str | os.PathLike,
    *,
    agent: np.ndarray | None = None,
    heading: float | None = None,
    spec: StateSpec | None = None,
    trajectories: Mapping[str, np.ndarray] | None = None,
    sight_step: float = 0.1,
    title: str | None = None,
    window: tuple[int, int] | None = None,
    show_agent: bool = True,
    planned=None,
) -> Path:
    """Render `scene` at time t s to the PNG `path`; returns the path.

    planned: the planner's Plan of the scene at t, when the caller has made it already.

    agent: (2,) m position of the agent (default: the scene's start), heading rad (default: the
    scene's start heading); spec: the state layout whose bins are drawn (default StateSpec());
    trajectories: optional name -> (F, 2) ground paths to overlay (a dot at each start);
    show_agent=False leaves out the agent, its bins and its planner path (a trajectories picture).
    """
    import pyvista as pv

    spec = StateSpec() if spec is None else spec
    agent = np.asarray(scene.start if agent is None else agent, dtype=float).reshape(2)
    heading = scene.start_heading if heading is None else float(heading)
    snap = scene.world.at(t)
    x0, x1, z0, z1 = scene.extent()
    if window is None:  # the scene fills the left 75% of a 1600-pixel-wide picture
        fx0, fx1, top, bottom = _frame((x0, x1, z0, z1))
        window = (1600, int(np.clip(1600 * 0.75 * (bottom - top) / (fx1 - fx0), 600, 1500)))
    plotter = new_plotter(window)
    plotter.enable_lightkit()
    plotter.remove_all_lights()  # flat colors: a map, not a lit 3D scene
    legend: list[tuple[str, str]] = []

    ground = polygons([np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])], _GROUND)
    plotter.add_mesh(ground, color="#f4f4f0")
    grid_lines(plotter, (x0, x1, z0, z1))

    # Sight: every grid cell centre some present enemy sees.
    if snap.n_enemies:
        # At most about a million cells: a wide view gets coarser cells, not unbounded work.
        sight_step = max(sight_step, float(np.sqrt((x1 - x0) * (z1 - z0) / MAX_SIGHT_CELLS)))
        xs = np.arange(x0 + sight_step / 2, x1, sight_step)
        zs = np.arange(z0 + sight_step / 2, z1, sight_step)
        gx, gz = np.meshgrid(xs, zs, indexing="ij")
        cells = np.stack([gx, gz], axis=-1)
        seen = enemy_sees(snap, cells).any(axis=-1)
        if seen.any():
            img = pv.ImageData(
                dimensions=(len(xs) + 1, 1, len(zs) + 1),
                spacing=(sight_step, 1.0, sight_step),
                origin=(xs[0] - sight_step / 2, _SIGHT, zs[0] - sight_step / 2),
            )
            img.cell_data["seen"] = seen.ravel(order="F").astype(float)
            lit = img.threshold(0.5, scalars="seen")
            plotter.add_mesh(lit, color=COLORS["sight"], opacity=0.28, show_edges=False)
            legend.append(("enemy's sight", COLORS["sight"]))

    # Crates, and the paths of those that move.
    if snap.n_crates:
        plotter.add_mesh(
            polygons(list(box_corners(snap.crates)), _CRATE),
            color=COLORS["crate"],
            show_edges=True,
            edge_color="#4a3015",
            line_width=2,
        )
        legend.append(("crate", COLORS["crate"]))
        times = np.linspace(0.0, scene.duration, 400)
        moved = False
        for i, c in enumerate(scene.world.crates):
            if len(c.track.times) < 2:
                continue
            centres = np.array([scene.world.at(tt).crates.centers[i] for tt in times[::4]])
            if np.ptp(centres, axis=0).max() > 1e-6:
                plotter.add_mesh(polyline(centres, _TRACK), color=COLORS["track"], line_width=2)
                moved = True
        if moved:
            legend.append(("crate motion", COLORS["track"]))

    if show_agent:
        _agent_layers(plotter, scene, snap, agent, heading, spec, legend, planned)
    _target(plotter, scene.target, legend)
    _enemies(plotter, scene, snap, legend)
    for k, (name, traj) in enumerate((trajectories or {}).items()):
        color = ["#0b7285", "#c2255c", "#5c940d", "#364fc7", "#e67700"][k % 5]
        traj = np.asarray(traj, dtype=float)
        plotter.add_mesh(
            polyline(traj, _PATH), color=color, line_width=4, render_lines_as_tubes=True
        )
        plotter.add_mesh(
            pv.PolyData(xyz(traj[:1], _MARK)),
            color=color,
            point_size=12,
            render_points_as_spheres=True,
        )
        legend.append((name, color))

    leg = plotter.add_legend(
        labels=[list(item) for item in legend],
        bcolor="white",
        face="rectangle",
        size=(0.2, 0.035 * len(legend)),
    )
    height = min(0.6, 0.033 * len(legend))
    leg.SetPosition(0.785, 0.93 - height)
    leg.SetPosition2(0.205, height)
    frame = int(round(t * scene.fps))
    plotter.add_title(
        title or f"{scene.name}: t = {t:.2f} s (frame {frame}), top view",
        font_size=12,
        color="black",
    )
    top_camera(plotter, _frame((x0, x1, z0, z1)), window)
    return save_png(plotter, path)


def _agent_layers(plotter, scene, snap, agent, heading, spec, legend, planned) -> None:
    """The agent's bins (occupied ones filled), its planner path and next waypoint, its disc."""
    import pyvista as pv

    occ = occupancy(spec, snap, agent, heading)
    rings = _bin_rings(spec, agent, heading)
    outline = pv.merge([polyline(r, _BINS, closed=True) for r in rings])
    plotter.add_mesh(outline, color=COLORS["bins"], line_width=1, opacity=0.7)
    if occ.any():
        full = polygons([rings[i] for i in np.flatnonzero(occ)], _BINS)
        plotter.add_mesh(full, color=COLORS["bins"], opacity=0.55)
    legend.append((f"occupied bins ({int(occ.sum())}/{spec.n_bins})", COLORS["bins"]))
    p = planned if planned is not None else plan(snap, scene.target, scene.world.agent_radius)
    line = p.path(agent)
    wp = p.query(agent[None])
    plotter.add_mesh(
        polyline(line, _PATH), color=COLORS["path"], line_width=5, render_lines_as_tubes=True
    )
    label = "planner path" + ("" if wp.reachable[0] else " (target unreachable)")
    legend.append((label, COLORS["path"]))
    plotter.add_mesh(
        pv.PolyData(xyz(wp.point, _MARK)),
        color=COLORS["path"],
        point_size=16,
        render_points_as_spheres=True,
    )
    legend.append(("next waypoint", COLORS["path"]))
    r = scene.world.agent_radius
    plotter.add_mesh(polygons([_disc(agent, r, _MARK)], _MARK), color=COLORS["agent"])
    tip = agent + 2.2 * r * np.array([math.sin(heading), math.cos(heading)])
    plotter.add_mesh(
        segments(np.array([[xyz(agent, _MARK), xyz(tip, _MARK)]])),
        color=COLORS["agent"],
        line_width=4,
    )
    legend.append(("agent (heading)", COLORS["agent"]))


def _target(plotter, tgt, legend) -> None:
    cross = np.array(
        [
            [[tgt[0] - 0.4, _MARK, tgt[1] - 0.4], [tgt[0] + 0.4, _MARK, tgt[1] + 0.4]],
            [[tgt[0] - 0.4, _MARK, tgt[1] + 0.4], [tgt[0] + 0.4, _MARK, tgt[1] - 0.4]],
        ]
    )
    plotter.add_mesh(segments(cross), color=COLORS["target"], line_width=6)
    legend.append(("target", COLORS["target"]))


def _enemies(plotter, scene, snap, legend) -> None:
    """Each enemy as a disc with a facing tick (grey while absent) and its patrol path."""
    any_absent = False
    for e in range(snap.n_enemies):
        pos, h = snap.enemy_position[e], snap.enemy_heading[e]
        color = COLORS["enemy"] if snap.enemy_present[e] else COLORS["absent"]
        any_absent |= not snap.enemy_present[e]
        plotter.add_mesh(polygons([_disc(pos, 0.35, _MARK)], _MARK), color=color)
        tip = pos + 0.9 * np.array([math.sin(h), math.cos(h)])
        plotter.add_mesh(
            segments(np.array([[xyz(pos, _MARK), xyz(tip, _MARK)]])), color=color, line_width=4
        )
        track = scene.world.enemies[e].track
        if len(track.times) > 1:
            plotter.add_mesh(
                polyline(track.values[:, :2], _TRACK), color=color, line_width=2, opacity=0.6
            )
    if snap.n_enemies and snap.enemy_present.any():
        legend.append(("enemy (facing)", COLORS["enemy"]))
    if any_absent:
        legend.append(("enemy, absent now", COLORS["absent"]))


def _frame(extent) -> tuple[float, float, float, float]:
    """Visible (xmin, xmax, top, bottom) around the scene: room for the title and the labels."""
    x0, x1, z0, z1 = extent
    span = max(x1 - x0, z1 - z0)
    return (x0 - 0.09 * span, x1 + 0.02 * span, z0 - 0.1 * span, z1 + 0.1 * span)
