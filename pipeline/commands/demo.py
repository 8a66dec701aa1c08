"""`pipeline demo [CLIPS_DIR] -o OUT_DIR`: the whole chain in one command, with an index.md.

Ingest the clips (default: the built-in synthetic ones), build the motion graph, train the full
controller (default budget; --quick: a small one), run it and the two baselines (greedy path
following, random walk) on the three shipped scenes, and write every table, picture, animation
and BVH into OUT_DIR with an index.md that shows them.
"""

from __future__ import annotations

import argparse
import fnmatch
import sys
import time
from pathlib import Path

from control.evaluate.runs import compare
from control.evaluate.starts import start_node
from control.evaluate.tables import markdown_table
from control.learn.controller import Controller, greedy_path_following, random_walk
from control.learn.runner import train
from control.learn.settings import BUDGETS, TrainSettings
from control.sim.simgraph import SimGraph
from control.world.scenes import list_scenes, load_scene
from mocap.errors import ConfigError
from pipeline.argtypes import check_workers, seed, workers
from pipeline.commands.build_graph import BUILD_STEPS
from pipeline.commands.common import add_out_dir
from pipeline.commands.distances import add_units_arguments, fps_of, scale_of
from pipeline.commands.evaluate import TABLE_COLUMNS, whole_frames
from pipeline.inputs import with_decisions
from pipeline.outputs import output_folder, safe_name, write_csv, write_text
from pipeline.progress import ThenTimer, TrainingBar, bar, wrap

HELP = "ingest, build the graph, train, evaluate on every scene; pictures and tables + index.md"
EXAMPLE = (
    "pipeline demo -o demo/                      (built-in synthetic clips)\n"
    "  pipeline demo ../shared/mocap/bandai-namco -o demo-bandai/ --workers 2\n"
    "  pipeline demo -o /tmp/demo --quick          (1-2 min: small training, 300-frame runs)"
)
DEFAULT_EXCLUDE: tuple[str, ...] = ()
MAX_GIF_IMAGES = 400  # per animation: a whole 167-s run in about 1.3 MB
# The evaluate command's table without the decision count, which a demo reader does not need.
COLUMNS = [c for c in TABLE_COLUMNS if c != "decisions"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "clips_dir",
        nargs="?",
        metavar="CLIPS_DIR",
        help="folder of BVH clips (default: the built-in synthetic clips, written on first use)",
    )
    add_out_dir(parser, "demo", "output folder (default demo/)")
    add_units_arguments(parser)
    parser.add_argument(
        "--quick",
        action="store_true",
        help="small training budget and 300-frame runs (for tests and a first look)",
    )
    parser.add_argument(
        "--budget", choices=sorted(BUDGETS), default=None, help="training budget (default: default)"
    )
    parser.add_argument(
        "--workers",
        type=workers,
        default=0,
        help="Dask workers for training (default 0: in this process; -1: one per core)",
    )
    parser.add_argument("--seed", type=seed, default=0, help="training seed (default 0)")
    parser.add_argument(
        "--exclude",
        action="append",
        metavar="GLOB",
        default=None,
        help="leave out clips whose name matches (repeatable; default: keep every clip, standing "
        "gestures included: they are where the agent waits)",
    )
    parser.add_argument("--no-animation", action="store_true", help="skip the GIFs (faster)")


def _log(t0: float, msg: str) -> None:
    print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)


def _clips(args, t0):
    from mocap.motions import load_folder
    from mocap.synth import default_clips_dir

    folder = Path(args.clips_dir) if args.clips_dir else default_clips_dir()
    if not folder.exists():
        raise ConfigError(f"{folder}: no such clips folder")
    if folder.is_file() and folder.suffix.lower() != ".bvh":
        raise ConfigError(f"{folder}: expected a folder of BVH clips or one .bvh file")
    clips, skipped = load_folder(
        folder, fps=fps_of(args), scale=scale_of(args), progress=wrap("ingest", "clip")
    )
    patterns = [p for p in (args.exclude if args.exclude is not None else DEFAULT_EXCLUDE) if p]
    kept = [c for c in clips if not any(fnmatch.fnmatch(c.name, p) for p in patterns)]
    if not kept:
        why = f"{len(clips)} read, all excluded by --exclude" if clips else "none readable"
        if skipped:  # the first unreadable file's reason, as ingest reports it
            why += f"; {skipped[0][0]}: {skipped[0][1]}"
            if len(skipped) > 1:
                why += f" (and {len(skipped) - 1} more)"
        raise ConfigError(f"{folder}: no usable clips ({why})")
    _log(
        t0,
        f"ingested {len(kept)} clips from {folder} ({len(clips) - len(kept)} excluded, "
        f"{len(skipped)} unreadable)",
    )
    return folder, kept, skipped, len(clips) - len(kept)


def run(args: argparse.Namespace) -> int:
    from graph.build import build_graph
    from graph.io import save_graph
    from mocap.motions import save_motions

    t0 = time.perf_counter()
    out = args.out_dir
    output_folder(out)
    check_workers(None if args.workers < 0 else args.workers)
    # Read the clips and build the graph first: bad input leaves no output folder behind.
    folder, clips, skipped, excluded = _clips(args, t0)
    try:
        with ThenTimer("distances", "block", BUILD_STEPS) as progress:
            g = build_graph(clips, progress=progress).graph
    except ConfigError as exc:
        raise ConfigError(f"{folder}: {exc}") from None
    with_decisions(g, folder, " (add clips that walk, turn and stop)")
    out.mkdir(parents=True, exist_ok=True)
    art = out / "artifacts"
    art.mkdir(exist_ok=True)
    written = [save_motions(art / "motions.npz", clips), save_graph(art / "graph.npz", g)]
    _log(
        t0,
        f"motion graph: {g.n_nodes} nodes, {g.n_edges} edges, {len(g.branch_nodes)} branch "
        f"points, {g.motion_summary()}",
    )
    sim = SimGraph.from_graph(g)
    budget = BUDGETS[args.budget or ("small" if args.quick else "default")]
    settings = TrainSettings(budget=budget, seed=args.seed)
    workers = None if args.workers < 0 else args.workers
    _log(t0, f"training the full controller ({budget.states} states x {budget.alphas} alphas)")
    with TrainingBar(budget.states, "train full") as progress:
        ctl = Controller.from_training(train(sim, settings, workers=workers, progress=progress))
    written.append(ctl.save(art / "controller.npz"))
    _log(t0, "trained")
    ctls = [ctl, greedy_path_following(), random_walk(seed=args.seed)]
    node = start_node(sim)
    sections, all_rows = [], []
    for name in list_scenes():
        scene = load_scene(name)
        frames = min(scene.frames, 300) if args.quick else scene.frames
        with bar(total=frames * len(ctls), desc=f"evaluate {name}", unit="frame") as b:
            table, runs = compare(
                ctls, sim, scene, frames, node=node, seed=args.seed, progress=lambda _j: b.update()
            )
        all_rows.append(table)
        written.append(write_csv(table, out / f"{name}.csv"))
        files = _pictures(g, scene, runs, out, args)
        written += [out / f for k, f in files.items() if k != "gif_stride"]
        sections.append((scene, frames, table, files))
        _log(t0, f"{name}: evaluated and drawn")
    import pandas as pd

    written.append(write_csv(pd.concat(all_rows), out / "evaluation.csv"))
    index = _write_index(
        out, folder, clips, skipped, excluded, g, ctl, settings, sections, time.perf_counter() - t0
    )
    print(*(f"wrote {f}" for f in [index, *written]), sep="\n", file=sys.stderr)
    _log(t0, f"done: open {out / 'index.md'}")
    print(out / "index.md")
    return 0


def _pictures(g, scene, runs, out: Path, args) -> dict[str, str]:
    """Every picture and motion file of one scene; name -> file name inside `out`."""
    from control.evaluate.export import write_run_bvh
    from pipeline.plots.evaluation import (
        animate_run,
        plot_pose_strip,
        plot_reward_over_time,
        plot_trajectories,
    )

    by_name = {r.controller: r for r in runs}
    full = runs[0]
    n = safe_name(scene.name, "scene")  # file names from the scene file: never a path
    files = {
        "trajectories": f"{n}-trajectories.png",
        "poses": f"{n}-poses.png",
        "reward": f"{n}-reward.png",
        "bvh": f"{n}-full.bvh",
    }
    with bar(total=len(files), desc=f"{n} pictures", unit="file") as b:
        plot_trajectories(scene, by_name, out / files["trajectories"])
        b.update()
        plot_pose_strip(g, full, scene, out / files["poses"])
        b.update()
        title = f"{n}: penalty per frame (-reward, Eq. 1)"
        plot_reward_over_time(by_name, out / files["reward"], title=title)
        b.update()
        write_run_bvh(g, full, out / files["bvh"])
        b.update()
    if not args.no_animation:
        stride = gif_stride(full.n_frames)
        gif = out / f"{n}-full.gif"
        animate_run(g, full, scene, gif, stride=stride, progress=wrap(gif.name, "image"))
        files["gif"] = gif.name
        files["gif_stride"] = stride
    return files


def gif_stride(frames: int) -> int:
    """Every how many run frames the demo's GIF draws one: 6, or more so that a whole run of
    `frames` frames takes at most MAX_GIF_IMAGES pictures."""
    return max(6, -(-int(frames) // MAX_GIF_IMAGES))


def _write_index(out, folder, clips, skipped, excluded, g, ctl, settings, sections, seconds):
    """Write out/index.md, which shows every table, picture, animation and BVH; its path."""
    b = settings.budget
    lines = [
        "# skulk demo",
        "",
        f"Clips: {len(clips)} from `{folder}` ({excluded} excluded by name, {len(skipped)} "
        f"unreadable). Motion graph: {g.n_nodes} nodes, {g.n_edges} edges, "
        f"{len(g.branch_nodes)} branch points, {g.motion_summary()}, "
        f"alternatives predicted {g.lookahead:g} s ahead. "
        f"Full controller: {b.states} sample states x {b.alphas} alphas x {b.rollout:g} s rollouts "
        f"(seed {settings.seed}). Made in {seconds:.0f} s.",
        "",
        "Each scene: the three controllers run greedily from the scene's start (the full "
        "controller, greedy path following with the distance term only, a random walk); "
        "reward per frame is Eq. 1 with w_I = w_F = 1000, w_Y = 1 / m. arrival_frame: first frame "
        "within 0.5 m of the target (- = never).",
        "",
        "Artifacts: `artifacts/motions.npz`, `artifacts/graph.npz`, `artifacts/controller.npz` "
        "(rerun any stage with `pipeline evaluate artifacts/controller.npz --graph "
        "artifacts/graph.npz --scene hide`). All numbers: `evaluation.csv`.",
        "",
    ]
    for scene, frames, table, files in sections:
        lines += [
            f"## {scene.name} ({frames} frames, {frames / scene.fps:.0f} s)",
            "",
            scene.description,
            "",
            markdown_table(whole_frames(table[COLUMNS])),
            "",
            f"![{scene.name} trajectories]({files['trajectories']})",
            "",
            f"Full controller, poses along the path: ![poses]({files['poses']})",
            "",
            f"![reward over time]({files['reward']})",
            "",
        ]
        if "gif" in files:
            k = files["gif_stride"]
            lines += [
                f"Animation of the whole run at real time, every {k}th frame "
                f"({k / scene.fps:.2g} s apart): ![animation]({files['gif']})",
                "",
            ]
        lines += [f"Motion (BVH, opens in Blender): [{files['bvh']}]({files['bvh']})", ""]
    return write_text(out / "index.md", "\n".join(lines))
