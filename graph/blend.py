"""Transition blends: the target aligned by the optimal 2D transform, root lerp, joint slerp."""

from __future__ import annotations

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
