"""`pipeline evaluate controller.npz [more ...] --scene hide --frames 2000`: greedy runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from control.evaluate.runs import compare
from control.evaluate.tables import markdown_table, run_counts
from control.learn.controller import Controller
from control.sim.simgraph import SimGraph
from control.world.scenes import list_scenes, load_scene
from graph.quality import quality_row
from pipeline.argtypes import frame_count, positive_int, seed
from pipeline.commands.common import BASELINES, add_out_dir, baseline
from pipeline.inputs import decision_graph, input_file, start_nodes_of
from pipeline.outputs import output_files, output_folder, safe_name, write_csv, write_text
from pipeline.progress import bar, wrap

HELP = "run controllers greedily in a scene; table of average reward per frame and its parts"
EXAMPLE = (
    "pipeline evaluate full.npz no-enemies.npz greedy-path --graph graph.npz --scene hide "
    "--frames 2000 --out-dir eval/ --bvh --plot --animate"
)
TABLE_COLUMNS = [
    "controller",
    "mean_reward",
    "reward_collision",
    "reward_seen",
    "reward_distance",
    "collision_frames",
    "seen_frames",
    "mean_waypoint_distance",
    "arrival_frame",
    "decisions",
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "controllers",
        nargs="+",
        help="controller.npz artifacts from `pipeline train`, or the baselines "
        "greedy-path (distance term only), random (a random walk) and prior-mean (alpha = the "
        "training prior's mean in every state: what training adds)",
    )
    parser.add_argument(
        "--graph", type=Path, default=Path("graph.npz"), help="the motion graph (default graph.npz)"
    )
    parser.add_argument(
        "--scene",
        default="hide",
        help=f"a shipped scene ({', '.join(list_scenes())}) or a scene .toml file (default hide)",
    )
    parser.add_argument(
        "--frames", type=frame_count, default=None, help="frames to run (default: the scene's own)"
    )
    add_out_dir(
        parser,
        "evaluation",
        "write evaluation.csv / .md and the BVH, pictures and GIFs here (default evaluation/)",
        short=False,
    )
    parser.add_argument(
        "--starts",
        type=positive_int,
        default=1,
        help="run from this many start poses and report the mean (default 1: the default start "
        "node; more: control.evaluate.starts.start_nodes). Motion and pictures show the first",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of the random walk (default 0)")
    parser.add_argument("--bvh", action="store_true", help="write each run's motion as BVH")
    parser.add_argument("--plot", action="store_true", help="Figure-4 picture and pose strips")
    parser.add_argument("--animate", action="store_true", help="a GIF of each run")
    parser.add_argument(
        "--no-foot-lock",
        dest="foot_lock",
        action="store_false",
        help="BVH, pictures and GIFs show the played frames as they are (default: planted feet "
        "locked by IK)",
    )
    parser.add_argument(
        "--inertialize",
        action="store_true",
        help="in the BVH, pictures and GIFs, transitions cut to each transition's target with "
        "the offset decayed by a critically damped spring (0.1 s half-life) instead of the "
        "graph's stored blend",
    )


STARTS_COLUMNS = ["starts", "runs_colliding_1pct", "arrived"]
FRAME_COLUMNS = ["arrival_frame", "collision_frames", "seen_frames", "decisions"]


def whole_frames(table: pd.DataFrame) -> pd.DataFrame:
    """`table` with its frame numbers and counts (FRAME_COLUMNS) as whole numbers for printing
    (1012, not 1012.00; a mean over several starts rounded; "-" for never)."""
    out = table.copy()
    for c in FRAME_COLUMNS:
        if c in out:
            out[c] = [("-" if v != v else f"{v:.0f}") for v in out[c].astype(float)]
    return out


def over_starts(every: pd.DataFrame) -> pd.DataFrame:
    """One row per controller (in order): the mean of each metric over its runs from several
    start nodes; starts, the share of runs in collision 1% of frames or more, arrivals "k/n",
    and the arrival frame averaged over the runs that arrived."""
    rows = []
    for name, grp in every.groupby("controller", sort=False):
        row = grp.mean(numeric_only=True).to_dict()
        row.update(controller=name, scene=grp.scene.iloc[0], starts=len(grp), **run_counts(grp))
        row.pop("start", None)
        rows.append(row)
    out = pd.DataFrame(rows)
    first = ["controller", "scene"]
    return out[first + [c for c in out.columns if c not in first]]


def load_controllers(names: list[str], sim: SimGraph) -> list[Controller]:
    """Controller artifacts (checked against the graph) and baselines by name."""
    out = []
    for name in names:
        if name in BASELINES:
            out.append(baseline(name))
        else:
            input_file(name, "controller", f" (or baseline: {', '.join(BASELINES)})")
            out.append(Controller.load(name, graph=sim))
    return out


def unique_names(names: list[str], controllers: list[Controller]) -> list[str]:
    """Row names: the controller's own name, with the file stem when two would clash, and a
    count when even those do (one file given twice, or a/full.npz and b/full.npz): every row
    and every file written for it must be its own."""
    own = [BASELINES.get(n, c.name) for n, c in zip(names, controllers, strict=True)]
    out = [
        own[i] if own.count(own[i]) == 1 else f"{own[i]} ({Path(n).stem})"
        for i, n in enumerate(names)
    ]
    return [f"{n} {out[:i].count(n) + 1}" if n in out[:i] else n for i, n in enumerate(out)]


def output_names(args: argparse.Namespace, scene: str, stems: list[str]) -> list[str]:
    """The files `run` writes in --out-dir, for the controllers' file name stems."""
    names = ["evaluation.csv", "evaluation.md"]
    if args.starts > 1:
        names.append("evaluation-runs.csv")
    if args.bvh:
        names += [f"{scene}-{s}.bvh" for s in stems]
    if args.plot:
        names += ["trajectories.png", *(f"{scene}-{s}-strip.png" for s in stems)]
    if args.animate:
        names += [f"{scene}-{s}.gif" for s in stems]
    return names


def run(args: argparse.Namespace) -> int:
    output_folder(args.out_dir)
    scene = load_scene(args.scene)
    input_file(args.graph, "motion graph", " (give --graph graph.npz)")
    sim = decision_graph(args.graph)
    nodes = start_nodes_of(sim, args.starts, args.graph)
    ctls = load_controllers(args.controllers, sim)
    names = unique_names(args.controllers, ctls)
    stems = [safe_name(n, "controller") for n in names]
    place = safe_name(scene.name, "scene")  # file names from the scene file: never a path
    inputs = [*args.controllers, args.graph, args.scene]
    output_files(args.out_dir, output_names(args, place, stems), inputs)
    print(f"evaluating {len(ctls)} controller(s) on {scene.name}", file=sys.stderr)
    tables, runs = [], None
    n_frames = scene.frames if args.frames is None else args.frames
    for i, node in enumerate(nodes):
        desc = f"evaluate {scene.name}" + (f" start {i + 1}/{len(nodes)}" if len(nodes) > 1 else "")
        with bar(total=n_frames * len(ctls), desc=desc, unit="frame") as b:
            table, node_runs = compare(
                ctls, sim, scene, n_frames, names=names, node=node, seed=args.seed,
                progress=lambda _j: b.update(),
            )  # fmt: skip
        tables.append(table.assign(start=node))
        runs = runs or node_runs  # motion and pictures: the first start's runs
    every = pd.concat(tables, ignore_index=True)
    table = every if args.starts == 1 else over_starts(every)
    shown = whole_frames(
        table[TABLE_COLUMNS if args.starts == 1 else TABLE_COLUMNS + STARTS_COLUMNS]
    )
    head = f"{scene.name}, {runs[0].n_frames} frames"
    if args.starts > 1:
        head += f", mean over {args.starts} start nodes"
    print(f"scene {head}\n")
    print(markdown_table(shown))
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    written = [write_csv(table, out / "evaluation.csv")]
    if args.starts > 1:
        written.append(write_csv(every, out / "evaluation-runs.csv"))
    quality = None
    if args.bvh:
        from control.evaluate.export import run_clip
        from mocap.writer import write_bvh

        rows = []
        each = list(zip(names, stems, runs, strict=True))
        for name, stem, r in bar(each, desc="BVH", unit="file"):
            clip = run_clip(sim.motion, r, lock=args.foot_lock, inertial=args.inertialize)
            written.append(write_bvh(clip, out / f"{place}-{stem}.bvh"))
            rows.append(
                {"controller": name, **quality_row(sim.motion, clip.positions, clip.rotations)}
            )
        quality = pd.DataFrame(rows)
        print("\nmotion quality of the BVH (slide: planted-foot m/s; jump: largest joint step m)")
        print(markdown_table(quality, digits=4))
    if args.plot:
        from pipeline.plots.evaluation import plot_pose_strip, plot_trajectories

        shown_runs = dict(zip(names, runs, strict=True))
        with bar(total=1 + len(runs), desc="pictures", unit="file") as b:
            written.append(plot_trajectories(scene, shown_runs, out / "trajectories.png"))
            b.update()
            for stem, r in zip(stems, runs, strict=True):
                strip = out / f"{place}-{stem}-strip.png"
                written.append(
                    plot_pose_strip(
                        sim.motion, r, scene, strip, lock=args.foot_lock, inertial=args.inertialize
                    )
                )
                b.update()
    if args.animate:
        from pipeline.plots.evaluation import animate_run

        for stem, r in zip(stems, runs, strict=True):
            gif = out / f"{place}-{stem}.gif"
            written.append(
                animate_run(
                    sim.motion,
                    r,
                    scene,
                    gif,
                    progress=wrap(gif.name, "image"),
                    lock=args.foot_lock,
                    inertial=args.inertialize,
                )
            )
    files = "".join(f"- [{Path(f).name}]({Path(f).name})\n" for f in written)
    md = f"# {head}\n\n" + markdown_table(shown)
    if quality is not None:
        md += "\n\n## Motion quality of the BVH\n\n" + markdown_table(quality, digits=4)
    md += "\n\n## Files\n\n" + files
    written.insert(1, write_text(out / "evaluation.md", md))
    print("", *(f"wrote {f}" for f in written), sep="\n", file=sys.stderr)
    return 0
