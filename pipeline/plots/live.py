"""The live demo's picture: a pyvista scene updated in place every frame, off-screen or in a window.

`LiveView(session)` draws a control.live.session.LiveSession seen from above at an angle (the camera
sits on the +z side looking toward -z, so x grows to the right as in the top-down pictures): the
ground with a meter grid, the enemies' sight (cells some present enemy sees, `sight_step` m), crates
as boxes, enemies with their facing, the planner's path and next waypoint, the target, the agent's
trail and its skeleton posed from the motion graph, and a counter of frame, decision and drawing
times. Every actor is made once per scene; a frame only moves points (`update`).

    view = LiveView(session)                 # off-screen (EGL) by default
    view.tick()                              # one session step, then update and render
    img = view.image()                       # (H, W, 3) uint8 of what is on screen
    run_offscreen(session, 300, frames_dir="frames/", record="out.mp4")
    run_window(session)                      # the interactive window (needs a display)

The window (`run_window`): left-drag a crate to move it; left-click the ground to set the target;
Tab selects the next crate and the arrow keys move the selected one 0.25 m (Up = away from the
camera, -z); space pauses, r restarts, 1-9 switch to the n-th shipped scene, q or Esc quits. A
repeating 33 ms timer drives the loop at the clip frame rate. On Linux it needs an X display
(VTK's X window, not the EGL one the off-screen pictures use).
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from pathlib import Path

import numpy as np

from control.world.geometry import box_corners
from control.world.sight import enemy_sees
from pipeline.plots import new_plotter
from pipeline.plots.ground import grid_lines, polyline, segments, xyz
from pipeline.plots.world import COLORS

CRATE_HEIGHT = 0.6  # m: crates are drawn as boxes this tall (the world itself is 2D)
ELEVATION = 55.0  # degrees above the ground of the camera's line of sight
NUDGE = 0.25  # m per arrow key press
TRAIL = 240  # frames of the agent's trail kept on screen
HELP = (
    "mouse: drag a crate; click the ground: new target\n"
    "Tab / arrows: select / move a crate (0.25 m)\n"
    "space: pause   r: restart   1-3: scene   q: quit"
)
_GROUND_RGB = (244, 244, 240)
_SIGHT_RGB = (246, 190, 188)  # COLORS["sight"] at 28% over the ground, as plot_scene shades it


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(v):02x}" for v in rgb)


EXTRA_COLORS = {
    "trail": "#4c8fe0",
    "skeleton": "#123a8c",
    "selected": "#ffd43b",
    "hit": "#e03131",
    "disc": "#8fb3ec",
}


def _box_mesh(n: int):
    """PolyData of n boxes (8 points each, 6 quads) to be positioned by `_box_points`."""
    import pyvista as pv

    quads = np.array(
        [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    )
    faces = np.concatenate([np.column_stack([np.full(6, 4), quads + 8 * i]) for i in range(n)])
    return pv.PolyData(np.zeros((8 * n, 3)), faces=faces.ravel())


def _box_points(corners: np.ndarray, height: float) -> np.ndarray:
    """(C * 8, 3) bottom then top corners of boxes whose ground corners are (C, 4, 2)."""
    bottom = xyz(corners, 0.0)
    top = xyz(corners, height)
    return np.concatenate([bottom, top], axis=1).reshape(-1, 3)


def _cross(target, size: float = 0.4, y: float = 0.05) -> np.ndarray:
    tx, tz = float(target[0]), float(target[1])
    return np.array(
        [
            [[tx - size, y, tz - size], [tx + size, y, tz + size]],
            [[tx - size, y, tz + size], [tx + size, y, tz - size]],
        ]
    )


def _ring(center, radius: float, y: float, n: int = 32) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return xyz(np.column_stack([center[0] + radius * np.sin(a), center[1] + radius * np.cos(a)]), y)


def ground_point(renderer, x: float, y: float, height: float = 0.0) -> np.ndarray | None:
    """Ground (x, z) m under display pixel (x, y), on the plane at `height` m; None if the ray
    misses it (looking above the horizon)."""
    ends = []
    for depth in (0.0, 1.0):
        renderer.SetDisplayPoint(float(x), float(y), depth)
        renderer.DisplayToWorld()
        w = np.array(renderer.GetWorldPoint(), dtype=float)
        ends.append(w[:3] / (w[3] if w[3] != 0 else 1.0))
    a, b = ends
    if abs(b[1] - a[1]) < 1e-12:
        return None
    u = (height - a[1]) / (b[1] - a[1])
    if u < 0:
        return None
    p = a + u * (b - a)
    return np.array([p[0], p[2]])


def display_point(renderer, point) -> tuple[float, float]:
    """Display pixel (x, y) of a world point (x, y, z) m."""
    renderer.SetWorldPoint(float(point[0]), float(point[1]), float(point[2]), 1.0)
    renderer.WorldToDisplay()
    d = renderer.GetDisplayPoint()
    return float(d[0]), float(d[1])


class LiveView:
    """A LiveSession drawn in a pyvista Plotter (off-screen unless one is given)."""

    def __init__(
        self,
        session,
        plotter=None,
        *,
        window=(1280, 800),
        sight_step: float = 0.25,
        show_help: bool = False,
    ):
        self.session = session
        self.window = tuple(window)
        self.plotter = new_plotter(self.window) if plotter is None else plotter
        # Multisampling (pyvista's default 8x MSAA) costs 4-5x the fill time of a software
        # (llvmpipe) renderer: off, with cheap FXAA instead when asked for.
        self.plotter.render_window.SetMultiSamples(0)
        self.sight_step = float(sight_step)
        self.show_help = bool(show_help)
        self.selected = 0
        self.frame_ms: list[float] = []
        self.draw_ms = 0.0
        self._scene = None
        self._restarts = -1
        self._grab = None
        self.build()

    # --- building ----------------------------------------------------------------------------
    def build(self) -> None:
        """(Re)make every actor for the session's current scene."""
        import pyvista as pv

        s = self.session
        p = self.plotter
        p.clear()
        p.enable_lightkit()
        self._scene = s.scene
        self._restarts = s.restarts
        x0, x1, z0, z1 = self.extent = s.scene.extent()
        snap = s.world.at(s.t)
        # The ground is the background (filling a ground quad costs ~4 ms a frame at 1280x800
        # on a software renderer), its edge a line. The enemies' sight: grid cells some present
        # enemy sees, merged into one opaque quad per run of seen cells along x (opaque:
        # translucent geometry costs extra passes; few solid quads: per-cell colours or a
        # texture cost a lookup per fragment).
        self.has_sight = snap.n_enemies > 0
        p.set_background(_hex(_GROUND_RGB))
        if self.has_sight:
            st = self.sight_step
            xs = np.arange(x0 + st / 2, x1, st)
            zs = np.arange(z0 + st / 2, z1, st)
            gz, gx = np.meshgrid(zs, xs, indexing="ij")  # rows along z, x fastest
            self._cells = np.stack([gx, gz], axis=-1).reshape(-1, 2)
            self._grid = (len(zs), len(xs), x0, z0, st)
            self.sight = pv.PolyData(np.zeros((4, 3)), faces=np.array([4, 0, 1, 2, 3]))
            self._sight_key = None
            p.add_mesh(self.sight, color=_hex(_SIGHT_RGB), lighting=False)
        edge = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
        p.add_mesh(polyline(edge, 0.003, closed=True), color="#a0a0a0", line_width=2)
        grid_lines(p, self.extent)
        legend = []
        if self.has_sight:
            legend.append(("enemy's sight", COLORS["sight"]))
        # Crates.
        n = snap.n_crates
        self.crates = _box_mesh(n) if n else None
        if n:
            self.crates.points = _box_points(box_corners(snap.crates), CRATE_HEIGHT)
            p.add_mesh(
                self.crates,
                color=COLORS["crate"],
                show_edges=True,
                edge_color="#4a3015",
                line_width=2,
            )
            legend.append(("crate", COLORS["crate"]))
            self.selected_mesh = pv.lines_from_points(np.zeros((5, 3)))
            p.add_mesh(
                self.selected_mesh, color=EXTRA_COLORS["selected"], line_width=5, lighting=False
            )
        # Enemies: a disc and a facing tick each; color shows presence.
        self.enemy_actors = []
        for _ in range(snap.n_enemies):
            disc = pv.PolyData(np.zeros((32, 3)), faces=np.r_[32, np.arange(32)])
            tick = pv.lines_from_points(np.zeros((2, 3)))
            a1 = p.add_mesh(disc, color=COLORS["enemy"], lighting=False)
            a2 = p.add_mesh(tick, color=COLORS["enemy"], line_width=5, lighting=False)
            self.enemy_actors.append((disc, tick, a1, a2))
        if snap.n_enemies:
            legend.append(("enemy (facing)", COLORS["enemy"]))
        # Planner path, waypoint, target.
        self.path = pv.lines_from_points(np.zeros((2, 3)))
        p.add_mesh(
            self.path,
            color=COLORS["path"],
            line_width=5,
            render_lines_as_tubes=True,
            lighting=False,
        )
        legend.append(("planner path", COLORS["path"]))
        self.waypoint = pv.PolyData(np.zeros((1, 3)))
        p.add_mesh(
            self.waypoint, color=COLORS["path"], point_size=14, render_points_as_spheres=True
        )
        legend.append(("next waypoint", COLORS["path"]))
        self.target = segments(_cross(s.target))
        p.add_mesh(self.target, color=COLORS["target"], line_width=6, lighting=False)
        legend.append(("target", COLORS["target"]))
        # The agent: trail, disc (red when it touches a crate), skeleton.
        self.trail_points: list[np.ndarray] = []
        self.trail = pv.lines_from_points(np.zeros((2, 3)))
        p.add_mesh(self.trail, color=EXTRA_COLORS["trail"], line_width=3, lighting=False)
        legend.append(("agent's trail", EXTRA_COLORS["trail"]))
        r = s.world.agent_radius
        self.disc = pv.PolyData(np.zeros((32, 3)), faces=np.r_[32, np.arange(32)])
        self._radius = r
        self.disc_actor = p.add_mesh(self.disc, color=EXTRA_COLORS["disc"], lighting=False)
        legend.append(("agent (disc: radius)", COLORS["agent"]))
        skel = s.sim.motion.skeleton
        self._bones = _bone_pairs(skel.parents, skel.pelvis)
        lines = np.column_stack([np.full(len(self._bones), 2), self._bones]).ravel()
        self.skeleton = pv.PolyData(np.zeros((skel.n_joints, 3)), lines=lines)
        p.add_mesh(
            self.skeleton, color=EXTRA_COLORS["skeleton"], line_width=8, render_lines_as_tubes=True
        )
        legend.append(("skeleton", EXTRA_COLORS["skeleton"]))
        # Texts: title, counter, help.
        sc = s.scene
        title = f"{sc.name}: {sc.description}"
        p.add_text(
            title,
            position="upper_edge",
            font_size=title_font_size(title, self.window[0]),
            color="black",
            name="title",
        )
        # A text actor at a pixel position (corner positions give an annotation without SetInput).
        self.counter = p.add_text(
            "", position=(12, self.window[1] - 96), font_size=10, color="black", name="counter"
        )
        if self.show_help:  # the window's controls (not in recorded frames)
            p.add_text(
                HELP, position=(self.window[0] - 430, 6), font_size=8, color="#555555", name="help"
            )
        leg = p.add_legend(
            labels=[list(item) for item in legend],
            bcolor="white",
            face="rectangle",
            size=(0.18, 0.032 * len(legend)),
        )
        leg.SetPosition(0.81, 0.9 - 0.032 * len(legend))
        self._camera()
        self.update()

    def _camera(self) -> None:
        """Perspective view from the +z side, ELEVATION degrees above the ground, fitted."""
        x0, x1, z0, z1 = self.extent
        span = max(x1 - x0, z1 - z0)
        # Room for the grid's labels (x ones below the near edge, z ones left of the scene) and
        # for the legend on the right.
        x0, x1, z1 = x0 - 0.05 * span, x1 + 0.2 * (x1 - x0), z1 + 0.08 * span
        cam = self.plotter.camera
        centre = np.array([(x0 + x1) / 2, 0.0, (z0 + z1) / 2 - 0.1 * (z1 - z0)])
        e = math.radians(ELEVATION)
        view = math.radians(30.0)
        aspect = self.window[0] / self.window[1]
        # Far enough that the width and the foreshortened depth both fit (a margin of 8%).
        dist = 1.08 * max(
            (x1 - x0) / 2 / math.tan(view / 2) / aspect,
            (z1 - z0) * math.sin(e) / 2 / math.tan(view / 2) + (z1 - z0) / 2 * math.cos(e),
        )
        cam.focal_point = centre
        cam.position = centre + dist * np.array([0.0, math.sin(e), math.cos(e)])
        cam.up = (0.0, 1.0, 0.0)
        cam.view_angle = math.degrees(view)
        self.plotter.renderer.ResetCameraClippingRange()

    # --- per frame ---------------------------------------------------------------------------
    def update(self) -> None:
        """Move every actor to the session's current state (no rendering)."""
        t0 = time.perf_counter()
        s = self.session
        if s.scene is not self._scene:
            self.build()
            return
        if s.restarts != self._restarts:
            self._restarts = s.restarts
            self.trail_points = []
        rec = s.last
        snap = s.world.at(rec.t if rec is not None else s.t)
        if self.crates is not None:
            corners = box_corners(snap.crates)
            self.crates.points = _box_points(corners, CRATE_HEIGHT)
            sel = min(self.selected, snap.n_crates - 1)
            ring = xyz(corners[sel], CRATE_HEIGHT + 0.01)
            self.selected_mesh.points = np.vstack([ring, ring[:1]])
        if self.has_sight:
            # Sight only changes when an enemy or a crate does (a static guard: computed once).
            key = np.concatenate(
                [
                    snap.enemy_position.ravel(),
                    snap.enemy_heading,
                    snap.enemy_present,
                    snap.crates.centers.ravel(),
                    snap.crates.headings,
                ]
            )
            if self._sight_key is None or not np.array_equal(key, self._sight_key):
                seen = enemy_sees(snap, self._cells).any(axis=-1)
                self.sight.copy_from(_runs_mesh(seen, *self._grid))
                self._sight_key = key
        for e, (disc, tick, a1, a2) in enumerate(self.enemy_actors):
            pos, h = snap.enemy_position[e], snap.enemy_heading[e]
            disc.points = _ring(pos, 0.35, 0.06)
            tip = pos + 0.9 * np.array([math.sin(h), math.cos(h)])
            tick.points = xyz(np.array([pos, tip]), 0.07)
            color = COLORS["enemy"] if snap.enemy_present[e] else COLORS["absent"]
            a1.prop.color = color
            a2.prop.color = color
        root = s.root if rec is None else rec.root
        path = s.current_path() if rec is None else rec.path
        self.path.copy_from(polyline(path, 0.04))
        wp = rec.waypoint if rec is not None else path[min(1, len(path) - 1)]
        self.waypoint.points = xyz(np.asarray(wp).reshape(1, 2), 0.05)
        self.target.points = _cross(s.target).reshape(-1, 3)
        if rec is not None and not rec.paused:
            self.trail_points.append(root[:2].copy())
            del self.trail_points[:-TRAIL]
        if len(self.trail_points) >= 2:
            self.trail.copy_from(polyline(np.array(self.trail_points), 0.03))
        self.disc.points = _ring(root[:2], self._radius, 0.02)
        hit = rec is not None and rec.collide
        self.disc_actor.prop.color = EXTRA_COLORS["hit"] if hit else EXTRA_COLORS["disc"]
        self.skeleton.points = s.joints()
        self._counter(rec)
        self.draw_ms = 1e3 * (time.perf_counter() - t0)

    def _counter(self, rec) -> None:
        s = self.session
        ft = np.array(self.frame_ms[-30:]) if self.frame_ms else np.zeros(1)
        lines = [
            f"t {s.t:6.2f} s   frame {ft.mean():5.1f} ms (max {ft.max():5.1f}, "
            f"goal {1e3 / s.fps:.0f})",
        ]
        if rec is not None:
            dec = [r.decide_ms for r in s.records[-90:] if r.decided]
            last_dec = f"{dec[-1]:.2f} ms" if dec else "-"
            lines.append(
                f"simulation {rec.sim_ms:5.2f} ms   decision {last_dec}   "
                f"drawing {self.draw_ms:5.1f} ms"
            )
            state = "PAUSED" if s.paused else ("arrived" if s.reached_at is not None else "")
            hits = sum(r.collide for r in s.records[-900:])
            lines.append(f"collision frames {hits}   {state}")
        self.counter.SetInput("\n".join(lines))

    def render(self) -> None:
        """Render now (pyvista's Plotter.render skips off-screen plotters never shown)."""
        self.plotter.render_window.Render()

    def tick(self, render: bool = True) -> float:
        """One session step, update, and (off-screen) render; returns the frame's ms."""
        t0 = time.perf_counter()
        self.session.step()
        self.update()
        if render:
            self.render()
        ms = 1e3 * (time.perf_counter() - t0)
        self.frame_ms.append(ms)
        return ms

    def image(self) -> np.ndarray:
        """(H, W, 3) uint8 of the last render (read back without rendering again)."""
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter

        if self._grab is None:
            self._grab = vtkWindowToImageFilter()
            self._grab.SetInput(self.plotter.render_window)
            self._grab.SetInputBufferTypeToRGB()
            self._grab.ReadFrontBufferOff()
            self._grab.ShouldRerenderOff()
        self._grab.Modified()
        self._grab.Update()
        out = self._grab.GetOutput()
        w, h, _ = out.GetDimensions()
        img = vtk_to_numpy(out.GetPointData().GetScalars()).reshape(h, w, -1)
        return np.ascontiguousarray(img[::-1, :, :3])

    def close(self) -> None:
        self.plotter.close()

    # --- user input in display pixels (the window's mouse and keys call these) -----------------
    def pick_crate(self, x: float, y: float) -> tuple[int, np.ndarray | None]:
        """The crate under display pixel (x, y) (its top face first, then the ground) and the
        ground point on the plane it was hit on; (-1, ground point) if none."""
        ren = self.plotter.renderer
        s = self.session
        for height in (CRATE_HEIGHT, 0.0):
            g = ground_point(ren, x, y, height)
            if g is None:
                continue
            i = s.world.crate_at(g, s.t)
            if i >= 0:
                return i, g
        return -1, ground_point(ren, x, y, 0.0)


def _runs_mesh(seen: np.ndarray, nz: int, nx: int, x0: float, z0: float, step: float):
    """PolyData of one quad per run of True cells along x in the (nz, nx) grid `seen` (flat,
    x fastest) of `step` m cells from (x0, z0), at 1 cm above the ground."""
    import pyvista as pv

    grid = seen.reshape(nz, nx)
    pad = np.zeros((nz, 1), dtype=np.int8)
    d = np.diff(np.hstack([pad, grid.astype(np.int8), pad]), axis=1)
    rows, start = np.nonzero(d == 1)
    _, stop = np.nonzero(d == -1)  # same row-major order: the k-th run ends at stop[k]
    if len(rows) == 0:
        return pv.PolyData(np.zeros((4, 3)), faces=np.array([4, 0, 1, 2, 3]))  # a zero quad
    xa, xb = x0 + start * step, x0 + stop * step
    za, zb = z0 + rows * step, z0 + (rows + 1) * step
    y = np.full(len(rows), 0.01)
    pts = np.stack(
        [
            np.column_stack([xa, y, za]),
            np.column_stack([xb, y, za]),
            np.column_stack([xb, y, zb]),
            np.column_stack([xa, y, zb]),
        ],
        axis=1,
    ).reshape(-1, 3)
    idx = np.arange(4 * len(rows)).reshape(-1, 4)
    faces = np.column_stack([np.full(len(rows), 4), idx]).ravel()
    return pv.PolyData(pts, faces=faces)


def title_font_size(text: str, width: int, largest: int = 11) -> int:
    """The font size at which `text` fits in 90% of a window `width` px wide (VTK's default font
    is about 1.07 x size px per character; measured on these titles), at most `largest`."""
    return int(max(6, min(largest, 0.9 * width / (1.07 * max(len(text), 1)))))


def _bone_pairs(parents: np.ndarray, pelvis: int) -> np.ndarray:
    """(B, 2) joint index pairs (parent, child) of the bones at and below the pelvis (the joints
    above it are zero / identity in the graph's baked frames and would draw a line to the
    origin)."""
    parents = np.asarray(parents)
    below = np.zeros(len(parents), dtype=bool)
    below[pelvis] = True
    for j in range(len(parents)):  # parents come before children in BVH order
        if parents[j] >= 0 and below[parents[j]]:
            below[j] = True
    child = np.flatnonzero(below & (np.arange(len(parents)) != pelvis))
    return np.column_stack([parents[child], child])


class Interaction:
    """Mouse and keyboard handling of a LiveView, independent of the VTK event plumbing, so the
    same code runs in the window and in tests (pass display pixels and key names)."""

    def __init__(self, view: LiveView, scenes: list[str] | None = None):
        from control.world.scenes import list_scenes

        self.view = view
        self.scenes = list_scenes() if scenes is None else list(scenes)
        self.dragging = -1
        self._grab = np.zeros(2)
        self._height = 0.0
        self.quit = False

    @property
    def session(self):
        return self.view.session

    def press(self, x: float, y: float) -> str:
        """Left button down: grab the crate under the mouse, else set the target there."""
        i, g = self.view.pick_crate(x, y)
        if i >= 0:
            centre = self.session.world.at(self.session.t).crates.centers[i]
            self.dragging, self.view.selected = i, i
            self._grab = centre - g
            self._height = CRATE_HEIGHT if self._on_top(x, y, i) else 0.0
            return "grab"
        if g is not None:
            self.session.set_target(g)
            return "target"
        return "none"

    def _on_top(self, x, y, i) -> bool:
        g = ground_point(self.view.plotter.renderer, x, y, CRATE_HEIGHT)
        return g is not None and self.session.world.crate_at(g, self.session.t) == i

    def move(self, x: float, y: float) -> bool:
        """Mouse moved: drag the grabbed crate so the grabbed point stays under the mouse."""
        if self.dragging < 0:
            return False
        g = ground_point(self.view.plotter.renderer, x, y, self._height)
        if g is None:
            return False
        self.session.move_crate(self.dragging, g + self._grab)
        return True

    def release(self) -> None:
        self.dragging = -1

    def key(self, sym: str) -> str:
        """A key by its VTK KeySym ('space', 'r', '1', 'Up', 'Tab', ...); returns what it did."""
        s = self.session
        n = len(s.world.crates)
        steps = {
            "Up": (0.0, -NUDGE),
            "Down": (0.0, NUDGE),
            "Left": (-NUDGE, 0.0),
            "Right": (NUDGE, 0.0),
        }
        if sym == "space":
            s.toggle_pause()
            return "pause" if s.paused else "resume"
        if sym == "r":
            s.restart()
            return "restart"
        if sym in ("q", "Escape"):
            self.quit = True
            return "quit"
        if sym == "Tab" and n:
            self.view.selected = (self.view.selected + 1) % n
            return "select"
        if sym in steps and n:
            i = min(self.view.selected, n - 1)
            c = s.world.at(s.t).crates.centers[i]
            s.move_crate(i, c + np.array(steps[sym]))
            return "nudge"
        if sym.isdigit() and 1 <= int(sym) <= len(self.scenes):
            s.load(self.scenes[int(sym) - 1])
            self.view.selected = 0
            return "scene"
        return ""


MOVIE_SUFFIXES = (".mp4", ".gif")


class Recorder:
    """Frames to PNG files in a folder and / or one movie, written by a background thread so the
    loop keeps its pace; `close()` finishes the files.

    The movie: .mp4 is every frame at `fps`, H.264 in yuv420p (a frame of odd width or height
    gets its last column or row repeated: the encoder needs even sizes); .gif is every
    `gif_every`-th frame, halved when wider than 1000 px. It is written to a temporary name
    beside `record` and renamed when complete, so `record` is never a half-written file
    (`close(keep=False)`, or an error while writing, removes the temporary file instead)."""

    def __init__(self, frames_dir=None, record=None, fps: float = 30.0, gif_every: int = 2):
        self.frames_dir = None if frames_dir is None else Path(frames_dir)
        self.record = None if record is None else movie_format(record)
        self.fps = float(fps)
        self.gif_every = int(gif_every)
        self.count = 0
        self.written: list[Path] = []
        self._q: queue.Queue = queue.Queue(maxsize=64)
        self._error: BaseException | None = None
        self._movie = None
        self._tmp = None
        if self.frames_dir is not None:
            self.frames_dir.mkdir(parents=True, exist_ok=True)
        if self.record is not None:
            self.record.parent.mkdir(parents=True, exist_ok=True)
            self._tmp = self.record.with_name(f".{self.record.stem}.tmp{self.record.suffix}")
        self._thread = threading.Thread(target=self._work, daemon=True)
        self._thread.start()

    @property
    def mp4(self) -> bool:
        return self.record is not None and self.record.suffix.lower() == ".mp4"

    def add(self, image: np.ndarray, frame: int | None = None, png: bool = True) -> None:
        """Queue one (H, W, 3) uint8 frame: for the movie, and as PNG `frame_NNNNN.png` (the
        session frame number, default: a running count) unless png=False."""
        if self._error is not None:
            raise self._error
        n = self.count if frame is None else int(frame)
        self._q.put((self.count, n, png, np.ascontiguousarray(image)))
        self.count += 1

    def _open_movie(self):
        import imageio.v2 as iio2
        import imageio.v3 as iio

        if self.mp4:
            return iio2.get_writer(
                self._tmp,
                format="FFMPEG",
                fps=self.fps,
                codec="libx264",
                pixelformat="yuv420p",
                quality=None,  # the constant rate factor below instead
                macro_block_size=1,  # sizes are made even here, never rescaled by imageio
                ffmpeg_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart"],
                ffmpeg_log_level="error",
            )
        return iio.imopen(self._tmp, "w", plugin="pillow")

    def _work(self) -> None:
        import imageio.v3 as iio

        while True:
            item = self._q.get()
            if item is None:
                break
            if self._error is not None:
                continue  # drain the queue after a failure
            k, n, png, img = item
            try:
                if self.frames_dir is not None and png:
                    path = self.frames_dir / f"frame_{n:05d}.png"
                    iio.imwrite(path, img, compress_level=1)  # speed over size
                    self.written.append(path)
                if self.record is not None:
                    if self._movie is None:
                        self._movie = self._open_movie()
                    if self.mp4:
                        self._movie.append_data(_even(img))
                    elif k % self.gif_every == 0:
                        small = img[::2, ::2] if img.shape[1] > 1000 else img
                        self._movie.write(small, duration=1e3 * self.gif_every / self.fps, loop=0)
            except BaseException as exc:  # noqa: BLE001 (re-raised in the loop's thread)
                self._error = exc

    def close(self, keep: bool = True) -> Path | None:
        """Finish writing; returns the movie path (None if no movie, or keep=False: the movie
        is discarded, as after an interrupted session). An interrupt while finishing discards
        the movie too: no file, temporary or not, is left."""
        done = False
        try:
            self._q.put(None)
            self._thread.join()
            keep = keep and self._error is None
            if self._movie is not None:
                if not keep:
                    self._drop_frames()
                try:
                    self._movie.close()
                except Exception as exc:  # noqa: BLE001 (the encoder failing to finish the file)
                    self._error = self._error or exc
                    keep = False
            if keep and self._tmp is not None and self._tmp.exists():
                os.replace(self._tmp, self.record)
                done = True
        except BaseException:  # an interrupt (a second Ctrl-C while a GIF is encoded)
            self._abandon()
            raise
        finally:
            if not done and self._tmp is not None and self._tmp.exists():
                self._tmp.unlink()
        if self._error is not None:
            raise self._error
        return self.record if done else None

    def _drop_frames(self) -> None:
        """Forget the frames the GIF writer holds: Pillow encodes them all only when the file
        is closed, which for a discarded GIF is work for nothing (minutes for a long run)."""
        held = getattr(self._movie, "images_to_write", None)
        if isinstance(held, list):
            held.clear()

    def _abandon(self) -> None:
        """Stop the writer thread's work and close the movie with no frames left to encode
        (else the writer would encode them when it is garbage-collected)."""
        self._error = self._error or KeyboardInterrupt()  # the thread skips what is queued
        if self._thread.is_alive():
            self._q.put(None)
            self._thread.join()
        if self._movie is not None:
            self._drop_frames()
            try:
                self._movie.close()
            except Exception:  # noqa: BLE001, S110 (a half-written movie, removed next)
                pass


def _even(img: np.ndarray) -> np.ndarray:
    """(H, W, 3) image padded to even H and W by repeating its last row / column (yuv420p
    stores colour at half resolution, so H.264 needs even sizes)."""
    h, w = img.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return img
    return np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def movie_format(path: str | os.PathLike) -> Path:
    """`path` as a movie file name: .mp4 (H.264, through the imageio-ffmpeg dependency) or .gif;
    ValueError for any other suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MOVIE_SUFFIXES:
        got = f"{suffix!r}" if suffix else "no suffix"
        raise ValueError(f"{path}: --record needs a .mp4 or .gif file name (got {got})")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError(
                f"{path}: MP4 needs the imageio-ffmpeg package (a skulk dependency: "
                "pip install imageio-ffmpeg), or record a .gif"
            ) from None
    return path


def run_offscreen(
    session,
    n_frames: int,
    *,
    frames_dir=None,
    record=None,
    every: int = 1,
    window=(1280, 800),
    progress=None,
) -> dict:
    """Play n_frames of `session` off-screen with rendering; PNG frames (every `every`-th) to
    frames_dir and / or a movie to `record` (.mp4: every frame at the session's frame rate;
    .gif: see Recorder; none if the loop fails or is interrupted). Returns timing figures (ms):
    frame_ms (T,) step + update + render, capture_ms (frames grabbed), and the written paths."""
    view = LiveView(session, window=window)
    rec = Recorder(frames_dir, record, session.fps) if (frames_dir or record) else None
    capture = []
    done = False
    try:
        for k in range(int(n_frames)):
            view.tick()
            png = frames_dir is not None and k % every == 0
            if png or record is not None:
                t0 = time.perf_counter()
                rec.add(view.image(), frame=k, png=png)
                capture.append(1e3 * (time.perf_counter() - t0))
            if progress is not None:
                progress(k)
        done = True
    finally:
        movie = rec.close(keep=done) if rec is not None else None  # interrupted: no movie
        view.close()
    return {
        "frame_ms": np.array(view.frame_ms),
        "capture_ms": np.array(capture),
        "frames": [] if rec is None else list(rec.written),
        "movie": movie,
    }


def run_window(
    session,
    *,
    window=(1280, 800),
    record=None,
    frames_dir=None,
    every: int = 1,
    max_frames: int | None = None,
):
    """The interactive window (blocks until it is closed or max_frames frames have played).

    A repeating timer of 1000 / fps ms steps the session; mouse and keys act through
    `Interaction`. Returns the LiveView (its frame_ms hold the loop's frame times)."""
    import pyvista as pv
    import vtk

    plotter = pv.Plotter(window_size=list(window), off_screen=False, title="skulk play")
    plotter.set_background("white")
    view = LiveView(session, plotter, window=window, show_help=True)
    inter = Interaction(view)
    rec = Recorder(frames_dir, record, session.fps) if (frames_dir or record) else None
    iren = plotter.iren.interactor
    iren.SetInteractorStyle(vtk.vtkInteractorStyleUser())  # no camera moves on left-drag

    def on_press(obj, _event):
        x, y = obj.GetEventPosition()
        inter.press(x, y)

    def on_move(obj, _event):
        x, y = obj.GetEventPosition()
        inter.move(x, y)

    def on_release(_obj, _event):
        inter.release()

    def on_key(obj, _event):
        inter.key(obj.GetKeySym() or "")
        if inter.quit:
            plotter.close()

    iren.AddObserver("LeftButtonPressEvent", on_press)
    iren.AddObserver("MouseMoveEvent", on_move)
    iren.AddObserver("LeftButtonReleaseEvent", on_release)
    iren.AddObserver("KeyPressEvent", on_key)
    limit = 10**9 if max_frames is None else int(max_frames)

    steps = [0]

    def on_timer(_obj, _event):
        # Our own repeating timer (not pyvista's, which renders once more after the callback),
        # so the frame time counted covers step, update and render.
        if steps[0] >= limit:
            return  # a tick queued while a loaded machine was closing the window
        view.tick(render=True)
        png = frames_dir is not None and steps[0] % every == 0
        if rec is not None and (png or record is not None):
            rec.add(view.image(), frame=steps[0], png=png)
        steps[0] += 1
        if steps[0] >= limit:
            plotter.close()

    iren.AddObserver("TimerEvent", on_timer)
    plotter.iren.create_timer(int(1000 / session.fps), repeating=True)
    done = False
    try:
        plotter.show(auto_close=False)
        done = True
    finally:
        if rec is not None:
            rec.close(keep=done)  # a failed session leaves no movie
    return view
