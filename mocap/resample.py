"""Resampling clips to a target frame rate: slerp joint rotations, lerp local translations."""

from __future__ import annotations

import numpy as np

from . import quat
from .errors import ConfigError
from .skeleton import Clip

# BVH files print Frame Time with 6-8 significant digits (0.0333333, 0.00833333), so a rate within
# this relative distance of a whole number of frames per second is taken to be that whole number.
FPS_SNAP = 1e-5


def nominal_fps(frame_time: float) -> float:
    """Frames per second of a file's `Frame Time`, snapped to a whole number when within 1e-5.

    0.0333333 s gives 30.0 (not 30.00003), 0.00833333 s gives 120.0; 0.04 s gives 25.0.
    """
    fps = 1.0 / float(frame_time)
    whole = round(fps)
    if whole > 0 and abs(fps - whole) <= FPS_SNAP * whole:
        return float(whole)
    return fps


def frame_times(n_frames: int, fps: float) -> np.ndarray:
    """(n_frames,) times in seconds of frames k / fps."""
    return np.arange(n_frames) / float(fps)


def resample(clip: Clip, fps: float = 30.0) -> Clip:
    """The clip at `fps` frames per second, with output frame k at exactly t = k / fps seconds.

    The source frame i is taken to be at i / nominal_fps(clip.frame_time). Output frames cover
    [0, duration]: n = floor(duration * fps) + 1 frames. Between source frames the local joint
    rotations are slerped (shortest arc) and the local translations linearly interpolated. When
    the source rate already equals `fps` the frames are kept as they are (frame_time becomes 1/fps).
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigError(f"target fps must be a positive number, got {fps}")
    src_fps = nominal_fps(clip.frame_time)
    frame_time = 1.0 / float(fps)
    source_fps = clip.source_fps if clip.source_fps is not None else src_fps
    if abs(src_fps - fps) <= FPS_SNAP * fps or clip.n_frames == 1:
        return Clip(
            skeleton=clip.skeleton,
            positions=clip.positions.copy(),
            rotations=clip.rotations.copy(),
            frame_time=frame_time,
            name=clip.name,
            source=clip.source,
            source_fps=source_fps,
        )
    duration = (clip.n_frames - 1) / src_fps
    # The small slack keeps a last frame that lands on the clip's end despite rounding.
    n_out = int(np.floor(duration * fps + 1e-9)) + 1
    s = frame_times(n_out, fps) * src_fps  # fractional source frame of each output frame
    i0 = np.minimum(np.floor(s + 1e-9).astype(np.int64), clip.n_frames - 2)
    t = np.clip(s - i0, 0.0, 1.0)
    p0, p1 = clip.positions[i0], clip.positions[i0 + 1]
    positions = p0 + (p1 - p0) * t[:, None, None]
    q0, q1 = clip.rotations[i0], clip.rotations[i0 + 1]
    rotations = quat.slerp(q0, q1, np.broadcast_to(t[:, None], q0.shape[:-1]))
    return Clip(
        skeleton=clip.skeleton,
        positions=positions,
        rotations=quat.unroll(rotations, axis=0),
        frame_time=frame_time,
        name=clip.name,
        source=clip.source,
        source_fps=source_fps,
    )
