"""Batched ground-plane geometry: oriented boxes (crates), discs (agents), segments (sight lines).

Everything lives on the ground plane (x, z) in meters. A box is a rectangle given by its centre
`centers (B, 2)`, half sizes `halves (B, 2)` (half width along its local x, half depth along its
local z) and heading `headings (B,)` in radians (the project's convention: 0 faces +Z, positive
turns +Z toward +X). A box with heading h has its local z axis along (sin h, cos h) and its local x
axis along (cos h, -sin h), so a world point is `c + lx * (cos h, -sin h) + lz * (sin h, cos h)`.

Every query broadcasts: points or segments carry any leading shape `(...)`, boxes add one trailing
axis, so `points_in_boxes((A, 2) points, boxes)` is `(A, B)`. Boxes are closed sets: touching counts
as inside / intersecting, as in shapely's `covers` and `intersects`.
"""

from __future__ import annotations

from functools import cached_property
from typing import NamedTuple

import numpy as np


class Boxes(NamedTuple):
    """B oriented rectangles: centres (B, 2) m, half sizes (B, 2) m, headings (B,) rad."""

    centers: np.ndarray
    halves: np.ndarray
    headings: np.ndarray

    @property
    def n(self) -> int:
        return int(self.centers.shape[0])

    def inflated(self, margin: float) -> Boxes:
        """The same boxes grown by `margin` meters on every side (sharp corners)."""
        return Boxes(self.centers, self.halves + margin, self.headings)

    def subset(self, mask: np.ndarray) -> Boxes:
        """Boxes selected by a boolean or index array."""
        return Boxes(self.centers[mask], self.halves[mask], self.headings[mask])


def make_boxes(centers, sizes, headings=None) -> Boxes:
    """Boxes from centres (B, 2), full sizes (B, 2) (width, depth) m and headings (B,) rad."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    halves = 0.5 * np.asarray(sizes, dtype=float).reshape(-1, 2)
    if headings is None:
        headings = np.zeros(len(centers))
    headings = np.asarray(headings, dtype=float).reshape(-1)
    return Boxes(centers, halves, headings)


def box_corners(boxes: Boxes) -> np.ndarray:
    """Corners (B, 4, 2) of each box, counter-clockwise in the (x, z) plane."""
    c, s = np.cos(boxes.headings), np.sin(boxes.headings)
    ax = np.stack([c, -s], axis=-1)  # local x axis in world
    az = np.stack([s, c], axis=-1)  # local z axis in world
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    hx = boxes.halves[:, None, 0:1] * signs[None, :, 0:1]
    hz = boxes.halves[:, None, 1:2] * signs[None, :, 1:2]
    return boxes.centers[:, None, :] + hx * ax[:, None, :] + hz * az[:, None, :]


def _local_xz(points: np.ndarray, boxes: Boxes) -> tuple[np.ndarray, np.ndarray]:
    """Box-frame coordinates lx, lz (..., B) of points (..., 2); components kept apart for speed.
    Boxes with leading axes ((n, B) centres, halves, headings) broadcast against the points'."""
    points = np.asarray(points, dtype=float)
    c, s = np.cos(boxes.headings), np.sin(boxes.headings)
    dx = points[..., 0, None] - boxes.centers[..., 0]
    dz = points[..., 1, None] - boxes.centers[..., 1]
    return dx * c - dz * s, dx * s + dz * c


def to_local(points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """Coordinates (..., B, 2) of points (..., 2) in each box's own frame (lx, lz)."""
    return np.stack(_local_xz(points, boxes), axis=-1)


def points_in_boxes(points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) bool: point (..., 2) lies in the closed box."""
    lx, lz = _local_xz(points, boxes)
    return (np.abs(lx) <= boxes.halves[:, 0]) & (np.abs(lz) <= boxes.halves[:, 1])


def point_box_distance(points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) Euclidean distance in meters from each point (..., 2) to each box (0 inside)."""
    lx, lz = _local_xz(points, boxes)
    qx = np.maximum(np.abs(lx) - boxes.halves[:, 0], 0.0)
    qz = np.maximum(np.abs(lz) - boxes.halves[:, 1], 0.0)
    return np.hypot(qx, qz)


def discs_hit_boxes(points: np.ndarray, radius: float | np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) bool: the closed disc of `radius` meters at each point (..., 2) meets the box.
    Boxes of n times ((n, B) fields) take points (..., n, 2): each time's points against its
    boxes."""
    lx, lz = _local_xz(points, boxes)
    qx = np.maximum(np.abs(lx) - boxes.halves[..., 0], 0.0)
    qz = np.maximum(np.abs(lz) - boxes.halves[..., 1], 0.0)
    r = np.asarray(radius, dtype=float)[..., None] if np.ndim(radius) else radius
    return qx * qx + qz * qz <= r * r


def _slab_axis(a: np.ndarray, d: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit parameters of a + t d in the slab |x| <= h (one axis)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-h - a) * inv
        t2 = (h - a) * inv
    lo = np.minimum(t1, t2)
    hi = np.maximum(t1, t2)
    flat = d == 0.0
    if flat.any():
        # A direction parallel to the slab: inside it for every t, or never.
        inside = np.abs(a) <= h
        lo = np.where(flat, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(flat, np.where(inside, np.inf, -np.inf), hi)
    return lo, hi


def _slab_xz(ax, az, dx, dz, halves: np.ndarray) -> np.ndarray:
    """Segment a + t d, t in [0, 1], meets the box |x| <= hx, |z| <= hz (arrays (..., B))."""
    lo_x, hi_x = _slab_axis(ax, dx, halves[:, 0])
    lo_z, hi_z = _slab_axis(az, dz, halves[:, 1])
    enter = np.maximum(np.maximum(lo_x, lo_z), 0.0)
    leave = np.minimum(np.minimum(hi_x, hi_z), 1.0)
    return enter <= leave


def _slab_hits(a: np.ndarray, d: np.ndarray, halves: np.ndarray) -> np.ndarray:
    """Slab test in box frames: a + t d, t in [0, 1], meets |x| <= halves ((..., B, 2))."""
    return _slab_xz(a[..., 0], a[..., 1], d[..., 0], d[..., 1], halves)


def segments_hit_boxes(a: np.ndarray, b: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) bool: the closed segment a -> b ((..., 2) each, broadcast) meets the closed box."""
    ax, az = _local_xz(a, boxes)
    bx, bz = _local_xz(b, boxes)
    return _slab_xz(ax, az, bx - ax, bz - az, boxes.halves)


class BoxFrame:
    """Per-box constants of the box-frame tests, computed when first asked for: cos, sin (B,) of
    the headings; rows, one tuple (cx, cz, cos, sin, hx, hz, reach) of plain floats per box for
    the few-pair tests (reach: the radius of a disc around the box, grown far beyond rounding)."""

    def __init__(self, boxes: Boxes):
        self.boxes = boxes
        self.cos, self.sin = np.cos(boxes.headings), np.sin(boxes.headings)

    @cached_property
    def columns(self) -> np.ndarray:
        """(6, B, 1, 1): cx, cz, cos, sin, hx, hz, the constants of a test laid out box-major over
        two more axes (box first makes the reductions over boxes run along rows); one array, so
        that a subset of the boxes is one gather."""
        b = self.boxes
        cols = (*b.centers.T, self.cos, self.sin, *b.halves.T)
        return np.stack([np.asarray(c, dtype=float) for c in cols]).reshape(6, -1, 1, 1)

    @cached_property
    def reach(self) -> np.ndarray:
        """(B, 1) radius in meters of a disc around each box, grown far beyond rounding: a point
        farther than this from the box's centre is outside it."""
        h = self.boxes.halves
        return (np.hypot(h[:, 0], h[:, 1]) * (1 + 1e-9) + 1e-9)[:, None]

    @cached_property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """cx, cz (B, 1) m of the box centres (without `columns`: most decisions need no more)."""
        c = np.asarray(self.boxes.centers, dtype=float)
        return c[:, :1], c[:, 1:]

    @cached_property
    def rows(self) -> list[tuple[float, ...]]:
        b = self.boxes
        cols = (*b.centers.T.tolist(), self.cos.tolist(), self.sin.tolist(), *b.halves.T.tolist())
        return list(zip(*cols, self.reach[:, 0].tolist(), strict=True))


_FRAMES: list[BoxFrame] = []  # the last few boxes asked for


def box_frame(boxes: Boxes) -> BoxFrame:
    """The BoxFrame of `boxes` (by identity), computed once: a frame's crates are queried by every
    decision of the frame (the boxes of a snapshot are never changed in place)."""
    for frame in _FRAMES:
        if frame.boxes is boxes:
            return frame
    frame = BoxFrame(boxes)
    _FRAMES.insert(0, frame)
    del _FRAMES[4:]  # a snapshot and its extrapolation, with room for another world's
    return frame


_JOINED: list[tuple[Boxes, Boxes, Boxes]] = []  # the last few pairs joined


def joined_boxes(a: Boxes, b: Boxes) -> Boxes:
    """The boxes of `a` then those of `b`, joined once per pair (by identity): the crates of a
    snapshot and of its extrapolation, tested together by every decision of a frame."""
    for x, y, both in _JOINED:
        if x is a and y is b:
            return both
    both = Boxes(*(np.concatenate([u, v]) for u, v in zip(a, b, strict=True)))
    _JOINED.insert(0, (a, b, both))
    del _JOINED[2:]
    return both


def _blocked_floats(a: np.ndarray, b: np.ndarray, boxes: Boxes) -> np.ndarray:
    """`segments_blocked` for a few segments a -> b (M, 2) in plain floats: the same operations as
    `segments_hit_boxes` in the same order (so the same answers), pair by pair, stopping at the
    first box hit. For the handful of sight lines of one decision a numpy slab test costs some
    fifty calls whatever its size; this costs about a microsecond per (segment, box) pair."""
    rows = box_frame(boxes).rows
    out = np.zeros(len(a), dtype=bool)
    for i, ((px, pz), (qx, qz)) in enumerate(zip(a.tolist(), b.tolist(), strict=True)):
        out[i] = segment_blocked_floats(px, pz, qx, qz, rows)
    return out


def segment_blocked_floats(px: float, pz: float, qx: float, qz: float, rows) -> bool:
    """One segment (px, pz) -> (qx, qz) against the boxes of `rows` (BoxFrame.rows), in plain
    floats: the same operations as `segments_hit_boxes` (so the same answers), stopping at the
    first box hit, and at the first axis whose slab the segment misses."""
    lo_x, hi_x = (px, qx) if px <= qx else (qx, px)
    lo_z, hi_z = (pz, qz) if pz <= qz else (qz, pz)
    for cx, cz, c, s, hx, hz, r in rows:
        if lo_x > cx + r or hi_x < cx - r or lo_z > cz + r or hi_z < cz - r:
            continue  # the segment's bounding box misses the disc around the box
        dx, dz = px - cx, pz - cz
        ax, az = dx * c - dz * s, dx * s + dz * c  # the start in the box's frame
        dx, dz = qx - cx, qz - cz
        ux, uz = (dx * c - dz * s) - ax, (dx * s + dz * c) - az  # the way to the end
        # _slab_axis for each axis in turn: the segment's t in [0, 1] inside |x| <= h.
        enter, leave = 0.0, 1.0
        for a, u, h in ((ax, ux, hx), (az, uz, hz)):
            if u == 0.0:  # parallel to the slab: inside it for every t, or never
                if not abs(a) <= h:
                    break
                continue
            inv = 1.0 / u
            t1, t2 = (-h - a) * inv, (h - a) * inv
            if t1 != t1 or t2 != t2:  # NaN: the array form's test is false
                break
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > enter:
                enter = t1
            if t2 < leave:
                leave = t2
            if enter > leave:
                break
        else:
            return True
    return False


# Up to this many (segment, box) pairs `segments_blocked` tests in plain floats.
_FEW_PAIRS = 96
# At most this many (segment, box) pairs in one array pass (8 MiB per float64 temporary).
_BLOCK = 1 << 20


def row_blocks(n_rows: int, per_row: int, budget: int) -> list[slice]:
    """Row slices covering range(n_rows), each of at most `budget` elements of `per_row` each
    (at least one row): how the large array passes keep their memory bounded."""
    step = max(1, budget // max(per_row, 1))
    return [slice(i, min(i + step, n_rows)) for i in range(0, n_rows, step)]


def segments_blocked(a: np.ndarray, b: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(...) bool: the segment a -> b meets any box (sight or passage blocked). A few pairwise
    segments (M, 2) are tested in plain floats, with the same answers."""
    if boxes.n == 0:
        return np.zeros(np.broadcast_shapes(np.shape(a)[:-1], np.shape(b)[:-1]), dtype=bool)
    pairwise = isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape
    if pairwise and a.ndim == 2 and len(a) * boxes.n <= _FEW_PAIRS:
        return _blocked_floats(a, b, boxes)
    if pairwise and a.ndim == 2 and len(a) * boxes.n > _BLOCK:
        # Many pairs (a sight map, a crowd): in blocks, so memory stays bounded by the block.
        out = np.empty(len(a), dtype=bool)
        for rows in row_blocks(len(a), boxes.n, _BLOCK):
            out[rows] = segments_hit_boxes(a[rows], b[rows], boxes).any(axis=-1)
        return out
    return segments_hit_boxes(a, b, boxes).any(axis=-1)


def lines_blocked(eye: np.ndarray, points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(M,) bool: the segment from one eye (2,) to each point (M, 2) meets a box; the answers of
    `segments_blocked`, for a few lines (one decision's) in plain floats with no array work."""
    if boxes.n == 0 or len(points) * boxes.n > _FEW_PAIRS:
        return segments_blocked(np.repeat(eye[None], len(points), axis=0), points, boxes)
    ex, ez = eye.tolist()
    rows = box_frame(boxes).rows
    hit = [segment_blocked_floats(ex, ez, x, z, rows) for x, z in points.tolist()]
    return np.array(hit, dtype=bool)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def heading_of(v: np.ndarray) -> np.ndarray:
    """Heading (...) in radians of ground vectors v (..., 2): 0 along +Z, positive toward +X."""
    v = np.asarray(v, dtype=float)
    return np.arctan2(v[..., 0], v[..., 1])


def forward(h: np.ndarray) -> np.ndarray:
    """Forward ground vectors (..., 2) = (sin h, cos h) of headings h (...) in radians."""
    h = np.asarray(h, dtype=float)
    return np.stack([np.sin(h), np.cos(h)], axis=-1)
