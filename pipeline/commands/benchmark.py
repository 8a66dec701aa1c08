"""`pipeline benchmark graph.npz full-s0.npz ... -o OUT`: the held-out generalization benchmark."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from control.evaluate.benchmark import (
    CONTACT_LIMIT,
    benchmark_markdown,
    run_benchmark,
    seed_groups,
    start_matrix,
    success_matrix,
    summarize_benchmark,
    worst_runs,
)
from control.evaluate.heldout_scenarios import KIND_NAMES, TIME_LIMIT, heldout_scenarios
from control.evaluate.tables import markdown_table
from control.learn.controller import Controller
from control.learn.settings import TrainSettings
from mocap.errors import ConfigError
from pipeline.argtypes import check_range, positive_int, seed_base
from pipeline.commands.common import add_out_dir, baselines
from pipeline.inputs import decision_graph, input_file
from pipeline.outputs import output_files, write_csv, write_text
from pipeline.progress import bar

HELP = (
    "held-out benchmark: controllers and baselines on seeded scenarios of seven kinds "
    "(sentry, watcher, patrol, corridor, sliders, pushed, mixed); success rates"
)
EXAMPLE = (
    "pipeline benchmark graph.npz full-s0.npz full-s1.npz full-s2.npz -o bench --plot\n"
    "  pipeline benchmark graph.npz -o /tmp/b --per-kind 1 --kinds sentry patrol  (quick)"
)
MAX_TIME_LIMIT = 3600.0  # s: an hour of a run


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", type=Path, help="the motion graph the controllers were trained on")
    parser.add_argument(
        "controllers",
        nargs="*",
        type=Path,
        help="controller.npz artifacts from `pipeline train` (named by file stem; files that "
        "differ only in the training seed are also summarised together)",
    )
    add_out_dir(
        parser,
        "benchmark",
        "where benchmark.md, benchmark-runs.csv and the pictures go (default benchmark/)",
    )
    parser.add_argument(
        "--per-kind",
        type=positive_int,
        default=10,
        help=f"scenarios of each kind (default 10: {10 * len(KIND_NAMES)} scenarios)",
    )
    parser.add_argument(
        "--seed-base",
        type=seed_base,
        default=0,
        help="another set of held-out scenarios (default 0; a number in [0, 2**32))",
    )
    parser.add_argument(
        "--baselines",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also run the prior-mean controller, greedy path following and a random walk "
        "(default: yes)",
    )
    parser.add_argument(
        "--kinds",
        nargs="+",
        choices=KIND_NAMES,
        default=list(KIND_NAMES),
        metavar="KIND",
        help=f"scenario kinds to run (default all: {', '.join(KIND_NAMES)})",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=TIME_LIMIT,
        metavar="S",
        help=f"seconds of every run (default {TIME_LIMIT:g}; the straight way takes at most 9 s)",
    )
    parser.add_argument(
        "--plot", action="store_true", help="a picture of the first controller's worst run per kind"
    )


def _names(paths: list[Path]) -> list[str]:
    """Row names: file stems, numbered where two clash."""
    stems = [p.stem for p in paths]
    return [
        s if stems.count(s) == 1 else f"{s} {stems[:i].count(s) + 1}" for i, s in enumerate(stems)
    ]


def _prior_settings(ctls: list[Controller]) -> tuple[TrainSettings, str]:
    """The training settings the prior-mean controller takes its state layout and prior from:
    the first controller file's, else the defaults; and where they came from."""
    for c in ctls:
        if c.kind == "learned" and c.settings_json not in ("", "{}"):
            try:
                return TrainSettings.from_json(c.settings_json), "the first controller file's"
            except (KeyError, TypeError, ValueError, json.JSONDecodeError):
                continue
    return TrainSettings(), "the default training settings'"


def _picture(kind: str) -> str:
    """The file name of the worst run's picture of `kind`."""
    return f"benchmark-worst-{kind}.png"


def _trained(name: str, ctl: Controller) -> str:
    """One line on how a controller file was made, from the settings saved in it."""
    try:
        s = TrainSettings.from_json(ctl.settings_json)
    except (KeyError, TypeError, ValueError, json.JSONDecodeError):
        return f"{name}: {ctl.kind} controller, {len(ctl.states)} sample states"
    b = s.budget
    return (
        f"{name}: {s.spec.mode} controller, seed {s.seed}, {b.states} sample states x {b.alphas} "
        f"alphas x {b.rollout:g} s"
    )


def run(args: argparse.Namespace) -> int:
    check_range("--time-limit", args.time_limit, 0.0, MAX_TIME_LIMIT, " s")
    if not args.controllers and not args.baselines:
        raise ConfigError("nothing to run: give controller files, or leave the baselines on")
    input_file(args.graph, "motion graph")
    for p in args.controllers:
        input_file(p, "controller")
    kinds = tuple(k for k in KIND_NAMES if k in args.kinds)
    files = ["benchmark-runs.csv", "benchmark.md"]
    if args.plot:
        files += [_picture(k) for k in kinds]
    output_files(args.out_dir, files, inputs=[args.graph, *args.controllers])
    sim = decision_graph(args.graph)
    loaded = [Controller.load(p, graph=sim) for p in args.controllers]
    names = _names(args.controllers)
    ctls = dict(zip(names, loaded, strict=True))
    prior_from = ""
    if args.baselines:
        settings, prior_from = _prior_settings(loaded)
        ctls.update(baselines(settings))
    t0 = time.perf_counter()
    n = args.per_kind * len(kinds)
    with bar(total=n, desc="scenarios", unit="scenario") as b:
        scenarios = heldout_scenarios(
            args.per_kind,
            args.seed_base,
            kinds,
            fps=sim.fps,
            time_limit=args.time_limit,
            progress=lambda _: b.update(),
        )
    t1 = time.perf_counter()
    first = next(iter(ctls))
    with bar(total=n * len(ctls), desc="benchmark", unit="run") as b:
        table, runs = run_benchmark(
            ctls,
            sim,
            scenarios,
            keep=(lambda name, _: args.plot and name == first),
            progress=lambda *_: b.update(),
        )
    t2 = time.perf_counter()
    groups = seed_groups(names, loaded)
    summary = summarize_benchmark(table, groups)
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    written = [write_csv(table, out / "benchmark-runs.csv")]
    trained = [_trained(n, c) for n, c in zip(names, loaded, strict=True)]
    note = _note(args, sim.motion, sim, scenarios, ctls, trained, prior_from, t1 - t0, t2 - t1)
    text = benchmark_markdown(summary, note, start_matrix(table, groups))
    written.insert(0, write_text(out / "benchmark.md", "# Held-out benchmark\n\n" + text))
    if args.plot:
        from pipeline.plots.evaluation import plot_trajectories

        by_name = {sc.scene.name: sc for sc in scenarios}
        worst = worst_runs(table, first)
        for kind, name in bar(worst.items(), total=len(worst), desc="pictures", unit="picture"):
            sc = by_name[name]
            run = runs[(first, name)]
            row = table[(table.controller == first) & (table.scenario == name)].iloc[0]
            verdict = "success" if row.success else "failure"
            written.append(
                plot_trajectories(
                    sc.scene,
                    {first: run},
                    out / _picture(kind),
                    title=f"{name}: {first}'s worst {kind} run ({verdict}; seen "
                    f"{row.seen_frames}, allowed {row.seen_allowed}; contact "
                    f"{row.contact_pct:.1f}%)",
                )
            )
    print(f"held-out benchmark: {len(scenarios)} scenarios, success %\n")
    print(markdown_table(success_matrix(summary), digits=0))
    print("", *(f"wrote {f}" for f in written), sep="\n", file=sys.stderr)
    return 0


def _note(args, graph, sim, scenarios, ctls, trained, prior_from, gen_s, run_s) -> str:
    hidden = sum(sc.route.hidden for sc in scenarios)
    cmd = " ".join(["pipeline benchmark", str(args.graph), *map(str, args.controllers)])
    cmd += f" -o {args.out_dir} --per-kind {args.per_kind}"
    if args.seed_base:
        cmd += f" --seed-base {args.seed_base}"
    if not args.baselines:
        cmd += " --no-baselines"
    if tuple(args.kinds) != KIND_NAMES:
        cmd += " --kinds " + " ".join(args.kinds)
    if args.time_limit != TIME_LIMIT:
        cmd += f" --time-limit {args.time_limit:g}"
    if args.plot:
        cmd += " --plot"
    frames = scenarios[0].scene.frames
    where = f"a route never in sight exists in {hidden} of them (the space-time grid check)"
    if hidden < len(scenarios):
        where += ", the others allow the fewest frames in sight it found"
    lines = [
        f"{len(scenarios)} held-out scenarios ({args.per_kind} per kind, seed base "
        f"{args.seed_base}; control/evaluate/heldout_scenarios.py), {args.time_limit:g} s each "
        f"({frames} frames); {where}. Controllers: {', '.join(ctls)}.",
        "",
        "Success: within 0.5 m of the target by the time limit and staying there to the end, "
        f"touching crates on under {CONTACT_LIMIT:g}% of the frames, seen on no more frames than "
        "allowed. Median time to arrive: over the runs that arrived (s, from the last entry "
        "into the 0.5 m; reached: ever within it). Start pose: the start node is drawn among the "
        "graph's walking and standing branch nodes "
        "(control.evaluate.heldout_scenarios.start_pool). Seed groups: the runs of all seeds "
        "pooled, +- the standard deviation of the seeds' success %.",
    ]
    if trained:
        lines.append("\nController files: " + "; ".join(trained) + ".")
    if "prior mean" in ctls:
        lines.append(
            f"\nPrior mean: alpha = the middle of every range of {prior_from} AlphaPrior, in "
            "every state (control/evaluate/benchmark.py)."
        )
    lines.append(
        f"\nMotion graph `{args.graph.name}`: {graph.n_nodes} nodes, {len(graph.branch_nodes)} "
        f"branch points, {len(graph.clip_names)} clips (checksum {sim.checksum[:12]}). Made by "
        f"`{cmd}` in {gen_s + run_s:.0f} s ({gen_s:.0f} s making the scenarios, {run_s:.0f} s "
        "running)."
    )
    if args.plot:
        first = next(iter(ctls))
        lines.append(
            f"\nPictures: {first}'s worst run of each kind (a failure before a success, then the "
            "lowest reward per frame): "
            + ", ".join(f"`{_picture(k)}`" for k in KIND_NAMES if k in args.kinds)
            + "."
        )
    return "\n".join(lines)
