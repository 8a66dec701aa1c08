"""Synthesized motion out: an evaluation run as a Clip on the source skeleton, ready for BVH.

    clip = run_clip(graph, run)                 # (T, J) poses, root carried continuously
    write_run_bvh(graph, run, "hide-full.bvh")  # opens in Blender; read_bvh reads it back
    states = clip_root_path(graph, clip)        # (T, 3) (x, z, heading) of the clip's pelvis

Each frame of the run plays a stored motion-graph frame; the frame is moved rigidly on the ground
(rotation about +Y, translation in x, z) so its ground-projected pelvis sits at the run's root
(x, z, heading) of that frame (graph.walk.place_frames). The run's roots are integrated from the
graph's per-frame root motion across every edge and transition, so the root never jumps.
Planted feet are locked (graph.footlock) unless `lock=False`; `inertial=True` cuts to each
transition's target with the offset decayed (graph.inertia) instead of playing the stored blend.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from graph.motion_graph import MotionGraph, root_state
from graph.walk import place_frames, synthesized
from mocap.errors import ConfigError
from mocap.skeleton import Clip, forward_kinematics


def run_clip(
    graph: MotionGraph, run, name: str | None = None, lock: bool = True, inertial: bool = False
) -> Clip:
    """The run's motion (T frames) as a Clip on the graph's skeleton (meters, 1 / fps s), as
    graph.walk.synthesized makes it: planted feet locked unless `lock` is False, transitions
    inertialized when `inertial`."""
    if run.n_frames == 0:
        raise ConfigError("an empty run has no motion to export")
    if int(run.frames.max()) >= graph.n_frames or int(run.frames.min()) < 0:
        raise ConfigError("the run played frames this motion graph does not have")
    pos, rot = place_frames(graph, run.frames, run.roots[:-1])
    pos, rot = synthesized(graph, run.frames, pos, rot, lock, inertial)
    return Clip(
        graph.skeleton,
        pos,
        rot,
        1.0 / graph.fps,
        name=name or f"{run.scene}-{run.controller}".replace(" ", "-"),
        source="skulk evaluation",
        source_fps=graph.fps,
    )


def clip_root_path(graph: MotionGraph, clip: Clip) -> np.ndarray:
    """(T, 3) ground-projected pelvis (x, z, heading) of a clip by forward kinematics."""
    p = clip.skeleton.pelvis
    wrot, wpos = forward_kinematics(clip.skeleton, clip.positions, clip.rotations, upto=p)
    return root_state(wpos[:, p], wrot[:, p], graph.forward)


def write_run_bvh(
    graph: MotionGraph,
    run,
    path: str | os.PathLike,
    unit: str = "m",
    lock: bool = True,
    inertial: bool = False,
) -> Path:
    """Write the run's motion as BVH (atomic, mocap.writer.write_bvh); returns the path."""
    from mocap.writer import write_bvh

    return write_bvh(run_clip(graph, run, lock=lock, inertial=inertial), path, unit=unit)
