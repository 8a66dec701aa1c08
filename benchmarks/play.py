"""The live demo's loop off-screen with rendering: frame time against the clip frame time (33 ms).

    /work/venv/bin/python benchmarks/play.py [--graph graph.npz --controller controller.npz]
        [--frames 300] [--window 1280x800] [--scene crate-push] [--no-foot-lock] [--inertialize]

One frame of the loop = the session step (apply user events, planner, state, prediction, alpha,
goodness, choice at a branch point, reward, root motion) + moving every actor (skeleton FK,
crates, enemies' sight, path) + rendering (pyvista / VTK off-screen, EGL). Reported: median and
95th percentile of the wall-clock frame time and of its parts, the share of frames over the 33 ms
budget, the decision time (median / p95 over the frames that decided at a branch point, its
goal being 200 us per agent) and, in a second run, the frame time when every frame is also
read back and written as PNG by the recorder thread. The first `--warmup` frames (VTK compiles its
shaders on the first render: seconds on a software renderer) are left out.

Input: a graph and a controller trained on it; without them the benchmark builds a graph of 18
Bandai Namco walk and turn clips (../shared/mocap/) and trains a controller with 200 sample
states (30 alphas each: the alphas count only costs training, the sample states are what a decision
interpolates over) with `pipeline train`. The session pushes the scene's crate three times onto the
agent's path (block events), so replans after user moves are part of the measured frames.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# Run as a file, this folder comes first on sys.path, and benchmarks/graph.py would shadow the
# `graph` package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

REPO = Path(__file__).resolve().parents[1]
BANDAI = REPO.parent / "shared" / "mocap" / "bandai-namco"
CLIPS = (
    [f"dataset-2_walk_normal_{i:03d}.bvh" for i in range(1, 7)]
    + [f"dataset-2_walk-turn-left_normal_{i:03d}.bvh" for i in range(1, 7)]
    + [f"dataset-2_walk-turn-right_normal_{i:03d}.bvh" for i in range(1, 7)]
)
BUDGET_MS = 1000.0 / 30.0


def make_inputs(folder: Path) -> tuple[Path, Path]:
    """graph.npz and controller.npz in `folder`, built from the shared clips."""
    from graph.build import build_graph
    from graph.io import save_graph
    from mocap.motions import load_folder
    from pipeline.cli import main

    clips_dir = folder / "clips"
    clips_dir.mkdir()
    for name in CLIPS:
        (clips_dir / name).symlink_to(BANDAI / name)
    clips, _ = load_folder(clips_dir)
    gpath = save_graph(folder / "graph.npz", build_graph(clips).graph)
    cpath = folder / "controller.npz"
    args = ["train", str(gpath), "-o", str(cpath), "--states", "200", "--alphas", "30"]
    if main(args + ["--workers", "0"]) != 0:
        raise SystemExit("training failed")
    return gpath, cpath


def session(sim, controller, scene: str, foot_lock: bool = True, inertial: bool = False):
    from control.evaluate.starts import start_node
    from control.live.events import Event
    from control.live.session import LiveSession

    node = start_node(sim, ("walk",))
    s = LiveSession(
        controller, sim, scene, hold_crates=True, node=node, foot_lock=foot_lock, inertial=inertial
    )
    if any(c.name == "pushed" for c in s.world.crates):
        s.schedule([Event(t, "block", crate="pushed", ahead=4.0, duration=0.3) for t in (2, 5, 8)])
    return s


def measure(s, n_frames: int, window, warmup: int, frames_dir: Path | None = None) -> dict:
    """Per-frame wall times (ms) of the loop's parts over n_frames after `warmup` frames."""
    from pipeline.plots.live import LiveView, Recorder

    view = LiveView(s, window=window)
    rec = Recorder(frames_dir, None) if frames_dir is not None else None
    parts = {k: [] for k in ("frame", "sim", "draw", "render", "capture", "cpu")}
    decide = []
    try:
        for k in range(warmup + n_frames):
            c0, t0 = time.process_time(), time.perf_counter()
            r = s.step()
            t1 = time.perf_counter()
            view.update()
            t2 = time.perf_counter()
            view.render()
            t3 = time.perf_counter()
            if rec is not None:
                rec.add(view.image(), frame=k)
            t4 = time.perf_counter()
            if k < warmup:
                continue
            parts["sim"].append(1e3 * (t1 - t0))
            parts["draw"].append(1e3 * (t2 - t1))
            parts["render"].append(1e3 * (t3 - t2))
            parts["capture"].append(1e3 * (t4 - t3))
            parts["frame"].append(1e3 * (t4 - t0))
            parts["cpu"].append(1e3 * (time.process_time() - c0))
            if r.decided:
                decide.append(r.decide_ms)
    finally:
        if rec is not None:
            rec.close()
        view.close()
    out = {k: np.array(v) for k, v in parts.items()}
    out["decide"] = np.array(decide)
    return out


def _row(name: str, a: np.ndarray, budget: bool = False) -> str:
    if len(a) == 0:
        return f"  {name:<26} -"
    med, p95 = np.median(a), np.percentile(a, 95)
    text = f"  {name:<26} median {med:8.3f} ms   p95 {p95:8.3f} ms"
    if budget:
        text += (
            f"   p95 / 33.3 ms = {p95 / BUDGET_MS:4.2f}   over budget {np.mean(a > BUDGET_MS):5.1%}"
        )
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graph", type=Path)
    ap.add_argument("--controller", type=Path)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=15)
    ap.add_argument("--window", default="1280x800")
    ap.add_argument("--scene", default="crate-push")
    ap.add_argument(
        "--no-foot-lock", dest="foot_lock", action="store_false", help="skeleton as played"
    )
    ap.add_argument("--inertialize", action="store_true", help="transitions inertialized")
    args = ap.parse_args()
    window = tuple(int(v) for v in args.window.split("x"))

    from control.learn.controller import Controller
    from control.sim.simgraph import SimGraph
    from graph.io import load_graph

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.graph is None or args.controller is None:
            t = time.perf_counter()
            gpath, cpath = make_inputs(tmp)
            print(
                "inputs: 18-clip Bandai graph and a 200-state controller "
                f"({time.perf_counter() - t:.0f} s)"
            )
        else:
            gpath, cpath = args.graph, args.controller
        g = load_graph(gpath)
        sim = SimGraph.from_graph(g)
        ctl = Controller.load(cpath, graph=sim)
        print(
            f"graph: {g.n_frames} frames, {len(g.branch_nodes)} branch nodes, "
            f"{g.skeleton.n_joints} joints; controller: {len(ctl.states)} sample states, "
            f"D = {ctl.spec.dim}; scene {args.scene}; window {window[0]}x{window[1]}; "
            f"feet {'locked' if args.foot_lock else 'as played'}"
            f"{', transitions inertialized' if args.inertialize else ''}; "
            f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
        )
        live = session(sim, ctl, args.scene, args.foot_lock, args.inertialize)
        plain = measure(live, args.frames, window, args.warmup)
        print(f"\nloop off-screen with rendering, {args.frames} frames (goal: frame p95 < 33 ms)")
        print(_row("frame (step+draw+render)", plain["frame"], budget=True))
        print(_row("  session step", plain["sim"]))
        print(_row("  moving the actors", plain["draw"]))
        print(_row("  render", plain["render"]))
        print(_row("  process CPU per frame", plain["cpu"]))
        print(_row(f"decision ({len(plain['decide'])} of them)", plain["decide"]))
        d = plain["decide"]
        if len(d):
            print(
                f"  decision median {np.median(d) * 1e3:.0f} us = {np.median(d) * 1e3 / 200:4.2f}"
                " x the 200 us goal of a decision (a decision between renders, caches cold: "
                "benchmarks/runtime.py times the warm cost against the goal)"
            )
        frames_dir = tmp / "frames"
        live = session(sim, ctl, args.scene, args.foot_lock, args.inertialize)
        cap = measure(live, args.frames, window, args.warmup, frames_dir)
        print("\nthe same, every frame read back and written as PNG (recorder thread)")
        print(_row("frame (+ read-back)", cap["frame"], budget=True))
        print(_row("  read-back + queue", cap["capture"]))


if __name__ == "__main__":
    main()
