"""Pictures of evaluation runs: Figure 4 trajectories, a strip of poses, an animation.

- `plot_trajectories(scene, runs, path)`: the paper's Figure 4, a top view of a scene (crates at
  t = 0, the paths of moving crates and enemies, the enemies' sight shaded by the share of the run
  it covers a place) with the root path of several controllers; frames where a run is seen are
  marked with dots, frames in collision with crosses, the first run's position every few seconds
  with its time.
- `plot_pose_strip(graph, run, scene, path)`: the paper's Figures 1, 2 and 5, panels at chosen
  times: the world at that time (crates, enemies and what they see), the path walked so far, the
  skeleton, and faint poses every second of the 12 s before it.
- `plot_reward_over_time(runs, path)`, `plot_decisions(graph, run, scene, path)`: Eq. 1 against
  time; the alternatives at branch points and where each leads at the look-ahead.
- `animate_run(graph, run, scene, path)`: a GIF (or MP4 by the file's suffix) of the skeleton
  moving through the scene with its crates and enemies, at real time (every `stride`-th frame).

Views: top views look straight down with x to the right and z growing down the page (as in
pipeline/plots/world.py); the 3D panels look from the south-west, above the scene. Meters.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from control.world.geometry import box_corners
from control.world.sight import enemy_sees
from mocap.artifacts import naming
from pipeline.plots import new_plotter, save_png
from pipeline.plots.ground import grid_lines, polygons, polyline, segments, top_camera, xyz

CRATE_HEIGHT = 1.0  # m, how tall crates are drawn
PENALTY_FLOOR = 0.1  # per frame: where the reward plot's log axis starts (0.1 m from the waypoint)
RUN_COLORS = ("#1f5fbf", "#d6336c", "#e67700", "#6741d9", "#0b7285", "#862e9c", "#5c940d")
C_CRATE, C_SIGHT, C_ENEMY, C_ABSENT = "#a0703c", "#e8464a", "#7a0d10", "#9a9a9a"
C_TARGET, C_TRACK, C_GROUND, C_SKEL = "#1a9641", "#6b4a2a", "#f4f4f0", "#1f3f8f"


def _box_points(corners: np.ndarray, height: float) -> np.ndarray:
    """(C * 8, 3) points of C crates (C, 4, 2) as cuboids from the ground to `height`."""
    lo = xyz(corners, 0.0)
    hi = xyz(corners, height)
    return np.concatenate([lo, hi], axis=1).reshape(-1, 3)


def _box_mesh(n: int, points: np.ndarray):
    import pyvista as pv

    quads = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    faces = []
    for c in range(n):
        for q in quads:
            faces += [4, *(8 * c + i for i in q)]
    return pv.PolyData(points, faces=np.array(faces))


def sight_fan(snapshot, e: int, extent, n_rays: int = 360, step: float = 0.05) -> np.ndarray:
    """(n_rays + 1, 2) fan of enemy e's sight: its eye, then per ray the farthest point it sees
    (sampled every `step` m inside `extent` (xmin, xmax, zmin, zmax); crates, range and field of
    view respected)."""
    x0, x1, z0, z1 = extent
    eye = snapshot.enemy_position[e]
    ang = np.linspace(-math.pi, math.pi, n_rays, endpoint=False)
    dirs = np.stack([np.sin(ang), np.cos(ang)], axis=-1)
    reach = math.hypot(x1 - x0, z1 - z0)
    dist = np.arange(1, int(reach / step) + 1) * step
    pts = eye + dist[None, :, None] * dirs[:, None, :]  # (R, S, 2)
    inside = (pts[..., 0] >= x0) & (pts[..., 0] <= x1) & (pts[..., 1] >= z0) & (pts[..., 1] <= z1)
    seen = enemy_sees(snapshot, pts)[..., e] & inside
    # Sight along a ray stops at the first crate: keep the seen prefix of each ray.
    prefix = np.cumprod(seen, axis=1).astype(bool)
    far = np.where(prefix.any(axis=1), dist[np.maximum(prefix.sum(axis=1) - 1, 0)], 0.0)
    far = np.where(prefix[:, 0], far, 0.0)
    return np.vstack([eye, eye + far[:, None] * dirs])


def view_extent(scene, paths: Sequence[np.ndarray] = (), pad: float = 1.0, grow: float = 0.35):
    """(xmin, xmax, zmin, zmax) m: the scene's picture extent grown to hold the paths (P_i, 2),
    by at most `grow` times the scene's size on each side (a path wandering far off is cut)."""
    x0, x1, z0, z1 = scene.extent()
    gx, gz = grow * (x1 - x0), grow * (z1 - z0)
    lim = (x0 - gx, x1 + gx, z0 - gz, z1 + gz)
    for p in paths:
        if len(p):
            lo, hi = np.min(p, axis=0) - pad, np.max(p, axis=0) + pad
            x0, x1 = max(min(x0, lo[0]), lim[0]), min(max(x1, hi[0]), lim[1])
            z0, z1 = max(min(z0, lo[1]), lim[2]), min(max(z1, hi[1]), lim[3])
    return (float(x0), float(x1), float(z0), float(z1))


def _fan_faces(n_rays: int) -> np.ndarray:
    k = np.arange(n_rays, dtype=np.int64)
    return np.column_stack([np.full(n_rays, 3), np.zeros_like(k), 1 + k, 1 + (k + 1) % n_rays])


def _bones(skeleton) -> np.ndarray:
    """(B, 2) joint index pairs of the bones below and including the pelvis."""
    p = skeleton.pelvis
    parents = np.asarray(skeleton.parents)
    under = np.zeros(len(parents), dtype=bool)
    under[p] = True
    for j in range(len(parents)):  # parents precede children (BVH depth-first order)
        if parents[j] >= 0 and under[parents[j]]:
            under[j] = True
    return np.array([(j, parents[j]) for j in range(len(parents)) if under[j] and j != p])


def _legend(plotter, items: list[tuple[str, str]], width: float = 0.22) -> None:
    height = min(0.6, 0.04 * len(items))
    leg = plotter.add_legend(
        labels=[list(i) for i in items], bcolor="white", face="rectangle", size=(width, height)
    )
    leg.SetPosition(1.0 - width - 0.01, 0.92 - height)
    leg.SetPosition2(width, height)


def _top_camera(plotter, extent, window, share: float = 0.74) -> None:
    """Parallel camera straight above: x right, z down; the scene in the left `share`."""
    x0, x1, z0, z1 = extent
    span = max(x1 - x0, z1 - z0)
    frame = (x0 - 0.1 * span, x1 + 0.02 * span, z0 - 0.09 * span, z1 + 0.1 * span)
    top_camera(plotter, frame, window, share)


def sight_share(scene, extent, seconds: float, step: float = 0.2, samples: int = 120):
    """(NZ, NX) share of `seconds` (at `samples` evenly spread times) in which some enemy sees
    the agent centred in each `step`-m cell of `extent` (xmin, xmax, zmin, zmax)."""
    x0, x1, z0, z1 = extent
    xs = np.arange(x0 + step / 2, x1, step)
    zs = np.arange(z0 + step / 2, z1, step)
    pts = np.stack(np.meshgrid(xs, zs), axis=-1)  # (NZ, NX, 2)
    seen = np.zeros(pts.shape[:2])
    times = np.linspace(0.0, seconds, samples, endpoint=False)
    for tt in times:  # one sight map per time: the world moves
        seen += enemy_sees(scene.world.at(float(tt)), pts).any(axis=-1)
    return seen / len(times)


def _share_image(share: np.ndarray, extent, y: float):
    """A ground image of sight_share: C_SIGHT with opacity growing with the share."""
    import pyvista as pv

    nz, nx = share.shape
    x0, x1, z0, z1 = extent
    img = pv.ImageData(
        dimensions=(nx + 1, 1, nz + 1),
        spacing=((x1 - x0) / nx, 1.0, (z1 - z0) / nz),
        origin=(x0, y, z0),
    )
    rgb = np.array([int(C_SIGHT[i : i + 2], 16) for i in (1, 3, 5)], dtype=np.uint8)
    rgba = np.empty((nz * nx, 4), dtype=np.uint8)
    rgba[:, :3] = rgb
    alpha = np.where(share > 0, 40 + 150 * share, 0.0)  # a glimpse stays visible
    rgba[:, 3] = alpha.ravel(order="C").astype(np.uint8)
    img.cell_data["rgba"] = rgba
    return img


def _time_marks(run, most: int = 8, near: float = 1.0) -> list[list[int]]:
    """Frames of `run` at round times (every 5, 10, 20, 30 or 60 s; at most `most`), in groups
    of consecutive ones within `near` m of the group's first (where the agent waits)."""
    seconds = run.n_frames / run.fps
    every = next((s for s in (5, 10, 20, 30, 60) if seconds / s <= most), 120)
    groups: list[list[int]] = []
    for f in (np.arange(every, seconds, every) * run.fps).round().astype(int):
        if groups and np.hypot(*(run.positions[f] - run.positions[groups[-1][0]])) <= near:
            groups[-1].append(int(f))
        else:
            groups.append([int(f)])
    return groups


def _present_text(present, seconds: float) -> str:
    """', present 0-20 s' for an enemy that comes or goes within `seconds`, else ''."""
    if present is None:
        return ""
    spans = [(a, min(b, seconds)) for a, b in present if a < seconds]
    if spans == [(0.0, seconds)]:
        return ""
    return ", present " + ", ".join(f"{a:g}-{b:g} s" for a, b in spans) if spans else ", absent"


def _target_cross(target, y: float, size: float = 0.4) -> np.ndarray:
    x, z = target
    return np.array(
        [
            [[x - size, y, z - size], [x + size, y, z + size]],
            [[x - size, y, z + size], [x + size, y, z - size]],
        ]
    )


def path_twins(runs: Mapping[str, object]) -> dict[str, list[str]]:
    """Per run, the earlier runs (in order) whose root path is the same (to 1 um): drawn later,
    its line hides theirs, so Figure 4's legend names them."""
    items = list(runs.items())
    return {
        name: [
            other
            for other, r in items[:k]
            if r.positions.shape == run.positions.shape
            and np.allclose(r.positions, run.positions, rtol=0.0, atol=1e-6)
        ]
        for k, (name, run) in enumerate(items)
    }


def plot_trajectories(
    scene,
    runs: Mapping[str, object],
    path: str | os.PathLike,
    *,
    t: float = 0.0,
    title: str | None = None,
    window: tuple[int, int] = (1600, 1000),
) -> Path:
    """Figure 4: the root paths of `runs` (name -> evaluation Run) in `scene` seen from above.

    Crates and enemies are drawn at time t s; moving crates and enemies show their paths over the
    run, and the enemies' sight is shaded by the share of the run's time it covers each place
    (sight_share). Dots: frames a run is seen; crosses: frames in collision; labelled black dots:
    the first run's position at round times. Start: circle; target: green cross."""
    import pyvista as pv

    snap = scene.world.at(t)
    ext = view_extent(scene, [r.positions for r in runs.values()])
    plotter = new_plotter(window)
    plotter.enable_lightkit()
    plotter.remove_all_lights()
    x0, x1, z0, z1 = ext
    plotter.add_mesh(
        polygons([np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])], 0.0), color=C_GROUND
    )
    grid_lines(plotter, ext)
    items: list[tuple[str, str]] = []
    dur = max(r.n_frames for r in runs.values()) / scene.fps if runs else scene.duration
    if snap.n_enemies:
        share = sight_share(scene, ext, dur)
        if share.max() > 0:
            plotter.add_mesh(_share_image(share, ext, 0.01), scalars="rgba", rgba=True)
            items.append((f"enemy sight over the {dur:.0f} s (darker: longer)", C_SIGHT))
    if snap.n_crates:
        plotter.add_mesh(
            polygons(list(box_corners(snap.crates)), 0.02),
            color=C_CRATE,
            show_edges=True,
            edge_color="#4a3015",
            line_width=2,
        )
        items.append((f"crate (t = {t:g} s)", C_CRATE))
        times = np.linspace(0.0, dur, 300)
        centres = np.array([scene.world.at(tt).crates.centers for tt in times])  # (T, C, 2)
        moved = np.ptp(centres, axis=0).max(axis=1) > 1e-6
        for i in np.flatnonzero(moved):
            plotter.add_mesh(polyline(centres[:, i], 0.015), color=C_TRACK, line_width=2)
        if moved.any():
            items.append(("crate motion", C_TRACK))
    for e in range(snap.n_enemies):
        pos, h = snap.enemy_position[e], snap.enemy_heading[e]
        col = C_ENEMY if snap.enemy_present[e] else C_ABSENT
        plotter.add_mesh(
            pv.Disc(center=xyz(pos, 0.05), inner=0, outer=0.35, normal=(0, 1, 0)), color=col
        )
        tip = pos + 0.9 * np.array([math.sin(h), math.cos(h)])
        plotter.add_mesh(
            segments(np.array([[xyz(pos, 0.05), xyz(tip, 0.05)]])), color=col, line_width=4
        )
        track = scene.world.enemies[e].track
        if len(track.times) > 1:
            plotter.add_mesh(
                polyline(track.values[:, :2], 0.015), color=col, line_width=2, opacity=0.6
            )
    for e, enemy in enumerate(scene.world.enemies):
        when = _present_text(enemy.present, dur)
        items.append((f"enemy {enemy.name or e + 1} at t = {t:g} s (facing){when}", C_ENEMY))
        if len(enemy.track.times) > 1:
            items.append((f"enemy {enemy.name or e + 1}: its track", C_ENEMY))
    plotter.add_mesh(segments(_target_cross(scene.target, 0.06)), color=C_TARGET, line_width=6)
    items.append(("target", C_TARGET))
    start = np.asarray(scene.start, dtype=float)
    plotter.add_mesh(
        pv.Disc(center=xyz(start, 0.06), inner=0.25, outer=0.4, normal=(0, 1, 0)), color="black"
    )
    items.append(("start", "black"))
    twins = path_twins(runs)
    for k, (name, run) in enumerate(runs.items()):
        col = RUN_COLORS[k % len(RUN_COLORS)]
        xy = run.positions
        # The first run (the full controller) is drawn highest, so where another run follows the
        # same way, the first run's colour shows.
        lift = 0.07 + 0.03 * (len(runs) - 1 - k)  # m: apart enough for the depth buffer
        line = polyline(xy, lift).clip_box((x0, x1, -1.0, 1.0, z0, z1), invert=False)
        if line.n_points:
            plotter.add_mesh(line, color=col, line_width=5, render_lines_as_tubes=True)
        # Marks only where the picture is: the path itself is cut at its edges.
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= z0) & (xy[:, 1] <= z1)
        if (run.seen & inside).any():
            pts = pv.PolyData(xyz(xy[run.seen & inside][::3], lift + 0.01))
            plotter.add_mesh(pts, color=col, point_size=9, render_points_as_spheres=True)
        if (run.collide & inside).any():
            c = xy[run.collide & inside][::3]
            s = 0.12
            crosses = np.concatenate(
                [
                    np.stack([xyz(c + [-s, -s], lift + 0.02), xyz(c + [s, s], lift + 0.02)], 1),
                    np.stack([xyz(c + [-s, s], lift + 0.02), xyz(c + [s, -s], lift + 0.02)], 1),
                ]
            )
            plotter.add_mesh(segments(crosses), color=col, line_width=3)
        m = run.metrics()
        same = twins[name]
        items.append(
            (
                f"{name}: {m['mean_reward']:.1f}/frame, seen {m['seen_frames']}, "
                f"hit {m['collision_frames']}"
                + (f" (the path of {', '.join(same)})" if same else ""),
                col,
            )
        )
    if runs:
        first_name, first = next(iter(runs.items()))
        marks = _time_marks(first)
        if marks:
            at = xyz(np.array([first.positions[m[0]] for m in marks]), 0.3)
            labels = [", ".join(f"{k / first.fps:.0f}" for k in m) + " s" for m in marks]
            plotter.add_point_labels(
                at, labels, font_size=15, point_size=12, point_color="black",
                text_color="black", shape="rounded_rect", shape_color="white",
                shape_opacity=0.85, always_visible=True, render_points_as_spheres=True,
            )  # fmt: skip
            items.append((f"black dots: where {first_name} was at t = ... s", "black"))
    if any(r.seen.any() for r in runs.values()):
        items.append(("dots: seen, crosses: collision", "#555555"))
    _legend(plotter, items, width=0.3)
    n = max((r.n_frames for r in runs.values()), default=scene.frames)
    plotter.add_title(
        title or f"{scene.name}: root paths over {n} frames ({n / scene.fps:.0f} s), top view",
        font_size=12,
        color="black",
    )
    _top_camera(plotter, ext, window, share=0.68)
    return save_png(plotter, path)


class ScenePainter:
    """A reusable 3D view of a scene, a skeleton and a path; `show(j)` poses it at run frame j.

    graph: the MotionGraph the run played (skeleton, frames); run: an evaluation Run; lock:
    planted feet locked (graph.footlock), inertial: transitions inertialized (graph.inertia), as
    in the exported BVH.
    """

    def __init__(
        self,
        graph,
        run,
        scene,
        window=(960, 600),
        ghosts: float = 1.0,
        top=False,
        lock=True,
        inertial=False,
    ):
        import pyvista as pv

        from control.evaluate.export import run_clip

        self.scene, self.run, self.window = scene, run, window
        clip = run_clip(graph, run, lock=lock, inertial=inertial)
        _, self.joints = clip.world()  # (T, J, 3) m
        self.bones = _bones(graph.skeleton)
        self.ghost_every = int(round(ghosts * run.fps)) if ghosts else 0
        self.plotter = p = new_plotter(window)
        self.extent = ext = view_extent(scene, [run.positions])
        x0, x1, z0, z1 = ext
        p.add_mesh(
            polygons([np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])], -0.08), color=C_GROUND
        )
        grid_lines(p, ext, labels=top)
        p.add_mesh(segments(_target_cross(scene.target, 0.02)), color=C_TARGET, line_width=6)
        snap = scene.world.at(0.0)
        self.n_crates = snap.n_crates
        if snap.n_crates:
            self.crates = _box_mesh(
                snap.n_crates, _box_points(box_corners(snap.crates), CRATE_HEIGHT)
            )
            p.add_mesh(self.crates, color=C_CRATE, show_edges=True, edge_color="#4a3015")
        self.n_rays = 240
        self.fans, self.fan_actors, self.heads, self.head_actors = [], [], [], []
        for _ in range(snap.n_enemies):
            fan = pv.PolyData(np.zeros((self.n_rays + 1, 3)), faces=_fan_faces(self.n_rays).ravel())
            self.fan_actors.append(p.add_mesh(fan, color=C_SIGHT, opacity=0.35))
            self.fans.append(fan)
            head = pv.Sphere(radius=0.3, center=(0, 1.6, 0))
            self.head_actors.append(p.add_mesh(head, color=C_ENEMY))
            self.heads.append((head, head.points.copy() - np.array([0, 1.6, 0])))
        self.trail = pv.PolyData(np.repeat(xyz(run.positions[:1], 0.06), 2, axis=0))
        self.trail.lines = np.array([2, 0, 1])
        p.add_mesh(self.trail, color="#ff8c00", line_width=3)
        segs = self._skeleton_segments(0)
        self.skel = segments(segs)
        p.add_mesh(self.skel, color=C_SKEL, line_width=5, render_lines_as_tubes=True)
        self.ghost = segments(segs)
        if self.ghost_every:
            p.add_mesh(self.ghost, color="#7f9ccf", line_width=2, opacity=0.6)
        self.text = p.add_text("", position="upper_left", font_size=11, color="black")
        if top:
            _top_camera(p, ext, window, share=0.98)
        else:
            cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
            span = max(x1 - x0, z1 - z0)
            p.camera.focal_point = (cx, 0.0, cz + 0.05 * span)
            p.camera.position = (cx - 0.05 * span, 0.75 * span, cz + 0.95 * span)
            p.camera.up = (0.0, 1.0, 0.0)
            p.camera.view_angle = 34.0

    def _skeleton_segments(self, j: int) -> np.ndarray:
        pts = self.joints[j]
        return np.stack([pts[self.bones[:, 0]], pts[self.bones[:, 1]]], axis=1)

    def show(self, j: int, caption: str | None = None) -> None:
        """Pose everything at run frame j (world time j / fps)."""
        import pyvista as pv

        run, scene = self.run, self.scene
        t = j / run.fps
        snap = scene.world.at(t)
        if self.n_crates:
            self.crates.points = _box_points(box_corners(snap.crates), CRATE_HEIGHT)
        for e in range(snap.n_enemies):
            on = bool(snap.enemy_present[e])
            self.fan_actors[e].SetVisibility(on)
            if on:
                self.fans[e].points = xyz(sight_fan(snap, e, self.extent, self.n_rays), 0.03)
            head, base = self.heads[e]
            head.points = base + xyz(snap.enemy_position[e], 1.6)
            self.head_actors[e].prop.color = C_ENEMY if on else C_ABSENT
        xy = run.positions[: j + 1]
        if len(xy) < 2:
            xy = np.repeat(xy, 2, axis=0)
        trail = pv.lines_from_points(xyz(xy, 0.06))
        self.trail.copy_from(trail)
        self.skel.points = self._skeleton_segments(j).reshape(-1, 3)
        if self.ghost_every:
            # The last 12 s at most: a long run's earlier poses would hide the scene.
            past = np.arange(j % self.ghost_every, j, self.ghost_every)[-12:]
            # With no earlier pose the ghost is the current one (hidden under the solid skeleton).
            segs = np.concatenate([self._skeleton_segments(k) for k in (*past, j)])
            self.ghost.copy_from(segments(segs))
        seen = " SEEN" if run.seen[j] else ""
        hit = " COLLISION" if run.collide[j] else ""
        self.text.SetText(
            2, caption or f"{scene.name} - {run.controller}: t = {t:5.1f} s{seen}{hit}"
        )

    def image(self) -> np.ndarray:
        """(H, W, 3) uint8 of the current view."""
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(return_img=True))[..., :3]

    def close(self) -> None:
        self.plotter.close()


def _write_image(img: np.ndarray, path: Path) -> Path:
    import imageio.v3 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        iio.imwrite(tmp, img)
        os.replace(tmp, path)
    except OSError as exc:  # a full disk: name the picture, not its temporary file
        raise naming(exc, path) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def strip_times(run, n: int = 4) -> np.ndarray:
    """(n,) frames for a strip: evenly spread from start to arrival (or the end), plus extra
    weight on the interesting parts is left to the caller."""
    end = run.arrival_frame
    end = run.n_frames - 1 if end is None else min(run.n_frames - 1, end + int(run.fps))
    return np.unique(np.linspace(0, end, n).round().astype(int))


def plot_pose_strip(
    graph,
    run,
    scene,
    path: str | os.PathLike,
    frames: Sequence[int] | None = None,
    *,
    panel: tuple[int, int] = (800, 560),
    columns: int = 2,
    lock: bool = True,
    inertial: bool = False,
) -> Path:
    """Panels of the skeleton in the world at run frames `frames` (default: 4 spread from the
    start to arrival), with the path so far and faint poses every second; a PNG grid."""
    frames = strip_times(run) if frames is None else np.asarray(frames, dtype=int)
    painter = ScenePainter(graph, run, scene, window=panel, lock=lock, inertial=inertial)
    try:
        imgs = []
        for j in frames:
            painter.show(int(j))
            imgs.append(painter.image())
    finally:
        painter.close()
    rows = -(-len(imgs) // columns)
    h, w = imgs[0].shape[:2]
    sheet = np.full((rows * h + (rows - 1) * 6, columns * w + (columns - 1) * 6, 3), 255, np.uint8)
    for k, img in enumerate(imgs):
        r, c = divmod(k, columns)
        sheet[r * (h + 6) : r * (h + 6) + h, c * (w + 6) : c * (w + 6) + w] = img
    return _write_image(sheet, Path(path))


def animate_run(
    graph,
    run,
    scene,
    path: str | os.PathLike,
    *,
    stride: int = 3,
    max_frames: int | None = None,
    window: tuple[int, int] = (640, 400),
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    lock: bool = True,
    inertial: bool = False,
) -> Path:
    """A GIF or MP4 (by suffix) of the run at real time: every `stride`-th frame, at fps / stride
    frames per second; `max_frames` caps the number of run frames shown (default: all). Written
    by the live demo's Recorder (H.264 for .mp4, atomic). `progress` may wrap the run frames
    drawn (e.g. pipeline.progress.wrap)."""
    from pipeline.plots.live import Recorder

    n = run.n_frames if max_frames is None else min(run.n_frames, int(max_frames))
    recorder = Recorder(record=path, fps=run.fps / stride, gif_every=1)
    painter = ScenePainter(graph, run, scene, window=window, ghosts=0, lock=lock, inertial=inertial)
    keep = False
    try:
        shown = range(0, n, stride)
        for j in shown if progress is None else progress(shown):
            painter.show(j)
            recorder.add(painter.image(), png=False)
        keep = True
    finally:
        painter.close()
        written = recorder.close(keep=keep)
    return written


def plot_reward_over_time(
    runs: Mapping[str, object], path: str | os.PathLike, title: str = ""
) -> Path:
    """Penalty per frame (-reward, Eq. 1) against time for several runs, on a log scale: a
    contact or sighting costs 1000 a frame, the waypoint distance a few meters, and both stay
    readable. Solid: 1 s running mean; dashed: the average so far (ending at the run's Table-1
    figure). A pyvista chart PNG with the legend beside the plot."""
    import pyvista as pv

    window = (1400, 620)
    plotter = new_plotter(window)
    chart = pv.Chart2D(
        size=(0.8, 0.9), loc=(0.0, 0.0), x_label="time (s)", y_label="-reward per frame (log)"
    )
    chart.legend_visible = False
    chart.border_color = "white"  # no box around the plot area
    items = []
    end = 0.0
    for k, (name, run) in enumerate(runs.items()):
        w = np.ones(max(int(run.fps), 1))
        # The mean of the frames there are: no fall towards 0 in the first and last half second.
        mean = np.convolve(run.reward, w, "same") / np.convolve(np.ones(run.n_frames), w, "same")
        cost = np.maximum(-mean, PENALTY_FLOOR)
        col = RUN_COLORS[k % len(RUN_COLORS)]
        chart.line(run.times, cost, color=col, width=2.0)
        avg = np.maximum(-np.cumsum(run.reward) / np.arange(1, run.n_frames + 1), PENALTY_FLOOR)
        chart.line(run.times, avg, color=col, width=2.5, style="--")
        items.append((f"{name} (mean reward {run.metrics()['mean_reward']:.1f})", col))
        end = max(end, float(run.times[-1]) if run.n_frames else 0.0)
    chart.x_range = [0.0, max(end, 1e-3)]
    chart.y_axis.log_scale = True
    chart.y_range = [PENALTY_FLOOR, 2000.0]
    plotter.add_chart(chart)
    items += [("solid: 1 s running mean", "#555555"), ("dashed: average so far", "#555555")]
    items += [("1000: in contact or seen", "#555555")]
    _legend(plotter, items, width=0.19)
    plotter.add_text(
        title or "penalty per frame", position="upper_edge", font_size=12, color="black"
    )
    return save_png(plotter, path)


def plot_decisions(
    graph,
    run,
    scene,
    path: str | os.PathLike,
    *,
    first: int = 0,
    last: int | None = None,
    window: tuple[int, int] = (1600, 1000),
) -> Path:
    """The decisions at branch points between run frames `first` and `last`, seen from above:
    the root path, and at every decision a line from the root to where each alternative would
    take it at the look-ahead (the branch annotation), the chosen one bold, colored by goodness
    rank (best: green, worst: red); crates and sight at the time of the first decision."""
    import pyvista as pv

    from graph.motion_graph import apply_delta

    last = run.n_frames if last is None else last
    sel = np.flatnonzero((run.decision_frame >= first) & (run.decision_frame < last))
    t = first / run.fps
    snap = scene.world.at(t)
    xy = run.positions[first:last]
    pts = [xy]
    ends = []
    for q in sel:
        j = run.decision_frame[q]
        edges = run.decision_edges[q]
        valid = edges >= 0
        pred = apply_delta(run.roots[j], graph.edge_offset[edges[valid]])
        ends.append((j, pred[:, :2], run.decision_f[q][valid], run.decision_choice[q]))
        pts.append(pred[:, :2])
    lo, hi = np.vstack(pts).min(axis=0) - 1.5, np.vstack(pts).max(axis=0) + 1.5
    mid, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, [6.0, 4.0])  # room for nearby crates
    ext = (
        float(mid[0] - half[0]),
        float(mid[0] + half[0]),
        float(mid[1] - half[1]),
        float(mid[1] + half[1]),
    )
    plotter = new_plotter(window)
    plotter.enable_lightkit()
    plotter.remove_all_lights()
    x0, x1, z0, z1 = ext
    plotter.add_mesh(
        polygons([np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])], 0.0), color=C_GROUND
    )
    grid_lines(plotter, ext)
    items = []
    for e in np.flatnonzero(snap.enemy_present):
        fan = sight_fan(snap, int(e), ext)
        mesh = pv.PolyData(xyz(fan, 0.01), faces=_fan_faces(len(fan) - 1).ravel())
        plotter.add_mesh(mesh, color=C_SIGHT, opacity=0.22)
    if snap.enemy_present.any():
        items.append((f"enemy sight (t = {t:.1f} s)", C_SIGHT))
    if snap.n_crates:
        plotter.add_mesh(polygons(list(box_corners(snap.crates)), 0.02), color=C_CRATE)
        items.append((f"crates (t = {t:.1f} s)", C_CRATE))
    if len(xy) > 1:
        plotter.add_mesh(polyline(xy, 0.05), color="#1f5fbf", line_width=4)
        items.append(("root path", "#1f5fbf"))
    for j, pred, f, k in ends:
        order = np.argsort(np.argsort(-f))  # 0 = best
        n = len(f)
        for i in range(n):
            u = order[i] / max(n - 1, 1)
            col = (u, 0.65 * (1 - u) + 0.1, 0.1)
            seg = np.array([[xyz(run.roots[j, :2], 0.06), xyz(pred[i], 0.06)]])
            plotter.add_mesh(segments(seg), color=col, line_width=5 if i == k else 1.5)
    items += [("alternative, best f", (0.0, 0.75, 0.1)), ("alternative, worst f", (1.0, 0.1, 0.1))]
    items.append(("bold: chosen", "black"))
    _legend(plotter, items, width=0.2)
    plotter.add_title(
        f"{scene.name} - {run.controller}: {len(sel)} decisions, frames {first}-{last} "
        f"(lines: where each alternative leads in {graph.lookahead:g} s)",
        font_size=11,
        color="black",
    )
    _top_camera(plotter, ext, window, share=0.72)
    return save_png(plotter, path)
