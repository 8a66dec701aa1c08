"""What a training run depends on: the sampling budget, the alpha prior, `TrainSettings`.

    settings = TrainSettings(budget=BUDGETS["small"], seed=3)  # saved in checkpoint and controller
    alphas = settings.prior.sample(rng, n, settings.spec)      # (n, D + 1)
    no_enemies = replace(settings, spec=settings.spec.with_mode("no-enemies"))

Units of alpha (Eq. 2): alpha_n = -1 per meter of waypoint distance, every other weight in meters
of detour. Budgets (`BUDGETS`): paper = 25 scenarios x 30 configurations x 3000 alphas x 4 s;
default = 150 states (30 scenarios x 5) x 600 alphas; small = 12 x 64 (smoke tests); `states` need
not be a multiple of `configurations` (the last scenario gets fewer). The reasons for the
defaults: docs/design-notes.md.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from mocap.errors import ConfigError

from ..agent.layout import TRAINING_SPEC, StateSpec
from ..world.reward import RewardWeights
from ..world.scenario import ScenarioSpec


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
    """Everything a training run depends on (saved in the checkpoint and the controller); spec:
    the state layout (default TRAINING_SPEC, control.agent.layout)."""

    budget: Budget = BUDGETS["default"]
    spec: StateSpec = TRAINING_SPEC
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
        if not isinstance(self.spec, StateSpec):
            raise ConfigError(f"settings spec must be a StateSpec, got {type(self.spec).__name__}")
        b = self.budget
        if min(b.states, b.configurations, b.alphas) < 1 or not b.rollout > 0:
            raise ConfigError(f"budget needs positive counts and rollout seconds, got {b}")
        if not self.temperature > 0:
            raise ConfigError(f"temperature must be > 0, got {self.temperature}")
        if not 0 < self.gamma <= 1:
            raise ConfigError(f"gamma must be in (0, 1], got {self.gamma}")

    def to_json(self) -> str:
        """The settings as JSON text, the layout nested as its `StateSpec.to_dict`."""
        d = asdict(self)
        d["spec"] = self.spec.to_dict()
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainSettings:
        """The settings `to_json` wrote; ConfigError for any other text."""
        try:
            d = json.loads(text)
            if not isinstance(d, dict):
                raise ConfigError(f"must be a JSON object, got {type(d).__name__}")
            names = [f.name for f in fields(cls)]
            unknown = sorted(set(d) - set(names))
            missing = [n for n in names if n not in d]
            if unknown or missing:
                raise ConfigError(
                    "; ".join(
                        f"{what} {', '.join(which)}"
                        for what, which in (("unknown", unknown), ("missing", missing))
                        if which
                    )
                )
            parts = {k: d.pop(k) for k in ("budget", "prior", "weights", "scenario", "spec")}
            for k, v in parts.items():
                if not isinstance(v, dict):
                    raise ConfigError(f"{k} must be a JSON object, got {type(v).__name__}")
            return cls(
                budget=Budget(**parts["budget"]),
                spec=StateSpec.from_dict(parts["spec"]),
                prior=AlphaPrior(**_tuples(parts["prior"])),
                weights=RewardWeights(**parts["weights"]),
                scenario=ScenarioSpec(**_tuples(parts["scenario"])),
                **d,
            )
        except (ValueError, TypeError, RecursionError) as exc:  # (ConfigError is a ValueError)
            raise ConfigError(f"training settings: {exc}") from None


def _tuples(d: dict) -> dict:
    """`d` with its lists (JSON's form of tuples) as tuples."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
