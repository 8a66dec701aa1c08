"""The graph commands end to end on a small folder of real clips, and their bad-input errors."""

from __future__ import annotations

import numpy as np
import pytest

from graph.io import load_distances, load_graph
from mocap.bvh import read_bvh
from pipeline.cli import main

SUBSET = [
    f"dataset-2_{k}_normal_00{i}.bvh"
    for k in ("walk", "walk-turn-left", "walk-turn-right")
    for i in (1, 2)
]


@pytest.fixture(scope="module")
def clips_dir(bandai_dir, tmp_path_factory):
    """A folder of links to a few shared clips (the data itself is never copied)."""
    d = tmp_path_factory.mktemp("clips")
    for n in SUBSET:
        (d / n).symlink_to(bandai_dir / n)
    return d


def test_build_annotate_walk_and_distances(clips_dir, tmp_path, capsys):
    g_path = tmp_path / "graph.npz"
    assert main(["build-graph", str(clips_dir), "-o", str(g_path), "--clips-table"]) == 0
    out = capsys.readouterr().out
    assert "kept_fraction" in out and "transitions by kind" in out and "jump_ratio_max" in out
    g = load_graph(g_path)
    assert g.n_edges > 0 and len(g.clip_names) == len(SUBSET)

    # annotate: recompute with the paper's one second, then back to the default two (as built).
    assert g.lookahead == 2.0
    a_path = tmp_path / "annotated.npz"
    assert main(["annotate", str(g_path), "-o", str(a_path), "--seconds", "1"]) == 0
    one = load_graph(a_path)
    assert one.lookahead == 1.0
    assert np.median(np.hypot(*g.edge_offset[:, :2].T)) > 1.5 * np.median(
        np.hypot(*one.edge_offset[:, :2].T)
    )
    assert main(["annotate", str(a_path)]) == 0
    back = load_graph(a_path)
    assert back.lookahead == 2.0
    np.testing.assert_allclose(back.edge_offset, g.edge_offset, atol=1e-9)
    assert "branch nodes" in capsys.readouterr().out

    bvh = tmp_path / "walk.bvh"
    assert main(["walk", str(g_path), "--seconds", "5", "-o", str(bvh), "--seed", "3"]) == 0
    clip = read_bvh(bvh)
    assert clip.n_frames >= 5 * 30 and abs(clip.fps - 30) < 1e-3

    d_path = tmp_path / "distances.npz"
    assert main(["distances", str(clips_dir), "-o", str(d_path), "--threshold", "0.1"]) == 0
    d = load_distances(d_path)
    assert np.all(d["ceiling"] >= 0.1) and len(d["minima_src"]) > 0
    assert d["small"].shape[0] <= 800 and d["threshold"].shape == (len(SUBSET),) * 2


def test_build_graph_scale_overrides_the_detected_unit(clips_dir, tmp_path, capsys):
    """--scale cm is what detection finds for Bandai's files; --scale mm makes the clips a tenth
    the size (the graph itself differs a little: the transition threshold has a floor in m)."""
    paths = {s: tmp_path / f"{s}.npz" for s in ("auto", "cm", "mm")}
    assert main(["build-graph", str(clips_dir), "-o", str(paths["auto"])]) == 0
    for s in ("cm", "mm"):
        assert main(["build-graph", str(clips_dir), "-o", str(paths[s]), "--scale", s]) == 0
    auto, cm, mm = (load_graph(paths[s]) for s in ("auto", "cm", "mm"))
    np.testing.assert_array_equal(cm.positions, auto.positions)
    # The same unblended clip frame, stored in both: every joint's local offset in proportion.
    f = int(
        np.intersect1d(
            auto.frame_clip_frame[auto.frame_clip == 0], mm.frame_clip_frame[mm.frame_clip == 0]
        ).max()
    )
    a, m = (g.positions[(g.frame_clip == 0) & (g.frame_clip_frame == f)][0] for g in (auto, mm))
    np.testing.assert_allclose(m[:, 1], 0.1 * a[:, 1], rtol=1e-4, atol=1e-5)
    assert 0.7 < a[:, 1].max() < 1.2  # the hip's height above the ground, in meters, when detected


@pytest.mark.parametrize(
    "argv, message",
    [
        (["build-graph", "/nonexistent/clips", "-o", "{tmp}/g.npz"], "no such file"),
        (["build-graph", "{clips}", "-o", "{tmp}/g.npz", "--threshold", "-1"], "threshold"),
        (["build-graph", "{clips}", "-o", "{tmp}/g.npz", "--threshold", "1e-5"], "dead-end"),
        (["walk", "{tmp}/missing.npz", "-o", "{tmp}/w.bvh"], "no such file"),
        (["walk", "{tmp}/notgraph.npz", "-o", "{tmp}/w.bvh"], "expected a graph artifact"),
        (["annotate", "{tmp}/garbage.npz"], "not a readable"),
        (["distances", "{tmp}/garbage.txt", "-o", "{tmp}/d.npz"], "expected a folder"),
        (["build-graph", "{clips}", "-o", "{tmp}/g.npz", "--scale", "furlong"], "--scale"),
        (["distances", "{tmp}/notgraph.npz", "--scale", "cm"], "in meters"),
    ],
)
def test_bad_inputs_exit_2_with_one_line(argv, message, clips_dir, tmp_path, capsys):
    np.savez(
        tmp_path / "notgraph.npz", __kind__=np.array("motions"), __format_version__=np.array(1)
    )
    (tmp_path / "garbage.npz").write_bytes(b"not a zip file at all")
    (tmp_path / "garbage.txt").write_text("hello")
    argv = [a.format(tmp=tmp_path, clips=clips_dir) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("pipeline ")
    assert not (tmp_path / "g.npz").exists() and not (tmp_path / "w.bvh").exists()
