"""The final approach (StateSpec.settle): near the target, alpha keeps only the distance, enemy
and contact weights, so the agent stops at the target and stays."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.layout import TRAINING_SPEC, StateSpec
from control.sim.choice import settled
from control.sim.simulation import Simulation
from control.sim.toy import toy_graph
from control.world.model import World
from mocap.errors import ConfigError


@pytest.fixture(scope="module")
def sim():
    from control.sim.simgraph import SimGraph

    return SimGraph.from_graph(toy_graph())


def _alpha(spec: StateSpec, m: int) -> np.ndarray:
    return np.arange(1.0, 1.0 + m * (spec.dim + 1)).reshape(m, spec.dim + 1)


def test_only_agents_on_their_final_approach_lose_the_bins_standing_and_patience(sim):
    spec = TRAINING_SPEC
    roots = [(9.0, 0.0, 0.0), (7.5, 0.0, 0.0), (0.0, 0.0, 0.0)]  # 1 m, 2.5 m and 10 m away
    s = Simulation(sim, World(), spec, (10.0, 0.0), np.array(roots), 0, n_agents=3)
    s.observe()  # waypoints: the target itself (no crates)
    idx = np.arange(3)
    alpha = _alpha(spec, 3)
    out = settled(s, idx, alpha)
    dropped = [*range(spec.n_bins), spec.standing_index, spec.patience_index]
    kept = [c for c in range(spec.dim + 1) if c not in dropped]
    assert spec.names[spec.n_bins] == "enemy" and kept == [
        spec.n_bins,
        spec.contact_index,
        spec.dim,
    ]
    np.testing.assert_array_equal(out[:2, dropped], 0.0)
    np.testing.assert_array_equal(out[:2, kept], alpha[:2, kept])
    np.testing.assert_array_equal(out[2], alpha[2])  # 10 m > settle = 3 m: untouched
    assert alpha[0, 0] == 1.0  # the input is not changed in place


def test_off_by_default_and_off_when_the_waypoint_is_not_the_target(sim):
    paper = StateSpec()
    s = Simulation(sim, World(), paper, (10.0, 0.0), (9.0, 0.0, 0.0), 0, n_agents=1)
    s.observe()
    alpha = _alpha(paper, 1)
    assert settled(s, np.arange(1), alpha) is alpha  # the paper's rule: settle = 0
    s2 = Simulation(sim, World(), TRAINING_SPEC, (10.0, 0.0), (9.0, 0.0, 0.0), 0, n_agents=1)
    s2.observe()
    s2.waypoints[:] = (9.5, 1.0)  # a detour's corner, not the target: no final approach yet
    a2 = _alpha(TRAINING_SPEC, 1)
    assert settled(s2, np.arange(1), a2) is a2


def test_no_obstacles_layout_keeps_its_enemy_bit(sim):
    spec = StateSpec("no-obstacles", standing=True, settle=2.0)
    s = Simulation(sim, World(), spec, (10.0, 0.0), (9.0, 0.0, 0.0), 0, n_agents=1)
    s.observe()
    out = settled(s, np.arange(1), _alpha(spec, 1))
    assert list(spec.names) == ["enemy", "standing"]
    np.testing.assert_array_equal(out, [[1.0, 0.0, 3.0]])  # enemy kept, standing 0, distance kept


def test_settle_must_be_a_finite_distance():
    with pytest.raises(ConfigError, match="settle"):
        StateSpec(settle=-1.0)
    with pytest.raises(ConfigError, match="settle"):
        StateSpec(settle=float("nan"))
