"""Forward kinematics on real clips against bvhio, an independent BVH reader, to 1e-4 m."""

from __future__ import annotations

import bvhio
import numpy as np
import pytest

from mocap.bvh import read_bvh

# run, fast walk, jump, pirouette (two full turns), kick: root ZYX and joints ZXY in every file
CMU_CLIPS = ["16_36.bvh", "08_08.bvh", "13_32.bvh", "05_11.bvh", "10_02.bvh"]
BANDAI_CLIPS = [
    "dataset-2_run_normal_001.bvh",
    "dataset-2_walk-turn-left_normal_001.bvh",
    "dataset-2_walk-turn-right_normal_002.bvh",
    "dataset-2_wave-both-hands_normal_001.bvh",
]
N_CHECKED = 12  # frames per clip, spread over the clip (bvhio's per-frame pose is slow)


def bvhio_world_positions(path, frames, names) -> np.ndarray:
    """(len(frames), J, 3) world joint positions in file units from bvhio, in `names` order."""
    root = bvhio.readAsHierarchy(str(path))
    joints = {joint.Name: joint for joint, _, _ in root.layout()}
    out = np.empty((len(frames), len(names), 3))
    for i, f in enumerate(frames):
        root.loadPose(int(f), recursive=True)
        out[i] = [list(joints[n].PositionWorld) for n in names]
    return out


def check_against_bvhio(path):
    clip = read_bvh(path)
    assert clip.skeleton.n_joints > 1
    frames = np.unique(np.linspace(0, clip.n_frames - 1, N_CHECKED).round().astype(int))
    _, ours = clip.world()
    scale = 0.01  # both sets are in centimeters; read_bvh detected it
    theirs = bvhio_world_positions(path, frames, clip.skeleton.names) * scale
    err = np.abs(ours[frames] - theirs).max()
    assert err < 1e-4, f"{path.name}: FK differs from bvhio by {err:.2e} m"
    # The comparison is not vacuous: the pose moves and the figure is human sized.
    assert np.ptp(theirs[:, :, 1]) > 1.0
    assert np.abs(np.diff(theirs, axis=0)).max() > 0.05


@pytest.mark.parametrize("name", CMU_CLIPS)
def test_cmu_fk_matches_bvhio(cmu_dir, name):
    clip = read_bvh(cmu_dir / name)
    orders = {clip.skeleton.rotation_order(j) for j in range(clip.skeleton.n_joints)}
    assert orders == {"ZYX", "ZXY"}
    check_against_bvhio(cmu_dir / name)


@pytest.mark.parametrize("name", BANDAI_CLIPS)
def test_bandai_fk_matches_bvhio(bandai_dir, name):
    check_against_bvhio(bandai_dir / name)


def test_detected_unit_is_centimeters(cmu_dir, bandai_dir):
    for path in (cmu_dir / "07_03.bvh", bandai_dir / "dataset-2_walk_normal_001.bvh"):
        raw = read_bvh(path, scale=1.0)
        auto = read_bvh(path)
        np.testing.assert_allclose(auto.positions, raw.positions * 0.01, rtol=1e-12)


def test_fk_over_leading_axes_blocks_and_upto(cmu_dir):
    from mocap import skeleton as sk_module
    from mocap.skeleton import forward_kinematics

    clip = read_bvh(cmu_dir / "16_36.bvh")
    sk = clip.skeleton
    _, ref = clip.world()
    # (agents, frames, J): the same answer as frame by frame, across block boundaries.
    pos = np.stack([clip.positions, clip.positions[::-1]])
    rot = np.stack([clip.rotations, clip.rotations[::-1]])
    old = sk_module.FK_CHUNK
    try:
        sk_module.FK_CHUNK = 7  # many blocks, one partial
        _, both = forward_kinematics(sk, pos, rot)
    finally:
        sk_module.FK_CHUNK = old
    np.testing.assert_allclose(both[0], ref, atol=1e-12)
    np.testing.assert_allclose(both[1], ref[::-1], atol=1e-12)
    # Offsets shared by all frames broadcast against per-frame rotations.
    _, shared = forward_kinematics(sk, sk.offsets, clip.rotations[:3])
    assert shared.shape == (3, sk.n_joints, 3)
    # upto: joints up to the pelvis only, the rest left at zero.
    _, root = forward_kinematics(sk, clip.positions, clip.rotations, upto=sk.pelvis)
    np.testing.assert_allclose(root[:, sk.pelvis], ref[:, sk.pelvis])
    assert not root[:, sk.pelvis + 1 :].any()
    np.testing.assert_allclose(clip.root_positions, ref[:, sk.pelvis])
