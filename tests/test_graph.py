"""The MotionGraph contract on a subset of the real Bandai Namco clips."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from graph.branches import next_default_frame
from graph.build import build_graph
from graph.io import load_graph, save_graph
from graph.motion_graph import SEGMENT, TRANSITION, apply_delta, relative_delta, root_state
from graph.quality import transition_quality
from graph.walk import play, random_walk
from mocap import quat
from mocap.bvh import read_bvh
from mocap.errors import ArtifactError
from mocap.skeleton import forward_kinematics

SUBSET = [
    f"dataset-2_{k}_normal_{i:03d}.bvh"
    for k in ("walk", "walk-turn-left", "walk-turn-right")
    for i in (1, 2, 3)
]


@pytest.fixture(scope="module")
def built(bandai_dir):
    clips = [read_bvh(bandai_dir / n) for n in SUBSET]
    return clips, build_graph(clips)


@pytest.fixture(scope="module")
def g(built):
    return built[1].graph


def test_one_strongly_connected_component_with_csr(g):
    m = coo_matrix((np.ones(g.n_edges), (g.edge_src, g.edge_dst)), shape=(g.n_nodes,) * 2)
    n_comp, _ = connected_components(m, directed=True, connection="strong")
    assert n_comp == 1
    assert g.node_out_ptr[0] == 0 and g.node_out_ptr[-1] == g.n_edges
    for v in range(g.n_nodes):
        assert np.all(g.edge_src[g.out_edges(v)] == v)
    assert np.all(np.diff(g.node_out_ptr) >= 1)
    # Edge frames tile the store in order.
    np.testing.assert_array_equal(g.edge_start, np.concatenate([[0], np.cumsum(g.edge_len)[:-1]]))
    assert g.edge_start[-1] + g.edge_len[-1] == g.n_frames
    np.testing.assert_array_equal(g.frame_edge, np.repeat(np.arange(g.n_edges), g.edge_len))
    assert set(np.unique(g.edge_kind)) == {SEGMENT, TRANSITION}
    assert np.all(g.edge_len[g.edge_kind == TRANSITION] == g.window + 1)
    assert g.window == 10 and g.positions.dtype == np.float32


def test_every_out_edge_of_a_node_starts_with_the_nodes_clip_frame(g, built):
    from graph.root import bake_root

    baked = [bake_root(c) for c in built[0]]
    for v in range(0, g.n_nodes, 7):
        clip = baked[g.node_clip[v]]
        f = g.node_frame[v]
        for e in g.out_edges(v):
            s = g.edge_start[e]
            np.testing.assert_allclose(g.positions[s], clip.positions[f], atol=1e-5)
            np.testing.assert_allclose(g.rotations[s], clip.rotations[f], atol=1e-6)


def test_segments_are_clip_frames_and_blends_end_at_the_aligned_target(g, built):
    from graph.root import bake_root

    baked = [bake_root(c) for c in built[0]]
    seg = np.flatnonzero(g.edge_kind == SEGMENT)[:5]
    for e in seg:
        c, f0 = g.node_clip[g.edge_src[e]], g.node_frame[g.edge_src[e]]
        fr = g.edge_frames(e)
        np.testing.assert_array_equal(g.frame_clip_frame[fr], f0 + np.arange(len(fr)))
        np.testing.assert_allclose(
            g.rotations[fr], baked[c].rotations[f0 : f0 + len(fr)], atol=1e-6
        )
    # The last blended frame is the target frame before arrival, moved by the alignment.
    from graph.blend import move_frames

    p = g.skeleton.pelvis
    for e in np.flatnonzero(g.edge_kind == TRANSITION)[:5]:
        d = g.edge_dst[e]
        clip = baked[g.node_clip[d]]
        f = g.node_frame[d] - 1
        mp, mr = move_frames(clip.positions[f], clip.rotations[f], p, g.edge_align[e])
        last = g.edge_start[e] + g.edge_len[e] - 1
        np.testing.assert_allclose(g.positions[last], mp, atol=1e-5)
        np.testing.assert_allclose(np.abs(np.sum(g.rotations[last] * mr, -1)), 1.0, atol=1e-5)


def test_frame_delta_composition_reproduces_the_fk_root_path(g):
    edges = random_walk(g, 40.0, seed=3)
    assert np.any(g.edge_kind[edges] == TRANSITION)
    frames, states, pos, rot = play(g, edges)
    wr, wp = forward_kinematics(g.skeleton, pos, rot, upto=g.skeleton.pelvis)
    p = g.skeleton.pelvis
    fk = root_state(wp[:, p], wr[:, p], g.forward)
    np.testing.assert_allclose(fk[:, :2], states[:, :2], atol=1e-4)
    dh = np.angle(np.exp(1j * (fk[:, 2] - states[:, 2])))
    assert np.max(np.abs(dh)) < 1e-4
    # No jump in the root at edge junctions: steps stay below running speed (< 0.25 m / frame).
    assert np.max(np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)) < 0.25
    # Independent check of the convention: a forward step (dz > 0) moves along (sin h, cos h).
    s = apply_delta(np.array([0.0, 0.0, 0.5]), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(s[:2], [np.sin(0.5), np.cos(0.5)])
    np.testing.assert_allclose(relative_delta(np.array([0.0, 0.0, 0.5]), s), [0, 1, 0], atol=1e-12)


def test_branch_offsets_match_an_fk_playback_of_the_lookahead(g):
    nxt = next_default_frame(g)
    assert g.lookahead == 2.0  # graph.branches.LOOKAHEAD
    steps = int(round(2.0 * g.fps))
    p = g.skeleton.pelvis
    for v in g.branch_nodes[:: max(1, len(g.branch_nodes) // 6)]:
        for e in g.out_edges(v):
            f = [int(g.edge_start[e])]
            for _ in range(steps):
                f.append(int(nxt[f[-1]]))
            # Place the frames by FK with the per-edge alignment chain: compose via play().
            seq_edges = [e]
            total = g.edge_len[e]
            while total <= steps:
                seq_edges.append(int(g.node_default_edge[g.edge_dst[seq_edges[-1]]]))
                total += g.edge_len[seq_edges[-1]]
            frames, states, pos, rot = play(g, np.array(seq_edges), start=np.zeros(3))
            assert list(frames[: steps + 1]) == f
            wr, wp = forward_kinematics(g.skeleton, pos[steps], rot[steps], upto=p)
            fk = root_state(wp[p], wr[p], g.forward)
            # Local frame at the branch point = the start state (origin, heading 0).
            np.testing.assert_allclose(g.edge_offset[e, :2], fk[:2], atol=1e-4)
            assert abs(np.angle(np.exp(1j * (g.edge_offset[e, 2] - fk[2])))) < 1e-4
    assert len(g.branch_nodes) == int(np.sum(np.diff(g.node_out_ptr) >= 2))


def test_heading_axis_points_along_walking(g):
    st = g.root_states()
    seg = g.edge_kind[g.frame_edge[:-1]] == SEGMENT
    same = g.frame_edge[1:] == g.frame_edge[:-1]
    ok = seg & same
    step = np.diff(st[:, :2], axis=0)[ok]
    h = st[:-1, 2][ok]
    forward = step[:, 0] * np.sin(h) + step[:, 1] * np.cos(h)
    side = -step[:, 0] * np.cos(h) + step[:, 1] * np.sin(h)
    assert forward.mean() * g.fps > 0.8  # walking ~1.1 m/s
    assert abs(side.mean()) < 0.2 * forward.mean()
    assert np.allclose(
        quat.heading(quat.identity(), g.forward), np.arctan2(g.forward[0], g.forward[2])
    )


def test_quality_of_transitions(g):
    q = transition_quality(g)
    assert q["transition_jump_max"] <= 2.0 * q["natural_jump_max"]
    assert q["blend_slide_mean"] <= 2.0 * q["source_slide_mean"]
    assert len(q["jump"]) == int(np.sum(g.edge_kind == TRANSITION))


def test_save_load_round_trip_and_errors(g, tmp_path):
    path = save_graph(tmp_path / "graph.npz", g)
    h = load_graph(path)
    for name in (
        "positions",
        "rotations",
        "frame_delta",
        "edge_src",
        "edge_dst",
        "edge_start",
        "edge_len",
        "edge_kind",
        "node_out_ptr",
        "node_out_edges",
        "edge_offset",
        "branch_nodes",
        "clip_names",
        "clip_kinds",
        "edge_align",
    ):
        np.testing.assert_array_equal(getattr(h, name), getattr(g, name))
    assert h.fps == g.fps and h.window == g.window and h.skeleton.same_as(g.skeleton)
    assert h.skeleton.channels == g.skeleton.channels and h.info == g.info
    assert h.lookahead == g.lookahead == 2.0
    # Wrong kind, truncated file, inconsistent arrays.
    np.savez(tmp_path / "other.npz", __kind__=np.array("motions"), __format_version__=np.array(1))
    with pytest.raises(ArtifactError, match="expected a graph artifact"):
        load_graph(tmp_path / "other.npz")
    data = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ArtifactError):
        load_graph(tmp_path / "cut.npz")
    bad = load_graph(path)
    bad.edge_dst = bad.edge_dst.copy()
    bad.edge_dst[0] = bad.n_nodes + 5
    with pytest.raises(ArtifactError, match="missing node"):
        save_graph(tmp_path / "bad.npz", bad)
    assert not (tmp_path / "bad.npz").exists()
    bad = load_graph(path)
    bad.positions = bad.positions[:-1]
    with pytest.raises(ArtifactError, match="axis 0 is"):
        save_graph(tmp_path / "bad.npz", bad)


def test_classify_motion_thresholds():
    from graph.report import classify_motion

    speed = np.array([0.0, 0.29, 0.31, 1.2, 1.2, 1.99, 2.0, 3.0])
    turn = np.radians([90.0, 0, 0, 10, -31, 0, 0, 90])
    assert list(classify_motion(speed, turn)) == [
        "standing",
        "standing",
        "walk",
        "walk",
        "turn",
        "walk",
        "run",
        "run",
    ]


def test_motion_table_counts_each_transition_by_its_played_root_speed(g):
    from graph.report import END_SECONDS, classify_motion, motion_table, transition_motion

    tr, src, dst = transition_motion(g)
    m = int(round(END_SECONDS * g.fps))
    # Independently: the root path of a transition's ends from FK of the played frames.
    p = g.skeleton.pelvis

    def fk_motion(first):
        wr, wp = forward_kinematics(
            g.skeleton,
            g.positions[first : first + m + 1].astype(float),
            g.rotations[first : first + m + 1].astype(float),
            upto=p,
        )
        root = root_state(wp[:, p], wr[:, p], g.forward)
        speed = np.linalg.norm(np.diff(root[:, :2], axis=0), axis=1).mean() * g.fps
        turn = np.angle(np.exp(1j * np.diff(root[:, 2]))).mean() * g.fps
        return classify_motion(np.array([speed]), np.array([turn]))[0]

    for i in range(0, len(tr), max(1, len(tr) // 25)):
        e = tr[i]
        assert src[i] == fk_motion(g.edge_start[e])
        assert dst[i] == fk_motion(g.edge_start[e] + g.edge_len[e] - 1 - m)
    t = motion_table(g)
    assert t.values.sum() == len(tr) == np.sum(g.edge_kind == TRANSITION)
    assert t.loc["walk"].sum() == np.sum(src == "walk")
    assert t["walk"].sum() == np.sum(dst == "walk")


def test_the_build_hands_on_the_quality_it_measured(built):
    """The quality the build measured for its jump rule, after its last drop, is the graph's
    own, and `build-graph` prints it without measuring again."""
    r = built[1]
    assert r.quality is not None
    fresh = transition_quality(r.graph)
    assert fresh["transition_jump_max"] <= fresh["natural_jump_max"]
    assert fresh.keys() == r.quality.keys()
    for k, v in fresh.items():
        np.testing.assert_array_equal(r.quality[k], v, err_msg=k)


def test_motion_summary_counts_clip_segments_not_blends():
    from control.sim.toy import toy_graph

    g = toy_graph()  # 8 gaits: 8 self-loop segments and 56 transitions of 15 frames at 30 fps
    assert g.n_frames == 64 * 15
    assert g.motion_summary() == "4 s of clip motion (100% of the clips' 4 s)"
    g.clip_frames = g.clip_frames * 2  # as if half of each clip had been pruned away
    assert g.motion_summary() == "4 s of clip motion (50% of the clips' 8 s)"
