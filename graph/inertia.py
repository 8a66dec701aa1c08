"""Inertialized transitions at run time: a played motion cuts to each transition's target.

Where a played motion passes a transition edge (its departure frame, then the stored blend), the
blend's frames are replaced by the transition's target window (MotionGraph.target_positions,
moved with the edge onto the played frames) plus the offset between the source pose continued
one frame past the departure and the target's first frame, decayed by a critically damped spring
(graph.blend.decay_offset, half-life HALFLIFE; gone by the arrival frame). The offset starts
from the motion as played, so the pose and velocity carry on through the cut. Contacts follow
the target once the offset's weight is under a half. The root path is the graph's own: the
pelvis offset decays onto it. Everything is numpy over (runs, frames).
"""

from __future__ import annotations

import numpy as np

from mocap import quat
from mocap.errors import ConfigError

from .blend import decay_offset, move_frames, rotvec, spring_decay
from .motion_graph import TRANSITION, MotionGraph, root_state

HALFLIFE = 0.1  # s


def has_targets(g: MotionGraph) -> bool:
    """Whether `g` stores every transition's target window (run-time inertialization needs it)."""
    n_tr = int((g.edge_kind == TRANSITION).sum())
    return g.target_positions is not None and len(g.target_positions) == n_tr


def need_targets(g: MotionGraph) -> None:
    """Raise ConfigError unless `g` stores its transitions' target windows."""
    if not has_targets(g):
        raise ConfigError(
            "this motion graph stores no transition targets: rebuild it with `pipeline "
            "build-graph` to inertialize at run time"
        )


def played_transforms(g: MotionGraph, frames, positions, rotations) -> np.ndarray:
    """(..., 3) (theta, x0, z0) moving stored `frames` (...) onto their played poses, local
    positions (..., J, 3) and rotations (..., J, 4) (graph.blend.move_frames' transform)."""
    p = g.skeleton.pelvis
    own = root_state(
        g.positions[frames, p].astype(float), g.rotations[frames, p].astype(float), g.forward
    )
    got = root_state(positions[..., p, :], rotations[..., p, :], g.forward)
    theta = got[..., 2] - own[..., 2]
    c, s = np.cos(theta), np.sin(theta)
    x0 = got[..., 0] - (c * own[..., 0] + s * own[..., 1])
    z0 = got[..., 1] - (-s * own[..., 0] + c * own[..., 1])
    return np.stack([theta, x0, z0], axis=-1)


def inertialize(
    g: MotionGraph,
    frames: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    halflife: float = HALFLIFE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local positions (..., T, J, 3), rotations (..., T, J, 4) and contacts (..., T, L, 2) of a
    played motion with every transition inertialized instead of blended.

    frames: (..., T) stored frames played; positions, rotations: the played local poses
    (graph.walk.place_frames), meters. Frames outside transitions are returned as they are.
    """
    need_targets(g)
    frames = np.asarray(frames)
    t, j = frames.shape[-1], g.skeleton.n_joints
    lead = frames.shape[:-1]
    b = int(np.prod(lead, dtype=np.int64))
    f = frames.reshape(b, t)
    pos = np.array(np.broadcast_to(positions, lead + (t, j, 3)), dtype=float).reshape(b, t, j, 3)
    rot = np.array(rotations, dtype=float).reshape(b, t, j, 4)
    contact = g.contacts()[f]
    k = g.window
    edge = g.frame_edge[f]
    row = np.cumsum(g.edge_kind == TRANSITION) - 1  # transition edge -> target window row
    # Departures: a transition's first frame followed by its first blend frame.
    dep = (g.edge_kind[edge] == TRANSITION) & (f == g.edge_start[edge])
    if t:
        dep[:, -1] = False
        dep[:, :-1] &= f[:, 1:] == f[:, :-1] + 1
    b, d = np.nonzero(dep)  # (runs, frames) of each departure
    if b.size:
        r = row[edge[b, d]]
        move = played_transforms(g, f[b, d], pos[b, d], rot[b, d])
        w_pos, w_rot = move_frames(
            g.target_positions[r].astype(float),
            g.target_rotations[r].astype(float),
            g.skeleton.pelvis,
            move[:, None, :],
        )
        before = np.maximum(d - 1, 0)  # the first frame played has no velocity
        vel = pos[b, d] - pos[b, before]
        step = quat.mul(rot[b, d], quat.inv(rot[b, before]))
        src_rot = quat.mul(step, rot[b, d])
        i_pos, i_rot = decay_offset(
            pos[b, d] + vel, vel, src_rot, rotvec(step), w_pos, w_rot, halflife * g.fps
        )
        # Write the window's frames that were played (a motion may end inside one).
        q = np.arange(k)
        tt = d[:, None] + 1 + q
        ok = tt < t
        ok[ok] = (
            f[np.broadcast_to(b[:, None], tt.shape)[ok], tt[ok]] == (f[b, d][:, None] + 1 + q)[ok]
        )
        bb = np.broadcast_to(b[:, None], tt.shape)
        pos[bb[ok], tt[ok]] = i_pos[ok]
        rot[bb[ok], tt[ok]] = i_rot[ok]
        if g.target_contact is not None and contact.shape[-2]:
            wx, _ = spring_decay(k, halflife * g.fps)
            follow = ok & (wx < 0.5)[None, :]
            contact = contact.copy()
            contact[bb[follow], tt[follow]] = g.target_contact[r][follow]
    return (
        pos.reshape(lead + (t, j, 3)),
        rot.reshape(lead + (t, j, 4)),
        contact.reshape(lead + (t,) + contact.shape[-2:]),
    )


class OnlineInertia:
    """inertialize one frame at a time, for a live view: the same frames as the batch. At a
    transition's first blend frame the whole window is made (it depends only on the departure,
    the frame before it and the target), then played from the cache."""

    def __init__(self, g: MotionGraph, halflife: float = HALFLIFE):
        need_targets(g)
        self.g, self.halflife = g, float(halflife)
        self.reset()

    def reset(self) -> None:
        """Forget the frames played: the next one starts a motion."""
        self.recent: list[tuple[int, np.ndarray, np.ndarray]] = []  # the last two played
        self.window: tuple[np.ndarray, tuple] | None = None  # (frames, (pos, rot, contact))
        self._last = -1  # the last frame played from the window

    def step(self, frame: int, positions: np.ndarray, rotations: np.ndarray):
        """Local positions (J, 3), rotations (J, 4) and contacts (L, 2) of stored frame `frame`
        played as `positions`, `rotations` (graph.walk.place_frames of one frame), meters."""
        g, frame = self.g, int(frame)
        recent = self.recent
        e = g.frame_edge[frame]
        first_blend = g.edge_kind[e] == TRANSITION and frame == g.edge_start[e] + 1
        if first_blend and recent and recent[-1][0] == frame - 1:
            k = g.window
            before = recent[0] if len(recent) == 2 else recent[-1]
            frames = np.array([before[0], frame - 1, *range(frame, frame + k)])
            pos = np.stack([before[1], recent[-1][1], *[positions] * k])
            rot = np.stack([before[2], recent[-1][2], *[rotations] * k])
            out = inertialize(g, frames, pos, rot, self.halflife)
            self.window = (frames[2:], tuple(a[2:] for a in out))
        self.recent = [*recent[-1:], (frame, positions, rotations)]
        if self.window is not None:
            frames, out = self.window
            q = frame - int(frames[0])
            if 0 <= q < len(frames) and (q == 0 or self._last == frame - 1):
                self._last = frame
                return out[0][q], out[1][q], out[2][q]
            self.window = None
        return positions, rotations, g.contacts()[frame]
