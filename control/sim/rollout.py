"""Rollouts: a Simulation run for n frames with a chooser at branch points, scored per agent.

    sim = SimGraph.from_graph(load_graph("graph.npz"))
    out = rollout(sim, world, spec, AlphaChooser(alphas, temperature=0.05, rng=rng),
                  target=(10, 0), root=(0, 0, 0), node=start_node, n_agents=3000, n_frames=120)
    out.score   # (A,) sum_j gamma^j r_j (Eq. 1, discounted as in section 5)

Grouped rollouts (`grouped_run`, the default of `rollout` for one start and an AlphaChooser):
agents that have made the same choices so far are at the same place with the same memory and
waypoint, so the simulation holds one entry per group and does every world query (planner,
sight, reward, prediction) once per group; only Eq. 2 and the choice are per agent, and a group
splits when its agents choose differently. With common random numbers most of a sample state's
3000 rollouts share a few hundred groups, which is where the training speed comes from. The
result equals the agent-by-agent batch exactly (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocap.errors import ConfigError

from ..agent.layout import StateSpec
from ..world.reward import RewardWeights
from .choice import AlphaChooser, Chooser
from .episode import play
from .simgraph import SimGraph
from .simulation import Simulation


@dataclass
class RolloutResult:
    """Per agent (A,): score = sum_j gamma^j r_j, reward_sum (undiscounted), frames in collision,
    frames seen, distance_sum (m summed over frames), decisions taken at branch points.
    With record=True: roots (T + 1, A, 3), frames (T, A) store frames played, rewards (T, A),
    waypoints (T, A, 2)."""

    score: np.ndarray
    reward_sum: np.ndarray
    intersect_frames: np.ndarray
    seen_frames: np.ndarray
    distance_sum: np.ndarray
    decisions: np.ndarray
    n_frames: int
    roots: np.ndarray | None = None
    frames: np.ndarray | None = None
    rewards: np.ndarray | None = None
    waypoints: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def mean_reward(self) -> np.ndarray:
        """(A,) average reward per frame."""
        return self.reward_sum / max(self.n_frames, 1)


class _Tally:
    """Per-agent sums of a rollout (and, with record, its per-frame log). `rows` maps the A
    agents to the simulation's entries: all of them in `run`, their groups in `grouped_run`."""

    def __init__(self, n_agents: int, n_frames: int, gamma: float, record: bool):
        a = n_agents
        self.n_frames, self.gamma, self.disc = n_frames, gamma, 1.0
        self.score, self.total, self.dist = np.zeros(a), np.zeros(a), np.zeros(a)
        self.hit = np.zeros(a, dtype=np.int64)
        self.seen = np.zeros(a, dtype=np.int64)
        self.decisions = np.zeros(a, dtype=np.int64)
        self.rec = (
            dict(
                roots=np.empty((n_frames + 1, a, 3)),
                frames=np.empty((n_frames, a), dtype=np.int64),
                rewards=np.empty((n_frames, a)),
                waypoints=np.empty((n_frames, a, 2)),
            )
            if record
            else {}
        )

    def before(self, j: int, sim: Simulation, rows) -> None:
        """Log frame j's roots, frames and waypoints (record only), before it is played."""
        if self.rec:
            self.rec["roots"][j] = sim.root[rows]
            self.rec["frames"][j] = sim.frame[rows]
            self.rec["waypoints"][j] = sim.waypoints[rows]

    def add(self, j: int, r: np.ndarray, terms, rows) -> None:
        """Count frame j's reward r (entries,) and its terms."""
        self.score += self.disc * r[rows]
        self.disc *= self.gamma
        self.total += r[rows]
        self.hit += terms.intersect[rows]
        self.seen += terms.seen[rows]
        self.dist += terms.distance[rows]
        if self.rec:
            self.rec["rewards"][j] = r[rows]

    def result(self, sim: Simulation, rows) -> RolloutResult:
        if self.rec:
            self.rec["roots"][self.n_frames] = sim.root[rows]
        return RolloutResult(
            self.score,
            self.total,
            self.hit,
            self.seen,
            self.dist,
            self.decisions,
            self.n_frames,
            **self.rec,
        )


def run(sim: Simulation, chooser: Chooser, n_frames: int, gamma: float = 1.0, record: bool = False):
    """Run a Simulation n_frames frames with a chooser at branch points; returns a RolloutResult."""
    tally = _Tally(sim.n_agents, n_frames, gamma, record)
    every = slice(None)

    def decide(idx: np.ndarray) -> None:
        sim.choose(idx, chooser(sim, sim.alternatives(idx)))
        tally.decisions[idx] += 1

    play(
        sim,
        n_frames,
        decide,
        lambda j: tally.before(j, sim, every),
        lambda j, r, terms: tally.add(j, r, terms, every),
    )
    return tally.result(sim, every)


class _Count:
    """What an AlphaChooser needs to know of the simulation in a grouped rollout."""

    def __init__(self, n_agents: int):
        self.n_agents = n_agents


def grouped_run(
    sim: Simulation,
    chooser: AlphaChooser,
    n_agents: int,
    n_frames: int,
    gamma: float = 1.0,
    record: bool = False,
) -> RolloutResult:
    """`run` for n_agents agents that all start as the single agent of `sim` (one place, one
    node), each with its own alphas in `chooser`: the simulation holds one entry per *group* of
    agents that have made the same choices so far (same place, memory, waypoint), so world
    queries (sight, reward, planner, prediction) are done once per group; only the choice
    (Eq. 2 with each agent's alpha) is per agent. A group splits when its agents choose
    differently. Results equal `run` over the n_agents agents exactly (same random draws)."""
    if sim.n_agents != 1:
        raise ConfigError("grouped_run starts from one simulated agent (one start for all)")
    a = int(n_agents)
    group = np.zeros(a, dtype=np.int64)
    proxy = _Count(a)
    k_max = sim.sim.max_alternatives
    tally = _Tally(a, n_frames, gamma, record)

    def decide(widx: np.ndarray) -> None:
        alts = sim.alternatives(widx)
        row_of = np.full(sim.n_agents, -1, dtype=np.int64)
        row_of[widx] = np.arange(len(widx))
        rows_all = row_of[group]
        agents = np.flatnonzero(rows_all >= 0)
        rows = rows_all[agents]
        sub = alts.rows(agents, rows)
        k = np.asarray(chooser(proxy, sub), dtype=np.int64)
        tally.decisions[agents] += 1
        # Split: one group per distinct (group, choice); the first keeps the group's id.
        key = group[agents] * k_max + k
        uk, inv = np.unique(key, return_inverse=True)
        pg, pk = uk // k_max, uk % k_max
        first = np.r_[True, pg[1:] != pg[:-1]]
        ids = pg.copy()
        if not first.all():
            ids[~first] = sim._split(pg[~first])
        group[agents] = ids[inv.reshape(-1)]
        sim._take(ids, pk)

    play(
        sim,
        n_frames,
        decide,
        lambda j: tally.before(j, sim, group),
        lambda j, r, terms: tally.add(j, r, terms, group),
    )
    out = tally.result(sim, group)
    out.extra["groups"] = sim.n_agents
    return out


def rollout(
    sim: SimGraph,
    world,
    spec: StateSpec,
    chooser: Chooser,
    *,
    target,
    root,
    node,
    n_frames: int,
    n_agents: int | None = None,
    t0: float = 0.0,
    gamma: float = 1.0,
    weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen, immutable)
    replan_every: float = 0.5,
    record: bool = False,
    grouped: bool | None = None,
) -> RolloutResult:
    """A batch of agents from one start, n_frames in lock step: see Simulation and run.

    grouped (default: when every agent starts at one root and node and the chooser is an
    AlphaChooser): simulate groups of agents that chose alike once (`grouped_run`), same result.
    """
    root = np.asarray(root, dtype=float)
    node = np.asarray(node, dtype=np.int64)
    one_start = root.ndim == 1 and node.ndim == 0
    if grouped is None:
        grouped = one_start and isinstance(chooser, AlphaChooser) and n_agents is not None
    if grouped:
        if not one_start:
            raise ConfigError("a grouped rollout needs one start root and node for every agent")
        s = Simulation(sim, world, spec, target, root, node, 1, t0, weights, replan_every)
        return grouped_run(s, chooser, int(n_agents), n_frames, gamma, record)
    s = Simulation(sim, world, spec, target, root, node, n_agents, t0, weights, replan_every)
    return run(s, chooser, n_frames, gamma, record)
