"""The live session's world: a scene's World whose crates the user moves, and planned paths.

world = LiveWorld(scene.world, hold=True)      # duck-types control.world.model.World
world.move_crate(i, (x, z), t, duration)       # from t s on, crate i slides there and stays
point_along(path, 3.0)                         # (2,) m along a polyline (K, 2)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..world.geometry import points_in_boxes
from ..world.model import Track, World


class LiveWorld:
    """A scene's World whose crates the user can move; duck-types control.world.model.World.

    hold=True keeps crates the scene moves on a "push" (clamped keyframe) track at their t = 0
    pose: the user, not the script, pushes them. Sliding crates and enemies keep their motion.
    """

    def __init__(self, world: World, hold: bool = False):
        self.base = world
        self.tracks = [c.track for c in world.crates]
        self.moved = np.zeros(len(self.tracks), dtype=bool)
        self.settle = -np.inf  # s: world time the last user-moved crate comes to rest
        if hold:
            for i, tr in enumerate(self.tracks):
                if tr.wrap == "clamp" and len(tr.times) > 1:
                    v = tr.values[0]
                    self.tracks[i] = Track.static(v[:2], v[2])
        self._build()

    def _build(self) -> None:
        crates = [replace(c, track=tr) for c, tr in zip(self.base.crates, self.tracks, strict=True)]
        self.world = World(crates, self.base.enemies, self.base.fps, self.base.agent_radius)

    @property
    def fps(self) -> float:
        return self.world.fps

    @property
    def agent_radius(self) -> float:
        return self.world.agent_radius

    @property
    def crates(self):
        return self.world.crates

    @property
    def enemies(self):
        return self.world.enemies

    def present(self, t: float) -> np.ndarray:
        return self.world.present(t)

    def at(self, t: float):
        """The world's Snapshot at time t s (control.world.model.World.at)."""
        return self.world.at(t)

    def at_frame(self, frame: int):
        return self.world.at(frame / self.world.fps)

    def move_crate(self, i: int, to, t: float, duration: float = 0.0) -> None:
        """From time t s on, crate i slides in a straight line to `to` (x, z) m over `duration`
        s (0: jumps there at t) and then stays; its heading is kept."""
        snap = self.world.at(t)
        h = float(snap.crates.headings[i])
        to = np.asarray(to, dtype=float).reshape(2)
        if duration > 0:
            here = snap.crates.centers[i]
            self.tracks[i] = Track.keyframes([t, t + duration], [here, to], [h, h], "clamp")
        else:
            self.tracks[i] = Track.static(to, h)
        self.moved[i] = True
        self.settle = max(self.settle, t + duration)
        self._build()

    def crate_at(self, point, t: float) -> int:
        """Index of the crate covering ground point (x, z) at time t s, -1 if none."""
        snap = self.world.at(t)
        if snap.n_crates == 0:
            return -1
        hit = np.flatnonzero(
            points_in_boxes(np.asarray(point, dtype=float).reshape(1, 2), snap.crates)[0]
        )
        return int(hit[0]) if len(hit) else -1


def path_distance(a: np.ndarray, b: np.ndarray, step: float = 0.1) -> float:
    """Symmetric Hausdorff distance (m) between two polylines (K, 2), sampled every `step` m."""

    def dense(p):
        p = np.asarray(p, dtype=float).reshape(-1, 2)
        if len(p) < 2:
            return p
        pts = [p[:1]]
        for a0, a1 in zip(p[:-1], p[1:], strict=True):
            n = max(1, int(np.ceil(np.hypot(*(a1 - a0)) / step)))
            u = np.arange(1, n + 1)[:, None] / n
            pts.append(a0 + u * (a1 - a0))
        return np.vstack(pts)

    pa, pb = dense(a), dense(b)
    d = np.hypot(*np.moveaxis(pa[:, None] - pb[None], -1, 0))
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def point_along(path: np.ndarray, distance: float) -> np.ndarray:
    """The point (2,) `distance` m along polyline (K, 2) from its start (its end if shorter)."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    seg = np.diff(path, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    if len(path) < 2 or distance >= cum[-1]:
        return path[-1].copy()
    k = int(np.searchsorted(cum, distance, side="right") - 1)
    u = (distance - cum[k]) / max(lengths[k], 1e-12)
    return path[k] + u * seg[k]
