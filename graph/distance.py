"""Pose distance over k-frame windows with the closed-form optimal 2D alignment (Kovar et al. 2002).

For windows a (source) and b (target) of world joint positions p and q, weights w per point:

    D(a, b) = min over (theta, x0, z0) of sum_i w_i |p_i - T(theta, x0, z0) q_i|^2

T rotates about +Y by theta (positive turns +Z toward +X) and translates on the ground. With the
xz coordinates of each window centered on its weighted mean, the optimum is
theta = atan2(B, A), A = sum w (x x' + z z'), B = sum w (x z' - z x') and

    D = |p~|^2 + |q~|^2 - 2 C - 2 sqrt(A^2 + B^2),   C = sum w y y'.

A, B and C are inner products of window vectors, so a block of rows against all columns is two
GEMMs plus elementwise work; memory stays O(N x block).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from mocap.skeleton import Skeleton

# Arm joints (by name: Bandai's Shoulder/UpperArm/LowerArm/Hand, CMU's Collar/Shldr/ForeArm/Hand,
# Mixamo's Shoulder/Arm/ForeArm/Hand) count ARM_WEIGHT: arms swing freely and are what differs most
# between standing gestures (waving) and locomotion, while the feet and the root make a transition
# seamless. Measured on Bandai: with weight 1, 12 of 275 standing branch points can start walking;
# with 0.25, 194 of 343, blends within 1.2x of the largest natural joint jump (docs/design.md).
ARM_WEIGHT = 0.25
ARM_NAMES = re.compile(r"shoulder|shldr|collar|clavicle|arm|elbow|wrist|hand", re.IGNORECASE)


def default_weights(skeleton: Skeleton) -> np.ndarray:
    """(J,) joint weights: 1 for the pelvis and the joints below it, 0 above it (a ground-level
    root such as Bandai's `joint_Root` is not a body point) and 0 for finger-like joints (below a
    joint with 4+ children, e.g. CMU's hands), so hands do not outweigh the body; ARM_WEIGHT for
    arm joints (ARM_NAMES)."""
    parents = np.asarray(skeleton.parents)
    n = skeleton.n_joints
    pelvis = skeleton.pelvis
    counts = np.bincount(parents[parents >= 0], minlength=n)
    w = np.zeros(n)
    for j in range(n):  # parents come first, so one pass propagates membership
        p = parents[j]
        if j == pelvis:
            w[j] = 1.0
        elif p >= 0 and w[p] > 0 and counts[p] < 4:
            w[j] = 1.0
    arms = np.array([bool(ARM_NAMES.search(name)) for name in skeleton.names], dtype=bool)
    w[arms & (w > 0)] = ARM_WEIGHT
    return w


def align_2d(
    p: np.ndarray, q: np.ndarray, w: np.ndarray | None = None
) -> tuple[float, float, float, float]:
    """Optimal (distance, theta, x0, z0) moving point cloud q (M, 3) onto p (M, 3) in meters.

    The moved cloud is R_y(theta) q + (x0, 0, z0); distance is the minimized weighted sum of
    squared point distances (m^2). w: (M,) weights, default 1.
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    w = np.ones(len(p)) if w is None else np.asarray(w, dtype=float)
    wt = w.sum()
    pm = (w[:, None] * p).sum(0) / wt
    qm = (w[:, None] * q).sum(0) / wt
    pc, qc = p - pm, q - qm
    a = np.sum(w * (pc[:, 0] * qc[:, 0] + pc[:, 2] * qc[:, 2]))
    b = np.sum(w * (pc[:, 0] * qc[:, 2] - pc[:, 2] * qc[:, 0]))
    theta = float(np.arctan2(b, a))
    c, s = np.cos(theta), np.sin(theta)
    x0 = pm[0] - (c * qm[0] + s * qm[2])
    z0 = pm[2] - (-s * qm[0] + c * qm[2])
    d = (
        np.sum(w * (pc[:, 0] ** 2 + pc[:, 2] ** 2 + qc[:, 0] ** 2 + qc[:, 2] ** 2))
        + np.sum(w * (p[:, 1] - q[:, 1]) ** 2)
        - 2.0 * np.hypot(a, b)
    )
    return max(float(d), 0.0), theta, float(x0), float(z0)


def align_2d_batch(p: np.ndarray, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Optimal (theta, x0, z0) (T, 3) moving clouds q (T, M, 3) onto p (T, M, 3); w: (M,)."""
    w = np.asarray(w, dtype=float)
    wt = w.sum()
    pm = np.einsum("tmc,m->tc", p, w) / wt
    qm = np.einsum("tmc,m->tc", q, w) / wt
    pc, qc = p - pm[:, None], q - qm[:, None]
    a = np.einsum("tm,m->t", pc[..., 0] * qc[..., 0] + pc[..., 2] * qc[..., 2], w)
    b = np.einsum("tm,m->t", pc[..., 0] * qc[..., 2] - pc[..., 2] * qc[..., 0], w)
    theta = np.arctan2(b, a)
    c, s = np.cos(theta), np.sin(theta)
    x0 = pm[:, 0] - (c * qm[:, 0] + s * qm[:, 2])
    z0 = pm[:, 2] - (-s * qm[:, 0] + c * qm[:, 2])
    return np.stack([theta, x0, z0], axis=-1)


def transform_points(q: np.ndarray, theta: float, x0: float, z0: float) -> np.ndarray:
    """Points (..., 3) rotated about +Y by theta and moved by (x0, 0, z0)."""
    c, s = np.cos(theta), np.sin(theta)
    out = np.empty_like(np.asarray(q, dtype=float))
    out[..., 0] = c * q[..., 0] + s * q[..., 2] + x0
    out[..., 1] = q[..., 1]
    out[..., 2] = -s * q[..., 0] + c * q[..., 2] + z0
    return out


@dataclass
class Windows:
    """All k-frame windows of a set of clips, as weighted, centered window vectors.

    xz: (W, 2 K) float, sqrt(w) * centered (x | z) of the K = k * J' window points (J' joints of
    nonzero weight); y: (W, K) sqrt(w) * (height - per-joint mean height); norm: (W,) float64
    |window|^2 = sum w (x~^2 + z~^2 + y^2); clip, start: (W,) clip index and first frame of each
    window; total_weight: sum of w over one window's points.
    """

    xz: np.ndarray
    y: np.ndarray
    norm: np.ndarray
    clip: np.ndarray
    start: np.ndarray
    k: int
    total_weight: float

    @property
    def n(self) -> int:
        return int(self.clip.shape[0])


PAD_NORM = 1e30  # |window|^2 of padding windows: every distance to them is huge


def make_windows(
    world_positions: list[np.ndarray],
    k: int,
    weights: np.ndarray,
    dtype: type = np.float32,
    pad: int = 0,
) -> Windows:
    """Windows of every clip. world_positions: per clip (F, J, 3) world joint positions in meters;
    clips shorter than k frames contribute none; weights: (J,).

    pad: padding windows (clip = start = -1, at a huge distance from everything) put before each
    clip and after the last, so a neighbourhood of +-pad never mixes two clips.
    """
    weights = np.asarray(weights, dtype=float)
    joints = np.flatnonzero(weights > 0)
    sw = np.sqrt(weights[joints])
    all_y = np.concatenate([wp[:, joints, 1] for wp in world_positions])
    y_mean = all_y.mean(axis=0) if len(all_y) else np.zeros(len(joints))
    xz_parts, y_parts, norms, clips, starts = [], [], [], [], []
    kj = k * len(joints)

    def add_pad() -> None:
        if pad:
            xz_parts.append(np.zeros((pad, 2 * kj), dtype))
            y_parts.append(np.zeros((pad, kj), dtype))
            norms.append(np.full(pad, PAD_NORM))
            clips.append(np.full(pad, -1, dtype=np.int64))
            starts.append(np.full(pad, -1, dtype=np.int64))

    for c, wp in enumerate(world_positions):
        f = wp.shape[0]
        if f < k:
            continue
        add_pad()
        pts = wp[:, joints].astype(float)
        # (F-k+1, k, J', 3) views of consecutive frames: window i covers frames i .. i+k-1.
        win = np.lib.stride_tricks.sliding_window_view(pts, k, axis=0).transpose(0, 3, 1, 2)
        wk = np.broadcast_to(sw**2, win.shape[:3])
        wsum = wk[0].sum()
        mx = (win[..., 0] * wk).sum(axis=(1, 2)) / wsum
        mz = (win[..., 2] * wk).sum(axis=(1, 2)) / wsum
        x = (win[..., 0] - mx[:, None, None]) * sw
        z = (win[..., 2] - mz[:, None, None]) * sw
        y = (win[..., 1] - y_mean) * sw
        n_w = win.shape[0]
        x = x.reshape(n_w, -1)
        z = z.reshape(n_w, -1)
        y = y.reshape(n_w, -1)
        xz_parts.append(np.concatenate([x, z], axis=1).astype(dtype))
        y_parts.append(y.astype(dtype))
        norms.append((x**2).sum(1) + (z**2).sum(1) + (y**2).sum(1))
        clips.append(np.full(n_w, c, dtype=np.int64))
        starts.append(np.arange(n_w, dtype=np.int64))
    if xz_parts:
        add_pad()
    if not xz_parts:
        return Windows(
            np.zeros((0, 2 * kj), dtype),
            np.zeros((0, kj), dtype),
            np.zeros(0),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
            k,
            float(k * weights.sum()),
        )
    return Windows(
        xz=np.concatenate(xz_parts),
        y=np.concatenate(y_parts),
        norm=np.concatenate(norms),
        clip=np.concatenate(clips),
        start=np.concatenate(starts),
        k=k,
        total_weight=float(k * weights.sum()),
    )


def row_features(win: Windows, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
    """Row-side GEMM operands of windows r0:r1: (2 b, 2 K) [2x 2z; -2z 2x] and (b, K + 2)
    [-2y, |w|^2, 1]."""
    rows = win.xz[r0:r1]
    half = rows.shape[1] // 2
    two = rows.dtype.type(2.0)
    ab = np.concatenate([rows * two, np.concatenate([-rows[:, half:], rows[:, :half]], 1) * two])
    y = np.empty((r1 - r0, win.y.shape[1] + 2), dtype=rows.dtype)
    y[:, :-2] = win.y[r0:r1] * -two
    y[:, -2] = win.norm[r0:r1]
    y[:, -1] = 1.0
    return ab, y


def column_features(
    win: Windows, c0: int = 0, c1: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Column-side GEMM operands of windows c0:c1: (c, 2 K) [x z] and (c, K + 2) [y, 1, |w|^2]."""
    c1 = win.n if c1 is None else c1
    y = np.empty((c1 - c0, win.y.shape[1] + 2), dtype=win.y.dtype)
    y[:, :-2] = win.y[c0:c1]
    y[:, -2] = 1.0
    y[:, -1] = win.norm[c0:c1]
    return win.xz[c0:c1], y


def fused_block(
    row_ab: np.ndarray, row_y: np.ndarray, col_xz: np.ndarray, col_y: np.ndarray
) -> np.ndarray:
    """Squared distances (b, c) from row and column operands: two GEMMs and two passes.

    [2x 2z] . [x' z'] = 2A and [-2z 2x] . [x' z'] = 2B; [-2y, n, 1] . [y', 1, n'] = n + n' - 2C;
    D = n + n' - 2C - sqrt((2A)^2 + (2B)^2). Tiny negative values from rounding are left in
    (minima and thresholds do not care; `rms` clips them).
    """
    b = row_y.shape[0]
    ab = row_ab @ col_xz.T
    d = row_y @ col_y.T
    # sqrt(2A^2 + 2B^2) in place: np.hypot is ~5x slower and allocates.
    h, h2 = ab[:b], ab[b:]
    np.multiply(h, h, out=h)
    np.multiply(h2, h2, out=h2)
    h += h2
    np.sqrt(h, out=h)
    d -= h
    return d


def distance_block(
    win: Windows, r0: int, r1: int, c0: int = 0, c1: int | None = None
) -> np.ndarray:
    """Squared window distances D[r0:r1, c0:c1] (m^2, the minimized sum) in the windows' dtype."""
    ra, ry = row_features(win, r0, r1)
    ca, cy = column_features(win, c0, c1)
    return np.maximum(fused_block(ra, ry, ca, cy), 0.0)


def distance_matrix(win: Windows, block: int | None = None) -> np.ndarray:
    """The full (W, W) squared distance matrix, computed in row blocks (for small inputs)."""
    block = win.n if block is None else block
    out = np.empty((win.n, win.n), dtype=win.xz.dtype)
    for r0 in range(0, win.n, block):
        r1 = min(win.n, r0 + block)
        out[r0:r1] = distance_block(win, r0, r1)
    return out


def rms(d2: np.ndarray, win: Windows) -> np.ndarray:
    """Squared window distances (m^2 sums) as RMS point distances in meters."""
    return np.sqrt(np.maximum(np.asarray(d2, dtype=float), 0.0) / win.total_weight)


def pair_distance_direct(win_pts_a: np.ndarray, win_pts_b: np.ndarray, w: np.ndarray) -> float:
    """Reference per-pair distance: window point clouds (k, J, 3) each, weights (J,). m^2."""
    k = win_pts_a.shape[0]
    return align_2d(win_pts_a.reshape(-1, 3), win_pts_b.reshape(-1, 3), np.tile(w, k))[0]


def natural_distances(win: Windows, step: int = 1) -> np.ndarray:
    """Squared distances between each window and the one `step` frames later in the same clip:
    (M,) m^2, the size of the pose change motion itself makes in step frames."""
    a = np.arange(max(win.n - step, 0))
    a = a[(win.clip[a] == win.clip[a + step]) & (win.clip[a] >= 0)]
    b = a + step
    xz_a, xz_b = win.xz[a].astype(float), win.xz[b].astype(float)
    half = xz_a.shape[1] // 2
    aa = np.einsum("ij,ij->i", xz_a, xz_b)
    bb = np.einsum("ij,ij->i", -xz_a[:, half:], xz_b[:, :half]) + np.einsum(
        "ij,ij->i", xz_a[:, :half], xz_b[:, half:]
    )
    cc = np.einsum("ij,ij->i", win.y[a].astype(float), win.y[b].astype(float))
    return np.maximum(win.norm[a] + win.norm[b] - 2 * cc - 2 * np.hypot(aa, bb), 0.0)
