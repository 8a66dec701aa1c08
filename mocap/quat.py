"""Quaternion math on numpy arrays: (w, x, y, z) in the last axis, broadcast over leading axes."""

from __future__ import annotations

import numpy as np

_AXES = {"X": 0, "Y": 1, "Z": 2}
_FORWARD = np.array([0.0, 0.0, 1.0])  # the character faces +Z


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
    """Euler angles in radians (..., 3) in `order` such that from_euler(to_euler(q), order) == q.

    The middle angle lies in [-pi/2, pi/2], the others in (-pi, pi]. Stable through gimbal lock:
    the last angle is solved from what the first two leave over, so the rotation is exact even
    where the first and last axes line up and only their sum is defined.
    """
    m = to_matrix(normalize(q))
    i, j, k = (_AXES[c] for c in order.upper())
    if len({i, j, k}) != 3:
        raise ValueError(f"Euler order {order!r} must name X, Y and Z once each")
    # Cyclic orders (XYZ, YZX, ZXY) and the others differ in the signs of the closed form.
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    # atan2 with the hypotenuse keeps the middle angle accurate near +-90 deg, where arcsin is not.
    a1 = np.arctan2(sign * m[..., i, k], np.hypot(m[..., i, i], m[..., i, j]))
    a0 = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    # Row j of R_i(a0)^T M is row j of R_k(a2): solve a2 from it.
    c0, s0 = np.cos(a0), sign * np.sin(a0)
    a2 = np.arctan2(
        sign * (c0 * m[..., j, i] + s0 * m[..., k, i]),
        c0 * m[..., j, j] + s0 * m[..., k, j],
    )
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


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation matrices (..., 3, 3), w >= 0.

    Shepperd's method: build the quaternion from whichever of w, x, y, z is largest, so the
    division is always by a number >= 1/2 and the result stays accurate for every rotation.
    """
    m = np.asarray(m, dtype=float)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # 4 * squares of w, x, y, z (each from the trace and the diagonal).
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        axis=-1,
    )
    pick = np.argmax(cand, axis=-1)
    r = np.sqrt(np.maximum(np.take_along_axis(cand, pick[..., None], axis=-1)[..., 0], 1e-300))
    zy, yz = m[..., 2, 1], m[..., 1, 2]
    xz, zx = m[..., 0, 2], m[..., 2, 0]
    yx, xy = m[..., 1, 0], m[..., 0, 1]
    options = np.stack(
        [
            np.stack([r, (zy - yz) / r, (xz - zx) / r, (yx - xy) / r], axis=-1),
            np.stack([(zy - yz) / r, r, (xy + yx) / r, (xz + zx) / r], axis=-1),
            np.stack([(xz - zx) / r, (xy + yx) / r, r, (yz + zy) / r], axis=-1),
            np.stack([(yx - xy) / r, (xz + zx) / r, (yz + zy) / r, r], axis=-1),
        ],
        axis=-2,
    )
    q = 0.5 * np.take_along_axis(options, pick[..., None, None], axis=-2)[..., 0, :]
    q = np.where(q[..., :1] < 0, -q, q)
    return normalize(q)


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


def heading(q: np.ndarray, forward: np.ndarray | None = None) -> np.ndarray:
    """Heading angle about Y in radians (...) of rotations q: the angle of q*forward on the ground.

    Zero when `forward` (default +Z) stays along +Z; positive turns +Z toward +X.
    """
    forward = _FORWARD if forward is None else np.asarray(forward, dtype=float)
    f = mul_vec(q, np.broadcast_to(forward, np.shape(q)[:-1] + (3,)))
    return np.arctan2(f[..., 0], f[..., 2])
