"""The choice at a branch point: the alternatives' predictions, and choosers that pick one.

    alts = simulation.alternatives(idx)                  # Alternatives of agents idx (m,)
    f = alts.goodness(alpha)                             # (m, K) Eq. 2 with alpha (m, P) or (P,)
    k = AlphaChooser(alphas, 0.05, rng)(simulation, alts)  # (m,) softmax(f / T) choices

A chooser is any callable (simulation, alternatives) -> (m,) index into each agent's alternatives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..agent.value import goodness, greedy_choice, stochastic_choice
from ..world.geometry import discs_hit_boxes

if TYPE_CHECKING:
    from .simulation import Simulation


@dataclass
class Alternatives:
    """The choice facing agents `idx` (m,) at their branch points, K padded alternatives each.

    edges (m, K) edge ids (-1 padding), valid (m, K), ends (m, K, W, 3) roots (x, z, heading) at
    the look-ahead, states (m, K, W, D) predicted states and distances (m, K, W) m from the
    predicted positions to the waypoint, for W = 1 + C ways past each alternative: the annotated
    one, then the spec's C extra continuations; stops (m, K, W) bool: the way ends standing
    (SimGraph.prediction_stops). predicted (m, K, 3), s_next / distance: the annotated one's;
    more_s_next / more_distance: the continuations' (None without them).
    """

    idx: np.ndarray
    edges: np.ndarray
    valid: np.ndarray
    ends: np.ndarray
    states: np.ndarray
    distances: np.ndarray
    stops: np.ndarray | None = None

    @property
    def predicted(self) -> np.ndarray:
        return self.ends[:, :, 0]

    @property
    def s_next(self) -> np.ndarray:
        return self.states[:, :, 0]

    @property
    def distance(self) -> np.ndarray:
        return self.distances[:, :, 0]

    @property
    def more_s_next(self) -> np.ndarray | None:
        return self.states[:, :, 1:] if self.states.shape[2] > 1 else None

    @property
    def more_distance(self) -> np.ndarray | None:
        return self.distances[:, :, 1:] if self.distances.shape[2] > 1 else None

    def goodness(self, alpha: np.ndarray, distances: np.ndarray | None = None) -> np.ndarray:
        """(m, K) Eq. 2 with alpha (m, P) or (P,); with extra continuations, the best f among
        an alternative's ways on (what the choices after it can still make of it). distances
        (m, K, W) m: instead of the waypoint distances (`approach`)."""
        d = self.distances if distances is None else distances
        f = goodness(np.asarray(alpha)[..., None, :], self.states, d)
        return f[..., 0] if f.shape[-1] == 1 else f.max(axis=-1)

    def rows(self, agents: np.ndarray, rows: np.ndarray) -> Alternatives:
        """The alternatives of `rows`, relabelled as agents `agents`."""
        return Alternatives(
            agents,
            self.edges[rows],
            self.valid[rows],
            self.ends[rows],
            self.states[rows],
            self.distances[rows],
            None if self.stops is None else self.stops[rows],
        )


class Chooser(Protocol):
    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        """(m,) index into each agent's alternatives."""


def choose_by_goodness(
    alpha: np.ndarray,
    alts: Alternatives,
    temperature: float | None = None,
    rng: np.random.Generator | None = None,
    distances: np.ndarray | None = None,
) -> np.ndarray:
    """(m,) choice by Eq. 2 with alpha (m, P) or (P,): greedy, or softmax(f / T) with `rng`;
    distances: as for Alternatives.goodness."""
    f = alts.goodness(alpha, distances)
    if temperature is None:
        return greedy_choice(f, alts.valid)
    return stochastic_choice(f, temperature, rng.random(len(alts.idx)), alts.valid)


@dataclass
class AlphaChooser:
    """Eq. 2 with fixed control parameters alphas (A, P) per agent (or (P,) for all).

    temperature None: greedy (run time); else softmax(f / T) with uniforms from `rng` (training).
    common=True draws common random numbers: the uniform of an agent's d-th decision is the same
    for every agent of the batch (table `rng.random(max_decisions)`), so agents with equal alphas
    in equal situations choose alike and score differences between alphas come from the alphas,
    not from luck (variance reduction; each agent's choices are still random draws of softmax).
    """

    alphas: np.ndarray
    temperature: float | None = None
    rng: np.random.Generator | None = None
    common: bool = False
    max_decisions: int = 1024
    _table: np.ndarray | None = field(default=None, repr=False)
    _count: np.ndarray | None = field(default=None, repr=False)

    def _uniforms(self, idx: np.ndarray, n_agents: int) -> np.ndarray:
        if not self.common:
            return self.rng.random(len(idx))
        if self._table is None:
            self._table = self.rng.random(self.max_decisions)
            self._count = np.zeros(n_agents, dtype=np.int64)
        u = self._table[self._count[idx] % self.max_decisions]
        self._count[idx] += 1
        return u

    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        a = np.asarray(self.alphas, dtype=float)
        alpha = a if a.ndim == 1 else a[alts.idx]
        f = alts.goodness(alpha)
        if self.temperature is None:
            return greedy_choice(f, alts.valid)
        u = self._uniforms(alts.idx, sim.n_agents)
        return stochastic_choice(f, self.temperature, u, alts.valid)


@dataclass
class InterpolatedChooser:
    """Eq. 2 with alpha(s_t) from a fitted interpolator (Eq. 3-4): the learned controller."""

    interpolator: object
    temperature: float | None = None
    rng: np.random.Generator | None = None

    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        alpha = self.interpolator.predict(sim.current_state(alts.idx))
        alpha, distances = approach(sim, alts, alpha)
        return choose_by_goodness(alpha, alts, self.temperature, self.rng, distances)


# The final approach (StateSpec.settle): a stop within ARRIVE_RADIUS m of the target arrives; a
# way still walking at the look-ahead is judged where it would stop, BRAKE m on along its heading
# (a Bandai walk stops about 0.9 s, 0.6 m, after the branch point that starts the stop); a way
# that stands farther than ARRIVE_RADIUS from the target, and every way of an alternative that
# stands now, counts STAND_OFF m worse, so an agent that stopped short or facing away walks on
# and comes round again instead of standing for good.
ARRIVE_RADIUS = 0.5
BRAKE = 0.6
STAND_OFF = 3.0
# With the final approach on (StateSpec.settle), away from it an agent that has stood IDLE_FOR
# s with nothing to wait for (no enemy about whose view can move, `Simulation.alerted`) counts
# every alternative that stands on STAND_OFF m worse: every start of a walking graph goes
# forward, so one that stopped facing away from its waypoint otherwise stands for good.
IDLE_FOR = 2.0


def on_final_approach(sim: Simulation, idx: np.ndarray) -> np.ndarray:
    """(m,) bool: agents idx (m,) are on their final approach (StateSpec.settle): their waypoint
    is the target itself, within `settle` m (all False when settle is 0)."""
    spec = sim.spec
    if not spec.settle:
        return np.zeros(len(idx), dtype=bool)
    gap = sim.root[idx, :2] - sim.target
    return (np.hypot(gap[:, 0], gap[:, 1]) <= spec.settle) & np.all(
        sim.waypoints[idx] == sim.target, axis=1
    )


def approach(
    sim: Simulation, alts: Alternatives, alpha: np.ndarray
) -> tuple[np.ndarray, np.ndarray | None]:
    """alpha (m, P) and the distances (m, K, W) of Eq. 2 for `alts` with the final approach's
    rule (StateSpec.settle, in layouts with the standing bit): for agents on their final approach
    (`on_final_approach`), alpha without the bins', standing bit's and patience's weights
    (`settled`), and each way's distance to the target where it leaves the agent standing,
    STAND_OFF m more for a way that stands away from the target and for every way of an
    alternative that stands now (the module's ARRIVE_RADIUS, BRAKE and STAND_OFF), and the
    contact weight's meters more for a way whose disc halfway along touches a crate; for agents
    standing idle away from it (`idle`), STAND_OFF m more for every way of an alternative that
    stands now. Returns (alpha, None) when no agent is on its final approach or idle."""
    on = on_final_approach(sim, alts.idx)
    alpha = settled(sim, alts.idx, alpha, on)
    spec = sim.spec
    stuck = idle(sim, alts.idx, on)
    if not spec.standing or not (on.any() or stuck.any()):
        return alpha, None
    distances = np.array(alts.distances, dtype=float)
    if stuck.any():
        rows = np.flatnonzero(stuck)
        distances[rows] += STAND_OFF * _stops(alts, rows, spec)[..., :1]
    if not on.any():
        return alpha, distances
    gap = sim.root[alts.idx, :2] - sim.target
    away = np.hypot(gap[:, 0], gap[:, 1]) > ARRIVE_RADIUS
    rows = np.flatnonzero(on)
    ends = alts.ends[rows]  # (r, K, W, 3)
    still = _stops(alts, rows, spec)
    to = sim.target - ends[..., :2]
    here = np.hypot(to[..., 0], to[..., 1])
    h = ends[..., 2]
    stop = to - BRAKE * np.stack([np.sin(h), np.cos(h)], axis=-1)
    d = np.where(still, here, np.hypot(stop[..., 0], stop[..., 1]))
    # An alternative that stands (its annotated way) is standing now, whatever its ways do later.
    off = still & (here > ARRIVE_RADIUS) | still[..., :1] & away[rows, None, None]
    d = d + STAND_OFF * off
    if spec.has_contact and sim.snapshot.n_crates:
        # Near the target every way turns tightly; one through a crate can end clear of it: its
        # contact is also tested halfway along (the line to its end, half the look-ahead on).
        half = sim.halfway
        mid = 0.5 * (sim.root[alts.idx[rows], None, None, :2] + ends[..., :2])
        hit = discs_hit_boxes(mid, half.agent_radius, half.crates).any(axis=-1)
        d = d - alpha[rows, spec.contact_index, None, None] * hit
    distances[rows] = d
    return alpha, distances


def _stops(alts: Alternatives, rows: np.ndarray, spec) -> np.ndarray:
    """(r, K, W) bool: each way of the alternatives of `rows` (r,) ends standing
    (Alternatives.stops, or the predicted standing bit where there are none)."""
    if alts.stops is None:
        return alts.states[rows][..., spec.standing_index] > 0
    return alts.stops[rows]


def idle(sim: Simulation, idx: np.ndarray, on: np.ndarray) -> np.ndarray:
    """(m,) bool: agents idx (m,) not on their final approach (`on` (m,)) that have stood for
    IDLE_FOR s or more with no enemy about worth waiting for (`Simulation.alerted`)."""
    if not (IDLE_FOR and sim.spec.standing and sim.spec.settle):
        return np.zeros(len(idx), dtype=bool)
    out = (sim.stood[idx] >= IDLE_FOR * sim.sim.fps) & ~on
    if out.any() and sim.spec.has_patience:
        rows = np.flatnonzero(out)
        out[rows] = ~sim.alerted(idx[rows])
    return out


def settled(
    sim: Simulation, idx: np.ndarray, alpha: np.ndarray, on: np.ndarray | None = None
) -> np.ndarray:
    """alpha (m, P) of agents idx (m,) with the final approach's rule (StateSpec.settle): for
    agents whose waypoint is the target itself, within `settle` m (`on` (m,) bool, default
    `on_final_approach`), the bins', standing bit's and patience's weights are 0. Returns alpha
    itself when no agent is on its final approach."""
    spec = sim.spec
    on = on_final_approach(sim, idx) if on is None else on
    if not on.any():
        return alpha
    cols = list(range(spec.n_bins * spec.uses_bins))
    if spec.standing:
        cols.append(spec.standing_index)
    if spec.has_patience:
        cols.append(spec.patience_index)
    out = np.array(alpha, dtype=float)  # a copy: alpha may be a controller's own array
    out[np.ix_(np.flatnonzero(on), cols)] = 0.0
    return out


@dataclass
class RandomChooser:
    """A random walk over the motion graph: uniform among the alternatives."""

    rng: np.random.Generator

    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        n = alts.valid.sum(axis=1)
        return np.minimum((self.rng.random(len(n)) * n).astype(np.int64), n - 1)
