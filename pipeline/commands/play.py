"""`pipeline play controller.npz --scene crate-push`: the live demo (the paper's Figure 1).

A window shows the scene from above at an angle; the agent runs on the trained controller while
you drag crates into its way, set targets, pause, restart and switch scenes (see
pipeline/plots/live.py for the controls). `--offscreen` runs the same loop without a window,
driven by a `--script` of timed events (control/live/events.py documents the format), and writes PNG
frames (`--frames-dir`) and / or a movie (`--record out.mp4`: H.264 at the clip frame rate, or
.gif). The result table (frames, collisions, arrival, frame and decision times) goes to stdout.

On a desktop: `pipeline play controller.npz --scene crate-push --graph graph.npz`. On a server
without a display: `xvfb-run -s "-screen 0 1280x800x24" pipeline play ...`, or `--offscreen`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mocap.errors import ConfigError
from pipeline.argtypes import frame_count, positive_int
from pipeline.outputs import output_file, output_files

HELP = "live demo: drag crates into the agent's way while the controller replans in real time"
EXAMPLE = (
    "pipeline play controller.npz --scene crate-push --graph graph.npz\n"
    "  pipeline play controller.npz --scene crate-push --offscreen --script events.toml "
    "--frames-dir frames/ --record play.mp4"
)


def _window(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT pixels, got {text!r}") from None
    if w < 200 or h < 150:
        raise argparse.ArgumentTypeError(f"window too small: {w}x{h} (at least 200x150)")
    if w > _MAX_WINDOW[0] or h > _MAX_WINDOW[1]:
        # Each off-screen frame is rendered at this size: 8K is already 100 MB a frame in flight.
        raise argparse.ArgumentTypeError(
            f"window too large: {w}x{h} (at most {_MAX_WINDOW[0]}x{_MAX_WINDOW[1]})"
        )
    return w, h


_MAX_WINDOW = (7680, 4320)


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not 0 < v <= _MAX_PERIOD:
        raise argparse.ArgumentTypeError(
            f"expected a number of seconds in (0, {_MAX_PERIOD:.0f}], got {v}"
        )
    return v


_MAX_PERIOD = 3600.0  # an hour; a longer planner period (or inf) is no period at all


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("controller", type=Path, help="controller artifact from `pipeline train`")
    parser.add_argument(
        "--scene",
        default="crate-push",
        help="shipped scene name (crate-push, hide, patrol) or a scene .toml (default crate-push)",
    )
    parser.add_argument(
        "--graph",
        type=Path,
        default=Path("graph.npz"),
        help="the motion graph the controller was trained on (default graph.npz)",
    )
    parser.add_argument(
        "--offscreen", action="store_true", help="no window: run the loop off-screen (EGL)"
    )
    parser.add_argument(
        "--script", type=Path, default=None, help="timed user events, .toml or .json"
    )
    parser.add_argument(
        "--frames",
        type=frame_count,
        default=None,
        help="frames to play off-screen (default: the scene's length); in the window: quit after",
    )
    parser.add_argument(
        "--frames-dir", type=Path, default=None, help="write every frame as a PNG here"
    )
    parser.add_argument(
        "--every", type=positive_int, default=1, help="with --frames-dir: every N-th frame only"
    )
    parser.add_argument(
        "--record",
        type=Path,
        default=None,
        help="save the session as a movie: .mp4 (H.264, every frame at the clip frame rate) or "
        ".gif (every 2nd frame)",
    )
    parser.add_argument(
        "--window", type=_window, default=(1280, 800), help="WIDTHxHEIGHT (default 1280x800)"
    )
    parser.add_argument(
        "--hold-crates",
        action="store_true",
        help="crates the scene pushes on a script wait for you instead",
    )
    parser.add_argument(
        "--start",
        choices=("walk", "standing"),
        default="walk",
        help="start the agent in a walking (default) or standing clip of the graph",
    )
    parser.add_argument(
        "--replan-every",
        type=_seconds,
        default=0.5,
        help="planner period in seconds (default 0.5; user moves replan at once)",
    )
    parser.add_argument(
        "--inertialize",
        action="store_true",
        help="the skeleton cuts to each transition's target with the offset decayed by a "
        "critically damped spring (0.1 s half-life) instead of the graph's stored blend",
    )


def _use_x_window() -> None:
    """VTK's X window instead of the EGL one pipeline.plots selects for off-screen pictures."""
    if sys.platform.startswith("linux"):
        if not os.environ.get("DISPLAY"):
            raise ConfigError(
                "no display for the window (DISPLAY is not set): run with --offscreen, or "
                'under a virtual display: xvfb-run -s "-screen 0 1280x800x24" pipeline play ...'
            )
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkXOpenGLRenderWindow"
    elif os.environ.get("VTK_DEFAULT_OPENGL_WINDOW") == "vtkEGLRenderWindow":
        del os.environ["VTK_DEFAULT_OPENGL_WINDOW"]


def _check_outputs(args, frames: int | None) -> Path | None:
    """The movie path, checked before anything is played: a .mp4 or .gif name where a file can
    be created (missing folders are made, as for every output; pipeline.outputs); and the PNG
    frames' folder, with the names of the frames it holds already that the session would
    overwrite (`frames` of them played; None: as many as the window is kept open)."""
    from pipeline.plots.live import movie_format

    inputs = [args.controller, args.graph, args.script]
    movie = None
    if args.record is not None:
        try:
            movie = movie_format(args.record)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        if movie.is_dir():
            raise ConfigError(f"{movie}: is a folder, not a movie file name")
        output_file(movie, inputs=inputs)
    if args.frames_dir is not None and args.frames_dir.exists() and not args.frames_dir.is_dir():
        raise ConfigError(f"{args.frames_dir}: exists and is not a folder")
    output_files(args.frames_dir, _frames_held(args.frames_dir, args.every, frames), inputs)
    return movie


def _frames_held(folder: Path | None, every: int, frames: int | None) -> list[str]:
    """Names in `folder` of the PNG frames a session would write (frame_NNNNN.png for every
    `every`-th frame below `frames`) that are there already (none: no folder yet)."""
    if folder is None or not folder.is_dir():
        return []
    held = []
    for p in folder.glob("frame_*.png"):
        digits = p.stem[len("frame_") :]
        if (
            digits.isdigit()
            and int(digits) % every == 0
            and (frames is None or int(digits) < frames)
        ):
            held.append(p.name)
    return sorted(held)


def run(args: argparse.Namespace) -> int:
    from control.evaluate.starts import start_node
    from control.learn.controller import Controller
    from control.live.events import load_script
    from control.live.session import LiveSession
    from control.world.scenes import load_scene
    from pipeline.inputs import decision_graph, input_file

    input_file(args.controller, "controller")
    input_file(
        args.graph, "motion graph", " (pass the one the controller was trained on with --graph)"
    )
    if args.script is not None:
        input_file(args.script, "script")
    scene = load_scene(args.scene)
    events = load_script(args.script) if args.script is not None else []
    movie = _check_outputs(args, (args.frames or scene.frames) if args.offscreen else args.frames)
    sim = decision_graph(args.graph)
    controller = Controller.load(args.controller, graph=sim)
    kinds = ("walk", "standing") if args.start == "walk" else ("standing", "walk")
    session = LiveSession(
        controller,
        sim,
        scene,
        replan_every=args.replan_every,
        hold_crates=args.hold_crates,
        node=start_node(sim, kinds),
        inertial=args.inertialize,
    )
    try:
        session.schedule(events)
    except ConfigError as exc:
        raise ConfigError(f"{args.script}: {exc}") from None
    frame_ms, out = _play(args, session, scene, movie)
    _report(session, frame_ms, out)
    return 0


def _play(args, session, scene, movie):
    """Play the session off-screen or in the window: (frame times in ms, written files)."""
    import numpy as np

    if args.offscreen:
        from pipeline.plots.live import run_offscreen
        from pipeline.progress import bar

        n = args.frames or scene.frames
        with bar(total=n, desc="play", unit="frame") as b:
            out = run_offscreen(
                session,
                n,
                frames_dir=args.frames_dir,
                record=movie,
                every=args.every,
                window=args.window,
                progress=lambda _k: b.update(1),
            )
        frame_ms = out["frame_ms"]
    else:
        _use_x_window()
        from pipeline.plots.live import run_window

        view = run_window(
            session,
            window=args.window,
            record=movie,
            frames_dir=args.frames_dir,
            every=args.every,
            max_frames=args.frames,
        )
        frame_ms = np.array(view.frame_ms)
        frames = sorted(args.frames_dir.glob("frame_*.png")) if args.frames_dir else []
        out = {"frames": frames, "movie": movie if movie is not None and movie.exists() else None}
    return frame_ms, out


def _report(session, frame_ms, out) -> None:
    import numpy as np
    import pandas as pd

    s = session.summary()
    ft = frame_ms if len(frame_ms) else np.zeros(1)
    row = {
        "scene": session.scene.name,
        "frames": s["frames"],
        "collision_frames": s["collision_frames"],
        "seen_frames": s["seen_frames"],
        "reached_at_s": np.nan if s["reached_at"] is None else round(s["reached_at"], 2),
        "decisions": s["decisions"],
        "replans": s["replans"],
        "frame_ms_median": round(float(np.median(ft)), 2),
        "frame_ms_p95": round(float(np.percentile(ft, 95)), 2),
        "decision_ms_median": round(s["decide_ms_median"], 3),
        "events": len(session.fired),
    }
    print(pd.DataFrame([row]).to_string(index=False))
    if out.get("frames"):  # the files on stderr, as every command lists them
        first, last = Path(out["frames"][0]), Path(out["frames"][-1])
        print(f"wrote {len(out['frames'])} frames: {first} ... {last.name}", file=sys.stderr)
    if out.get("movie"):
        print(f"wrote {out['movie']}", file=sys.stderr)
