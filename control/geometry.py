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


def to_local(points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """Coordinates (..., B, 2) of points (..., 2) in each box's own frame (lx, lz)."""
    c, s = np.cos(boxes.headings), np.sin(boxes.headings)
    d = np.asarray(points, dtype=float)[..., None, :] - boxes.centers
    lx = d[..., 0] * c - d[..., 1] * s
    lz = d[..., 0] * s + d[..., 1] * c
    return np.stack([lx, lz], axis=-1)


def points_in_boxes(points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) bool: point (..., 2) lies in the closed box."""
    loc = np.abs(to_local(points, boxes))
    return (loc[..., 0] <= boxes.halves[:, 0]) & (loc[..., 1] <= boxes.halves[:, 1])


def point_box_distance(points: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) Euclidean distance in meters from each point (..., 2) to each box (0 inside)."""
    q = np.maximum(np.abs(to_local(points, boxes)) - boxes.halves, 0.0)
    return np.hypot(q[..., 0], q[..., 1])


def discs_hit_boxes(points: np.ndarray, radius: float | np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) bool: the closed disc of `radius` meters at each point (..., 2) meets the box."""
    q = np.maximum(np.abs(to_local(points, boxes)) - boxes.halves, 0.0)
    r = np.asarray(radius, dtype=float)[..., None] if np.ndim(radius) else radius
    return q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] <= r * r


def _slab_hits(a: np.ndarray, d: np.ndarray, halves: np.ndarray) -> np.ndarray:
    """Slab test in box frames: segment a + t d, t in [0, 1], meets |x| <= halves ((..., B, 2))."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-halves - a) * inv
        t2 = (halves - a) * inv
    lo = np.minimum(t1, t2)
    hi = np.maximum(t1, t2)
    # A direction parallel to a slab: inside the slab for every t, or never.
    flat = d == 0.0
    inside = np.abs(a) <= halves
    lo = np.where(flat, np.where(inside, -np.inf, np.inf), lo)
    hi = np.where(flat, np.where(inside, np.inf, -np.inf), hi)
    enter = np.maximum(np.maximum(lo[..., 0], lo[..., 1]), 0.0)
    leave = np.minimum(np.minimum(hi[..., 0], hi[..., 1]), 1.0)
    return enter <= leave


def segments_hit_boxes(a: np.ndarray, b: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(..., B) bool: the closed segment a -> b ((..., 2) each, broadcast) meets the closed box."""
    la = to_local(a, boxes)
    lb = to_local(b, boxes)
    return _slab_hits(la, lb - la, boxes.halves)


def segments_blocked(a: np.ndarray, b: np.ndarray, boxes: Boxes) -> np.ndarray:
    """(...) bool: the segment a -> b meets any box (sight or passage blocked)."""
    if boxes.n == 0:
        return np.zeros(np.broadcast_shapes(np.shape(a)[:-1], np.shape(b)[:-1]), dtype=bool)
    return segments_hit_boxes(a, b, boxes).any(axis=-1)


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
