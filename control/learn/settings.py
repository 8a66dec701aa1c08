"""What a training run depends on: the sampling budget, the alpha prior, `TrainSettings`.

    settings = TrainSettings(budget=BUDGETS["small"], seed=3)  # saved in checkpoint and controller
    alphas = settings.prior.sample(rng, n, settings.spec)      # (n, D + 1)

Units of alpha (Eq. 2): alpha_n = -1 per meter of waypoint distance, every other weight in meters
of detour. Budgets (`BUDGETS`): paper = 25 scenarios x 30 configurations x 3000 alphas x 4 s;
default = 150 states (30 scenarios x 5) x 600 alphas; small = 12 x 64 (smoke tests); `states` need
not be a multiple of `configurations` (the last scenario gets fewer). The reasons for the
defaults: docs/design-notes.md.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from mocap.errors import ConfigError

from ..agent.layout import CONTINUATIONS, MODES, StateSpec
from ..world.reward import RewardWeights
from ..world.scenario import ScenarioSpec

# control.agent.layout's log-polar rings (0.5, 1, 2, 4 m) plus an inner ring 0-0.5 m: its bins (0.25
# m from the root) fall inside a crate the agent is predicted to touch, so a predicted collision
# shows in s_{t+1} (without it, bins start 0.75 m out and Eq. 2 cannot see one).
RING_EDGES = (0.0, 0.5, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class Budget:
    """Sampling budget: sample states, `configurations` of them per random scenario, alphas per
    state, seconds of each rollout."""

    states: int
    configurations: int
    alphas: int
    rollout: float = 4.0

    @property
    def scenarios(self) -> int:
        return -(-self.states // self.configurations)


BUDGETS = {
    "paper": Budget(25 * 30, 30, 3000),
    "default": Budget(150, 5, 600),
    "small": Budget(12, 2, 64),
}


@dataclass(frozen=True)
class AlphaPrior:
    """Distribution of random control parameters (docs/design-notes.md), uniform in ranges:
    alpha_n ~ U(distance), each bin weight ~ U(bins), the enemy-bit weight ~ U(enemy), the
    standing-bit weight ~ U(standing), the patience weight ~ U(patience)."""

    distance: tuple[float, float] = (-1.0, -1.0)
    bins: tuple[float, float] = (-3.0, 1.0)
    enemy: tuple[float, float] = (-16.0, 0.0)
    standing: tuple[float, float] = (-2.0, 1.0)
    patience: tuple[float, float] = (0.0, 8.0)
    contact: tuple[float, float] = (-16.0, 0.0)

    def sample(self, rng: np.random.Generator, n: int, spec: StateSpec) -> np.ndarray:
        """(n, D + 1) alphas for states laid out by `spec`."""
        cols = []
        if spec.uses_bins:
            cols.append(rng.uniform(self.bins[0], self.bins[1], (n, spec.n_bins)))
        if spec.uses_enemy:
            cols.append(rng.uniform(self.enemy[0], self.enemy[1], (n, 1)))
        if spec.standing:
            cols.append(rng.uniform(self.standing[0], self.standing[1], (n, 1)))
        if spec.has_patience:
            cols.append(rng.uniform(self.patience[0], self.patience[1], (n, 1)))
        if spec.has_contact:
            cols.append(rng.uniform(self.contact[0], self.contact[1], (n, 1)))
        cols.append(rng.uniform(self.distance[0], self.distance[1], (n, 1)))
        return np.concatenate(cols, axis=1)


@dataclass(frozen=True)
class TrainSettings:
    """Everything a training run depends on (saved in the checkpoint and the controller)."""

    budget: Budget = BUDGETS["default"]
    state: str = "full"
    ring_edges: tuple[float, ...] = RING_EDGES
    sectors: int = StateSpec().sectors
    standing: bool = True
    continuations: tuple[str, ...] = CONTINUATIONS
    midway: bool = True
    patience: bool = True
    contact: bool = True
    aware: bool = True
    sight_margin: float = 0.0
    sight_spread: float = 0.2
    prior: AlphaPrior = AlphaPrior()
    temperature: float = 0.05
    elite: int = 30
    common_random: bool = True
    gamma: float = 0.98
    t0_max: float = 4.0
    replan_every: float = 0.5
    weights: RewardWeights = RewardWeights()
    scenario: ScenarioSpec = field(default_factory=ScenarioSpec)
    seed: int = 0

    def __post_init__(self):
        if self.state not in MODES:
            raise ConfigError(f"--state must be one of {', '.join(MODES)}, got {self.state!r}")
        b = self.budget
        if min(b.states, b.configurations, b.alphas) < 1 or not b.rollout > 0:
            raise ConfigError(f"budget needs positive counts and rollout seconds, got {b}")
        if not self.temperature > 0:
            raise ConfigError(f"temperature must be > 0, got {self.temperature}")
        if not 0 < self.gamma <= 1:
            raise ConfigError(f"gamma must be in (0, 1], got {self.gamma}")

    @property
    def spec(self) -> StateSpec:
        return StateSpec(
            self.state,
            self.ring_edges,
            self.sectors,
            self.standing,
            tuple(self.continuations),
            self.midway,
            self.patience,
            self.contact,
            self.aware,
            self.sight_margin,
            self.sight_spread,
        )

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainSettings:
        d = json.loads(text)
        d.setdefault("standing", False)  # settings written before the standing bit existed
        d["continuations"] = tuple(d.get("continuations", ()))  # ... or the continuations
        d.setdefault("midway", False)  # ... or the midway sight test
        d.setdefault("patience", False)  # ... or the patience component
        d.setdefault("contact", False)  # ... or the contact component
        d.setdefault("aware", False)  # ... or aware agents
        d.setdefault("sight_margin", 0.0)  # ... or the sight margin
        d.setdefault("sight_spread", 0.0)  # ... or its spread
        sc = d.pop("scenario")
        return cls(
            budget=Budget(**d.pop("budget")),
            prior=AlphaPrior(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("prior").items()}
            ),
            weights=RewardWeights(**d.pop("weights")),
            scenario=ScenarioSpec(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in sc.items()}
            ),
            ring_edges=tuple(d.pop("ring_edges")),
            **d,
        )
