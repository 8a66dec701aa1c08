"""Commands name every file they write, results on stdout and the rest on stderr, and leave no
temporary or checkpoint file behind after success."""

from __future__ import annotations

import re

from control.sim.toy import toy_graph
from graph.io import save_graph
from pipeline.cli import main


def test_evaluate_names_and_links_every_file_it_wrote(tmp_path, monkeypatch, capsys):
    save_graph(tmp_path / "toy.npz", toy_graph())
    monkeypatch.chdir(tmp_path)
    argv = ["evaluate", "greedy-path", "random", "--graph", "toy.npz", "--scene", "crate-push"]
    assert main([*argv, "--frames", "30", "--out-dir", "ev", "--bvh", "--plot", "--animate"]) == 0
    out, err = capsys.readouterr()
    on_disk = sorted(p.name for p in (tmp_path / "ev").iterdir())
    assert on_disk == sorted(
        [
            "evaluation.csv",
            "evaluation.md",
            "crate-push-greedy-path.bvh",
            "crate-push-random-walk.bvh",
            "trajectories.png",
            "crate-push-greedy-path-strip.png",
            "crate-push-random-walk-strip.png",
            "crate-push-greedy-path.gif",
            "crate-push-random-walk.gif",
        ]
    )
    listed = sorted(re.findall(r"^wrote ev/(\S+)$", err, flags=re.M))
    assert listed == on_disk
    assert "| greedy path |" in out and "wrote" not in out  # the table on stdout, files on stderr
    assert "%|" not in err and "\r" not in err  # no bar: stderr is not a terminal
    md = (tmp_path / "ev" / "evaluation.md").read_text()
    linked = sorted(re.findall(r"\]\(([^)]+)\)", md))
    assert linked == [n for n in on_disk if n != "evaluation.md"]


def test_train_says_what_it_wrote_on_stdout_and_leaves_no_checkpoint(tmp_path, capsys):
    save_graph(tmp_path / "toy.npz", toy_graph())
    c = tmp_path / "c.npz"
    argv = ["train", str(tmp_path / "toy.npz"), "-o", str(c), "--states", "2", "--alphas", "4"]
    assert main([*argv, "--workers", "0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"wrote {c}: full controller, 2 sample states x 4 alphas")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.npz", "toy.npz"]


def test_frame_numbers_print_whole():
    import pandas as pd

    from control.evaluate.tables import markdown_table
    from pipeline.commands.evaluate import whole_frames

    t = pd.DataFrame(
        {"controller": ["a", "b"], "mean_reward": [-1.5, 2.0], "arrival_frame": [1012.0, None]}
    )
    lines = markdown_table(whole_frames(t)).splitlines()
    assert lines[2:] == ["| a | -1.50 | 1012 |", "| b | 2.00 | - |"]
    assert t.arrival_frame.iloc[0] == 1012.0  # the table itself keeps its numbers
