"""The held-out benchmark: the success rule, the prior-mean controller, the runs and their summary.

    scenarios = heldout_scenarios(10, fps=sim.fps)            # control.evaluate.heldout_scenarios
    ctls = {"full-s0": full, "prior mean": prior_mean_controller(), ...}
    table, runs = run_benchmark(ctls, sim, scenarios)         # one row per controller x scenario
    summary = summarize_benchmark(table, {"full": ["full-s0", "full-s1"]})
    text = benchmark_markdown(summary)

Success of a run (`outcome`, `success`): the agent arrives within the arrival radius (0.5 m,
control.evaluate.runs.DEFAULT_ARRIVE_RADIUS) of the target within the time limit (the run's length)
and stays within it to the end (a run that touches the radius, drifts out and comes back counts
from its last entry: `settle_frame`), its disc touches a crate on fewer than 1% of the frames, and
it is seen on no more frames than the scenario allows (`HeldoutScenario.seen_allowed`: 0 where a
hidden route exists).

The prior-mean controller (`prior_mean_controller`): the learned kind with one sample state whose
alpha is the mean of every range of the training prior (control.learn.settings.AlphaPrior), so the
interpolator returns it in every state: what a controller knows before training, and what the
trained controllers are measured against.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..learn.controller import Controller
from ..learn.settings import AlphaPrior, TrainSettings
from .heldout_scenarios import KIND_NAMES, HeldoutScenario
from .runs import Run, evaluate
from .tables import markdown_table

CONTACT_LIMIT = 1.0  # % of frames: a successful run touches crates on fewer


def settle_frame(run: Run) -> int | None:
    """The first frame from which the root stays within the arrival radius to the end of the run
    (None when it ends outside)."""
    inside = run.target_distance <= run.arrive_radius
    if len(inside) == 0 or not inside[-1]:
        return None
    out = np.flatnonzero(~inside)
    return int(out[-1] + 1) if len(out) else 0


@dataclass(frozen=True)
class Outcome:
    """The parts of the success rule for one run: arrived (and stayed), arrival_s (s at the
    settle frame, NaN when it did not arrive), contact_pct, seen_frames, seen_allowed; and, not
    part of the rule, reached_s: s of the first frame within the radius (NaN if never)."""

    arrived: bool
    arrival_s: float
    contact_pct: float
    seen_frames: int
    seen_allowed: int
    reached_s: float = math.nan

    @property
    def clean(self) -> bool:
        """Touches crates on fewer than CONTACT_LIMIT % of the frames."""
        return self.contact_pct < CONTACT_LIMIT

    @property
    def unseen(self) -> bool:
        """Seen on no more frames than allowed."""
        return self.seen_frames <= self.seen_allowed

    @property
    def success(self) -> bool:
        return self.arrived and self.clean and self.unseen


def outcome(run: Run, seen_allowed: int) -> Outcome:
    """The success rule's parts of `run` (module docstring) with `seen_allowed` frames in sight."""
    settled, first = settle_frame(run), run.arrival_frame
    return Outcome(
        settled is not None,
        math.nan if settled is None else settled / run.fps,
        run.collision_pct,
        int(run.seen.sum()),
        int(seen_allowed),
        math.nan if first is None else first / run.fps,
    )


def success(run: Run, scenario: HeldoutScenario) -> bool:
    """Whether `run` of `scenario` succeeds (module docstring)."""
    return outcome(run, scenario.seen_allowed).success


class _Middles:
    """Stands in for a numpy Generator: every uniform draw is the middle of its range."""

    def uniform(self, low: float, high: float, size) -> np.ndarray:
        return np.full(size, 0.5 * (low + high))


def prior_means(prior: AlphaPrior, spec) -> np.ndarray:
    """(P,) the mean of `prior` for every component of the state layout `spec`, in the order
    AlphaPrior.sample lays them out."""
    return prior.sample(_Middles(), 1, spec)[0]


def prior_mean_controller(settings: TrainSettings = TrainSettings()) -> Controller:  # noqa: B008
    """A learned-kind controller whose alpha is `prior_means(settings.prior, settings.spec)` in
    every state (one sample state: the interpolator returns its alpha everywhere)."""
    spec = settings.spec
    alpha = prior_means(settings.prior, spec)[None]
    return Controller(
        spec,
        np.zeros((1, spec.dim)),
        alpha,
        np.zeros(1),
        kind="learned",
        settings_json=settings.to_json(),
        seed=settings.seed,
    )


ROW_COLUMNS = [
    "controller",
    "kind",
    "seed",
    "scenario",
    "attempt",
    "start_node",
    "start_kind",
    "success",
    "arrived",
    "arrival_s",
    "reached_s",
    "seen_frames",
    "seen_allowed",
    "contact_pct",
    "reward_per_frame",
    "final_distance_m",
]


def run_benchmark(
    controllers: Mapping[str, Controller],
    sim,
    scenarios: Sequence[HeldoutScenario],
    *,
    keep: Callable[[str, HeldoutScenario], bool] | None = None,
    progress: Callable[[str, HeldoutScenario], None] | None = None,
):
    """Every controller (name -> Controller) run greedily on every scenario from its start node.

    sim: the SimGraph the controllers were trained on. Returns (table, runs): a pandas DataFrame
    with one row per controller x scenario (ROW_COLUMNS; seed: the variant's index within its
    kind; start_kind: the clip kind of the start node), and {(controller, scenario name): Run}
    for the pairs `keep` accepts (default all). progress(name, scenario) is called after each
    run."""
    import pandas as pd

    kinds = sim.node_kind
    rows, runs = [], {}
    for sc in scenarios:
        node = sc.start_node(sim)
        for name, ctl in controllers.items():
            run = evaluate(ctl, sim, sc.scene, node=node, seed=sc.walk_seed, name=name)
            o = outcome(run, sc.seen_allowed)
            rows.append(
                {
                    "controller": name,
                    "kind": sc.kind,
                    "seed": sc.index,
                    "scenario": sc.scene.name,
                    "attempt": sc.attempt,
                    "start_node": node,
                    "start_kind": str(kinds[node]),
                    "success": o.success,
                    "arrived": o.arrived,
                    "arrival_s": o.arrival_s,
                    "reached_s": o.reached_s,
                    "seen_frames": o.seen_frames,
                    "seen_allowed": o.seen_allowed,
                    "contact_pct": o.contact_pct,
                    "reward_per_frame": float(run.reward.mean()),
                    "final_distance_m": float(run.target_distance[-1]),
                }
            )
            if keep is None or keep(name, sc):
                runs[(name, sc.scene.name)] = run
            if progress is not None:
                progress(name, sc)
    return pd.DataFrame(rows, columns=ROW_COLUMNS), runs


def seed_groups(names: Sequence[str], controllers: Sequence[Controller]) -> dict[str, list[str]]:
    """Controllers that differ only in their training seed (same settings otherwise, same graph),
    two or more with different seeds: label -> their names. The label is the names' common
    prefix without a trailing seed marker ("full-s0", "full-s1" -> "full"), else the state mode."""
    import json

    by_key: dict[tuple[str, str], list[int]] = {}
    for i, c in enumerate(controllers):
        if c.kind != "learned":
            continue
        settings = json.loads(c.settings_json)
        settings.pop("seed", None)
        by_key.setdefault((json.dumps(settings, sort_keys=True), c.graph_checksum), []).append(i)
    out = {}
    for members in by_key.values():
        if len({controllers[i].seed for i in members}) < 2:
            continue
        group = [names[i] for i in members]
        label = re.sub(r"[-_ .]*(?:seed|s)?$", "", os.path.commonprefix(group))
        label = label or controllers[members[0]].name
        while label in out or label in names:
            label += "'"
        out[label] = group
    return out


def _stats(rows) -> dict:
    arrived = rows[rows.arrived]
    pct = (lambda col: 100.0 * float(col.mean())) if len(rows) else (lambda col: math.nan)
    return {
        "runs": len(rows),
        "success_pct": pct(rows.success),
        "arrived_pct": pct(rows.arrived),
        "reached_pct": pct(rows.reached_s.notna()),
        "median_arrival_s": float(arrived.arrival_s.median()) if len(arrived) else math.nan,
        "seen_frames": float(rows.seen_frames.mean()),
        "contact_pct": float(rows.contact_pct.mean()),
        "reward_per_frame": float(rows.reward_per_frame.mean()),
    }


def summarize_benchmark(table, groups: Mapping[str, Sequence[str]] | None = None):
    """Per controller, then per group of seeds (`groups`: label -> controller names, shown as
    "label (mean over N seeds)", the runs of all its seeds pooled, success_sd the standard
    deviation of the members' success %), per kind (in KINDS order) and "overall": runs,
    success %, arrived %, median time to arrive s (over the runs that arrived), mean seen frames,
    mean contact %, mean reward per frame; reached %: runs ever within the radius (staying or
    not)."""
    import pandas as pd

    kinds = [k for k in KIND_NAMES if k in set(table.kind)]
    entries = [(n, [n]) for n in table.controller.unique()]
    entries += [(f"{g} (mean over {len(m)} seeds)", list(m)) for g, m in (groups or {}).items()]
    out = []
    for label, members in entries:
        mine = table[table.controller.isin(members)]
        for kind in [*kinds, "overall"]:
            rows = mine if kind == "overall" else mine[mine.kind == kind]
            per = [100.0 * rows[rows.controller == m].success.mean() for m in members]
            sd = float(np.std(per)) if len(members) > 1 else math.nan
            out.append({"controller": label, "kind": kind, **_stats(rows), "success_sd": sd})
    return pd.DataFrame(out)


def success_matrix(summary):
    """Success % with one row per controller and one column per kind, then "overall"."""
    m = summary.pivot(index="controller", columns="kind", values="success_pct")
    cols = [k for k in KIND_NAMES if k in m.columns] + ["overall"]
    m = m.reindex(index=summary.controller.unique(), columns=cols)
    m.columns.name = None
    return m.reset_index()


def start_matrix(table, groups: Mapping[str, Sequence[str]] | None = None):
    """Success % per controller (and seed group) by the clip kind of the start node, and how
    many runs started from each."""
    import pandas as pd

    entries = [(n, [n]) for n in table.controller.unique()]
    entries += [(f"{g} (mean over {len(m)} seeds)", list(m)) for g, m in (groups or {}).items()]
    starts = sorted(set(table.start_kind.fillna("")))
    out = []
    for label, members in entries:
        mine = table[table.controller.isin(members)]
        row = {"controller": label}
        for s in starts:
            rows = mine[mine.start_kind.fillna("") == s]
            row[f"{s or 'unknown'} start ({len(rows) // len(members)} runs)"] = (
                100.0 * float(rows.success.mean()) if len(rows) else math.nan
            )
        out.append(row)
    return pd.DataFrame(out)


def benchmark_markdown(summary, note: str = "", starts=None) -> str:
    """The summary as markdown: success % by kind, by start pose (`starts`, a start_matrix, when
    given), then every figure per kind, then `note`."""
    long = summary.copy()
    long["success_pct"] = [
        f"{p:.0f}" if sd != sd else f"{p:.0f} +- {sd:.0f}"
        for p, sd in zip(long.success_pct, long.success_sd, strict=True)
    ]
    long = long.drop(columns="success_sd")
    return (
        "## Success % by scenario kind\n\n"
        + markdown_table(success_matrix(summary), digits=0)
        + (
            ""
            if starts is None
            else "\n\n## Success % by start pose\n\n" + markdown_table(starts, digits=0)
        )
        + "\n\n## Per kind\n\n"
        + markdown_table(long, digits=2)
        + ("\n\n" + note if note else "")
        + "\n"
    )


def worst_runs(table, controller: str) -> dict[str, str]:
    """Per kind, the scenario of `controller`'s worst run: a failure before a success, then the
    lowest reward per frame."""
    mine = table[table.controller == controller]
    out = {}
    for kind in [k for k in KIND_NAMES if k in set(mine.kind)]:
        rows = mine[mine.kind == kind].sort_values(["success", "reward_per_frame"], kind="stable")
        out[kind] = str(rows.scenario.iloc[0])
    return out
