"""`pipeline demo --quick`: the whole chain on the built-in synthetic clips into one folder whose
index.md shows every table, picture, animation and BVH it links."""

from __future__ import annotations

import contextlib
import fcntl
import os
import pty
import re
import struct
import termios
import threading

import numpy as np
import pandas as pd
import pytest

from control.world.scenes import list_scenes
from mocap.bvh import read_bvh
from pipeline.cli import main


def _on_a_terminal(argv: list[str]) -> tuple[int, str]:
    """(exit code, stderr) of main(argv) run in this process with stderr a pseudo-terminal."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    chunks: list[bytes] = []

    def read() -> None:
        while True:  # until the last writer closes (EOF, or EIO on Linux)
            try:
                chunk = os.read(master, 4096)
            except OSError:
                return
            if not chunk:
                return
            chunks.append(chunk)

    reader = threading.Thread(target=read)
    reader.start()
    with os.fdopen(slave, "w", buffering=1) as tty, contextlib.redirect_stderr(tty):
        code = main(argv)
    reader.join()
    os.close(master)
    return code, b"".join(chunks).decode(errors="replace")


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """(output folder, stderr) of `pipeline demo --quick` at a terminal."""
    out = tmp_path_factory.mktemp("demo")
    code, err = _on_a_terminal(["demo", "-o", str(out), "--quick"])
    assert code == 0, err
    return out, err


@pytest.fixture(scope="module")
def demo(demo_run):
    return demo_run[0]


def test_a_terminal_sees_a_bar_for_every_long_step(demo_run):
    _, err = demo_run
    for name in ["ingest", "distances", "train full", "evaluate crate-push", "hide-full.gif",
                 "patrol pictures"]:  # fmt: skip
        assert re.search(rf"{re.escape(name)}:\s+\d+%\|", err), name


def test_every_file_written_is_listed_and_nothing_else_is_left(demo_run):
    out, err = demo_run
    listed = sorted(re.findall(r"^wrote (\S+)\r?$", err, flags=re.M))
    on_disk = sorted(str(p) for p in out.rglob("*") if p.is_file())
    assert listed == on_disk  # no temporary file among them
    assert len(on_disk) == 3 + 1 + 1 + 6 * len(list_scenes())  # artifacts, index, evaluation.csv


def test_index_links_every_file_and_every_link_resolves(demo):
    text = (demo / "index.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert links, "index.md links nothing"
    for link in links:
        assert (demo / link).is_file(), link
    for scene in list_scenes():
        assert f"## {scene} (300 frames" in text
        for suffix in ("-trajectories.png", "-poses.png", "-reward.png", "-full.gif", "-full.bvh"):
            assert f"{scene}{suffix}" in links
    for art in ("motions.npz", "graph.npz", "controller.npz"):
        assert (demo / "artifacts" / art).is_file()


def test_tables_hold_three_controllers_per_scene(demo):
    table = pd.read_csv(demo / "evaluation.csv")
    assert len(table) == 3 * len(list_scenes())
    assert sorted(set(table.controller)) == ["full", "greedy path", "random walk"]
    # Reward parts add up to the average reward per frame.
    parts = table.reward_collision + table.reward_seen + table.reward_distance
    np.testing.assert_allclose(parts, table.mean_reward, rtol=1e-9, atol=1e-9)
    text = (demo / "index.md").read_text()
    assert text.count("| controller | mean_reward |") == len(list_scenes())


def test_pictures_animation_and_motion_are_real(demo):
    import imageio.v3 as iio

    for png in demo.glob("*.png"):
        img = iio.imread(png)
        assert img.shape[0] >= 400 and img.shape[1] >= 800, png.name
        assert np.unique(img.reshape(-1, img.shape[-1])[::101], axis=0).shape[0] > 20, png.name
    frames = iio.imread(demo / "hide-full.gif", index=None)
    assert frames.shape[0] == 50  # the whole 300-frame run, every 6th frame
    assert "every 6th frame" in (demo / "index.md").read_text()
    assert not np.array_equal(frames[0], frames[-1])  # the skeleton moves
    clip = read_bvh(demo / "crate-push-full.bvh")
    assert clip.n_frames == 300 and clip.fps == pytest.approx(30.0)
    run = pd.read_csv(demo / "crate-push.csv")
    assert run.frames.iloc[0] == 300


def test_demo_bad_folder(tmp_path, capsys):
    assert main(["demo", str(tmp_path / "nothing-here"), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing-here" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "flag, message", [(["--fps", "0"], "--fps 0"), (["--scale", "furlong"], "--scale 'furlong'")]
)
def test_demo_bad_units_flags(flag, message, tmp_path, capsys):
    (tmp_path / "clips").mkdir()
    assert main(["demo", str(tmp_path / "clips"), "-o", str(tmp_path / "o"), *flag]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "o").exists()


def test_demo_names_the_unreadable_clip_and_writes_nothing(tmp_path, capsys):
    clips = tmp_path / "clips"
    clips.mkdir()
    (clips / "cut.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n")
    assert main(["demo", str(clips), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no usable clips" in err[0] and "cut.bvh" in err[0]
    assert not (tmp_path / "o").exists()


def test_demo_refuses_an_artifact_in_place_of_clips(tmp_path, capsys):
    np.savez(tmp_path / "motions.npz", x=np.zeros(3))
    assert main(["demo", str(tmp_path / "motions.npz"), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "motions.npz" in err[0] and "folder of BVH clips" in err[0]
    assert not (tmp_path / "o").exists()


def test_demo_on_clips_with_no_branch_points_writes_nothing(tmp_path, capsys):
    from mocap.synth import write_synthetic_clips

    stand = [p for p in write_synthetic_clips(tmp_path / "all") if "stand_000" in p.name][0]
    assert main(["demo", str(stand), "-o", str(tmp_path / "o"), "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()  # progress lines, then the error
    assert stand.name in err[-1] and "branch points" in err[-1] and "ingested" in err[0]
    assert not any("Traceback" in line for line in err) and len(err) == 2
    assert not (tmp_path / "o").exists()


def test_demo_refuses_more_workers_than_cores(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path / "o"), "--workers", "100000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers 100000" in err[0] and "cores" in err[0]
    assert not (tmp_path / "o").exists()
