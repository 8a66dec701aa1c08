"""Eq. 1 reward and its I and F terms, against shapely and hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from control.world.geometry import box_corners
from control.world.model import Crate, Enemy, Track, World
from control.world.reward import RewardWeights, combine, intersects, reward, reward_terms
from control.world.sight import agent_sees, enemy_sees, enemy_sees_one, nearest_seen_enemy, seen
from mocap.errors import ConfigError


def random_scene(rng, n_crates=12, n_enemies=4, limited=True):
    crates = [
        Crate(
            tuple(rng.uniform(0.3, 2.5, 2)), Track.static(rng.uniform(-6, 6, 2), rng.uniform(-3, 3))
        )
        for _ in range(n_crates)
    ]
    enemies = []
    for i in range(n_enemies):
        fov = rng.uniform(0.5, 2 * math.pi) if limited and i % 2 else 2 * math.pi
        rng_ = rng.uniform(3, 10) if limited and i % 3 == 1 else math.inf
        enemies.append(
            Enemy(
                Track.static(rng.uniform(-7, 7, 2), rng.uniform(-3, 3)),
                fov=fov,
                view_range=rng_,
                present=None if i != 3 else ((5.0, 6.0),),
            )
        )
    return World(crates, enemies, agent_radius=0.3)


def test_intersection_matches_shapely_on_random_scenes():
    rng = np.random.default_rng(10)
    for _ in range(3):
        w = random_scene(rng)
        s = w.at(0)
        pts = rng.uniform(-8, 8, (3000, 2))
        union = unary_union([Polygon(c) for c in box_corners(s.crates)])
        d = shapely.distance(union, shapely.points(pts))
        clear = np.abs(d - 0.3) > 1e-9
        got = intersects(s, pts)
        assert 0.1 < got.mean() < 0.9
        np.testing.assert_array_equal(got[clear], (d <= 0.3)[clear])


def test_line_of_sight_matches_shapely_with_range_and_field_of_view():
    rng = np.random.default_rng(11)
    for _ in range(3):
        w = random_scene(rng)
        s = w.at(0)
        pts = rng.uniform(-8, 8, (2000, 2))
        union = unary_union([Polygon(c) for c in box_corners(s.crates)])
        shapely.prepare(union)
        got = enemy_sees(s, pts)
        for e in range(s.n_enemies):
            eye = s.enemy_position[e]
            lines = shapely.linestrings(np.stack([np.broadcast_to(eye, pts.shape), pts], axis=1))
            clear_line = ~shapely.intersects(union, lines)
            margin = shapely.distance(union, lines) > 1e-9
            v = pts - eye
            dist = np.hypot(v[:, 0], v[:, 1])
            # The angle off the enemy's facing (sin h, cos h), by the dot product.
            f = np.array([math.sin(s.enemy_heading[e]), math.cos(s.enemy_heading[e])])
            off = np.arccos(np.clip(v @ f / dist, -1, 1))
            fov_ok = (off <= s.enemy_fov[e] / 2) | (s.enemy_fov[e] >= 2 * math.pi)
            want = s.enemy_present[e] & clear_line & fov_ok & (dist <= s.enemy_range[e])
            decidable = (margin | ~clear_line) & (np.abs(off - s.enemy_fov[e] / 2) > 1e-9)
            np.testing.assert_array_equal(got[decidable, e], want[decidable])
            both = agent_sees(s, pts)[:, e]
            np.testing.assert_array_equal(both[margin], (s.enemy_present[e] & clear_line)[margin])
        np.testing.assert_array_equal(seen(s, pts), got.any(axis=1))
    # The scheduled enemy (index 3) sees nothing while absent, then looks.
    assert not enemy_sees(w.at(0), pts)[:, 3].any()
    assert enemy_sees(w.at(5.5), pts)[:, 3].any()


def test_crates_block_sight_even_at_a_grazing_corner_and_hide_the_inside():
    w = World([Crate((2, 2), Track.static((0, 0)))], [Enemy(Track.static((-5, 0)))])
    s = w.at(0)
    pts = np.array(
        [
            [5.0, 0.0],  # behind the crate
            [5.0, 4.0],  # line z = 0.4 (x + 5): z = 1.6 over the front face x = -1: passes above
            [5.0, 2.0],  # line z = 0.2 (x + 5): z = 0.8 at the front face: blocked
            [5.0, 2.5],  # line z = (x + 5) / 4 touches only the corner (-1, 1): grazing = blocked
            [0.0, 0.0],  # inside the crate: hidden
            [-2.0, 0.0],  # in front: seen
        ]
    )
    np.testing.assert_array_equal(seen(s, pts), [False, True, False, False, False, True])


def test_field_of_view_and_range_by_hand():
    # Facing +X (heading pi/2) with a 90 degree cone and 5 m of range.
    e = Enemy(Track.static((0, 0), math.pi / 2), fov=math.pi / 2, view_range=5.0, face_motion=False)
    s = World([], [e]).at(0)
    pts = np.array([[3, 0], [3, 2.9], [3, 3.1], [-3, 0], [0, 3], [4.9, 0], [5.1, 0], [0, 0]])
    np.testing.assert_array_equal(
        enemy_sees(s, pts)[:, 0], [True, True, False, False, False, True, False, True]
    )
    # The agent notices the enemy all around regardless of the enemy's cone.
    assert agent_sees(s, pts).all()


def test_reward_combines_the_terms_with_weights():
    w = World(
        [Crate((2, 2), Track.static((0, 0)))], [Enemy(Track.static((-5, 0)))], agent_radius=0.3
    )
    s = w.at(0)
    pos = np.array([[-1.2, 0.0], [-3.0, 0.0], [3.0, 0.0], [1.2, 0.0]])
    wp = np.array([[-1.2, 4.0], [0.0, 4.0], [3.0, 0.0], [4.2, 4.0]])
    t = reward_terms(s, pos, wp)
    np.testing.assert_array_equal(t.intersect, [True, False, False, True])
    np.testing.assert_array_equal(t.seen, [True, True, False, False])
    np.testing.assert_allclose(t.distance, [4.0, 5.0, 0.0, 5.0])
    np.testing.assert_allclose(reward(s, pos, wp), [-2004.0, -1005.0, 0.0, -1005.0])
    weights = RewardWeights(intersect=10.0, seen=100.0, waypoint=2.0)
    np.testing.assert_allclose(reward(s, pos, wp, weights), [-118.0, -110.0, 0.0, -20.0])
    np.testing.assert_allclose(combine(t, weights), reward(s, pos, wp, weights))
    # Any leading shape.
    assert reward(s, np.zeros((3, 4, 2)), np.ones((3, 4, 2))).shape == (3, 4)
    with pytest.raises(ConfigError, match="seen"):
        RewardWeights(seen=-1.0)


def test_memory_keeps_the_nearest_seen_enemy():
    w = World(
        [Crate((1, 4), Track.static((0, 0)))],
        [Enemy(Track.static((-3, 0))), Enemy(Track.static((6, 0)))],
    )
    s = w.at(0)
    pts = np.array([[2.0, 0.0], [-1.0, 0.0], [0.0, 5.0]])
    m = nearest_seen_enemy(s, pts)
    np.testing.assert_array_equal(m, [1, 0, 0])  # (0, 5) sees both; enemy 0 is nearer
    hidden = np.array([[0.0, 0.0]])  # inside the crate: sees nobody, keeps its memory
    np.testing.assert_array_equal(nearest_seen_enemy(s, hidden, np.array([1])), [1])
    np.testing.assert_array_equal(nearest_seen_enemy(s, hidden), [-1])


def test_one_remembered_enemy_equals_gathering_all():
    rng = np.random.default_rng(12)
    w = random_scene(rng)
    s = w.at(5.5)
    pts = rng.uniform(-8, 8, (500, 3, 2))
    idx = rng.integers(-1, s.n_enemies, (500, 3))
    full = enemy_sees(s, pts)
    want = np.take_along_axis(full, np.maximum(idx, 0)[..., None], axis=-1)[..., 0] & (idx >= 0)
    np.testing.assert_array_equal(enemy_sees_one(s, pts, idx), want)
    assert want.any() and not want.all()
