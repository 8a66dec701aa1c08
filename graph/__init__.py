"""Motion graphs: pose distances, transitions, blending, pruning, branch annotation, the artifact."""
