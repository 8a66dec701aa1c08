"""Blends: the ease weights, the 2D move of a frame, and blended windows' ends."""

from __future__ import annotations

import numpy as np
import pytest

from graph.blend import blend_frames, ease, move_frames
from graph.root import bake_root
from mocap import quat
from mocap.bvh import read_bvh
from mocap.skeleton import forward_kinematics


def test_ease_is_the_kovar_weight():
    k = 10
    a = ease(k)
    p = np.arange(k)
    expected = 2 * ((p + 1) / k) ** 3 - 3 * ((p + 1) / k) ** 2 + 1
    np.testing.assert_allclose(a, expected)
    assert a[-1] == 0.0 and a[0] == pytest.approx(0.972)
    assert np.all(np.diff(a) < 0)


@pytest.fixture(scope="module")
def walk(bandai_dir):
    return bake_root(read_bvh(bandai_dir / "dataset-2_walk_normal_001.bvh"))


def test_move_frames_is_a_rigid_ground_motion(walk):
    s = walk.skeleton
    pos, rot = walk.positions[:5], walk.rotations[:5]
    theta, x0, z0 = 2.4, 1.5, -3.0
    mp, mr = move_frames(pos, rot, s.pelvis, np.array([theta, x0, z0]))
    _, w0 = forward_kinematics(s, pos, rot)
    _, w1 = forward_kinematics(s, mp, mr)
    c, sn = np.cos(theta), np.sin(theta)
    expect = np.stack(
        [c * w0[..., 0] + sn * w0[..., 2] + x0, w0[..., 1], -sn * w0[..., 0] + c * w0[..., 2] + z0],
        -1,
    )
    body = np.arange(s.pelvis, s.n_joints)
    np.testing.assert_allclose(w1[:, body], expect[:, body], atol=1e-9)


def test_blend_ends_at_the_aligned_target_and_keeps_unit_quaternions(walk):
    k = 10
    src_p, src_r = walk.positions[20:30], walk.rotations[20:30]
    dst_p, dst_r = move_frames(
        walk.positions[60:70],
        walk.rotations[60:70],
        walk.skeleton.pelvis,
        np.array([0.4, 0.1, 0.2]),
    )
    bp, br = blend_frames(src_p, src_r, dst_p, dst_r)
    assert bp.shape == (k, walk.skeleton.n_joints, 3)
    np.testing.assert_allclose(bp[-1], dst_p[-1], atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(br[-1] * dst_r[-1], -1)), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(br, axis=-1), 1.0, atol=1e-9)
    # Frame 0 is 97.2 % source: the root position is the weighted mix.
    a0 = ease(k)[0]
    np.testing.assert_allclose(bp[0], a0 * src_p[0] + (1 - a0) * dst_p[0], atol=1e-12)
    # Blending a window with itself changes nothing.
    same_p, same_r = blend_frames(src_p, src_r, src_p, src_r)
    np.testing.assert_allclose(same_p, src_p, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(same_r * src_r, -1)), 1.0, atol=1e-9)


def test_slerp_midpoint_of_blend_is_halfway():
    a = quat.from_angle_y(np.zeros(4))[:, None, :]
    b = quat.from_angle_y(np.full(4, 1.0))[:, None, :]
    pos = np.zeros((4, 1, 3))
    _, r = blend_frames(pos, a, pos, b)
    angles = 2 * np.arctan2(r[:, 0, 2], r[:, 0, 0])
    np.testing.assert_allclose(angles, 1.0 - ease(4), atol=1e-12)
