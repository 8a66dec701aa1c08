"""Quaternion math on numpy arrays, (w, x, y, z) in the last axis, broadcasting over leading axes."""

from __future__ import annotations

import numpy as np

_AXES = {"X": 0, "Y": 1, "Z": 2}


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of the given leading shape: (..., 4)."""
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b: (..., 4)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def inv(q: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions (the conjugate): (..., 4)."""
    return np.asarray(q) * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Unit quaternions: (..., 4)."""
    q = np.asarray(q, dtype=float)
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), eps)


def mul_vec(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    q = np.asarray(q)
    v = np.asarray(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions rotating `angle` radians (...) about unit `axis` (..., 3)."""
    angle = np.asarray(angle, dtype=float)[..., None]
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * np.asarray(axis)], axis=-1)


def from_angle_y(angle: np.ndarray) -> np.ndarray:
    """Rotations about the vertical (Y) axis by `angle` radians (...): (..., 4)."""
    angle = np.asarray(angle, dtype=float)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 2] = np.sin(angle / 2)
    return q


def from_euler(angles: np.ndarray, order: str) -> np.ndarray:
    """Quaternions from Euler angles in radians (..., 3) listed in `order` (e.g. "ZXY").

    BVH semantics: the channels in file order compose left to right, R = R_0 R_1 R_2.
    """
    angles = np.asarray(angles, dtype=float)
    q = None
    for k, axis_name in enumerate(order.upper()):
        axis = np.zeros(3)
        axis[_AXES[axis_name]] = 1.0
        qk = from_axis_angle(axis, angles[..., k])
        q = qk if q is None else mul(q, qk)
    return q


def to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Euler angles in radians (..., 3) in `order` such that from_euler(to_euler(q)) == q."""
    m = to_matrix(q)
    i, j, k = (_AXES[c] for c in order.upper())
    # Sign of the permutation (i, j, k) decides the signs of the closed form.
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    a1 = np.arcsin(np.clip(sign * m[..., i, k], -1.0, 1.0))
    a0 = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    a2 = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    # Near gimbal lock cos(a1) ~ 0: put the whole twist on a0 and zero a2.
    lock = np.abs(sign * m[..., i, k]) > 1.0 - 1e-9
    if np.any(lock):
        a2 = np.where(lock, 0.0, a2)
        a0 = np.where(lock, np.arctan2(sign * m[..., k, j], m[..., j, j]), a0)
    return np.stack([a0, a1, a2], axis=-1)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def unroll(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along `axis` (frames) so consecutive quaternions lie in one hemisphere."""
    q = np.moveaxis(np.array(q, dtype=float), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([np.zeros((1,) + dots.shape[1:]), (dots < 0).astype(float)])
    sign = np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)
    return np.moveaxis(q * sign[..., None], 0, axis)


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Shortest-arc spherical interpolation from a to b by t (broadcast to (...,)): (..., 4)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-6
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def heading(q: np.ndarray, forward: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """Heading angle about Y in radians (...) of rotations q: the angle of q*forward on the ground.

    Zero when `forward` (default +Z) stays along +Z; positive turns +Z toward +X.
    """
    f = mul_vec(q, np.broadcast_to(forward, np.shape(q)[:-1] + (3,)))
    return np.arctan2(f[..., 0], f[..., 2])
