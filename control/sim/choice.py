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

if TYPE_CHECKING:
    from .simulation import Simulation


@dataclass
class Alternatives:
    """The choice facing agents `idx` (m,) at their branch points, K padded alternatives each.

    edges (m, K) edge ids (-1 padding), valid (m, K), predicted (m, K, 3) root at the look-ahead;
    states (m, K, W, D) predicted states and distances (m, K, W) m from the predicted positions to
    the waypoint, for W = 1 + C ways past each alternative: the annotated one, then the spec's C
    extra continuations. s_next / distance: the annotated one's; more_s_next / more_distance:
    the continuations' (None without them).
    """

    idx: np.ndarray
    edges: np.ndarray
    valid: np.ndarray
    predicted: np.ndarray
    states: np.ndarray
    distances: np.ndarray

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

    def goodness(self, alpha: np.ndarray) -> np.ndarray:
        """(m, K) Eq. 2 with alpha (m, P) or (P,); with extra continuations, the best f among
        an alternative's ways on (what the choices after it can still make of it)."""
        f = goodness(np.asarray(alpha)[..., None, :], self.states, self.distances)
        return f[..., 0] if f.shape[-1] == 1 else f.max(axis=-1)

    def rows(self, agents: np.ndarray, rows: np.ndarray) -> Alternatives:
        """The alternatives of `rows`, relabelled as agents `agents`."""
        return Alternatives(
            agents,
            self.edges[rows],
            self.valid[rows],
            self.predicted[rows],
            self.states[rows],
            self.distances[rows],
        )


class Chooser(Protocol):
    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        """(m,) index into each agent's alternatives."""


def choose_by_goodness(
    alpha: np.ndarray,
    alts: Alternatives,
    temperature: float | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """(m,) choice by Eq. 2 with alpha (m, P) or (P,): greedy, or softmax(f / T) with `rng`."""
    f = alts.goodness(alpha)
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
        alpha = settled(sim, alts.idx, self.interpolator.predict(sim.current_state(alts.idx)))
        return choose_by_goodness(alpha, alts, self.temperature, self.rng)


def settled(sim: Simulation, idx: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """alpha (m, P) of agents idx (m,) with the final approach's rule (StateSpec.settle): for
    agents whose waypoint is the target itself, within `settle` m, the bins', standing bit's and
    patience's weights are 0. Returns alpha itself when no agent is on its final approach."""
    spec = sim.spec
    if not spec.settle:
        return alpha
    gap = sim.root[idx, :2] - sim.target
    on = (np.hypot(gap[:, 0], gap[:, 1]) <= spec.settle) & np.all(
        sim.waypoints[idx] == sim.target, axis=1
    )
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
