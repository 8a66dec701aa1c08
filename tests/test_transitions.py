"""Transition candidates: the blocked 5x5 minima scan against a brute-force search."""

from __future__ import annotations

import numpy as np
import pytest

from graph.distance import distance_matrix, make_windows, rms
from graph.transitions import (
    THRESHOLD_FACTOR,
    clip_scales,
    default_threshold,
    find_minima,
    select_transitions,
)


def _smooth_clips(seed, lengths, joints=5):
    rng = np.random.default_rng(seed)
    return [np.cumsum(rng.normal(scale=0.05, size=(n, joints, 3)), axis=0) for n in lengths]


def _brute_minima(win, ceiling, gap):
    """Every (a, b) whose value is <= all its 5x5 neighbours from the same pair of clips."""
    d = distance_matrix(win)
    n = win.n
    out = set()
    for a in range(n):
        if win.clip[a] < 0:
            continue
        for b in range(n):
            if win.clip[b] < 0 or rms(d[a, b], win) >= ceiling:
                continue
            if win.clip[a] == win.clip[b] and abs(a - b) < gap:
                continue
            ok = True
            for da in range(-2, 3):
                for db in range(-2, 3):
                    na, nb = a + da, b + db
                    if (da or db) and 0 <= na < n and 0 <= nb < n:
                        same = win.clip[na] == win.clip[a] and win.clip[nb] == win.clip[b]
                        if same and d[na, nb] < d[a, b]:
                            ok = False
            if ok:
                out.add((a, b))
    return out


@pytest.mark.parametrize("block,chunk", [(3, 7), (16, 2044), (5, 11)])
def test_blocked_scan_finds_exactly_the_brute_force_minima(block, chunk):
    clips = _smooth_clips(0, [40, 31, 26])
    win = make_windows(clips, 4, np.ones(5), dtype=np.float64, pad=2)
    ceiling = float(
        np.percentile(rms(distance_matrix(win)[win.clip >= 0][:, win.clip >= 0], win), 30)
    )
    m = find_minima(win, ceiling, gap=4, block=block, chunk=chunk)
    found = set(zip(m.src.tolist(), m.dst.tolist(), strict=True))
    expected = _brute_minima(win, ceiling, 4)
    assert len(expected) > 10
    assert found == expected
    # Values are the RMS distances of those pairs; the sampled matrix is symmetric.
    d = distance_matrix(win)
    np.testing.assert_allclose(m.dist, rms(d[m.src, m.dst], win), rtol=1e-9)
    small = np.nan_to_num(m.small, nan=-1)
    np.testing.assert_allclose(small, small.T)


def test_separable_min_filter_matches_scipy():
    from scipy.ndimage import minimum_filter

    from graph.transitions import _min5

    x = np.random.default_rng(9).random((37, 61)).astype(np.float32)
    np.testing.assert_array_equal(_min5(x), minimum_filter(x, size=5)[2:-2, 2:-2])


def test_scan_needs_padding():
    win = make_windows(_smooth_clips(1, [20]), 4, np.ones(5))
    with pytest.raises(ValueError):
        find_minima(win, 1.0)


def test_thresholds_scale_with_each_clips_motion():
    # Clip 1 is clip 0 sped up 3x; for random-walk motion its 2-frame changes grow ~sqrt(3).
    slow = _smooth_clips(2, [80])[0]
    fast = slow[::3][:26]
    win = make_windows([slow, fast], 4, np.ones(5), dtype=np.float64, pad=2)
    s = clip_scales(win, 2)
    assert s[1] > 1.5 * s[0]
    thr = default_threshold(win, 2)
    assert thr[0, 0] == pytest.approx(THRESHOLD_FACTOR * s[0])
    assert thr[0, 1] == thr[1, 0] == pytest.approx(THRESHOLD_FACTOR * s[1])


def test_selection_respects_clip_ends_threshold_and_cells():
    clips = _smooth_clips(3, [50, 44])
    win = make_windows(clips, 4, np.ones(5), dtype=np.float64, pad=2)
    m = find_minima(win, 10.0, gap=4)
    frames = np.array([50, 44])
    thr = float(np.median(m.dist))
    a, b, d = select_transitions(win, m, thr, frames, cell=5, per_cell=2)
    assert len(a) > 0 and np.all(d <= thr)
    assert np.all(win.start[a] >= 1)
    assert np.all(win.start[b] + 4 <= frames[win.clip[b]] - 1)
    cell = win.clip[a] * 100 + win.start[a] // 5
    assert np.bincount(cell).max() <= 2
    # Per source cell at most one transition into each target clip.
    pairs = set()
    for c, t in zip(cell, win.clip[b], strict=True):
        assert (c, t) not in pairs
        pairs.add((c, t))
