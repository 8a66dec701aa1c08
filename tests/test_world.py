"""Crates and enemies over time: keyframes, wraps, pushes, patrols, presence, extrapolation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.world.model import Crate, Enemy, Track, World
from control.world.sight import enemy_sees
from mocap.errors import ConfigError


def test_keyframes_clamp_positions_and_velocities():
    tr = Track.keyframes([1.0, 3.0, 4.0], [[0, 0], [4, 0], [4, 2]], [0.0, 1.0, 1.0])
    w = World([Crate((1, 1), tr)])
    cases = {
        0.0: ([0, 0], [0, 0], 0.0, 0.0),  # before the first key: held, still
        1.0: ([0, 0], [2, 0], 0.0, 0.5),
        2.0: ([2, 0], [2, 0], 0.5, 0.5),
        3.5: ([4, 1], [0, 2], 1.0, 0.0),
        4.0: ([4, 2], [0, 0], 1.0, 0.0),  # the last key: at rest
        9.0: ([4, 2], [0, 0], 1.0, 0.0),
    }
    for t, (pos, vel, head, spin) in cases.items():
        s = w.at(t)
        np.testing.assert_allclose(s.crates.centers[0], pos, atol=1e-12, err_msg=f"t={t}")
        np.testing.assert_allclose(s.crate_velocity[0], vel, atol=1e-12, err_msg=f"t={t}")
        assert s.crates.headings[0] == pytest.approx(head)
        assert s.crate_spin[0] == pytest.approx(spin)
    np.testing.assert_allclose(w.at(0).crates.halves, [[0.5, 0.5]])


def test_slide_goes_back_and_forth():
    w = World([Crate((1, 1), Track.slide((0, 0), (4, 0), period=4.0, phase=1.0))])
    # At a at t = phase, at b half a period later, back at a after a full one.
    expect = {1.0: 0.0, 2.0: 2.0, 3.0: 4.0, 4.0: 2.0, 5.0: 0.0, 6.0: 2.0, 0.0: 2.0}
    for t, x in expect.items():
        assert w.at(t).crates.centers[0, 0] == pytest.approx(x), t
    assert w.at(2.0).crate_velocity[0, 0] == pytest.approx(2.0)
    assert w.at(4.0).crate_velocity[0, 0] == pytest.approx(-2.0)
    assert w.at(0.5).crate_velocity[0, 0] == pytest.approx(-2.0)  # before phase: on its way back


def test_loop_wraps_around():
    tr = Track.keyframes([0.0, 1.0, 2.0], [[0, 0], [1, 0], [0, 0]], wrap="loop")
    w = World([Crate((1, 1), tr)])
    for t, x in {0.25: 0.25, 1.5: 0.5, 2.25: 0.25, 7.75: 0.25}.items():
        assert w.at(t).crates.centers[0, 0] == pytest.approx(x), t


def test_pushes_move_a_crate_at_scripted_times():
    tr = Track.pushes((5, 5), 0.3, [(2.0, (0, 5), 1.0), (6.0, (0, 0), 0.5)])
    w = World([Crate((1, 2), tr)])
    np.testing.assert_allclose(w.at(1.9).crates.centers[0], [5, 5])
    np.testing.assert_allclose(w.at(2.5).crates.centers[0], [2.5, 5])
    np.testing.assert_allclose(w.at(2.5).crate_velocity[0], [-5, 0])
    np.testing.assert_allclose(w.at(4.0).crates.centers[0], [0, 5])
    np.testing.assert_allclose(w.at(4.0).crate_velocity[0], [0, 0])
    np.testing.assert_allclose(w.at(6.25).crates.centers[0], [0, 2.5])
    np.testing.assert_allclose(w.at(100).crates.centers[0], [0, 0])
    assert w.at(3.0).crates.headings[0] == pytest.approx(0.3)
    with pytest.raises(ConfigError, match="before the previous push"):
        Track.pushes((0, 0), 0.0, [(1.0, (1, 1), 2.0), (2.0, (0, 0), 1.0)])


def test_patrol_walks_at_speed_faces_its_way_and_retraces():
    e = Enemy(Track.patrol([(0, 0), (0, 6), (3, 6)], speed=1.5))
    w = World([], [e])
    s = w.at(2.0)
    np.testing.assert_allclose(s.enemy_position[0], [0, 3])
    np.testing.assert_allclose(s.enemy_velocity[0], [0, 1.5])
    assert s.enemy_heading[0] == pytest.approx(0.0)  # facing +Z
    s = w.at(5.0)  # 6 m up, then 1.5 m toward +X
    np.testing.assert_allclose(s.enemy_position[0], [1.5, 6])
    assert s.enemy_heading[0] == pytest.approx(math.pi / 2)
    s = w.at(7.0)  # total 9 m one way in 6 s; now 1 s on the way back
    np.testing.assert_allclose(s.enemy_position[0], [1.5, 6])
    assert abs(s.enemy_heading[0]) == pytest.approx(math.pi / 2) and s.enemy_heading[0] < 0
    np.testing.assert_allclose(w.at(12.0).enemy_position[0], [0, 0])


def test_closed_patrol_with_pauses():
    e = Enemy(Track.patrol([(0, 0), (2, 0)], speed=1.0, closed=True, pause=1.0))
    w = World([], [e])
    # Pause 1 s at (0, 0), walk 2 s to (2, 0), pause 1 s, walk back 2 s: a 6 s loop.
    for t, x in {0.5: 0.0, 2.0: 1.0, 3.5: 2.0, 5.0: 1.0, 6.5: 0.0, 8.0: 1.0}.items():
        assert w.at(t).enemy_position[0, 0] == pytest.approx(x), t
    assert np.allclose(w.at(0.5).enemy_velocity[0], 0.0)
    assert w.at(5.0).enemy_heading[0] == pytest.approx(-math.pi / 2)


def test_presence_schedule_and_frames():
    e = Enemy(Track.static((0, 0)), present=((0.0, 10.0), (20.0, 25.0)))
    w = World([], [e, Enemy(Track.static((1, 1)))], fps=30.0)
    assert w.at(0).enemy_present.tolist() == [True, True]
    assert w.at(9.99).enemy_present.tolist() == [True, True]
    assert w.at(10.0).enemy_present.tolist() == [False, True]
    assert w.at(22.0).enemy_present.tolist() == [True, True]
    assert w.at_frame(300).t == pytest.approx(10.0)
    assert w.at_frame(300).enemy_present.tolist() == [False, True]
    assert w.frame_time(45) == pytest.approx(1.5)


def test_extrapolate_moves_everything_at_current_velocity():
    w = World(
        [Crate((1, 1), Track.keyframes([0, 10], [[0, 0], [10, 0]], [0, 1]))],
        [Enemy(Track.keyframes([0, 10], [[0, 0], [0, -20]]), face_motion=False)],
    )
    s = w.at(9.5)
    a = s.extrapolate(1.0)  # past the last key: extrapolation does not know the crate will stop
    np.testing.assert_allclose(a.crates.centers[0], [10.5, 0])
    assert a.crates.headings[0] == pytest.approx(1.05)
    np.testing.assert_allclose(a.enemy_position[0], [0, -21])
    assert a.t == pytest.approx(10.5)
    np.testing.assert_array_equal(a.enemy_present, s.enemy_present)


def test_extrapolate_widens_the_view_of_enemies_that_turn_with_their_track():
    # A guard walking +Z (face_motion) with a 90-degree view, a static lookout with the same view
    # and a guard with face_motion off: only the first may have turned by the look-ahead.
    fov = math.radians(90)
    guard = Enemy(Track.patrol([(0, 0), (0, 6)], speed=1.0, pause=2.0), fov=fov)
    lookout = Enemy(Track.static((5, 0), 0.0), fov=fov)
    rigid = Enemy(Track.patrol([(-5, 0), (-5, 6)], speed=1.0), fov=fov, face_motion=False)
    s = World([], [guard, lookout, rigid]).at(7.0)  # the guard paused at (0, 6), facing +Z
    np.testing.assert_allclose(s.enemy_velocity[0], [0, 0])
    assert s.enemy_turns.tolist() == [True, False, False]
    np.testing.assert_allclose(s.enemy_fov, [fov] * 3)
    a = s.extrapolate(1.0)
    np.testing.assert_allclose(a.enemy_fov, [2 * math.pi, fov, fov])
    np.testing.assert_array_equal(a.enemy_heading, s.enemy_heading)
    # Behind the paused guard: unseen now, in its predicted sight.
    behind = np.array([[0.0, 3.0]])
    assert not enemy_sees(s, behind)[0, 0] and enemy_sees(a, behind)[0, 0]


def test_bad_inputs_raise_config_errors():
    with pytest.raises(ConfigError, match="strictly increase"):
        Track.keyframes([0, 0], [[0, 0], [1, 1]])
    with pytest.raises(ConfigError, match="size"):
        Crate((0, 1), Track.static((0, 0)))
    with pytest.raises(ConfigError, match="fov"):
        Enemy(Track.static((0, 0)), fov=0.0)
    with pytest.raises(ConfigError, match="on < off"):
        Enemy(Track.static((0, 0)), present=((3.0, 1.0),))
    with pytest.raises(ConfigError, match="period"):
        Track.slide((0, 0), (1, 0), period=0)
    with pytest.raises(ConfigError, match="fps"):
        World(fps=0)


def test_many_tracks_sample_like_one_at_a_time():
    rng = np.random.default_rng(0)
    crates = []
    for i in range(20):
        k = int(rng.integers(1, 6))
        times = np.cumsum(rng.uniform(0.2, 2.0, k))
        wrap = ["clamp", "loop", "pingpong"][i % 3]
        tr = Track.keyframes(times, rng.uniform(-5, 5, (k, 2)), rng.uniform(-3, 3, k), wrap)
        crates.append(Crate(tuple(rng.uniform(0.5, 2, 2)), tr))
    big = World(crates)
    for t in rng.uniform(-2, 20, 25):
        s = big.at(t)
        for i, c in enumerate(crates):
            one = World([c]).at(t)
            np.testing.assert_allclose(s.crates.centers[i], one.crates.centers[0], atol=1e-12)
            np.testing.assert_allclose(s.crate_velocity[i], one.crate_velocity[0], atol=1e-12)
    # And the velocity is the derivative of the position (away from keys).
    for t in rng.uniform(0.1, 15, 20):
        d = (big.at(t + 1e-6).crates.centers - big.at(t - 1e-6).crates.centers) / 2e-6
        v = big.at(t).crate_velocity
        smooth = np.all(np.abs(d - v) < 1e-3, axis=1)
        assert smooth.mean() > 0.8  # a few may straddle a key
