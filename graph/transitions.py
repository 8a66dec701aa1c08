"""Transition candidates: local minima of the window distance matrix, found block by block."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from .distance import Windows, column_features, fused_block, natural_distances, rms, row_features

# Default threshold = THRESHOLD_FACTOR x the median distance between a window and the window
# NATURAL_STEP frames later in the same clip (see default_threshold). Measured on the shared clips
# with arm weights 1 (fraction of data kept, largest transition joint jump / largest natural one,
# blend foot sliding / source): factor 2 keeps CMU 20% (jump 0.5x, slide 0.95x) and Bandai 72% with
# one walk->standing transition; 3 keeps CMU 78% (0.7x, 1.9x) and Bandai 75% (1.0x, 1.0x) with 269
# transitions into standing. With today's defaults (arms 0.25, quarter-second cells, the jump
# limit of graph.build): CMU 82% (0.65x, 1.91x), Bandai 83% (1.19x, 1.11x); see docs/design.md.
NATURAL_STEP = 2
THRESHOLD_FACTOR = 3.0
# Smallest default threshold (RMS m): still clips (standing) change so little per frame that 3x
# their natural change would only ever accept near-identical windows; a few centimeters of RMS
# difference disappear in a 1/3 s blend.
THRESHOLD_FLOOR = 0.05
PER_CELL = 4  # transitions kept per source cell (see select_transitions)
# Source cells of a quarter second: a branch point's alternatives differ little one second ahead
# (median 8 degrees of heading), so how fast an agent can steer is set by how often it decides.
# Measured (Bandai, full controllers of 5 training seeds x 3 scenes x 2 start nodes): 0.5 s cells,
# 3770 branch points, collision frames 2.0% on average; 0.25 s, 7035 branch points, 1.0%; blends
# as good (jump 1.2x / slide 1.1x the natural on Bandai, 0.65x / 1.9x on CMU).
CELL_SECONDS = 0.25


@dataclass
class Minima:
    """Local minima of the distance matrix under a ceiling.

    src, dst: (M,) window indices (source window a, target window b); dist: (M,) RMS meters;
    small: (S, S) RMS distance matrix sampled every `step` windows (for pictures), float32.
    """

    src: np.ndarray
    dst: np.ndarray
    dist: np.ndarray
    small: np.ndarray
    step: int


def clip_scales(win: Windows, n_clips: int) -> np.ndarray:
    """(C,) per clip the median RMS distance (m) between windows NATURAL_STEP frames apart: how
    much the clip's own motion changes the pose in that time (0 for clips with no windows)."""
    a = np.arange(max(win.n - NATURAL_STEP, 0))
    a = a[(win.clip[a] == win.clip[a + NATURAL_STEP]) & (win.clip[a] >= 0)]
    nat = rms(natural_distances(win, NATURAL_STEP), win)
    out = np.zeros(n_clips)
    clip = win.clip[a]
    if nat.size:
        order = np.argsort(clip, kind="stable")
        bounds = np.searchsorted(clip[order], np.arange(n_clips + 1))
        for c in range(n_clips):  # one median per clip
            if bounds[c + 1] > bounds[c]:
                out[c] = np.median(nat[order[bounds[c] : bounds[c + 1]]])
    return out


def default_threshold(win: Windows, n_clips: int) -> np.ndarray:
    """(C, C) default transition threshold in RMS meters for each (source clip, target clip).

    THRESHOLD_FACTOR x the larger of the two clips' natural scales (`clip_scales`), at least
    THRESHOLD_FLOOR: a transition
    is accepted when the two windows differ by about as much as the faster of the two motions
    changes by itself in NATURAL_STEP frames. A single global number would either reject every
    walk-run transition (runs change the pose ~3x faster) or accept sloppy walk-walk ones.
    """
    sc = clip_scales(win, n_clips)
    return np.maximum(THRESHOLD_FACTOR * np.maximum(sc[:, None], sc[None, :]), THRESHOLD_FLOOR)


def block_rows(n: int) -> int:
    """Rows per block: big enough for an efficient two-core GEMM (measured: 1020 x 4092 tiles
    ran ~2x faster than 252 x 2044 ones), a working set of ~100 MB whatever N is."""
    return 1020 if n > 4096 else 252


def _min5(d: np.ndarray) -> np.ndarray:
    """Separable 5x5 minimum filter: (R, C) -> (R - 4, C - 4), the min over each 5x5 patch.

    Per axis min5(x)[i] = min(min2[i], min2[i + 2], x[i + 4]) with min2[i] = min(x[i], x[i + 1]):
    three passes instead of four.
    """
    m2 = np.minimum(d[:, :-1], d[:, 1:])
    m = np.minimum(m2[:, :-3], m2[:, 2:-1])
    np.minimum(m, d[:, 4:], out=m)
    c2 = np.minimum(m[:-1], m[1:])
    out = np.minimum(c2[:-3], c2[2:-1])
    np.minimum(out, m[4:], out=out)
    return out


def find_minima(
    win: Windows,
    ceiling: float,
    gap: int | None = None,
    block: int | None = None,
    chunk: int = 4092,
    small_size: int = 800,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
    window_ceiling: np.ndarray | None = None,
) -> Minima:
    """5x5 local minima of D (window a in the source vs window b in the target) below `ceiling`.

    ceiling: RMS meters; with `window_ceiling` (W,) RMS m per window, a pair (a, b) is kept only
    under min(ceiling, max(window_ceiling[a], window_ceiling[b])), so what is stored stays
    proportional to what the thresholds can use. `win` must have been made with pad >= 2, so a
    neighbourhood never mixes clips. Pairs within one clip less than `gap` windows apart
    (default k) are the trivial continuation and are dropped. D is symmetric, so only b >= a is
    scanned and the minima are mirrored. Work goes in (block + 4) x (chunk + 4) tiles that stay
    in memory: two GEMMs, the fused distance, the separable 5x5 minimum; memory O(W x block).
    """
    n = win.n
    if n and (win.clip[:2] >= 0).any():
        raise ValueError("find_minima needs windows made with pad >= 2")
    gap = win.k if gap is None else gap
    block = block_rows(n) if block is None else block
    step = max(1, int(np.ceil(n / small_size)))
    n_small = (n + step - 1) // step if n else 0
    small = np.full((n_small, n_small), np.nan, dtype=np.float32)
    ceil2 = np.float32(ceiling**2 * win.total_weight)
    wc2 = None
    if window_ceiling is not None:
        wc2 = (np.asarray(window_ceiling, dtype=float) ** 2 * win.total_weight).astype(np.float32)
    col_xz, col_y = column_features(win)
    src_parts, dst_parts, val_parts = [], [], []
    starts = range(2, max(2, n - 2), block)
    for r0 in progress(starts) if progress is not None else starts:
        r1 = min(n - 2, r0 + block)
        row_ab, row_y = row_features(win, r0 - 2, r1 + 2)
        rs = np.arange((r0 + step - 1) // step * step, r1, step)
        for c0 in range(r0, n - 2, chunk):
            c1 = min(n - 2, c0 + chunk)
            d = fused_block(row_ab, row_y, col_xz[c0 - 2 : c1 + 2], col_y[c0 - 2 : c1 + 2])
            core = d[2:-2, 2:-2]
            cs = np.arange((c0 + step - 1) // step * step, c1, step)
            if rs.size and cs.size:
                small[np.ix_(rs // step, cs // step)] = rms(core[np.ix_(rs - r0, cs - c0)], win)
            hit = core < ceil2
            hit &= core <= _min5(d)
            rr, cc = np.nonzero(hit)
            if rr.size and wc2 is not None:
                ok = core[rr, cc] < np.maximum(wc2[rr + r0], wc2[cc + c0])
                rr, cc = rr[ok], cc[ok]
            a, b = rr + r0, cc + c0
            # Upper triangle only (mirrored below), never the trivial continuation.
            ok = (b >= a) & ~((win.clip[a] == win.clip[b]) & (np.abs(a - b) < gap))
            if ok.any():
                src_parts.append(a[ok].astype(np.int32))
                dst_parts.append(b[ok].astype(np.int32))
                val_parts.append(core[rr[ok], cc[ok]])
    src = np.concatenate(src_parts) if src_parts else np.zeros(0, np.int32)
    dst = np.concatenate(dst_parts) if dst_parts else np.zeros(0, np.int32)
    val = rms(np.concatenate(val_parts), win) if val_parts else np.zeros(0)
    del src_parts, dst_parts, val_parts
    # Mirror: a minimum at (a, b) is one at (b, a) since D is symmetric.
    off = src != dst
    src, dst = np.concatenate([src, dst[off]]), np.concatenate([dst, src[off]])
    val = np.concatenate([val, val[off]])
    order = np.lexsort((dst, src))
    lower = np.isnan(small)
    small[lower] = small.T[lower]
    pad = win.clip[np.arange(n_small) * step] < 0
    small[pad] = np.nan
    small[:, pad] = np.nan
    return Minima(
        src[order].astype(np.int64),
        dst[order].astype(np.int64),
        val[order].astype(float),
        small,
        step,
    )


def select_transitions(
    win: Windows,
    minima: Minima,
    threshold: float | np.ndarray,
    clip_frames: np.ndarray,
    cell: int,
    clip_group: np.ndarray | None = None,
    per_cell: int = PER_CELL,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transitions (src_window, dst_window, dist) among `minima` with dist <= threshold (m RMS;
    a number, or a (C, C) array per source and target clip).

    A transition leaves its source clip at the frame before window a (every out-edge of a node
    starts with the node's frame), so a = 0 is dropped; it arrives at frame b + k of the target
    clip, which must exist. Thinning keeps the graph small without losing variety: per source
    cell (`cell` frames of one clip) the best minimum into each target clip; of those the best
    into each target group (`clip_group` (C,) ints, e.g. motion kinds; default: each clip its
    own) come first, then the cheapest others, `per_cell` in all.
    """
    a, b, d = minima.src, minima.dst, minima.dist
    thr = np.asarray(threshold, dtype=float)
    ok = d <= (thr[win.clip[a], win.clip[b]] if thr.ndim == 2 else thr)
    ok &= win.start[a] >= 1
    ok &= win.start[b] + win.k <= clip_frames[win.clip[b]] - 1
    a, b, d = a[ok], b[ok], d[ok]
    n_clips = len(clip_frames)
    groups = np.arange(n_clips) if clip_group is None else np.asarray(clip_group)
    src_cell = win.clip[a] * (int(clip_frames.max()) // cell + 1) + win.start[a] // cell
    # Best per (source cell, target clip).
    order = np.lexsort((d, win.clip[b], src_cell))
    pair = src_cell[order] * n_clips + win.clip[b][order]
    first = np.concatenate([[True], pair[1:] != pair[:-1]]) if len(pair) else np.zeros(0, bool)
    idx = order[first]
    # Of those, the best into each target group goes first, then the cheapest others.
    g_key = src_cell[idx] * (int(groups.max(initial=0)) + 1) + groups[win.clip[b[idx]]]
    o = np.lexsort((d[idx], g_key))
    lead = np.zeros(len(idx), dtype=bool)
    lead[o[np.concatenate([[True], g_key[o][1:] != g_key[o][:-1]])] if len(o) else o] = True
    order = idx[np.lexsort((d[idx], ~lead, src_cell[idx]))]
    cells = src_cell[order]
    start = np.concatenate([[True], cells[1:] != cells[:-1]]) if len(cells) else np.zeros(0, bool)
    group_start = np.maximum.accumulate(np.where(start, np.arange(len(cells)), 0))
    rank = np.arange(len(cells)) - group_start
    idx = np.sort(order[rank < per_cell])
    return a[idx], b[idx], d[idx]
