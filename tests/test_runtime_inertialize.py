"""Transitions inertialized at run time (graph.inertia): a played motion cuts to each
transition's stored target window, the offset from the motion as played decayed by a critically
damped spring; against the closed form and the graph's own blend."""

from __future__ import annotations

import numpy as np
import pytest

from graph.blend import move_frames
from graph.build import build_graph
from graph.inertia import HALFLIFE, OnlineInertia, inertialize, played_transforms
from graph.io import load_graph, save_graph
from graph.motion_graph import TRANSITION
from graph.quality import jumps
from graph.walk import play, random_walk, synthesized, walk_clip
from mocap.errors import ArtifactError, ConfigError
from mocap.skeleton import forward_kinematics
from mocap.synth import synth_clips


@pytest.fixture(scope="module")
def walk():
    """A synthetic graph and a 40 s random walk through it: graph, frames, positions, rotations."""
    g = build_graph(synth_clips(seed=0)).graph
    frames, _, pos, rot = play(g, random_walk(g, 40.0, seed=2))
    return g, frames, pos, rot


def _departures(g, frames):
    """Walk indices of the transitions' departure frames (each followed by its whole window)."""
    e = g.frame_edge[frames]
    first = (g.edge_kind[e] == TRANSITION) & (frames == g.edge_start[e])
    t = np.flatnonzero(first)
    return t[(t >= 1) & (t + g.window + 1 < len(frames))]


def test_the_target_without_offset_is_the_blends_last_frame(walk):
    g, frames, pos, rot = walk
    # With no offset left (a vanishing half-life) the window is the target as placed; the
    # stored blend ends on the same target frame, moved by the walk's own root path.
    ipos, irot, _ = inertialize(g, frames, pos, rot, halflife=1e-6)
    last = _departures(g, frames) + g.window
    assert last.size >= 5
    np.testing.assert_allclose(ipos[last], pos[last], atol=1e-5)
    np.testing.assert_allclose(np.abs(np.sum(irot[last] * rot[last], -1)), 1.0, atol=1e-6)


def test_the_offset_decays_as_the_closed_form_critically_damped_spring(walk):
    g, frames, pos, rot = walk
    k, p = g.window, g.skeleton.pelvis
    ipos, _, _ = inertialize(g, frames, pos, rot)
    y = 2 * np.log(2) / (HALFLIFE * g.fps)  # per frame
    q = np.arange(k + 1.0)
    spring = np.exp(-y * q)
    fade = (q / k) ** 2 * (3 - 2 * q / k)
    row = np.cumsum(g.edge_kind == TRANSITION) - 1
    for d in _departures(g, frames)[:10]:
        # The target window moved as the edge was played (its placement: the test above).
        move = played_transforms(g, frames[d], pos[d], rot[d])
        r = row[g.frame_edge[frames[d]]]
        w = move_frames(g.target_positions[r], g.target_rotations[r], p, move)[0][:, p]
        v = pos[d, p] - pos[d - 1, p]  # the played pelvis velocity at the departure
        x0 = pos[d, p] + v - w[0]
        v0 = v - (w[1] - w[0])
        # x(t) = exp(-y t) (x0 + (v0 + y x0) t), less its value at t = k faded in by a smoothstep.
        x = spring[:, None] * (x0 + (v0 + y * x0) * q[:, None])
        want = x[:k] - fade[:k, None] * x[k]
        assert np.abs(want).max() > 1e-3  # a real offset
        np.testing.assert_allclose(ipos[d + 1 : d + 1 + k, p] - w, want, atol=1e-5)


def test_the_cut_continues_the_played_motion_and_the_rest_is_untouched(walk):
    g, frames, pos, rot = walk
    ipos, irot, contact = inertialize(g, frames, pos, rot)
    d = _departures(g, frames)
    p = g.skeleton.pelvis
    # The first window frame is the departure moved on by its own velocity.
    np.testing.assert_allclose(ipos[d + 1, p], 2 * pos[d, p] - pos[d - 1, p], atol=1e-9)
    e = g.frame_edge[frames]
    in_window = (g.edge_kind[e] == TRANSITION) & (frames > g.edge_start[e])
    np.testing.assert_array_equal(ipos[~in_window], pos[~in_window])
    np.testing.assert_array_equal(irot[~in_window], rot[~in_window])
    np.testing.assert_array_equal(contact[~in_window], g.contacts()[frames][~in_window])
    # Late in the window the contacts are the target's.
    row = np.cumsum(g.edge_kind == TRANSITION)[e[d]] - 1
    np.testing.assert_array_equal(contact[d + g.window], g.target_contact[row, -1])


def test_batched_runs_give_each_runs_own_answer(walk):
    g, frames, pos, rot = walk
    n = len(frames) // 2
    fb = np.stack([frames[:n], frames[n : 2 * n]])
    pb, rb = np.stack([pos[:n], pos[n : 2 * n]]), np.stack([rot[:n], rot[n : 2 * n]])
    both = inertialize(g, fb, pb, rb)
    for i in range(2):
        one = inertialize(g, fb[i], pb[i], rb[i])
        for a, b in zip(both, one, strict=True):
            np.testing.assert_array_equal(a[i], b)


def test_inertialized_walks_lock_their_feet_and_keep_the_pose_continuous(walk):
    g, frames, pos, rot = walk
    ipos, irot = synthesized(g, frames, pos, rot, lock=True, inertial=True)
    _, world = forward_kinematics(g.skeleton, ipos, irot)
    _, natural = forward_kinematics(
        g.skeleton, g.positions.astype(float), g.rotations.astype(float)
    )
    # No step of the inertialized walk jumps past twice the clips' largest (synthetic clips).
    assert jumps(world).max() < 2 * jumps(natural).max()
    clip = walk_clip(g, random_walk(g, 10.0, seed=2), inertial=True)
    assert clip.n_frames >= 300 and np.all(np.isfinite(clip.positions))


def test_targets_round_trip_and_a_graph_without_them_says_so(tmp_path, walk):
    g = walk[0]
    back = load_graph(save_graph(tmp_path / "g.npz", g))
    np.testing.assert_array_equal(back.target_rotations, g.target_rotations)
    np.testing.assert_array_equal(back.target_contact, g.target_contact)
    assert back.target_positions.shape == (int((g.edge_kind == 1).sum()), g.window) + (
        g.skeleton.n_joints,
        3,
    )
    bare = load_graph(tmp_path / "g.npz")
    bare.target_positions = bare.target_rotations = bare.target_contact = None
    bare = load_graph(save_graph(tmp_path / "bare.npz", bare))
    assert bare.target_positions is None
    with pytest.raises(ConfigError, match="rebuild it"):
        inertialize(bare, *walk[1:])


def test_a_graph_with_the_wrong_number_of_targets_is_refused(tmp_path, walk):
    import zipfile

    path = save_graph(tmp_path / "g.npz", walk[0])
    arrays = dict(np.load(path, allow_pickle=False))
    for name in ("target_positions", "target_rotations", "target_contact"):
        arrays[name] = arrays[name][1:]
    kind, version = str(arrays.pop("__kind__")), int(arrays.pop("__format_version__"))
    from mocap.artifacts import save_npz

    bad = save_npz(tmp_path / "bad.npz", kind, version, arrays)
    assert zipfile.is_zipfile(bad)
    with pytest.raises(ArtifactError, match="target windows of"):
        load_graph(bad)


def test_the_live_view_inertializes_each_frame_as_the_batch_does(walk):
    g, frames, pos, rot = walk
    ipos, irot, icon = inertialize(g, frames, pos, rot)
    live = OnlineInertia(g)
    n = 300
    got = [live.step(int(f), p, r) for f, p, r in zip(frames[:n], pos[:n], rot[:n], strict=True)]
    assert (_departures(g, frames) < n - g.window).sum() >= 3
    np.testing.assert_allclose(np.stack([p for p, _, _ in got]), ipos[:n], atol=1e-9)
    np.testing.assert_allclose(np.stack([r for _, r, _ in got]), irot[:n], atol=1e-9)
    np.testing.assert_array_equal(np.stack([c for _, _, c in got]), icon[:n])
