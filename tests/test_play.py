"""The live demo's pictures, mouse and keys, and `pipeline play` (off-screen, recorded, in a
window under Xvfb), on a small real Bandai Namco graph and a controller from `pipeline train`."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from control.evaluate.starts import start_node
from control.live.events import Event
from control.live.session import LiveSession
from control.world.scenes import list_scenes
from graph.io import save_graph
from pipeline.cli import main
from pipeline.plots.live import (
    CRATE_HEIGHT,
    Interaction,
    LiveView,
    display_point,
    ground_point,
    run_offscreen,
)

WINDOW = (960, 600)


@pytest.fixture(scope="module")
def trained(play_trained):
    """(graph, SimGraph, controller, graph path, controller path) on 7 real clips (conftest)."""
    return play_trained


def _session(trained, events=(), scene="crate-push"):
    g, sim, ctl, _, _ = trained
    s = LiveSession(ctl, sim, scene, hold_crates=True, node=start_node(sim, ("walk",)))
    s.schedule(list(events))
    return s


def _near(img, xy, rgb, radius=4, tol=40) -> bool:
    """Some pixel within `radius` of display point xy (VTK: origin bottom left) is within `tol`
    of the colour rgb in every channel."""
    h = img.shape[0]
    x, y = int(round(xy[0])), int(round(h - 1 - xy[1]))
    patch = img[max(0, y - radius) : y + radius + 1, max(0, x - radius) : x + radius + 1, :3]
    return bool((np.abs(patch.astype(int) - np.array(rgb)) <= tol).all(axis=-1).any())


def _shade_near(img, xy, rgb, radius=4) -> bool:
    """Some pixel within `radius` of display point xy is a shade of rgb: its colour points the
    same way (cosine > 0.995) at 0.2-1.2x the brightness (a lit mesh turned from the light is
    darker; a flat marker of a similar hue but brighter does not count)."""
    h = img.shape[0]
    x, y = int(round(xy[0])), int(round(h - 1 - xy[1]))
    patch = img[max(0, y - radius) : y + radius + 1, max(0, x - radius) : x + radius + 1, :3]
    c = patch.reshape(-1, 3).astype(float)
    ref = np.asarray(rgb, dtype=float)
    norm = np.linalg.norm(c, axis=1)
    cos = c @ ref / np.maximum(norm * np.linalg.norm(ref), 1e-9)
    scale = norm / np.linalg.norm(ref)
    return bool(np.any((cos > 0.995) & (scale > 0.2) & (scale < 1.2)))


def _rgb(hex_color: str) -> tuple[int, int, int]:
    return tuple(int(hex_color[i : i + 2], 16) for i in (1, 3, 5))


def test_frames_show_the_crate_the_agent_and_the_path(trained, tmp_path):
    from pipeline.plots.live import EXTRA_COLORS
    from pipeline.plots.world import COLORS

    s = _session(trained, [Event(0.5, "block", crate="pushed", ahead=3.0)])
    out = run_offscreen(s, 40, frames_dir=tmp_path, every=39, window=WINDOW)
    assert [p.name for p in out["frames"]] == ["frame_00000.png", "frame_00039.png"]
    first, last = (iio.imread(p) for p in out["frames"])
    assert last.shape == (WINDOW[1], WINDOW[0], 3)
    # Project the world onto the picture with the same camera, then look at those pixels.
    view = LiveView(s, window=WINDOW)
    view.render()
    ren = view.plotter.renderer
    rec = s.last
    snap = s.world.at(rec.t)
    crate = snap.crates.centers[0]
    top = display_point(ren, (crate[0], CRATE_HEIGHT, crate[1]))
    # The pushed crate's top (lit: within 60 of its colour), now on the way, not in frame 0.
    assert _near(last, top, _rgb(COLORS["crate"]), tol=60)
    assert not _near(first, top, _rgb(COLORS["crate"]), tol=60)
    # The planner's path around it (a corner of the grown crate in between): orange halfway
    # along its last leg, from the crate to the target (a leg along the crate's far side is
    # hidden behind the 0.6 m box from this camera).
    path = rec.path
    assert len(path) >= 3
    probe = path[-2] + 0.5 * (path[-1] - path[-2])
    assert _near(last, display_point(ren, (probe[0], 0.04, probe[1])), _rgb(COLORS["path"]))
    # The skeleton at the agent: at its pelvis pixel a shade of skeleton blue (how lit depends
    # on the pose), and not in frame 0, when the agent stood elsewhere.
    joints = s.joints(rec)
    pelvis = display_point(ren, joints[trained[0].skeleton.pelvis])
    assert _shade_near(last, pelvis, _rgb(EXTRA_COLORS["skeleton"]))
    assert not _shade_near(first, pelvis, _rgb(EXTRA_COLORS["skeleton"]))
    view.close()
    assert len(out["frame_ms"]) == 40 and np.all(out["frame_ms"] > 0)


def test_the_title_fits_a_narrow_window(trained, tmp_path):
    """The scene's title is scaled to the window: at 800 px wide no text is cut at either edge
    (at the fixed font size of a 1280 px window it ran past both)."""
    from pipeline.plots.live import title_font_size

    s = _session(trained)
    out = run_offscreen(s, 1, frames_dir=tmp_path, window=(800, 500))
    img = iio.imread(out["frames"][0]).astype(float)
    band = img[:30].mean(axis=2)  # the title's rows
    dark = band < 100  # black text on the light background
    cols = np.flatnonzero(dark.any(axis=0))
    assert len(cols) > 100  # the title is drawn ...
    assert cols.min() > 10 and cols.max() < 790  # ... and whole
    assert title_font_size("x" * 92, 1280) == 11 and title_font_size("x" * 92, 800) < 11


def test_ground_picking_inverts_the_projection(trained):
    view = LiveView(_session(trained), window=WINDOW)
    view.render()
    ren = view.plotter.renderer
    for x, z in [(-9.0, 0.0), (3.0, -4.0), (8.0, 5.0)]:
        for h in (0.0, CRATE_HEIGHT):
            px = display_point(ren, (x, h, z))
            np.testing.assert_allclose(ground_point(ren, *px, height=h), [x, z], atol=1e-6)
    view.close()


def test_mouse_drags_crates_and_sets_targets_keys_act(trained):
    s = _session(trained)
    s.run(5)
    view = LiveView(s, window=WINDOW)
    view.render()
    ren = view.plotter.renderer
    ui = Interaction(view)
    c0 = s.world.at(s.t).crates.centers[0].copy()
    grab = c0 + np.array([0.3, 0.2])  # off centre on the crate's top face
    assert ui.press(*display_point(ren, (grab[0], CRATE_HEIGHT, grab[1]))) == "grab"
    drop = np.array([-2.0, 0.5])
    assert ui.move(*display_point(ren, (drop[0], CRATE_HEIGHT, drop[1])))
    ui.release()
    s.step()
    np.testing.assert_allclose(s.world.at(s.t).crates.centers[0], drop - [0.3, 0.2], atol=1e-6)
    assert s.last.replanned and not ui.move(10, 10)  # released: no more dragging
    # A click on the bare ground sets the target there.
    assert ui.press(*display_point(ren, (6.0, 0.0, -3.0))) == "target"
    np.testing.assert_allclose(s.target, [6.0, -3.0], atol=1e-6)
    s.step()
    np.testing.assert_allclose(s.last.path[-1], [6.0, -3.0], atol=1e-6)
    # Keys: Tab selects the next crate, arrows move it 0.25 m, space pauses, r restarts.
    assert ui.key("Tab") == "select" and view.selected == 1
    c1 = s.world.at(s.t).crates.centers[1].copy()
    ui.key("Right")
    ui.key("Up")
    np.testing.assert_allclose(s.world.at(s.t).crates.centers[1], c1 + [0.25, -0.25])
    assert ui.key("space") == "pause" and s.paused
    t = s.t
    s.step()
    assert s.t == t
    assert ui.key("space") == "resume" and not s.paused
    assert ui.key("r") == "restart" and s.t == 0.0
    np.testing.assert_allclose(s.world.at(0.0).crates.centers[1], c1)  # the scene's own again
    assert ui.key("2") == "scene" and s.scene.name == list_scenes()[1]
    view.update()  # rebuilds for the new scene
    assert view._scene is s.scene
    assert ui.key("q") == "quit" and ui.quit
    view.close()


def test_pipeline_play_offscreen_writes_frames_and_a_movie(trained, tmp_path, capsys):
    _, _, _, gpath, cpath = trained
    script = tmp_path / "events.toml"
    script.write_text('[[events]]\nt = 0.3\naction = "block"\ncrate = "pushed"\nahead = 3.0\n')
    frames = tmp_path / "frames"
    movie = tmp_path / "play.gif"
    code = main(
        ["play", str(cpath), "--graph", str(gpath), "--scene", "crate-push", "--offscreen"]
        + ["--script", str(script), "--frames", "20", "--frames-dir", str(frames)]
        + ["--every", "10", "--record", str(movie), "--window", "640x400"]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "collision_frames" in out and "frame_ms_p95" in out and "crate-push" in out
    assert sorted(p.name for p in frames.iterdir()) == ["frame_00000.png", "frame_00010.png"]
    gif = iio.imread(movie, index=None)
    assert gif.shape == (10, 400, 640, 3)  # every 2nd of 20 frames, full size below 1000 px
    assert not list(tmp_path.glob(".*tmp*"))  # no half-written movie left behind


def test_pipeline_play_stopped_by_sigterm_leaves_no_temporary_movie(trained, tmp_path):
    """A `kill` ends the session as Ctrl-C does: exit 130, the half-written movie removed."""
    import signal
    import time

    _, _, _, gpath, cpath = trained
    movie = tmp_path / "new" / "x.mp4"  # a missing folder is made, as for other outputs
    cmd = [sys.executable, "-m", "pipeline", "play", str(cpath), "--graph", str(gpath)]
    cmd += ["--offscreen", "--frames", "2592000", "--record", str(movie), "--window", "320x200"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(movie.parent.glob(".x.tmp*")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.2)
        assert list(movie.parent.glob(".x.tmp*")), "no movie was being written"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and err.rstrip().endswith("pipeline play: interrupted")
    assert list(movie.parent.iterdir()) == []


@pytest.mark.parametrize(
    "extra, problem",
    [
        (["--script", "missing.toml"], "no such script"),
        (["--graph", "missing.npz"], "no such motion graph"),
        (["--scene", "nowhere"], "no scene named"),
        (["--record", "x.avi"], "mp4 or .gif"),
    ],
)
def test_pipeline_play_bad_input_is_one_line_exit_2(
    trained, tmp_path, capsys, monkeypatch, extra, problem
):
    _, _, _, gpath, cpath = trained
    args = ["play", str(cpath), "--graph", str(gpath), "--offscreen", "--frames", "2"]
    monkeypatch.chdir(tmp_path)
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and problem in err[0] and err[0].startswith("pipeline play: error:")


def test_pipeline_play_checks_the_script_before_playing(trained, tmp_path, capsys):
    _, _, _, gpath, cpath = trained
    script = tmp_path / "events.json"
    script.write_text('[{"t": 1, "action": "block", "crate": "lid"}]')
    out = tmp_path / "frames"
    args = ["play", str(cpath), "--graph", str(gpath), "--offscreen", "--script", str(script)]
    assert main(args + ["--frames-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "has no crate 'lid'" in err and len(err.strip().splitlines()) == 1
    assert f"error: {script}: event 0" in err  # names the script
    assert not out.exists()  # nothing written


def test_pipeline_play_refuses_a_controller_for_another_graph(trained, tmp_path, capsys):
    from control.sim.toy import toy_graph

    other = save_graph(tmp_path / "toy.npz", toy_graph())
    assert main(["play", str(trained[4]), "--graph", str(other), "--offscreen"]) == 2
    assert "different motion graph" in capsys.readouterr().err


def test_window_needs_a_display(trained, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["play", str(trained[4]), "--graph", str(trained[3]), "--frames", "2"]) == 2
    assert "no display" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run not installed")
def test_window_runs_under_xvfb(trained, tmp_path):
    """The real interactive window (X, not EGL) on a virtual display, quitting after 15 frames."""
    _, _, _, gpath, cpath = trained
    movie = tmp_path / "win.gif"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24"]
    cmd += [sys.executable, "-m", "pipeline", "play", str(cpath), "--graph", str(gpath)]
    cmd += ["--frames", "15", "--window", "640x400", "--record", str(movie)]
    env = {k: v for k, v in os.environ.items() if k != "VTK_DEFAULT_OPENGL_WINDOW"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert " 15 " in done.stdout  # the result table: 15 frames played
    frames = iio.imread(movie, index=None)
    assert frames.shape[0] == 8 and frames.shape[1:] == (400, 640, 3)
    assert frames[-1].std() > 10  # a drawn scene, not a blank window
