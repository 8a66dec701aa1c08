"""`pipeline play --record`: a real MP4 (H.264, yuv420p, even size, the clip frame rate) read back
with imageio's ffmpeg reader; GIF kept for .gif; bad movie paths refused before anything is played,
and no half-written movie left behind. On a small real Bandai Namco graph and a controller from
`pipeline train`."""

from __future__ import annotations

import os

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest

from control.evaluate.starts import start_node
from control.live.session import LiveSession
from pipeline.cli import main
from pipeline.plots.live import EXTRA_COLORS, Recorder, movie_format, run_offscreen
from pipeline.plots.world import COLORS

FRAMES = 30  # one second of play
W, H = 960, 600


@pytest.fixture(scope="module")
def trained(play_trained):
    """(graph, SimGraph, controller, graph path, controller path) on 7 real clips (conftest)."""
    return play_trained


def _play(trained, tmp_path, *extra) -> list[str]:
    _, _, _, gpath, cpath = trained
    script = tmp_path / "events.toml"
    script.write_text('[[events]]\nt = 0.3\naction = "block"\ncrate = "pushed"\nahead = 3.0\n')
    return (
        ["play", str(cpath), "--graph", str(gpath), "--scene", "crate-push", "--offscreen"]
        + ["--script", str(script), "--frames", str(FRAMES)]
        + list(extra)
    )


def _mask(img: np.ndarray, hex_color: str, tol: int) -> np.ndarray:
    """(H, W) pixels within tol of the colour in every channel."""
    rgb = np.array([int(hex_color[i : i + 2], 16) for i in (1, 3, 5)])
    return (np.abs(img.astype(int) - rgb) <= tol).all(axis=-1)


def _skeleton(img: np.ndarray) -> np.ndarray:
    """(H, W) pixels of the skeleton: its lit tubes render far darker than EXTRA_COLORS' navy,
    so dark blue (not the green target, the lighter blue disc and trail, or black text)."""
    r, g, b = (img[..., c].astype(int) for c in range(3))
    return (b > r + 25) & (b > g + 15) & (r < 60) & (b < 130)


def test_play_records_a_real_mp4_of_every_frame(trained, tmp_path, capsys):
    movie = tmp_path / "play.mp4"
    frames_dir = tmp_path / "frames"
    args = _play(trained, tmp_path, "--record", str(movie), "--window", f"{W}x{H}")
    assert main(args + ["--frames-dir", str(frames_dir)]) == 0
    out, err = capsys.readouterr()
    assert f"wrote {movie}" in err.splitlines() and "wrote" not in out  # files on stderr
    first, last = frames_dir / "frame_00000.png", f"frame_{FRAMES - 1:05d}.png"
    assert f"wrote {FRAMES} frames: {first} ... {last}" in err.splitlines()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["events.toml", "frames", "play.mp4"]
    # The container as ffmpeg reads it: H.264 in yuv420p, the window's size, 30 fps (the clips'
    # rate), one movie frame per frame played.
    meta = iio.immeta(movie, plugin="FFMPEG")
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["size"] == (W, H) and meta["fps"] == 30.0
    assert imageio_ffmpeg.count_frames_and_secs(str(movie)) == (FRAMES, FRAMES / 30.0)
    video = iio.imread(movie, index=None, plugin="FFMPEG")
    assert video.shape == (FRAMES, H, W, 3) and video.dtype == np.uint8
    # Frame k of the movie is the session's frame k (its PNG), up to the lossy encoding (and
    # yuv420p's colour range: a flat shift of a level or two), in order, none dropped: on the
    # pixels that change during the session, each movie frame is nearest its own PNG.
    pngs = np.stack([iio.imread(p) for p in sorted(frames_dir.glob("frame_*.png"))])
    assert pngs.shape == video.shape
    video16, pngs16 = video.astype(np.int16), pngs.astype(np.int16)
    assert np.abs(video16 - pngs16).mean(axis=(1, 2, 3)).max() < 4.0
    moving = (np.abs(np.diff(pngs16, axis=0)) > 30).any(axis=(0, 3))  # (H, W)
    assert moving.sum() > 5000
    vm, pm = video16[:, moving], pngs16[:, moving]  # (FRAMES, M, 3)
    err = np.stack([np.abs(vm[k] - pm).mean(axis=(1, 2)) for k in range(FRAMES)])
    np.testing.assert_array_equal(err.argmin(axis=1), np.arange(FRAMES))
    # What the frames show (left of the legend, whose swatches have the same colours): crates
    # (their lit tops) throughout, the pushed one moved onto the path; the planner's path; the
    # skeleton a meter on to the right (x grows to the right) and its trail behind it.
    first, last = video[0, :, : int(0.8 * W)], video[-1, :, : int(0.8 * W)]
    crate0, crate1 = _mask(first, COLORS["crate"], 30), _mask(last, COLORS["crate"], 30)
    assert crate0.sum() > 2000 and crate1.sum() > 2000
    assert (crate0 ^ crate1).sum() > 1000
    assert _mask(last, COLORS["path"], 40).sum() > 1000
    skel0, skel1 = (_skeleton(f) for f in (first, last))
    assert skel0.sum() > 200 and skel1.sum() > 200
    x0, x1 = (np.nonzero(m)[1].mean() for m in (skel0, skel1))
    assert x1 > x0 + 15  # pixels: about 40 a meter at this size
    trail0, trail1 = (_mask(f, EXTRA_COLORS["trail"], 40).sum() for f in (first, last))
    assert trail1 > trail0 + 10
    # Consecutive frames differ (the agent moves every frame).
    assert (np.abs(np.diff(video16, axis=0)).max(axis=(1, 2, 3)) > 30).all()


def test_odd_window_sizes_are_made_even_by_repeating_the_edge(tmp_path):
    rng = np.random.default_rng(0)
    frames = [np.full((151, 201, 3), 40 * k, dtype=np.uint8) for k in range(5)]
    frames[2][:, -1] = rng.integers(0, 255, (151, 3))  # the last column is repeated, not lost
    rec = Recorder(record=tmp_path / "odd.mp4", fps=30.0)
    for f in frames:
        rec.add(f, png=False)
    assert rec.close() == tmp_path / "odd.mp4"
    video = iio.imread(tmp_path / "odd.mp4", index=None, plugin="FFMPEG")
    assert video.shape == (5, 152, 202, 3)
    means = video[:, :150, :200].mean(axis=(1, 2, 3))
    np.testing.assert_allclose(means, [0, 40, 80, 120, 160], atol=3)  # in order, none dropped


def test_gif_is_kept_for_gif_names(trained, tmp_path):
    movie = tmp_path / "new" / "play.gif"  # a missing folder is made, as for every output
    assert main(_play(trained, tmp_path, "--record", str(movie), "--window", "640x400")) == 0
    assert iio.imread(movie, index=None).shape == (FRAMES // 2, 400, 640, 3)  # every 2nd frame


def test_movie_format_takes_mp4_and_gif_only(tmp_path):
    assert movie_format(tmp_path / "a.mp4") == tmp_path / "a.mp4"
    assert movie_format(tmp_path / "b.GIF") == tmp_path / "b.GIF"
    for name in ("c.avi", "d"):
        with pytest.raises(ValueError, match=r"needs a \.mp4 or \.gif"):
            movie_format(tmp_path / name)


def _unwritable_folder(tmp_path):
    """A folder where no file can be created, also for root (a read-only pseudo file system)."""
    if os.geteuid() == 0:
        if not os.path.isdir("/sys"):
            pytest.skip("no /sys to stand for an unwritable folder")
        return "/sys"
    ro = tmp_path / "read-only"
    ro.mkdir()
    ro.chmod(0o500)
    return str(ro)


@pytest.mark.parametrize(
    "where, problem",
    [
        ("movie.avi", "needs a .mp4 or .gif file name (got '.avi')"),
        ("movie", "needs a .mp4 or .gif file name (got no suffix)"),
        ("a-file/movie.mp4", "is not a folder"),
        ("a-folder.mp4", "is a folder, not a movie file name"),
        ("UNWRITABLE/movie.mp4", "cannot write in"),
    ],
)
def test_bad_movie_paths_are_one_line_exit_2_and_write_nothing(
    trained, tmp_path, capsys, where, problem
):
    work = tmp_path / "work"
    work.mkdir()
    (work / "a-file").write_text("not a folder")
    (work / "a-folder.mp4").mkdir()
    before = sorted(p.name for p in work.iterdir())
    if where.startswith("UNWRITABLE"):
        path = where.replace("UNWRITABLE", _unwritable_folder(tmp_path))
    else:
        path = str(work / where)
    assert main(_play(trained, tmp_path, "--record", path)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pipeline play: error:") and problem in err[0]
    assert "Traceback" not in err[0]
    assert sorted(p.name for p in work.iterdir()) == before  # nothing written, no temp file


def test_an_interrupted_session_leaves_no_movie(trained, tmp_path):
    g, sim, ctl, _, _ = trained
    session = LiveSession(ctl, sim, "crate-push", node=start_node(sim, ("walk",)))

    def stop(k):
        if k == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_offscreen(
            session, FRAMES, record=tmp_path / "cut.mp4", window=(320, 200), progress=stop
        )
    assert list(tmp_path.iterdir()) == []  # neither the movie nor its temporary file
