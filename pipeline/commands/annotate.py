"""`pipeline annotate graph.npz -o graph.npz`: recompute the branch-point annotations."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from graph.branches import LOOKAHEAD, MAX_LOOKAHEAD, annotate
from graph.io import load_graph, save_graph
from graph.report import branch_table
from pipeline.argtypes import check_range, positive_int
from pipeline.inputs import input_file
from pipeline.outputs import output_file

HELP = "recompute branch points and where each alternative takes the root after --seconds"
EXAMPLE = "pipeline annotate graph.npz -o graph.npz"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", metavar="graph.npz", help="graph artifact to read")
    parser.add_argument("-o", "--output", help="graph artifact to write (default: overwrite)")
    parser.add_argument(
        "--seconds",
        type=float,
        default=LOOKAHEAD,
        help=f"look-ahead of the annotation (default {LOOKAHEAD:g} s; the paper's is 1 s)",
    )
    parser.add_argument(
        "--rows", type=positive_int, default=12, help="branch alternatives to print"
    )


def run(args) -> int:
    check_range("--seconds", args.seconds, 0.0, MAX_LOOKAHEAD, " s")
    input_file(args.graph, "motion graph")  # before -o: by default the same path
    out = args.output or args.graph
    output_file(out, ".npz")
    g = load_graph(args.graph)
    annotate(g, args.seconds)
    save_graph(out, g)
    table = branch_table(g)
    print(
        f"branch nodes {len(g.branch_nodes)} of {g.n_nodes}, alternatives {len(table)}, "
        f"mean {len(table) / max(len(g.branch_nodes), 1):.2f} per branch node"
    )
    if len(table):
        print(table.head(args.rows).to_string(index=False))
        reach = np.hypot(table.dx_m, table.dz_m)
        print(
            f"\n{args.seconds:g}-second reach (m): min {reach.min():.2f} "
            f"median {np.median(reach):.2f} max {reach.max():.2f}; |heading change| (deg) "
            f"median {np.median(abs(table.dyaw_deg)):.1f} max {abs(table.dyaw_deg).max():.1f}"
        )
    print(f"wrote {out}", file=sys.stderr)
    return 0
