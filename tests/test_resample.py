"""Resampling: exact output frame times, slerped rotations and lerped translations."""

from __future__ import annotations

import numpy as np
import pytest

from mocap import quat
from mocap.errors import ConfigError
from mocap.resample import nominal_fps, resample
from mocap.skeleton import Clip, Skeleton

SKELETON = Skeleton(
    names=("root", "child"),
    parents=np.array([-1, 0]),
    offsets=np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]]),
    channels=(
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
        ("Zrotation", "Xrotation", "Yrotation"),
    ),
)


def ramp_clip(n_frames: int, fps: float) -> Clip:
    """Root at x = 1 + 2 t (m) with a wobble in z; the child turns about Y by angle(t)."""
    t = np.arange(n_frames) / fps
    pos = np.zeros((n_frames, 2, 3))
    pos[:, 0, 0] = 1.0 + 2.0 * t
    pos[:, 0, 2] = np.sin(7 * t)  # not linear: interpolation must use the neighbouring frames
    pos[:, 1] = SKELETON.offsets[1]
    rot = quat.identity((n_frames, 2))
    rot[:, 1] = quat.from_angle_y(angle(t))
    return Clip(SKELETON, pos, rot, frame_time=1.0 / fps, name="ramp", source="ramp.bvh")


def angle(t):
    return 0.3 + 2.5 * t + 0.4 * np.sin(3 * t)


def same_rotation(a, b, atol=1e-12):
    d = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    assert d.max() < atol


def test_120_to_30_takes_every_fourth_frame():
    clip = ramp_clip(121, 120.0)  # 1 s
    out = resample(clip, 30.0)
    assert out.n_frames == 31 and out.frame_time == 1 / 30 and out.fps == 30.0
    np.testing.assert_allclose(out.positions, clip.positions[::4], atol=1e-12)
    same_rotation(out.rotations, clip.rotations[::4])
    assert out.source_fps == 120.0 and out.name == "ramp" and out.source == "ramp.bvh"


def test_file_frame_time_of_120_fps_is_snapped():
    # CMU files say 0.00833333 s: frame 4k must land exactly on output frame k, not drift.
    clip = ramp_clip(600, 120.0)
    clip.frame_time = 0.00833333
    out = resample(clip, 30.0)
    assert nominal_fps(0.00833333) == 120.0 and nominal_fps(0.0333333) == 30.0
    assert out.n_frames == 150
    np.testing.assert_allclose(out.positions, clip.positions[::4], atol=1e-12)


def test_30_to_30_is_identity():
    clip = ramp_clip(50, 30.0)
    clip.frame_time = 0.0333333  # as Bandai files write it
    out = resample(clip, 30.0)
    np.testing.assert_array_equal(out.positions, clip.positions)
    np.testing.assert_array_equal(out.rotations, clip.rotations)
    assert out.frame_time == 1 / 30
    assert out.positions is not clip.positions  # a copy: editing one leaves the other


def test_non_integer_ratio_30_to_24_hand_computed():
    clip = ramp_clip(31, 30.0)  # frames at k / 30 s, 1 s long
    out = resample(clip, 24.0)
    assert out.n_frames == 25  # 0, 1/24, ..., 24/24 = 1 s
    # Output frame k is at t = k / 24, source frame s = 1.25 k: k = 1 lies a quarter of the way
    # from source frame 1 to 2, k = 2 halfway between 2 and 3, k = 4 exactly on source frame 5.
    p = clip.positions[:, 0]
    np.testing.assert_allclose(out.positions[1, 0], p[1] + 0.25 * (p[2] - p[1]), atol=1e-12)
    np.testing.assert_allclose(out.positions[2, 0], 0.5 * (p[2] + p[3]), atol=1e-12)
    np.testing.assert_allclose(out.positions[4, 0], p[5], atol=1e-12)
    np.testing.assert_allclose(out.positions[24, 0], p[30], atol=1e-12)
    # About one fixed axis slerp is linear in the angle: k = 1 turns by a1 + 0.25 (a2 - a1).
    a = angle(np.arange(31) / 30.0)
    same_rotation(out.rotations[1, 1], quat.from_angle_y(a[1] + 0.25 * (a[2] - a[1])))
    same_rotation(out.rotations[2, 1], quat.from_angle_y(0.5 * (a[2] + a[3])))
    # x = 1 + 2 t is linear, so lerp reproduces it exactly at every output time.
    np.testing.assert_allclose(out.positions[:, 0, 0], 1.0 + 2.0 * np.arange(25) / 24, atol=1e-12)


def test_upsampling_and_a_duration_that_does_not_divide():
    clip = ramp_clip(31, 30.0)
    up = resample(clip, 60.0)
    assert up.n_frames == 61
    mid = 0.5 * (clip.positions[0, 0] + clip.positions[1, 0])
    np.testing.assert_allclose(up.positions[1, 0], mid, atol=1e-12)
    odd = resample(clip, 7.0)  # frames at 0, 1/7, ..., 7/7 s
    assert odd.n_frames == 8
    np.testing.assert_allclose(odd.positions[:, 0, 0], 1.0 + 2.0 * np.arange(8) / 7, atol=1e-12)
    short = resample(ramp_clip(30, 30.0), 7.0)  # 29/30 s long: 0..6/7 s fit, 7/7 does not
    assert short.n_frames == 7


def test_slerp_takes_the_short_way_across_a_sign_flip():
    clip = ramp_clip(3, 30.0)
    clip.rotations[1, 1] *= -1.0  # same rotation, other hemisphere
    out = resample(clip, 60.0)
    a = angle(np.arange(3) / 30.0)
    same_rotation(out.rotations[1, 1], quat.from_angle_y(0.5 * (a[0] + a[1])))
    np.testing.assert_allclose(np.linalg.norm(out.rotations, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan"), float("inf")])
def test_bad_target_fps(fps):
    with pytest.raises(ConfigError, match="fps"):
        resample(ramp_clip(5, 30.0), fps)
