"""The per-frame reward of Eq. 1, batched over agents: r = -w_I I(p) - w_F F(p) - w_Y ||y - p||.

    terms = reward_terms(snapshot, positions, waypoints)     # I (A,), F (A,), distance (A,) m
    r = reward(snapshot, positions, waypoints, RewardWeights())  # (A,)

I(p) = 1 when the agent's disc (radius `snapshot.agent_radius`, at the root) touches a crate.
F(p) = 1 when some present enemy sees the agent's centre (control.world.sight: range, field of view,
crates block sight). y is the planner's next waypoint.

Default weights. The paper fixes w_Y = 1 and sets w_I, w_F "very large". Its Table 1 gives a full
controller at -215 to -351 per frame and reduced ones at -1,600 to -9,300: the full controller's
value is a plausible mean distance to the waypoint only in centimetres (2-3.5 m), and the reduced
ones then imply w of order 1e4 per penalised frame in that unit, i.e. about 100-200 with distances
in meters. We default to w_I = w_F = 1000: one penalised frame costs as much as a kilometre of
waypoint distance, so with scenes of tens of meters no shortcut ever pays for a collision or a
sighting (the paper's intent), and a reduced controller that is seen or colliding on a fraction q
of the frames scores about -1000 q per frame against a few meters for a clean one.
Both are configurable.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mocap.errors import ConfigError

from .geometry import discs_hit_boxes
from .sight import seen


@dataclass(frozen=True)
class RewardWeights:
    """Weights of Eq. 1: intersect = w_I, seen = w_F (per frame), waypoint = w_Y (per meter)."""

    intersect: float = 1000.0
    seen: float = 1000.0
    waypoint: float = 1.0

    def __post_init__(self):
        for name in ("intersect", "seen", "waypoint"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"reward weight {name} must be a finite number >= 0, got {v}")


class RewardTerms(NamedTuple):
    """Per-agent parts of Eq. 1: intersect (...) bool, seen (...) bool, distance (...) m."""

    intersect: np.ndarray
    seen: np.ndarray
    distance: np.ndarray


def intersects(snapshot, positions: np.ndarray) -> np.ndarray:
    """(...) bool: the agent disc at positions (..., 2) touches some crate: I(p)."""
    positions = np.asarray(positions, dtype=float)
    if snapshot.n_crates == 0:
        return np.zeros(positions.shape[:-1], dtype=bool)
    return discs_hit_boxes(positions, snapshot.agent_radius, snapshot.crates).any(axis=-1)


def reward_terms(snapshot, positions: np.ndarray, waypoints: np.ndarray) -> RewardTerms:
    """I, F and ||y - p|| for agents at positions (..., 2) heading for waypoints (..., 2)."""
    positions = np.asarray(positions, dtype=float)
    d = np.asarray(waypoints, dtype=float) - positions
    return RewardTerms(
        intersects(snapshot, positions), seen(snapshot, positions), np.hypot(d[..., 0], d[..., 1])
    )


def combine(terms: RewardTerms, weights: RewardWeights = RewardWeights()) -> np.ndarray:
    """Eq. 1 from its parts: (...) reward per frame."""
    return -(
        weights.intersect * terms.intersect
        + weights.seen * terms.seen
        + weights.waypoint * terms.distance
    )


def reward(
    snapshot, positions: np.ndarray, waypoints: np.ndarray, weights: RewardWeights = RewardWeights()
) -> np.ndarray:
    """Eq. 1: (...) reward of agents at positions (..., 2) with next waypoints (..., 2)."""
    return combine(reward_terms(snapshot, positions, waypoints), weights)
