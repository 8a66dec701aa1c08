"""`pipeline walk graph.npz --seconds 60 -o walk.bvh`: a random walk through the graph as BVH."""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd

from graph.io import load_graph
from graph.quality import quality_row
from graph.walk import random_walk, walk_clip
from mocap.errors import ConfigError
from pipeline.argtypes import seed
from pipeline.outputs import output_file

HELP = "play a random walk through a motion graph and write it as a BVH file"
EXAMPLE = "pipeline walk graph.npz --seconds 60 -o walk.bvh --seed 1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", metavar="graph.npz", help="graph artifact to read")
    parser.add_argument(
        "-o", "--output", default="walk.bvh", help="BVH file to write (default walk.bvh)"
    )
    parser.add_argument(
        "--seconds", type=float, default=60.0, help="length of the walk (default 60)"
    )
    parser.add_argument("--seed", type=seed, default=0, help="random seed of the walk (default 0)")
    parser.add_argument(
        "--unit",
        choices=("m", "cm"),
        help="length unit of the BVH file (default: m, or cm when the figure is too large to "
        "read back as meters)",
    )
    parser.add_argument(
        "--plot", metavar="PNG", help="picture: the root path from above, poses from the side"
    )
    parser.add_argument(
        "--no-foot-lock",
        dest="foot_lock",
        action="store_false",
        help="write the played frames as they are (default: planted feet locked by IK)",
    )
    parser.add_argument(
        "--inertialize",
        action="store_true",
        help="transitions: cut to each transition's target with the offset decayed by a critically "
        "damped spring (0.1 s half-life) instead of the graph's stored blend",
    )


def run(args) -> int:
    if not (np.isfinite(args.seconds) and 0 < args.seconds <= 24 * 3600):
        raise ConfigError(f"--seconds must be between 0 and 86400, got {args.seconds}")
    output_file(args.output, ".bvh", inputs=[args.graph])
    output_file(args.plot, ".png", inputs=[args.graph])
    g = load_graph(args.graph)
    edges = random_walk(g, args.seconds, args.seed)
    clip = walk_clip(
        g, edges, name=f"walk_seed{args.seed}", lock=args.foot_lock, inertial=args.inertialize
    )
    from mocap.writer import write_bvh

    write_bvh(clip, args.output, unit=args.unit)
    q = quality_row(g, clip.positions, clip.rotations)
    kinds = g.edge_kind[edges]
    row = {
        "seconds": round(clip.n_frames / g.fps, 2),
        "frames": clip.n_frames,
        "edges": len(edges),
        "transitions": int((kinds == 1).sum()),
        **q,
    }
    print(pd.DataFrame([row]).to_string(index=False))
    if args.plot:
        from pipeline.plots.motion import plot_walk

        plot_walk(g, edges, args.plot, inertial=args.inertialize)
        print(f"wrote {args.plot}", file=sys.stderr)
    print(f"wrote {args.output}", file=sys.stderr)
    return 0
