"""Motion graphs: pose distances, transitions, blending, pruning, branch points, the artifact."""
