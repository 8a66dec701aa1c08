"""The sample states of training (section 5): a random scenario and start each, and its rollouts.

    scene, root, node, t0 = make_sample(sim, settings, i)  # root (3,) (x, z, heading) m / rad
    r = train_sample(sim, settings, i)                     # SampleResult: s_0 (D,), alpha (P,)

Sample state i belongs to scenario s = i // configurations (control.world.scenario, seeded); its
start node is a uniform branch node (the paper's skeletal configuration), its start the
scenario's own, a point near a crate or a point an enemy sees (a third each), its heading uniform
and its scenario time uniform in [0, t0_max] s. `alphas` control parameter vectors are drawn, each
held fixed for one rollout of `rollout` s (the budget's) with stochastic choices at branch points
(softmax(f / T), control.agent.value), all in lock step as one batch (control.sim.rollout); a
rollout scores sum_j gamma^j r_j (Eq. 1) and the mean of the `elite` best alphas is kept. Random
numbers come from SeedSequence(seed, spawn_key=(s, ...)) only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..agent.state import current_state
from ..sim.choice import AlphaChooser
from ..sim.rollout import rollout
from ..sim.simgraph import SimGraph
from ..world.geometry import point_box_distance
from ..world.scenario import random_scenario
from ..world.sight import nearest_seen_enemy, seen
from .settings import TrainSettings


@dataclass
class SampleResult:
    """One trained sample state: its index, s_0 (D,), best alpha (P,), best score, mean score
    over all alphas, and how it was made (scenario index, node, start (x, z, heading), t0 s)."""

    index: int
    state: np.ndarray
    alpha: np.ndarray
    score: float
    mean_score: float
    scenario: int
    node: int
    start: np.ndarray
    t0: float


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(key)))


def _start_place(rng, scene, snap, radius: float, half: float) -> np.ndarray:
    """A start point (2,): the scenario's own, near a crate, or in an enemy's sight (1/3 each)."""
    kind = rng.integers(3)
    if kind == 0 or snap.n_crates == 0 and snap.n_enemies == 0:
        return np.asarray(scene.start, dtype=float)
    # Candidates around the scene; keep the ones clear of crates and of the wanted kind.
    cand = rng.uniform(-half, half, (256, 2))
    if snap.n_crates:
        gap = point_box_distance(cand, snap.crates).min(axis=1)
    else:
        gap = np.full(len(cand), np.inf)
    ok = gap > radius + 0.05
    if kind == 1 and snap.n_crates:
        ok &= gap < 2.5
    elif kind == 2 and snap.n_enemies:
        ok &= seen(snap, cand)
    good = np.flatnonzero(ok)
    if len(good) == 0:
        return np.asarray(scene.start, dtype=float)
    return cand[good[rng.integers(len(good))]]


def make_sample(sim: SimGraph, settings: TrainSettings, index: int):
    """The scenario and start of sample state `index`: (scene, start root (3,), node, t0 s)."""
    b = settings.budget
    s, c = divmod(index, b.configurations)
    spec = replace(settings.scenario, fps=sim.fps, frames=int(round(b.rollout * sim.fps)))
    scene = random_scenario(_rng(settings.seed, s, 0), spec)
    rng = _rng(settings.seed, s, 1 + c)
    t0 = float(rng.uniform(0.0, settings.t0_max))
    snap = scene.world.at(t0)
    xy = _start_place(rng, scene, snap, scene.world.agent_radius, 0.5 * spec.size)
    heading = float(rng.uniform(-math.pi, math.pi))
    nodes = sim.branch_nodes if len(sim.branch_nodes) else np.arange(sim.n_nodes)
    node = int(nodes[rng.integers(len(nodes))])
    return scene, np.array([xy[0], xy[1], heading]), node, t0


def train_sample(sim: SimGraph, settings: TrainSettings, index: int) -> SampleResult:
    """Sample state `index`: n_alphas rollouts in lock step, the best alpha kept."""
    b = settings.budget
    spec = settings.spec
    scene, root, node, t0 = make_sample(sim, settings, index)
    snap0 = scene.world.at(t0)
    standing0 = sim.standing_at(np.array([node]))
    # The rollout's first frame remembers the enemy in sight, or knows the nearest (aware).
    memory0 = nearest_seen_enemy(snap0, root[None, :2], aware=spec.aware)
    s0 = current_state(spec, snap0, root[None, :2], root[None, 2], standing0, memory0)[0]
    s, c = divmod(index, b.configurations)
    rng = _rng(settings.seed, s, 1 + c, 1)
    alphas = settings.prior.sample(rng, b.alphas, spec)
    out = rollout(
        sim,
        scene.world,
        spec,
        AlphaChooser(alphas, settings.temperature, rng, settings.common_random),
        target=scene.target,
        root=root,
        node=node,
        n_agents=b.alphas,
        n_frames=int(round(b.rollout * sim.fps)),
        t0=t0,
        gamma=settings.gamma,
        weights=settings.weights,
        replan_every=settings.replan_every,
    )
    order = np.argsort(-out.score, kind="stable")
    best = order[: max(1, min(settings.elite, len(order)))]
    return SampleResult(
        index,
        s0,
        alphas[best].mean(axis=0),
        float(out.score[best[0]]),
        float(out.score.mean()),
        s,
        node,
        root,
        t0,
    )
