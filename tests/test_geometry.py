"""Batched box, disc and segment tests against shapely on thousands of random and grazing cases."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from control.world.geometry import (
    Boxes,
    box_corners,
    discs_hit_boxes,
    forward,
    heading_of,
    make_boxes,
    point_box_distance,
    points_in_boxes,
    segments_blocked,
    segments_hit_boxes,
    to_local,
)


def random_boxes(rng, n, spread=4.0, rotate=True) -> Boxes:
    centers = rng.uniform(-spread, spread, (n, 2))
    sizes = rng.uniform(0.2, 3.0, (n, 2))
    heads = rng.uniform(-np.pi, np.pi, n) if rotate else np.zeros(n)
    return make_boxes(centers, sizes, heads)


def polygons(boxes: Boxes) -> list[Polygon]:
    return [Polygon(c) for c in box_corners(boxes)]


def test_corners_follow_the_heading_convention():
    # A 2 x 4 box (width along local x, depth along local z) turned by +90 degrees: its depth now
    # runs along +X (forward (sin h, cos h) = (1, 0)), its width along Z.
    b = make_boxes([[1.0, 2.0]], [[2.0, 4.0]], [np.pi / 2])
    c = box_corners(b)[0]
    np.testing.assert_allclose(c.min(axis=0), [-1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(c.max(axis=0), [3.0, 3.0], atol=1e-12)
    assert Polygon(c).area == pytest.approx(8.0)
    assert Polygon(c).exterior.is_ccw
    np.testing.assert_allclose(forward(np.pi / 2), [1.0, 0.0], atol=1e-15)
    assert heading_of(np.array([1.0, 0.0])) == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(to_local(np.array([3.0, 2.0]), b)[0], [0.0, 2.0], atol=1e-12)


def test_points_in_boxes_match_shapely_covers():
    rng = np.random.default_rng(0)
    boxes = random_boxes(rng, 40)
    pts = rng.uniform(-6, 6, (3000, 2))
    got = points_in_boxes(pts, boxes)
    polys = polygons(boxes)
    shp = shapely.points(pts)
    want = np.stack([shapely.covers(p, shp) for p in polys], axis=1)
    dist = np.stack([shapely.distance(p.exterior, shp) for p in polys], axis=1)
    clear = dist > 1e-9  # off the boundary by more than rounding
    assert clear.mean() > 0.99 and want.sum() > 500
    np.testing.assert_array_equal(got[clear], want[clear])


def test_points_on_edges_and_corners_count_as_inside():
    b = make_boxes([[0.0, 0.0]], [[2.0, 1.0]])
    on = np.array([[1.0, 0.0], [-1.0, 0.5], [1.0, 0.5], [0.0, -0.5], [-1.0, -0.5]])
    off = on * (1 + 1e-12) + np.array(
        [[1e-12, 0], [-1e-12, 1e-12], [1e-12, 1e-12], [0, -1e-12], [0, -1e-12]]
    )
    assert points_in_boxes(on, b).all()
    assert not points_in_boxes(off, b).any()
    poly = polygons(b)[0]
    assert all(poly.covers(Point(p)) for p in on)
    assert not any(poly.covers(Point(p)) for p in off)


def test_disc_box_intersection_matches_shapely_distance():
    rng = np.random.default_rng(1)
    boxes = random_boxes(rng, 30)
    pts = rng.uniform(-6, 6, (3000, 2))
    radius = 0.3
    got = discs_hit_boxes(pts, radius, boxes)
    polys = polygons(boxes)
    shp = shapely.points(pts)
    dist = np.stack([shapely.distance(p, shp) for p in polys], axis=1)
    clear = np.abs(dist - radius) > 1e-9
    np.testing.assert_array_equal(got[clear], (dist <= radius)[clear])
    np.testing.assert_allclose(point_box_distance(pts, boxes), dist, atol=1e-9)
    # Per-point radii broadcast too.
    radii = rng.uniform(0.1, 1.0, len(pts))
    got2 = discs_hit_boxes(pts, radii, boxes)
    clear2 = np.abs(dist - radii[:, None]) > 1e-9
    np.testing.assert_array_equal(got2[clear2], (dist <= radii[:, None])[clear2])


def test_grazing_discs_on_sides_and_corners():
    b = make_boxes([[0.0, 0.0]], [[2.0, 1.0]])
    r = 0.25
    theta = np.linspace(0.05, np.pi / 2 - 0.05, 50)
    corner = np.column_stack([1 + r * np.cos(theta), 0.5 + r * np.sin(theta)])
    side = np.array([[1.25, 0.1], [-1.25, -0.3], [0.2, 0.75], [-0.9, -0.75]])
    for pts in (corner, side):
        assert discs_hit_boxes(pts * (1 - 1e-9), r, b).all()
        assert not discs_hit_boxes(pts * (1 + 1e-6), r, b).any()
    # Exactly touching a side counts (closed sets), like shapely's distance <= r.
    assert discs_hit_boxes(side, r, b).all()
    poly = polygons(b)[0]
    assert all(poly.distance(Point(p)) <= r for p in side)


def _shapely_segment_hits(a, b, polys):
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    return np.stack([shapely.intersects(p, lines) for p in polys], axis=1)


def _shapely_segment_clearance(a, b, polys):
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    return np.stack([shapely.distance(p.exterior, lines) for p in polys], axis=1)


def test_segments_match_shapely_intersects():
    rng = np.random.default_rng(2)
    boxes = random_boxes(rng, 25)
    a = rng.uniform(-7, 7, (4000, 2))
    b = a + rng.normal(0, 3, (4000, 2))
    got = segments_hit_boxes(a, b, boxes)
    polys = polygons(boxes)
    want = _shapely_segment_hits(a, b, polys)
    clear = _shapely_segment_clearance(a, b, polys) > 1e-9
    assert want.sum() > 2000
    np.testing.assert_array_equal(got[clear], want[clear])
    np.testing.assert_array_equal(segments_blocked(a, b, boxes), got.any(axis=1))


def test_axis_aligned_grazing_segments_are_exact():
    b = make_boxes([[0.0, 0.0]], [[2.0, 1.0]])
    poly = polygons(b)[0]
    cases = [
        # (a, b, touches)
        ((-3.0, 0.5), (3.0, 0.5), True),  # along the top edge
        ((-3.0, 0.5 + 1e-12), (3.0, 0.5 + 1e-12), False),
        ((1.0, -2.0), (1.0, 2.0), True),  # along the right edge
        ((0.0, 1.5), (2.0, -0.5), True),  # through the corner (1, 0.5) only
        ((0.0, 1.5 + 1e-9), (2.0, -0.5 + 1e-9), False),
        ((2.0, 0.0), (1.0, 0.0), True),  # ends on the edge
        ((2.0, 0.0), (1.0 + 1e-12, 0.0), False),  # stops just short
        ((0.2, 0.1), (0.2, 0.1), True),  # a point inside
        ((3.0, 3.0), (3.0, 3.0), False),  # a point outside
        ((-0.5, 0.0), (0.5, 0.0), True),  # wholly inside
        ((-5.0, -3.0), (5.0, 3.0), True),  # crossing through
        ((-1.0, 0.5), (1.0, 0.5), True),  # exactly the edge
        ((1.0, 0.5), (3.0, 2.0), True),  # leaves from the corner
    ]
    for a, bb, touches in cases:
        got = bool(segments_hit_boxes(np.array(a), np.array(bb), b)[0])
        want = poly.intersects(LineString([a, bb])) if a != bb else poly.covers(Point(a))
        assert got == touches == want, (a, bb)


def test_rotated_grazing_segments_agree_with_shapely():
    rng = np.random.default_rng(3)
    boxes = random_boxes(rng, 200)
    corners = box_corners(boxes)  # (B, 4, 2)
    k = rng.integers(0, 4, boxes.n)
    corner = corners[np.arange(boxes.n), k]
    # A line through the corner, outside the box: perpendicular to the corner's outward diagonal.
    out = corner - boxes.centers
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    tangent = np.column_stack([-out[:, 1], out[:, 0]])
    for offset, want in ((1e-7, False), (-1e-7, True)):
        p = corner + offset * out
        a, b = p - 2 * tangent, p + 2 * tangent
        got = np.diagonal(segments_hit_boxes(a, b, boxes))  # each segment with its own box
        polys = polygons(boxes)
        sh = np.array(
            [
                poly.intersects(LineString([aa, bb]))
                for poly, aa, bb in zip(polys, a, b, strict=True)
            ]
        )
        np.testing.assert_array_equal(sh, want)
        np.testing.assert_array_equal(got, want)


def test_broadcasting_shapes():
    rng = np.random.default_rng(4)
    boxes = random_boxes(rng, 5)
    pts = rng.uniform(-4, 4, (7, 3, 2))
    assert points_in_boxes(pts, boxes).shape == (7, 3, 5)
    assert discs_hit_boxes(pts, 0.3, boxes).shape == (7, 3, 5)
    eyes = rng.uniform(-4, 4, (2, 2))
    assert segments_hit_boxes(eyes, pts[..., None, :], boxes).shape == (7, 3, 2, 5)
    flat = segments_hit_boxes(
        np.repeat(eyes[None, None], 7, 0).repeat(3, 1).reshape(-1, 2),
        np.repeat(pts[..., None, :], 2, -2).reshape(-1, 2),
        boxes,
    )
    np.testing.assert_array_equal(
        segments_hit_boxes(eyes, pts[..., None, :], boxes).reshape(-1, 5), flat
    )
    empty = make_boxes(np.zeros((0, 2)), np.zeros((0, 2)))
    assert segments_blocked(pts, pts + 1, empty).shape == (7, 3)
    assert not segments_blocked(pts, pts + 1, empty).any()
