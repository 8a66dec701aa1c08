"""Bad output paths and out-of-range flags on every command: exit 2, one line naming the path or
the flag, before any work is done, and nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from control.sim.toy import toy_graph
from graph.io import load_graph, save_graph
from mocap.errors import ConfigError
from pipeline.cli import main
from pipeline.inputs import decision_graph


@pytest.fixture()
def place(tmp_path, monkeypatch):
    """A folder with a toy graph, a plain file `afile`, a folder `adir` and a broken link
    `gone.bvh`; cwd is the folder."""
    save_graph(tmp_path / "toy.npz", toy_graph())
    (tmp_path / "afile").write_text("a file, not a folder")
    (tmp_path / "adir").mkdir()
    (tmp_path / "gone.bvh").symlink_to(tmp_path / "nowhere.bvh")
    monkeypatch.chdir(tmp_path)
    return tmp_path


CASES = [
    (["annotate", "toy.npz", "-o", "afile/x.npz"], "afile is not a folder"),
    (["annotate", "toy.npz", "-o", "adir"], "adir: is a folder"),
    (["annotate", "toy.npz", "--seconds", "1e9"], "--seconds 1e+09: expected a number in (0, 30]"),
    (["walk", "toy.npz", "--plot", "afile/p.png"], "afile is not a folder"),
    (["walk", "toy.npz", "--seed", "-1"], "argument --seed: expected a seed"),
    (["walk", "toy.npz", "-o", "walk.txt"], "walk.txt: expected a .bvh file name"),
    (["annotate", "toy.npz", "-o", "g.txt"], "g.txt: expected a .npz file name"),
    (["distances", "--plot", "d.jpg"], "d.jpg: expected a .png file name"),
    (["ingest", "-o", "m.npz", "--plot", "adir/m.npz"], "adir/m.npz: expected a .png file name"),
    (["annotate", "toy.npz", "--rows", "-1"], "argument --rows: expected a positive whole number"),
    (["annotate", "toy.npz", "--rows", "0"], "argument --rows: expected a positive whole number"),
    (["train", "toy.npz", "-o", "afile/c.npz"], "afile is not a folder"),
    (["train", "toy.npz", "--checkpoint", "adir"], "adir: is a folder"),
    (["train", "toy.npz", "--checkpoint", "c.ckpt.txt"], "c.ckpt.txt: expected a .npz file name"),
    (["train", "toy.npz", "-o", "c.npz", "--checkpoint", "c.npz"], "c.npz: is the -o file too"),
    (["train", "toy.npz", "--seed", "18446744073709551616"], "argument --seed"),
    (["train", "toy.npz", "--scheduler", "bogus"], "--scheduler bogus: cannot connect"),
    (["evaluate", "greedy-path", "--graph", "toy.npz", "--out-dir", "afile"], "afile is not a"),
    (["evaluate", "greedy-path", "--graph", "toy.npz", "--seed", "-1"], "argument --seed"),
    (["table1", "toy.npz", "--cache-dir", "afile/c"], "afile is not a folder"),
    (["table1", "toy.npz", "--workers", "-1"], "argument --workers"),
    (["table1", "toy.npz", "--starts", "1000"], "--starts 1000: toy.npz: the graph has only"),
    (["evaluate", "random", "--graph", "toy.npz", "--starts", "1000"], "--starts 1000: toy.npz"),
    (["table1", "toy.npz", "--workers", "100000"], "--workers 100000: more than this machine's"),
    (["train", "toy.npz", "--workers", "100000"], "give --scheduler ADDRESS"),
    (["scene", "hide", "-o", "afile/s.png"], "afile is not a folder"),
    (["scene", "hide", "--t=1e308"], "--t must be a time in seconds in [0, 86400]"),
    (["scene", "hide", "--heading=nan"], "--heading must be a finite number"),
    (["scene", "hide", "--frame", "99999999999"], "--frame must be a frame number in [0, 2592000]"),
    (["evaluate", "greedy-path", "--graph", "toy.npz", "--frames", "99999999999"], "--frames: exp"),
    (["evaluate", "greedy-path", "--graph", "toy.npz", "--frames", "2592001"], "at most 2592000"),
    (["play", "toy.npz", "--graph", "toy.npz", "--frames", "100000000"], "argument --frames"),
    (["distances", "--fps=1e5"], "--fps 100000: expected a number in (0, 1000]"),
    (["build-graph", "--threshold=1e300"], "--threshold 1e+300: expected a number in (0, 10] m"),
    (["build-graph", "--plot-dir", "afile"], "afile: afile is not a folder"),
    (["demo", "-o", "afile/d"], "afile is not a folder"),
    (["demo", "--workers", "-5"], "argument --workers"),
    (["synth", "-o", "afile/clips"], "afile is not a folder"),
    (["play", "toy.npz", "--graph", "toy.npz", "--frames-dir", "afile/f"], "afile is not a"),
    (["play", "toy.npz", "--graph", "toy.npz", "--record", "afile/x.mp4"], "afile is not a"),
    # A folder or a broken link where a file is expected: said so, not "no such file".
    (["train", "adir"], "adir: is a folder, expected a graph file"),
    (["walk", "adir"], "adir: is a folder, expected a graph file"),
    (["annotate", "adir"], "adir: is a folder, expected a motion graph file"),
    (["table1", "adir"], "adir: is a folder, expected a motion graph file"),
    (["evaluate", "greedy-path", "--graph", "adir"], "adir: is a folder, expected a motion graph"),
    (["evaluate", "adir", "--graph", "toy.npz"], "adir: is a folder, expected a controller file"),
    (["play", "toy.npz", "--graph", "adir"], "adir: is a folder, expected a motion graph file"),
    (["play", "adir", "--graph", "toy.npz"], "adir: is a folder, expected a controller file"),
    (["play", "toy.npz", "--graph", "toy.npz", "--script", "adir"], "adir: is a folder, expected"),
    (["ingest", "gone.bvh", "-o", "m.npz"], "gone.bvh: a broken link (to "),
    (["build-graph", "gone.bvh", "-o", "g.npz"], "gone.bvh: a broken link (to "),
    (["train", "gone.bvh"], "gone.bvh: a broken link (to "),
    (["ingest", "nowhere.bvh", "-o", "m.npz"], "nowhere.bvh: no such file"),
    (["play", "toy.npz", "--graph", "toy.npz", "--scene", "adir"], "adir: is a folder, expected a"),
    (["play", "toy.npz", "--graph", "toy.npz", "--window", "9000x900"], "window too large: 9000"),
    (["play", "toy.npz", "--graph", "toy.npz", "--replan-every", "inf"], "in (0, 3600], got inf"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(c[0][:3]) for c in CASES])
def test_bad_output_or_flag_exits_2_in_one_line_and_writes_nothing(argv, message, place, capsys):
    before = sorted(p.name for p in place.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("pipeline ")
    assert sorted(p.name for p in place.iterdir()) == before
    assert [p.name for p in (place / "adir").iterdir()] == []


def test_a_folder_that_refuses_files_is_found_by_trying(place, capsys):
    """/proc accepts no new files, whatever its permission bits say (and root may write anywhere
    else): the check tries to create a file."""
    assert main(["walk", "toy.npz", "--seconds", "2", "-o", "/proc/skulk-walk.bvh"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pipeline walk: error: /proc/skulk-walk.bvh: ")
    assert "cannot write in /proc" in err[0]


def test_an_os_error_while_writing_is_one_line(place, capsys, monkeypatch):
    """An OSError no check foresaw (say, a disk that fills up) is one line and exit 2 as well."""
    import mocap.writer

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device", "walk.bvh")

    monkeypatch.setattr(mocap.writer, "write_bvh", full_disk)
    assert main(["walk", "toy.npz", "--seconds", "2", "-o", "walk.bvh"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pipeline walk: error: walk.bvh: No space left on device"]


def test_more_local_workers_than_cores(place, capsys, monkeypatch):
    """One worker process per core at most (a thousand hang the start): named with the count."""
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    assert main(["train", "toy.npz", "-o", "c.npz", "--budget", "small", "--workers", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers 3: more than this machine's 2 cores" in err[0]
    assert not (place / "c.npz").exists()

    # With --scheduler the workers are the scheduler's own: no local limit.
    def no_training(*args, **kwargs):
        raise ConfigError(f"training with scheduler {kwargs['scheduler']}")

    monkeypatch.setattr("pipeline.commands.train.train", no_training)
    argv = ["train", "toy.npz", "-o", "c.npz", "--workers", "3", "--scheduler", "tcp://a:1"]
    assert main(argv) == 2
    assert "training with scheduler tcp://a:1" in capsys.readouterr().err


def test_a_graph_without_branch_points_is_refused_where_something_is_decided(place, capsys):
    """build-graph writes it (with a warning): a walk can use it; a controller would never
    decide, so train, evaluate, play and table1 refuse it, writing nothing."""
    from mocap.synth import synth_clips
    from mocap.writer import write_bvh

    write_bvh(synth_clips()[0], place / "stand.bvh")  # one standing clip: a loop, no branches
    assert main(["build-graph", "stand.bvh", "-o", "single.npz"]) == 0
    warn = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(warn) == 1 and "single.npz: the motion graph has no branch points" in warn[0]
    before = sorted(p.name for p in place.iterdir())
    for argv in (
        ["train", "single.npz", "-o", "c.npz", "--budget", "small", "--workers", "0"],
        ["evaluate", "greedy-path", "--graph", "single.npz", "--out-dir", "ev"],
        ["play", "toy.npz", "--graph", "single.npz", "--offscreen", "--frames", "2"],
        ["table1", "single.npz", "-o", "t1", "--budget", "small", "--workers", "0"],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [
            f"pipeline {argv[0]}: error: single.npz: the motion graph has no branch points: "
            "nothing to decide"
        ]
        assert sorted(p.name for p in place.iterdir()) == before, argv


def test_a_graph_without_lookahead_is_refused_where_something_is_decided(place, capsys):
    """A graph not annotated has no look-ahead to predict the alternatives over: train,
    evaluate, play and table1 say so in one line, writing nothing; `pipeline annotate` gives it
    one."""
    g = toy_graph()
    g.lookahead, g.edge_offset = None, np.zeros_like(g.edge_offset)
    save_graph(place / "bare.npz", g)
    before = sorted(p.name for p in place.iterdir())
    evaluate = ["evaluate", "greedy-path", "--graph", "bare.npz", "--out-dir", "ev", "--frames"]
    for argv in (
        ["train", "bare.npz", "-o", "c.npz", "--budget", "small", "--workers", "0"],
        [*evaluate, "5"],
        ["play", "toy.npz", "--graph", "bare.npz", "--offscreen", "--frames", "2"],
        ["table1", "bare.npz", "-o", "t1", "--budget", "small", "--workers", "0"],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [
            f"pipeline {argv[0]}: error: bare.npz: the motion graph has no look-ahead: "
            "annotate it (`pipeline annotate`)"
        ]
        assert sorted(p.name for p in place.iterdir()) == before, argv
    assert main(["annotate", "bare.npz", "--seconds", "1.5"]) == 0
    sim = decision_graph("bare.npz")  # what the commands decide on: the artifact's look-ahead
    assert sim.lookahead == sim.motion.lookahead == load_graph("bare.npz").lookahead == 1.5
    assert main([*evaluate, "5"]) == 0
    assert (place / "ev" / "evaluation.csv").is_file()


SAME_FILE = [
    ["train", "toy.npz", "-o", "toy.npz", "--budget", "small", "--workers", "0"],
    ["train", "toy.npz", "-o", "c.npz", "--checkpoint", "./toy.npz", "--workers", "0"],
    ["train", "link.npz", "-o", "toy.npz", "--budget", "small", "--workers", "0"],
    ["build-graph", "toy.npz", "-o", "toy.npz"],
    ["distances", "toy.npz", "-o", "adir/../toy.npz"],
    ["ingest", "toy.npz", "-o", "toy.npz", "--no-plot"],
]


@pytest.mark.parametrize("argv", SAME_FILE, ids=[" ".join(a[:4]) for a in SAME_FILE])
def test_an_output_that_is_an_input_is_refused(argv, place, capsys):
    """Another spelling or a link of the input is the same file: refused, the input kept."""
    (place / "link.npz").symlink_to(place / "toy.npz")
    data = (place / "toy.npz").read_bytes()
    before = sorted(p.name for p in place.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "toy.npz: the output would overwrite the input " in err[0], err
    assert (place / "toy.npz").read_bytes() == data
    assert sorted(p.name for p in place.iterdir()) == before


def test_train_checkpoint_only_over_a_checkpoint_and_resume_without_one(place, capsys):
    """--checkpoint is rewritten after every state: an existing file that is no checkpoint is
    refused; --resume with no checkpoint says it starts from the beginning."""
    (place / "other.npz").write_bytes((place / "toy.npz").read_bytes())
    (place / "notes.npz").write_text("not an artifact")
    train = ["train", "toy.npz", "-o", "c.npz", "--states", "2", "--alphas", "8", "--workers", "0"]
    for name, what in (("other.npz", "a graph artifact"), ("notes.npz", "not a skulk artifact")):
        data = (place / name).read_bytes()
        assert main(train + ["--checkpoint", name]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [
            f"pipeline train: error: {name}: exists and is not a training checkpoint ({what}): "
            "give another --checkpoint"
        ]
        assert (place / name).read_bytes() == data and not (place / "c.npz").exists()

    assert main(train + ["--resume"]) == 0
    err = capsys.readouterr().err
    assert "pipeline train: no checkpoint at c.ckpt.npz: training starts from the beginning" in err
    assert (place / "c.npz").exists() and not (place / "c.ckpt.npz").exists()  # done: removed


BLOCKED = [
    (["evaluate", "greedy-path", "--graph", "toy.npz", "--out-dir", "out"], "evaluation.md"),
    (
        ["evaluate", "random", "--graph", "toy.npz", "--out-dir", "out", "--plot"],
        "trajectories.png",
    ),
    (["table1", "toy.npz", "-o", "out", "--workers", "0"], "table1.csv"),
    (
        ["table1", "toy.npz", "-o", "t1", "--cache-dir", "out", "--seeds", "2"],
        "no-enemies-seed1.npz",
    ),
    (["synth", "-o", "out"], "synth_walk_000.bvh"),
    (["build-graph", "toy.npz", "-o", "g.npz", "--plot-dir", "out"], "walk.png"),
    (
        [
            "play",
            "toy.npz",
            "--graph",
            "toy.npz",
            "--offscreen",
            "--frames-dir",
            "out",
            "--frames",
            "20",
        ],
        "frame_00010.png",
    ),
]


@pytest.mark.parametrize("argv, name", BLOCKED, ids=[f"{a[0]} {n}" for a, n in BLOCKED])
def test_a_blocked_file_name_in_an_output_folder_fails_before_any_file(argv, name, place, capsys):
    """A folder where one of a command's fixed output names goes: refused before the first file
    is written (not after writing the others)."""
    (place / "out" / name).mkdir(parents=True)
    before = sorted(str(p.relative_to(place)) for p in place.rglob("*"))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"out/{name}: is a folder, expected a" in err[0], err
    assert sorted(str(p.relative_to(place)) for p in place.rglob("*")) == before


def test_play_checks_only_the_frames_it_would_write(place, capsys):
    """A folder named as a frame the session does not write (not every --every-th, or past the
    last frame) is no obstacle: the command goes on to its next check."""
    (place / "out" / "frame_00010.png").mkdir(parents=True)
    play = ["play", "toy.npz", "--graph", "toy.npz", "--offscreen", "--frames-dir", "out"]
    for more in (["--frames", "20", "--every", "3"], ["--frames", "10"]):
        assert main(play + more) == 2
        err = capsys.readouterr().err
        assert "toy.npz: expected a controller artifact" in err and "frame_" not in err
