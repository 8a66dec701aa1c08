"""Tables of evaluation runs: counts over runs and markdown tables of pandas DataFrames."""

from __future__ import annotations

import numpy as np


def run_counts(runs) -> dict:
    """Over the runs (a DataFrame of Run.metrics rows): the share in collision 1% of frames or
    more ("runs_colliding_1pct"), arrivals as "k/n" ("arrived") and the arrival frame averaged
    over the runs that arrived ("arrival_frame", NaN when none did)."""
    arrived = runs.arrival_frame.notna()
    return {
        "runs_colliding_1pct": float((runs.collision_pct >= 1.0).mean()),
        "arrived": f"{int(arrived.sum())}/{len(runs)}",
        "arrival_frame": runs.arrival_frame[arrived].mean() if arrived.any() else float("nan"),
    }


def markdown_table(df, digits: int = 2) -> str:
    """A pandas DataFrame as a GitHub markdown table (floats to `digits` places, NaN as "-")."""

    def cell(v) -> str:
        if isinstance(v, float | np.floating):
            if v != v:
                return "-"
            text = f"{v:.{digits}f}"
            return f"{0.0:.{digits}f}" if float(text) == 0 else text  # no "-0.00"
        return str(v)

    head = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])
