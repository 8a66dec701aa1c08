"""Random walks: reproducible, follow the graph, and export to BVH with the root carried over."""

from __future__ import annotations

import numpy as np
import pytest

from graph.build import build_graph
from graph.walk import play, random_walk, walk_clip
from mocap.bvh import read_bvh
from mocap.errors import ConfigError
from mocap.skeleton import forward_kinematics

SUBSET = [f"dataset-2_{k}_normal_001.bvh" for k in ("walk", "walk-turn-left", "walk-turn-right")]


@pytest.fixture(scope="module")
def g(bandai_dir):
    return build_graph([read_bvh(bandai_dir / n) for n in SUBSET]).graph


def test_walks_are_reproducible_and_follow_edges(g):
    a = random_walk(g, 30.0, seed=5)
    b = random_walk(g, 30.0, seed=5)
    c = random_walk(g, 30.0, seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(g.edge_src[a[1:]], g.edge_dst[a[:-1]])
    played = g.edge_len[a].sum()
    assert 30 * g.fps <= played < 30 * g.fps + g.edge_len.max()
    frames = g.walk_frames(a)
    assert len(frames) == played
    np.testing.assert_array_equal(frames[: g.edge_len[a[0]]], g.edge_frames(a[0]))


def test_bad_lengths_are_config_errors(g):
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError):
            random_walk(g, bad)


def test_bvh_export_reads_back_with_the_same_motion(g, tmp_path):
    from mocap.writer import write_bvh

    edges = random_walk(g, 12.0, seed=2)
    clip = walk_clip(g, edges)
    path = write_bvh(clip, tmp_path / "walk.bvh")
    back = read_bvh(path)
    assert back.n_frames == clip.n_frames
    _, w0 = forward_kinematics(g.skeleton, clip.positions, clip.rotations)
    _, w1 = back.world()
    np.testing.assert_allclose(w1, w0, atol=1e-4)
    # The root is carried across edges: no step longer than a fast stride per frame.
    _, states, _, _ = play(g, edges)
    assert np.max(np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)) < 0.1
    assert np.linalg.norm(states[-1, :2] - states[0, :2]) > 3.0  # it went somewhere
