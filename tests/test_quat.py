"""mocap.quat against scipy's Rotation as the independent oracle.

scipy stores quaternions (x, y, z, w); its uppercase sequences are intrinsic rotations, so BVH's
"ZXY" channels (R = Rz Rx Ry) are scipy's `from_euler("ZXY", ...)`.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mocap import quat

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


def to_scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1).reshape(-1, 4))


def from_scipy(r: Rotation) -> np.ndarray:
    s = r.as_quat()
    return np.concatenate([s[..., 3:], s[..., :3]], axis=-1)


def same_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in radians between rotations a and b (q and -q are the same rotation)."""
    d = np.abs(np.sum(quat.normalize(a) * quat.normalize(b), axis=-1))
    # 2 asin(|a - b| / 2) is accurate near zero, where arccos of the dot is not.
    diff = np.minimum(
        np.linalg.norm(quat.normalize(a) - quat.normalize(b), axis=-1),
        np.linalg.norm(quat.normalize(a) + quat.normalize(b), axis=-1),
    )
    assert np.all(d <= 1 + 1e-12)
    return 4 * np.arcsin(np.clip(diff / 2, 0, 1))


@pytest.fixture(scope="module")
def rots() -> np.ndarray:
    return from_scipy(Rotation.random(500, random_state=7))


def test_identity_and_normalize():
    q = quat.identity((2, 3))
    assert q.shape == (2, 3, 4)
    assert np.array_equal(q[..., 0], np.ones((2, 3)))
    n = quat.normalize(np.array([[0.0, 3.0, 0.0, 4.0]]))
    np.testing.assert_allclose(n, [[0.0, 0.6, 0.0, 0.8]])


def test_mul_inv_mul_vec_to_matrix(rots):
    a, b = rots[:250], rots[250:]
    ra, rb = to_scipy(a), to_scipy(b)
    assert same_rotation(quat.mul(a, b), from_scipy(ra * rb)).max() < 1e-12
    assert same_rotation(quat.inv(a), from_scipy(ra.inv())).max() < 1e-12
    v = np.random.default_rng(0).normal(size=(250, 3))
    np.testing.assert_allclose(quat.mul_vec(a, v), ra.apply(v), atol=1e-12)
    np.testing.assert_allclose(quat.to_matrix(a), ra.as_matrix(), atol=1e-12)
    # Broadcasting over leading axes: one rotation against many vectors.
    many = quat.mul_vec(a[:1], v)
    np.testing.assert_allclose(many, ra[0].apply(v), atol=1e-12)


def test_from_matrix(rots):
    m = to_scipy(rots).as_matrix()
    q = quat.from_matrix(m.reshape(20, 25, 3, 3)).reshape(-1, 4)
    assert same_rotation(q, rots).max() < 1e-12
    assert np.all(q[:, 0] >= 0)
    # Half turns, where w = 0 and the trace formula alone would divide by zero.
    half = Rotation.from_rotvec(np.pi * np.eye(3))
    assert same_rotation(quat.from_matrix(half.as_matrix()), from_scipy(half)).max() < 1e-12


def test_axis_angle_and_angle_y():
    rng = np.random.default_rng(1)
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(-4, 4, 100)
    expect = from_scipy(Rotation.from_rotvec(axis * angle[:, None]))
    assert same_rotation(quat.from_axis_angle(axis, angle), expect).max() < 1e-12
    expect_y = from_scipy(Rotation.from_euler("y", angle[:, None]))
    assert same_rotation(quat.from_angle_y(angle), expect_y).max() < 1e-12


@pytest.mark.parametrize("order", ORDERS)
def test_from_euler_matches_scipy_intrinsic(order):
    angles = np.random.default_rng(2).uniform(-np.pi, np.pi, (300, 3))
    expect = from_scipy(Rotation.from_euler(order, angles))
    assert same_rotation(quat.from_euler(angles, order), expect).max() < 1e-12
    # BVH meaning by hand: R = R_0 R_1 R_2 in channel order.
    m = np.eye(3)
    for k, axis in enumerate(order):
        m = m @ Rotation.from_euler(axis.lower(), angles[0, k]).as_matrix()
    np.testing.assert_allclose(quat.to_matrix(quat.from_euler(angles[0], order)), m, atol=1e-12)


def gimbal_angles(n: int, seed: int) -> np.ndarray:
    """Random angles with the middle one at, and 1e-1 .. 1e-12 rad from, +-90 degrees."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-np.pi, np.pi, (n, 3))
    a[:, 1] = rng.uniform(-np.pi / 2, np.pi / 2, n)
    gaps = 10.0 ** -np.arange(1, 13)
    a[: gaps.size, 1] = np.pi / 2 - gaps
    a[gaps.size : 2 * gaps.size, 1] = -np.pi / 2 + gaps
    a[2 * gaps.size, 1] = np.pi / 2
    a[2 * gaps.size + 1, 1] = -np.pi / 2
    return a


@pytest.mark.parametrize("order", ORDERS)
def test_to_euler_round_trips_through_gimbal_lock(order):
    q = quat.from_euler(gimbal_angles(400, 3), order)
    angles = quat.to_euler(q, order)
    assert angles.shape == (400, 3)
    assert same_rotation(quat.from_euler(angles, order), q).max() < 1e-10
    assert np.all(np.abs(angles[:, 1]) <= np.pi / 2 + 1e-12)
    # Arbitrary rotations (not made by from_euler), checked with scipy's own composition.
    r = Rotation.random(300, random_state=4)
    back = Rotation.from_euler(order, quat.to_euler(from_scipy(r), order))
    assert (back * r.inv()).magnitude().max() < 1e-10


@pytest.mark.parametrize("order", ["ZXY", "ZYX", "XYZ"])
def test_to_euler_matches_scipy_angles_away_from_lock(order):
    a = np.random.default_rng(5).uniform(-1.2, 1.2, (200, 3))
    ours = quat.to_euler(quat.from_euler(a, order), order)
    np.testing.assert_allclose(ours, a, atol=1e-10)
    np.testing.assert_allclose(ours, Rotation.from_euler(order, a).as_euler(order), atol=1e-10)


def test_to_euler_broadcasts_over_leading_axes():
    q = quat.from_euler(np.random.default_rng(6).uniform(-1, 1, (4, 5, 3)), "ZXY")
    assert quat.to_euler(q, "ZXY").shape == (4, 5, 3)
    with pytest.raises(ValueError):
        quat.to_euler(q, "ZZY")


def test_slerp_matches_scipy(rots):
    a, b = rots[:50], rots[50:100]
    t = np.linspace(0, 1, 7)
    for i in range(5):
        key = Rotation.concatenate([to_scipy(a[i]), to_scipy(b[i])])
        expect = from_scipy(Slerp([0, 1], key)(t))
        got = quat.slerp(a[i], b[i], t)
        assert same_rotation(got, expect).max() < 1e-9
    # Sign-flipped endpoint takes the same short arc.
    assert same_rotation(quat.slerp(a, -b, 0.3), quat.slerp(a, b, 0.3)).max() < 1e-12
    # Nearly equal endpoints fall back to lerp without NaN.
    assert np.isfinite(quat.slerp(a, a, 0.5)).all()


def test_unroll_makes_neighbours_one_hemisphere(rots):
    q = quat.slerp(rots[0], rots[1], np.linspace(0, 1, 50))
    flips = np.where(np.random.default_rng(8).random(50) < 0.5, -1.0, 1.0)
    un = quat.unroll(q * flips[:, None], axis=0)
    assert np.all(np.sum(un[1:] * un[:-1], axis=-1) > 0)
    assert same_rotation(un, q).max() < 1e-12


def test_heading_convention():
    # 0 faces +Z; +90 degrees about +Y turns +Z toward +X, and the forward vector is (sin h, cos h).
    h = np.array([0.0, 0.5, np.pi / 2, -2.0])
    np.testing.assert_allclose(quat.heading(quat.from_angle_y(h)), h, atol=1e-12)
    fwd = quat.mul_vec(quat.from_angle_y(h), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(fwd[:, [0, 2]], np.stack([np.sin(h), np.cos(h)], 1), atol=1e-12)
    # Pitch and roll on top of the yaw do not change the heading.
    tilt = quat.mul(quat.from_angle_y(h), quat.from_euler(np.array([0.0, 0.3, 0.2]), "YXZ"))
    np.testing.assert_allclose(quat.heading(tilt), h, atol=1e-12)
