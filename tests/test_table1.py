"""Table 1: training (or reusing) the three controllers over seeds, evaluating them with the three
baselines, the summary beside the paper's numbers, and the `pipeline table1` command."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from control.evaluate.table1 import (
    PAPER_TABLE1,
    summarize,
    table1,
    table1_markdown,
    trained_controller,
)
from control.learn.settings import BUDGETS, TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.toy import toy_graph
from graph.io import save_graph
from pipeline.cli import main

TINY = TrainSettings(budget=replace(BUDGETS["small"], states=4, configurations=2, alphas=16))
SCENES = (("hide", 90), ("patrol", 60))


@pytest.fixture(scope="module")
def toy():
    g = toy_graph()
    return g, SimGraph.from_graph(g)


@pytest.fixture(scope="module")
def result(toy, tmp_path_factory):
    _, sim = toy
    cache = tmp_path_factory.mktemp("controllers")
    return table1(sim, seeds=2, settings=TINY, cache_dir=cache, scenes=SCENES, workers=0), cache


def test_every_controller_runs_on_every_scene(result):
    (table, summary, runs), cache = result
    # 3 learned modes x 2 seeds + greedy path + prior mean + 2 random walks, on 2 scenes.
    assert len(table) == 2 * (3 * 2 + 1 + 1 + 2) == len(runs)
    assert sorted(p.name for p in cache.glob("*.npz")) == sorted(
        f"{m}-seed{s}.npz" for m in ("full", "no-obstacles", "no-enemies") for s in (0, 1)
    )
    assert set(table.frames[table.scene == "hide"]) == {90}
    assert set(table.frames[table.scene == "patrol"]) == {60}


def test_summary_is_the_mean_and_spread_over_seeds(result):
    (table, summary, _), _ = result
    for r in summary.itertuples():
        rows = table[(table.scene == r.scene) & (table.controller == r.controller)]
        assert r.seeds == len(rows)
        assert r.reward_mean == pytest.approx(rows.mean_reward.mean())
        assert r.reward_std == pytest.approx(np.std(rows.mean_reward.to_numpy()))
        full = table[(table.scene == r.scene) & (table.controller == "full")].mean_reward.mean()
        assert r.x_worse_than_full == pytest.approx(r.reward_mean / full)
        if r.controller in PAPER_TABLE1[r.scene]:
            assert r.paper == PAPER_TABLE1[r.scene][r.controller]
    hide = summary.set_index(["scene", "controller"]).loc[("hide", "no-enemies")]
    assert hide.paper_x_worse == pytest.approx(9253.00 / 351.33)


def test_summarize_by_hand():
    table = pd.DataFrame(
        {
            "scene": ["hide"] * 4,
            "controller": ["full", "full", "no-enemies", "no-enemies"],
            "mean_reward": [-2.0, -4.0, -30.0, -10.0],
            "collision_pct": [0.0, 1.0, 2.0, 4.0],
            "seen_frames": [0, 2, 10, 30],
            "mean_waypoint_distance": [1.0, 3.0, 2.0, 2.0],
            "arrival_frame": [700.0, float("nan"), 100.0, 300.0],
        }
    )
    s = summarize(table).set_index("controller")
    assert s.loc["full", "reward_mean"] == -3.0 and s.loc["full", "reward_std"] == 1.0
    assert s.loc["no-enemies", "x_worse_than_full"] == pytest.approx(20.0 / 3.0)
    assert s.loc["full", "arrived"] == "1/2" and s.loc["full", "arrival_frame"] == 700.0
    assert (
        s.loc["no-enemies", "arrival_frame"] == 200.0 and s.loc["no-enemies", "seen_frames"] == 20
    )
    md = table1_markdown(s.reset_index(), note="n")
    assert "runs >= 1%" not in md  # one start node: no such column
    assert "| hide | no-enemies | 2 | -20.00 +- 10.00 | 6.7 | -9,253.00 | 26.3 |" in md
    assert md.rstrip().endswith("n")


def test_cached_controllers_are_reused_only_for_the_same_settings(toy, tmp_path):
    _, sim = toy
    path = tmp_path / "full-seed0.npz"
    a, reused_a = trained_controller(sim, TINY, path, workers=0)
    b, reused_b = trained_controller(sim, TINY, path, workers=0)
    assert (reused_a, reused_b) == (False, True)
    np.testing.assert_array_equal(a.alphas, b.alphas)
    c, reused_c = trained_controller(sim, replace(TINY, seed=9), path, workers=0)
    assert not reused_c and c.seed == 9 and not np.array_equal(a.alphas, c.alphas)


def test_pipeline_table1_writes_the_table_and_figure4(toy, tmp_path, capsys):
    g, _ = toy
    gp = save_graph(tmp_path / "toy.npz", g)
    out = tmp_path / "results"
    code = main(
        [
            "table1", str(gp), "-o", str(out), "--seeds", "1", "--budget", "small",
            "--states", "2", "--alphas", "8", "--frames-scale", "0.02", "--workers", "0",
        ]
    )  # fmt: skip
    assert code == 0
    for name in ("table1.md", "table1.csv", "table1-runs.csv", "figure4.png", "figure4-patrol.png"):
        assert (out / name).stat().st_size > 100, name
    md = (out / "table1.md").read_text()
    assert "| hide | full | 1 |" in md and "-351.33" in md and "| patrol | no-enemies | 1 |" in md
    assert (tmp_path / "table1-controllers" / "no-enemies-seed0.npz").exists()
    out_text, err = capsys.readouterr()
    assert "| scene | controller |" in out_text and "wrote" not in out_text
    listed = sorted(re.findall(r"^wrote (\S+)$", err, flags=re.M))  # each file, on stderr
    assert "%|" not in err and "\r" not in err  # no bar: stderr is not a terminal
    assert listed == sorted(str(p) for p in out.iterdir())
    kept = sorted(p.name for p in (tmp_path / "table1-controllers").iterdir())
    assert kept == ["full-seed0.npz", "no-enemies-seed0.npz", "no-obstacles-seed0.npz"]
    line = [ln for ln in err.splitlines() if ln.startswith("controllers (trained or reused): ")]
    assert len(line) == 1 and all(str(tmp_path / "table1-controllers" / k) in line[0] for k in kept)


def test_pipeline_table1_bad_input(tmp_path, capsys):
    assert main(["table1", str(tmp_path / "missing.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.npz" in err[0] and "no such motion graph" in err[0]
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["table1", str(bad)]) == 2
    assert "bad.npz" in capsys.readouterr().err
    assert main(["table1", str(bad), "--seeds", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--seeds" in err[0]
    (tmp_path / "a_file").write_text("x")
    # Output paths are checked before any training: at once, and nothing is written.
    assert main(["table1", str(bad), "-o", str(tmp_path / "a_file" / "out")]) == 2
    assert "a_file is not a folder" in capsys.readouterr().err
    assert main(["table1", str(bad), "--workers", "-1"]) == 2


def test_start_nodes_spread_over_the_walking_branch_nodes(toy):
    from control.evaluate.starts import start_node, start_nodes
    from mocap.errors import ConfigError

    g, sim = toy
    kinds = np.asarray(g.clip_kinds)[np.asarray(g.node_clip)]
    walking = [v for v in sim.branch_nodes if kinds[v] == "walk"]  # 1, 2, 3, 4 and 7
    assert walking == [1, 2, 3, 4, 7]
    assert start_nodes(sim, 1) == [start_node(sim)] == [1]
    # Two more, at (i + 0.5) / 2 of the 4 remaining (2, 3, 4, 7): their 2nd and 4th.
    assert start_nodes(sim, 3) == [1, 3, 7]
    assert start_nodes(sim, 5) == walking
    with pytest.raises(ConfigError, match="only 5 start nodes"):
        start_nodes(sim, 6)


def test_table1_from_several_start_nodes(toy):
    _, sim = toy
    table, summary, runs = table1(
        sim, seeds=1, settings=TINY, scenes=(("hide", 60),), workers=0, starts=2
    )
    # 4: the middle of the other walking branch nodes (2, 3, 4, 7).
    assert len(table) == 2 * (3 + 1 + 1 + 1) and sorted(set(table.start)) == [1, 4]
    assert ("hide", "full", 0) in runs and ("hide", "full", 0, 1) in runs
    a, b = runs[("hide", "full", 0)], runs[("hide", "full", 0, 1)]
    assert a.roots[0].tolist() == b.roots[0].tolist() and a.frames[0] != b.frames[0]
    full = summary.set_index("controller").loc["full"]
    rows = table[table.controller == "full"]
    assert full.seeds == 1 and full.starts == 2
    assert full.reward_mean == pytest.approx(rows.mean_reward.mean())
    assert full.runs_colliding_1pct == pytest.approx((rows.collision_pct >= 1).mean())
    md = table1_markdown(summary)
    assert "| hide | full | 1 x 2 starts |" in md and "| runs >= 1% collision |" in md
    assert f"| {100 * full.runs_colliding_1pct:.0f}% |" in md
