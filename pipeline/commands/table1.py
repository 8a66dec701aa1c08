"""`pipeline table1 graph.npz -o docs/results`: the paper's Table 1 and Figure 4, over seeds."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from control.evaluate.table1 import TABLE1_MODES, TABLE1_SCENES, table1, table1_markdown
from control.evaluate.tables import markdown_table
from control.learn.settings import BUDGETS, TrainSettings
from control.world.scenes import load_scene
from mocap.errors import ConfigError
from pipeline.argtypes import check_workers, count, positive_int
from pipeline.commands.common import add_out_dir
from pipeline.inputs import decision_graph, input_file, start_nodes_of
from pipeline.outputs import (
    output_files,
    output_folder,
    safe_name,
    same_file,
    write_csv,
    write_text,
)
from pipeline.progress import TrainingBar, bar

HELP = "train full / no-obstacles / no-enemies controllers over seeds; Table 1 and Figure 4"
EXAMPLE = (
    "pipeline table1 graph.npz -o docs/results --seeds 5 --budget default\n"
    "  pipeline table1 graph.npz -o /tmp/t1 --seeds 1 --budget small --frames-scale 0.1  (quick)"
)


def _scale(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {v}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", type=Path, help="motion graph artifact (graph.npz)")
    add_out_dir(
        parser,
        "docs/results",
        "where table1.md, table1.csv, table1-runs.csv and figure4*.png go (default docs/results)",
    )
    parser.add_argument(
        "--seeds", type=positive_int, default=5, help="training seeds per controller (default 5)"
    )
    parser.add_argument(
        "--budget",
        choices=sorted(BUDGETS),
        default="default",
        help="training budget of every controller (default: default)",
    )
    parser.add_argument("--states", type=positive_int, default=None, help="override: sample states")
    parser.add_argument(
        "--alphas", type=positive_int, default=None, help="override: alphas per state"
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="controllers are kept here as MODE-seedS.npz and reused when their settings and "
        "graph match (default: table1-controllers/ next to the graph)",
    )
    parser.add_argument(
        "--workers",
        type=count,
        default=None,
        help="Dask workers for training (default: one per core; 0 = in this process)",
    )
    parser.add_argument(
        "--starts",
        type=positive_int,
        default=1,
        help="run every controller from this many start poses (default 1: the default start "
        "node; more: start_nodes() adds walking branch nodes spread over the clips)",
    )
    parser.add_argument(
        "--frames-scale",
        type=_scale,
        default=1.0,
        help="run this fraction of the paper's 2000 / 5000 frames (for quick checks; default 1)",
    )


def run(args: argparse.Namespace) -> int:
    check_workers(args.workers)
    input_file(args.graph, "motion graph")
    cache = args.cache_dir or args.graph.resolve().parent / "table1-controllers"
    scenes = tuple((s, max(1, int(round(f * args.frames_scale)))) for s, f in TABLE1_SCENES)
    figures = ["figure4.png" if n == "hide" else f"figure4-{safe_name(n)}.png" for n, _ in scenes]
    results = ["table1-runs.csv", "table1.csv", "table1.md", *figures]
    output_files(args.out_dir, results, inputs=[args.graph])
    output_folder(cache)
    for name in (f"{m}-seed{s}.npz" for m in TABLE1_MODES for s in range(args.seeds)):
        # Reused when its settings match, else replaced (atomically: read-only files are fine).
        kept = cache / name
        if kept.is_dir():
            raise ConfigError(f"{kept}: is a folder, expected a controller file")
        if same_file(kept, args.graph):
            raise ConfigError(f"{kept}: is the motion graph, not a controller: give --cache-dir")
    sim = decision_graph(args.graph)
    start_nodes_of(sim, args.starts, args.graph)  # a shortage named by the flag and the file
    budget = BUDGETS[args.budget]
    if args.states is not None:
        budget = replace(budget, states=args.states)
    if args.alphas is not None:
        budget = replace(budget, alphas=args.alphas)
    settings = TrainSettings(budget=budget)
    t0 = time.perf_counter()

    training = TrainingBar(desc="train")
    frames = []  # the bar of the evaluation running, made at its first frame

    def frame(_j: int) -> None:
        if not frames:
            frames.append(bar(desc="evaluate", unit="frame"))
        frames[0].update()

    def close_bars() -> None:
        training.close()
        while frames:
            frames.pop().close()

    def progress(msg: str) -> None:
        close_bars()  # each step its own bar, under its line
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    try:
        table, summary, runs = table1(
            sim,
            seeds=args.seeds,
            settings=settings,
            cache_dir=cache,
            scenes=scenes,
            workers=args.workers,
            progress=progress,
            starts=args.starts,
            train_progress=training,
            frame_progress=frame,
        )
    finally:
        close_bars()
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    note = _note(summary, args, budget, scenes) + _graph_note(sim, args)
    head = "# Table 1: average reward per frame\n\n"
    written = [
        write_text(out / "table1.md", head + table1_markdown(summary, note)),
        write_csv(summary, out / "table1.csv"),
        write_csv(table, out / "table1-runs.csv"),
    ]
    from pipeline.plots.evaluation import plot_trajectories

    pairs = list(zip(scenes, figures, strict=True))
    for (name, _), figure in bar(pairs, desc="figure 4", unit="picture"):
        scene = load_scene(name)
        shown = {m: runs[(name, m, 0)] for m in TABLE1_MODES}
        written.append(
            plot_trajectories(
                scene,
                shown,
                out / figure,
                title=f"Figure 4 ({name}): full and reduced-state controllers, seed 0",
            )
        )
    print(markdown_table(summary))
    kept = [cache / f"{m}-seed{s}.npz" for m in TABLE1_MODES for s in range(args.seeds)]
    print("", *(f"wrote {f}" for f in written), sep="\n", file=sys.stderr)
    print(f"controllers (trained or reused): {', '.join(str(k) for k in kept)}", file=sys.stderr)
    return 0


def _graph_note(sim, args) -> str:
    cmd = f"pipeline table1 {args.graph} -o {args.out_dir} --seeds {args.seeds}"
    cmd += f" --budget {args.budget}"
    for flag in ("states", "alphas"):
        if getattr(args, flag) is not None:
            cmd += f" --{flag} {getattr(args, flag)}"
    if args.starts != 1:
        cmd += f" --starts {args.starts}"
    if args.frames_scale != 1.0:
        cmd += f" --frames-scale {args.frames_scale:g}"
    graph = sim.motion
    return (
        f"\n\nMotion graph `{args.graph.name}`: {graph.n_nodes} nodes, {graph.n_edges} edges, "
        f"{len(graph.branch_nodes)} branch points, {graph.motion_summary()} "
        f"from {len(graph.clip_names)} clips (checksum {sim.checksum[:12]}). Made by `{cmd}`."
    )


def _note(summary, args, budget, scenes) -> str:
    frames = ", ".join(f"{s} {f} frames" for s, f in scenes)
    over = f"{args.seeds} training seeds"
    if args.starts > 1:
        over += (
            f" x {args.starts} start poses (the default start node and {args.starts - 1} walking "
            "branch nodes spread over the clips: control.evaluate.starts.start_nodes)"
        )
    lines = [
        f"Ours: mean +- standard deviation over {over} (greedy path following is "
        f"deterministic: 1 run{' a start' if args.starts > 1 else ''}; the random walk: one run "
        f"per seed), {frames}, "
        f"training budget `{args.budget}` ({budget.states} sample states x {budget.alphas} "
        f"alphas x {budget.rollout:g} s). Reward weights w_I = w_F = 1000 per frame, w_Y = 1 per "
        "meter (control/world/reward.py); the paper's figures use its own (unpublished) weights "
        "and units, so compare ratios, not values. 'x worse than full' = controller's mean reward "
        "/ full controller's mean reward (the bar: >= 5 for both reduced controllers).",
    ]
    for scene in summary.scene.unique():
        s = summary[summary.scene == scene].set_index("controller")
        ratios = [s.loc[m, "x_worse_than_full"] for m in TABLE1_MODES[1:] if m in s.index]
        ok = all(r >= 5 for r in ratios)
        lines.append(
            f"- {scene}: reduced / full = "
            + ", ".join(f"{r:.1f}x" for r in ratios)
            + (" (meets the 5x bar)" if ok else " (below the 5x bar)")
        )
    return "\n".join(lines)
