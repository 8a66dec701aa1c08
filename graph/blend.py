"""Transition frames: the target aligned by the optimal 2D transform, then Kovar's blend (root
lerp, joint slerp) or an inertialized cut (a decaying offset from the source)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocap import quat


def ease(k: int) -> np.ndarray:
    """(k,) source weights a(p) = 2((p+1)/k)^3 - 3((p+1)/k)^2 + 1, p = 0..k-1 (Kovar et al.)."""
    t = (np.arange(k) + 1.0) / k
    return 2 * t**3 - 3 * t**2 + 1


def move_frames(
    positions: np.ndarray, rotations: np.ndarray, pelvis: int, transform: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Frames rigidly moved on the ground: rotate about +Y by theta, translate by (x0, 0, z0).

    positions (..., J, 3), rotations (..., J, 4) with a baked pelvis; transform (..., 3) =
    (theta, x0, z0) broadcast over the leading axes.
    """
    transform = np.asarray(transform, dtype=float)
    theta, x0, z0 = transform[..., 0], transform[..., 1], transform[..., 2]
    pos = np.array(positions, dtype=float)
    rot = np.array(rotations, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    px, pz = pos[..., pelvis, 0].copy(), pos[..., pelvis, 2].copy()
    pos[..., pelvis, 0] = c * px + s * pz + x0
    pos[..., pelvis, 2] = -s * px + c * pz + z0
    rot[..., pelvis, :] = quat.mul(quat.from_angle_y(theta), rot[..., pelvis, :])
    return pos, rot


def blend_frames(
    src_pos: np.ndarray, src_rot: np.ndarray, dst_pos: np.ndarray, dst_rot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """k blended frames (..., k, J, 3) / (..., k, J, 4) from aligned source and target windows.

    Local translations (the baked pelvis' world position included) are lerped and every joint
    rotation slerped, with the source weight a(p) of `ease` (1 -> 0 over the window).
    """
    k = src_pos.shape[-3]
    a = ease(k)[:, None]
    pos = a[..., None] * src_pos + (1.0 - a[..., None]) * dst_pos
    t = np.broadcast_to(1.0 - a, src_rot.shape[:-1])
    rot = quat.slerp(src_rot, dst_rot, t)
    return pos, rot


def rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) in radians of unit quaternions (..., 4), shortest arc."""
    q = np.where(q[..., :1] < 0, -q, q)
    sin = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(sin, q[..., :1])
    return q[..., 1:] * (angle / np.maximum(sin, 1e-12))


def from_rotvec(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors (..., 3)."""
    angle = np.linalg.norm(v, axis=-1)
    return quat.from_axis_angle(v / np.maximum(angle, 1e-12)[..., None], angle)


def spring_decay(k: int, halflife_frames: float) -> tuple[np.ndarray, np.ndarray]:
    """(k,) weights of an initial offset and of its velocity (per frame) at frames 0..k-1 of a
    critically damped spring with that half-life, less their value at frame k faded in by a
    smoothstep, so the offset is exactly gone on the frame after the window."""
    t = np.arange(k + 1, dtype=float)
    y = 2.0 * np.log(2.0) / halflife_frames
    e = np.exp(-y * t)
    wx, wv = e * (1.0 + y * t), e * t
    s = t / k
    fade = s * s * (3.0 - 2.0 * s)
    return (wx - wx[-1] * fade)[:k], (wv - wv[-1] * fade)[:k]


def inertialize_frames(
    src_pos: np.ndarray,
    src_rot: np.ndarray,
    dst_pos: np.ndarray,
    dst_rot: np.ndarray,
    halflife_frames: float,
) -> tuple[np.ndarray, np.ndarray]:
    """k frames (..., k, J, 3) / (..., k, J, 4) cutting to the aligned target window at once and
    decaying the offset from the source (its pose and velocity at the cut, per joint: local
    translation and rotation vector) with spring_decay. Same windows as blend_frames."""
    s0, s1 = src_rot[..., 0, :, :], src_rot[..., 1, :, :]
    return decay_offset(
        src_pos[..., 0, :, :],
        src_pos[..., 1, :, :] - src_pos[..., 0, :, :],
        s0,
        rotvec(quat.mul(s1, quat.inv(s0))),
        dst_pos,
        dst_rot,
        halflife_frames,
    )


def decay_offset(
    src_pos: np.ndarray,
    src_vel: np.ndarray,
    src_rot: np.ndarray,
    src_turn: np.ndarray,
    dst_pos: np.ndarray,
    dst_rot: np.ndarray,
    halflife_frames: float,
) -> tuple[np.ndarray, np.ndarray]:
    """k frames (..., k, J, 3) / (..., k, J, 4): the target window dst with the offset of a
    source at its first frame decayed by spring_decay (Holden's inertialization).

    src_pos (..., J, 3) m, src_rot (..., J, 4): the source pose at the target's first frame;
    src_vel (..., J, 3) m and src_turn (..., J, 3) rotation vector (rad): its change per frame.
    Offsets are per joint, of local translations and of rotations (on the left of the target's).
    """
    wx, wv = spring_decay(dst_pos.shape[-3], halflife_frames)
    wx, wv = wx[:, None, None], wv[:, None, None]
    d0, d1 = dst_pos[..., 0, :, :], dst_pos[..., 1, :, :]
    dp, vp = src_pos - d0, src_vel - (d1 - d0)
    pos = dst_pos + wx * dp[..., None, :, :] + wv * vp[..., None, :, :]
    r0, r1 = dst_rot[..., 0, :, :], dst_rot[..., 1, :, :]
    dr = rotvec(quat.mul(src_rot, quat.inv(r0)))
    wd = rotvec(quat.mul(r1, quat.inv(r0)))
    off = wx * dr[..., None, :, :] + wv * (src_turn - wd)[..., None, :, :]
    rot = quat.normalize(quat.mul(from_rotvec(off), dst_rot))
    return pos, rot


@dataclass(frozen=True)
class KovarBlend:
    """Transitions as Kovar et al.'s blend of the two windows (blend_frames)."""

    name: str = "kovar"

    def frames(self, src_pos, src_rot, dst_pos, dst_rot, fps: float):
        return blend_frames(src_pos, src_rot, dst_pos, dst_rot)


@dataclass(frozen=True)
class Inertialize:
    """Transitions as a cut to the target with the offset decayed (inertialize_frames)."""

    halflife: float = 0.1  # seconds
    name: str = "inertialize"

    def frames(self, src_pos, src_rot, dst_pos, dst_rot, fps: float):
        return inertialize_frames(src_pos, src_rot, dst_pos, dst_rot, self.halflife * fps)


TRANSITIONS = {t.name: t for t in (KovarBlend(), Inertialize())}
