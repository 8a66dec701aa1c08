"""Shape-context state, reduced modes and the one-second prediction, against hand-built cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from control.agent.layout import StateSpec
from control.agent.state import current_state, occupancy, predicted_state
from control.world.geometry import box_corners
from control.world.model import Crate, Enemy, Track, World
from control.world.sight import nearest_seen_enemy
from mocap.errors import ConfigError


def test_default_layout():
    spec = StateSpec()
    assert spec.rings == 3 and spec.sectors == 8 and spec.n_bins == 24
    np.testing.assert_allclose(spec.bin_radii, [0.75, 1.5, 3.0])
    assert spec.dim == 25 and spec.names[0] == "bin r0s0" and spec.names[-1] == "enemy"
    assert spec.with_mode("no-obstacles").dim == 1
    assert spec.with_mode("no-enemies").dim == 24
    assert spec.with_mode("no-enemies").names[-1] == "bin r2s7"
    lp = StateSpec.log_polar(rings=4, sectors=12, inner=0.25, outer=4.0)
    np.testing.assert_allclose(lp.ring_edges, [0.25, 0.5, 1.0, 2.0, 4.0])
    assert lp.dim == 49
    with pytest.raises(ConfigError, match="mode"):
        StateSpec(mode="blind")
    with pytest.raises(ConfigError, match="ring_edges"):
        StateSpec(ring_edges=(1.0, 1.0))


def small_crate_at(x, z):
    return Crate((0.2, 0.2), Track.static((x, z)))


def test_bins_are_in_the_agent_heading_frame():
    spec = StateSpec()
    # A small crate 1.5 m straight ahead of an agent at the origin facing +Z: ring 1, sector 0.
    s = World([small_crate_at(0.0, 1.5)]).at(0)
    occ = occupancy(spec, s, np.zeros(2), 0.0)
    assert occ.tolist() == [i == 8 for i in range(24)]
    # Facing +X (heading pi/2) the same crate is 90 degrees to the agent's negative side: sector 6.
    occ = occupancy(spec, s, np.zeros(2), math.pi / 2)
    assert np.flatnonzero(occ).tolist() == [8 + 6]
    # A crate at (+X) 3 m for an agent facing +Z: sector 2 (positive angles turn +Z to +X), ring 2.
    s = World([small_crate_at(3.0, 0.0)]).at(0)
    assert np.flatnonzero(occupancy(spec, s, np.zeros(2), 0.0)).tolist() == [16 + 2]
    # Translating agent and crate together changes nothing.
    s2 = World([small_crate_at(13.0, -4.0)]).at(0)
    assert np.flatnonzero(occupancy(spec, s2, np.array([10.0, -4.0]), 0.0)).tolist() == [18]


def test_occupancy_matches_shapely_on_random_scenes():
    rng = np.random.default_rng(5)
    crates = [
        Crate(
            tuple(rng.uniform(0.3, 2, 2)), Track.static(rng.uniform(-5, 5, 2), rng.uniform(-3, 3))
        )
        for _ in range(10)
    ]
    s = World(crates).at(0)
    spec = StateSpec()
    pos = rng.uniform(-5, 5, (500, 2))
    head = rng.uniform(-math.pi, math.pi, 500)
    got = occupancy(spec, s, pos, head)
    centers = spec.bin_centers(pos, head).reshape(-1, 2)
    union = unary_union([Polygon(c) for c in box_corners(s.crates)])
    want = shapely.covers(union, shapely.points(centers)).reshape(500, 24)
    assert 0.05 < want.mean() < 0.5
    np.testing.assert_array_equal(got, want)
    # Bin centres sit at the ring mid radii, sector angles from the heading.
    c = spec.bin_centers(np.zeros(2), 0.3)
    np.testing.assert_allclose(np.hypot(*c.T), np.repeat(spec.bin_radii, 8))
    ang = np.arctan2(c[:, 0], c[:, 1])
    np.testing.assert_allclose(np.cos(ang - 0.3), np.cos(np.tile(spec.bin_angles, 3)), atol=1e-12)


def hide_world():
    # A wall between an enemy at (-6, 0) and the region x > 1; a crate sliding toward +Z at 1 m/s.
    wall = Crate((1.0, 6.0), Track.static((0.0, 0.0)))
    slider = Crate((1.0, 1.0), Track.keyframes([0, 10], [[3.0, -2.0], [3.0, 8.0]]))
    return World([wall, slider], [Enemy(Track.keyframes([0, 10], [[-6.0, 0.0], [-6.0, 10.0]]))])


def test_current_state_modes_and_enemy_bit():
    w = hide_world()
    s = w.at(0)
    pos = np.array([[2.0, 0.0], [-2.0, 0.0]])
    head = np.zeros(2)
    full = current_state(StateSpec(), s, pos, head)
    assert full.shape == (2, 25) and full.dtype == np.float64
    np.testing.assert_array_equal(full[:, -1], [0.0, 1.0])  # behind the wall: hidden
    np.testing.assert_array_equal(
        current_state(StateSpec("no-obstacles"), s, pos, head), full[:, -1:]
    )
    np.testing.assert_array_equal(
        current_state(StateSpec("no-enemies"), s, pos, head), full[:, :24]
    )
    # Agent at (2, 0) facing +Z: the wall (x in [-0.5, 0.5]) covers the bin at 1.5 m to its -X side.
    assert full[0, 8 + 6] == 1.0


def test_predicted_state_extrapolates_crates_and_the_last_seen_enemy():
    w = hide_world()
    s = w.at(1.0)  # slider at (3, -1) moving +Z at 1 m/s; enemy at (-6, 1) moving +Z at 1 m/s
    ahead = s.extrapolate(1.0)
    spec = StateSpec()
    # An agent predicted at (3, -1.5) facing +Z: the slider, then at (3, 0), is 1.5 m ahead.
    st = predicted_state(spec, ahead, np.array([3.0, -1.5]), 0.0, 0)
    # (The wall, 3 m to the agent's -X side, fills ring 2 sector 6 too.)
    assert np.flatnonzero(st[:24]).tolist() == [8, 22]
    now = current_state(spec, s, np.array([3.0, -1.5]), 0.0)
    assert np.flatnonzero(now[:24]).tolist() == [0, 22]  # the slider just ahead, not at 1.5 m
    # Predicted positions beyond the wall's end (z > 3) are in the predicted enemy's sight only if
    # remembered: the enemy at (-6, 2) sees (2, 4.5) past the wall end at z = 3.
    pos = np.array([[[2.0, 4.5], [2.0, 0.0]], [[2.0, 4.5], [2.0, 0.0]]])  # (A=2, K=2, 2)
    head = np.zeros((2, 2))
    memory = np.array([0, -1])  # agent 0 has seen enemy 0, agent 1 has seen nobody
    st = predicted_state(spec, ahead, pos, head, memory[:, None])
    assert st.shape == (2, 2, 25)
    np.testing.assert_array_equal(st[..., -1], [[1.0, 0.0], [0.0, 0.0]])
    st_all = predicted_state(spec, ahead, pos, head, memory[:, None], enemies="all")
    np.testing.assert_array_equal(st_all[..., -1], [[1.0, 0.0], [1.0, 0.0]])
    # Reduced modes keep the same parts.
    red = predicted_state(spec.with_mode("no-obstacles"), ahead, pos, head, memory[:, None])
    np.testing.assert_array_equal(red, st[..., -1:])


def test_last_seen_enemy_gone_means_bit_zero():
    w = World([], [Enemy(Track.static((0, 0)), present=((0.0, 5.0),))])
    pos = np.array([[3.0, 0.0]])
    memory = nearest_seen_enemy(w.at(1.0), pos)
    assert memory.tolist() == [0]
    spec = StateSpec("no-obstacles")
    assert predicted_state(spec, w.at(1.0).extrapolate(1.0), pos, [0.0], memory).tolist() == [[1.0]]
    assert predicted_state(spec, w.at(6.0).extrapolate(1.0), pos, [0.0], memory).tolist() == [[0.0]]
