"""Window pose distance: closed form vs numerical minimization, blocked vs unblocked, real clips."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from graph.distance import (
    ARM_WEIGHT,
    align_2d,
    align_2d_batch,
    default_weights,
    distance_block,
    distance_matrix,
    make_windows,
    natural_distances,
    pair_distance_direct,
    transform_points,
)
from graph.root import bake_root
from mocap.bvh import read_bvh


def _numerical(p, q, w):
    """Direct minimization over (theta, x0, z0) from several starting angles."""

    def f(v):
        return np.sum(w * np.sum((p - transform_points(q, *v)) ** 2, axis=1))

    runs = [
        minimize(f, [a, 0.0, 0.0], method="BFGS", options={"gtol": 1e-12})
        for a in np.linspace(-np.pi, np.pi, 9)
    ]
    return min(runs, key=lambda r: r.fun)


@pytest.mark.parametrize("seed", range(6))
def test_closed_form_matches_numerical_minimum(seed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(40, 3))
    q = rng.normal(size=(40, 3)) + rng.normal(size=3) * 3
    w = rng.uniform(0.2, 2.0, size=40)
    d, theta, x0, z0 = align_2d(p, q, w)
    best = _numerical(p, q, w)
    assert abs(d - best.fun) <= 1e-6 * best.fun
    # The closed form's transform achieves its own value.
    assert np.sum(w * np.sum((p - transform_points(q, theta, x0, z0)) ** 2, 1)) == pytest.approx(d)


@pytest.mark.parametrize("angle", [0.3, 2.0, -2.6, 3.1])
def test_recovers_large_rotations(angle):
    """atan2, not atan: angles beyond +-90 degrees come back exactly."""
    rng = np.random.default_rng(1)
    q = rng.normal(size=(25, 3))
    p = transform_points(q, angle, 1.5, -0.7)
    d, theta, x0, z0 = align_2d(p, q)
    assert d == pytest.approx(0.0, abs=1e-10)
    assert np.angle(np.exp(1j * (theta - angle))) == pytest.approx(0.0, abs=1e-12)
    assert (x0, z0) == pytest.approx((1.5, -0.7))
    batch = align_2d_batch(p[None], q[None], np.ones(25))[0]
    assert batch == pytest.approx([theta, x0, z0])


def _random_clips(rng, lengths, joints=6):
    return [rng.normal(size=(n, joints, 3)) for n in lengths]


def test_windows_match_direct_pairs_and_blocks():
    rng = np.random.default_rng(4)
    clips = _random_clips(rng, [30, 22, 17])
    w = np.array([1.0, 0.5, 0.0, 2.0, 1.0, 1.0])
    k = 5
    win = make_windows(clips, k, w, dtype=np.float64)
    full = distance_matrix(win)
    for a, b in [(0, 0), (3, 40), (25, 7), (50, win.n - 1)]:
        ca, sa = win.clip[a], win.start[a]
        cb, sb = win.clip[b], win.start[b]
        direct = pair_distance_direct(clips[ca][sa : sa + k], clips[cb][sb : sb + k], w)
        assert full[a, b] == pytest.approx(direct, rel=1e-9, abs=1e-9)
    # Blocked equals unblocked up to BLAS summation order (a few ulp).
    blocked = distance_matrix(win, block=7)
    np.testing.assert_allclose(blocked, full, rtol=1e-12, atol=1e-12)
    b32 = make_windows(clips, k, w, dtype=np.float32)
    np.testing.assert_allclose(
        distance_matrix(b32, block=5), distance_matrix(b32), rtol=1e-5, atol=1e-4
    )
    # An off-diagonal tile equals the same slice of the full matrix.
    np.testing.assert_allclose(distance_block(win, 10, 20, 33, 51), full[10:20, 33:51], atol=1e-12)
    np.testing.assert_allclose(full, full.T, atol=1e-9)


def test_float32_fast_path_close_to_float64():
    rng = np.random.default_rng(5)
    clips = [c * 0.3 for c in _random_clips(rng, [60, 45], joints=10)]
    w = np.ones(10)
    d64 = distance_matrix(make_windows(clips, 8, w, dtype=np.float64))
    d32 = distance_matrix(make_windows(clips, 8, w, dtype=np.float32), block=16)
    assert d32.dtype == np.float32
    # Errors are relative to the window norms (~ sum of squares), not to each small distance.
    assert np.max(np.abs(d32 - d64)) < 1e-4 * np.max(d64)


def test_padding_windows_are_far_and_natural_distances_skip_them():
    rng = np.random.default_rng(6)
    clips = _random_clips(rng, [12, 9])
    win = make_windows(clips, 4, np.ones(6), pad=2)
    assert list(win.clip[:2]) == [-1, -1] and list(win.clip[-2:]) == [-1, -1]
    d = distance_matrix(win)
    pad = win.clip < 0
    assert np.all(d[pad][:, ~pad] > 1e20)
    nat = natural_distances(win, 1)
    assert len(nat) == (12 - 4) + (9 - 4)


def test_real_clip_windows_match_direct(bandai_dir):
    clips = [
        bake_root(read_bvh(bandai_dir / n))
        for n in ("dataset-2_walk_normal_001.bvh", "dataset-2_run_normal_001.bvh")
    ]
    world = [c.world()[1][:60] for c in clips]
    w = default_weights(clips[0].skeleton)
    names = list(clips[0].skeleton.names)
    assert w[0] == 0 and w[clips[0].skeleton.pelvis] == 1
    # 13 body joints at 1 (hips to toes and head), 8 arm joints (shoulder to hand) at ARM_WEIGHT.
    assert w[names.index("Hand_L")] == w[names.index("Shoulder_R")] == ARM_WEIGHT
    assert w[names.index("Head")] == w[names.index("Toes_R")] == 1
    assert w.sum() == pytest.approx(13 + 8 * ARM_WEIGHT)
    win = make_windows(world, 10, w, dtype=np.float32)
    d = distance_block(win, 0, win.n)
    for a, b in [(3, 70), (40, 12), (5, 5)]:
        ca, sa, cb, sb = win.clip[a], win.start[a], win.clip[b], win.start[b]
        direct = pair_distance_direct(world[ca][sa : sa + 10], world[cb][sb : sb + 10], w)
        assert d[a, b] == pytest.approx(direct, rel=1e-3, abs=1e-3)
