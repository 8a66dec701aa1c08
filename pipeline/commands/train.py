"""`pipeline train graph.npz -o controller.npz`: learn a controller (section 5) on Dask."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from control.agent.layout import MODES, TRAINING_SPEC
from control.learn.checkpoints import CHECKPOINT_KIND
from control.learn.controller import Controller
from control.learn.runner import train
from control.learn.settings import BUDGETS, TrainSettings
from mocap.artifacts import stored_kind
from mocap.errors import ConfigError
from pipeline.argtypes import check_workers, count, positive_int, seed
from pipeline.inputs import decision_graph
from pipeline.outputs import output_file, same_file
from pipeline.progress import TrainingBar

HELP = "learn a controller by sampling control parameters for random sample states (Dask)"
EXAMPLE = (
    "pipeline train graph.npz -o controller.npz --budget default --workers 2 --seed 0\n"
    "  pipeline train graph.npz -o ignore-obstacles.npz --state no-obstacles\n"
    "  pipeline train graph.npz -o controller.npz --resume      (after an interruption)"
)

NOTES = (
    "progress (at a terminal): a bar of sample states done; 'score' is the discounted reward\n"
    "sum (Eq. 1) of the rollout of a state's best alpha, far below 0 when that rollout is seen\n"
    "or touches a crate (-1000 a frame): the best over the states so far, and that of the state\n"
    "just done. The summary's 'mean best score' is its mean over the states."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "graph",
        nargs="?",
        type=Path,
        default=Path("graph.npz"),
        help="motion graph artifact from `pipeline build-graph` (default graph.npz)",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("controller.npz"),
        help="controller artifact to write (default controller.npz)",
    )
    parser.add_argument(
        "--budget",
        choices=sorted(BUDGETS),
        default="default",
        help="sampling budget, times for the 154-clip Bandai graph on 2 cores (longer when other "
        "jobs share them; docs/benchmarks.md): paper = 750 states x 3000 alphas (5-8 min), "
        "default = 150 x 600 (about 25 s; 1-4 min on shared cores), small = 12 x 64 (smoke test)",
    )
    parser.add_argument(
        "--states",
        type=positive_int,
        default=None,
        help="number of sample states (overrides the budget's)",
    )
    parser.add_argument(
        "--alphas",
        type=positive_int,
        default=None,
        help="random control parameter sets per state (overrides the budget's)",
    )
    parser.add_argument(
        "--state",
        choices=MODES,
        default="full",
        help="state layout: full, or the paper's reduced no-obstacles / no-enemies",
    )
    parser.add_argument(
        "--workers",
        type=count,
        default=None,
        help="Dask LocalCluster workers (default: one per core; 0 = no Dask)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler, e.g. tcp://host:8786",
    )
    parser.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        help="checkpoint file (default: OUTPUT with .ckpt.npz)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue from the checkpoint, skipping finished states",
    )


def settings_from_args(args: argparse.Namespace) -> TrainSettings:
    budget = BUDGETS[args.budget]
    if args.states is not None:
        budget = replace(budget, states=args.states)
    if args.alphas is not None:
        budget = replace(budget, alphas=args.alphas)
    return TrainSettings(budget=budget, spec=TRAINING_SPEC.with_mode(args.state), seed=args.seed)


def run(args: argparse.Namespace) -> int:
    if args.output.suffix != ".npz":
        raise ConfigError(f"{args.output}: the controller artifact must be a .npz file")
    if args.scheduler is None:  # a scheduler's workers are its own; --workers is then unused
        check_workers(args.workers, "for more, start a Dask cluster and give --scheduler ADDRESS")
    checkpoint = args.checkpoint or args.output.with_suffix(".ckpt.npz")
    output_file(args.output, inputs=[args.graph])
    output_file(checkpoint, ".npz", inputs=[args.graph])
    if same_file(checkpoint, args.output):  # the controller would replace the checkpoint
        raise ConfigError(f"--checkpoint {checkpoint}: is the -o file too: give another name")
    if checkpoint.exists():  # rewritten after the first state: only ever over a checkpoint
        kind = stored_kind(checkpoint)
        if kind != CHECKPOINT_KIND:
            what = f"a {kind} artifact" if kind else "not a skulk artifact"
            raise ConfigError(
                f"{checkpoint}: exists and is not a training checkpoint ({what}): give another "
                "--checkpoint"
            )
    elif args.resume:
        print(
            f"pipeline train: no checkpoint at {checkpoint}: training starts from the beginning",
            file=sys.stderr,
        )
    settings = settings_from_args(args)
    sim = decision_graph(args.graph)
    n = settings.budget.states
    t = time.perf_counter()
    with TrainingBar(n, f"train {settings.spec.mode}") as progress:
        result = train(
            sim,
            settings,
            workers=args.workers,
            scheduler=args.scheduler,
            checkpoint=checkpoint,
            resume=args.resume,
            progress=progress,
        )
    ctl = Controller.from_training(result)
    ctl.save(args.output)
    # The checkpoint is for resuming an interrupted run: once the controller is saved it is done.
    checkpoint.unlink(missing_ok=True)
    print(
        f"wrote {args.output}: {args.state} controller, {n} sample states x "
        f"{settings.budget.alphas} alphas, mean best score {result.scores.mean():.1f}, "
        f"{time.perf_counter() - t:.1f} s"
    )
    return 0
