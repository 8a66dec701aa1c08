"""Random walks through a motion graph and playing them as continuous motion."""

from __future__ import annotations

import numpy as np

from mocap.errors import ConfigError
from mocap.skeleton import Clip

from .blend import move_frames
from .footlock import lock_feet
from .inertia import inertialize
from .motion_graph import MotionGraph, apply_delta


def random_walk(
    g: MotionGraph, seconds: float, seed: int = 0, start_node: int | None = None
) -> np.ndarray:
    """Edge ids (W,) of a uniform random walk playing at least `seconds` of motion."""
    if not (np.isfinite(seconds) and seconds > 0):
        raise ConfigError(f"walk length must be a positive number of seconds, got {seconds}")
    if g.n_edges == 0:
        raise ConfigError("the graph has no edges to walk")
    rng = np.random.default_rng(seed)
    v = int(rng.integers(g.n_nodes)) if start_node is None else int(start_node)
    need = int(np.ceil(seconds * g.fps))
    edges: list[int] = []
    played = 0
    while played < need:  # one step per edge: a walk is a sequence of choices
        out = g.out_edges(v)
        if out.size == 0:
            raise ConfigError(f"walk dead-ended at node {v} (graph not strongly connected)")
        e = int(out[rng.integers(out.size)])
        edges.append(e)
        played += int(g.edge_len[e])
        v = int(g.edge_dst[e])
    return np.array(edges, dtype=np.int64)


def root_path(g: MotionGraph, frames: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """Root states (..., T, 3) of frame sequences (..., T) composed from frame_delta.

    start: (..., 3) state of the first frame; default: that frame's own stored root state.
    """
    frames = np.asarray(frames)
    states = np.empty(frames.shape + (3,))
    states[..., 0, :] = g.root_states()[frames[..., 0]] if start is None else start
    for t in range(1, frames.shape[-1]):  # sequential composition, vectorized over sequences
        states[..., t, :] = apply_delta(states[..., t - 1, :], g.frame_delta[frames[..., t - 1]])
    return states


def place_frames(
    g: MotionGraph, frames: np.ndarray, states: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Local positions (..., T, J, 3) and rotations (..., T, J, 4) of stored `frames` (..., T)
    moved rigidly so their roots sit at `states` (..., T, 3)."""
    own = g.root_states()[frames]
    theta = states[..., 2] - own[..., 2]
    c, s = np.cos(theta), np.sin(theta)
    # Rotate about the origin by theta, then translate the root onto the wanted ground position.
    x0 = states[..., 0] - (c * own[..., 0] + s * own[..., 1])
    z0 = states[..., 1] - (-s * own[..., 0] + c * own[..., 1])
    return move_frames(
        g.positions[frames], g.rotations[frames], g.skeleton.pelvis, np.stack([theta, x0, z0], -1)
    )


def play(g: MotionGraph, edges: np.ndarray, start: np.ndarray | None = None):
    """Frames (T,), root states (T, 3), positions (T, J, 3) and rotations (T, J, 4) of a walk."""
    frames = g.walk_frames(edges)
    states = root_path(g, frames, start)
    pos, rot = place_frames(g, frames, states)
    return frames, states, pos, rot


def synthesized(
    g: MotionGraph, frames, positions, rotations, lock: bool = True, inertial: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Played poses (..., T, J, 3) / (..., T, J, 4) of stored `frames` (..., T) as every output
    shows them: transitions inertialized (graph.inertia) when `inertial`, then planted feet
    locked (graph.footlock) when `lock`."""
    contact = None
    if inertial:
        positions, rotations, contact = inertialize(g, frames, positions, rotations)
    if lock:
        positions, rotations = lock_feet(g, frames, positions, rotations, contact=contact)
    return positions, rotations


def walk_clip(
    g: MotionGraph, edges: np.ndarray, name: str = "walk", lock: bool = True, inertial=False
) -> Clip:
    """A walk as a Clip, root carried continuously across edges (ready for write_bvh), as
    `synthesized` makes it (feet locked, transitions blended by default)."""
    frames, _, pos, rot = play(g, edges)
    pos, rot = synthesized(g, frames, pos, rot, lock, inertial)
    return Clip(g.skeleton, pos, rot, 1.0 / g.fps, name=name, source="motion graph walk")
