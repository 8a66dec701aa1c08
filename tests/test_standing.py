"""The standing bit: the agent's own motion in s_t and in each alternative's s_{t+1}."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.layout import StateSpec
from control.agent.state import current_state, decision_states, predicted_state
from control.learn.controller import Controller
from control.learn.settings import AlphaPrior, TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.sim.toy import toy_graph
from control.world.model import Crate, Enemy, Track, World
from graph.motion_graph import STANDING_SPEED
from mocap.errors import ConfigError

SPEC = StateSpec(standing=True)


@pytest.fixture(scope="module")
def sim():
    return SimGraph.from_graph(toy_graph())


def test_layout_puts_the_standing_bit_last_in_every_mode():
    for mode, dim, enemy in [("full", 26, 24), ("no-obstacles", 2, 0), ("no-enemies", 25, None)]:
        spec = StateSpec(mode, standing=True)
        assert spec.dim == dim and spec.names[-1] == "standing"
        assert spec.with_mode("full").standing
        if enemy is not None:
            assert spec.names[spec.enemy_index] == "enemy"
    assert StateSpec().dim == 25 and "standing" not in StateSpec().names


def test_state_needs_and_places_the_bit():
    world = World()
    snap = world.at(0.0)
    pos, head = np.zeros((3, 2)), np.zeros(3)
    with pytest.raises(ConfigError):
        current_state(SPEC, snap, pos, head)
    s = current_state(SPEC, snap, pos, head, np.array([True, False, True]))
    np.testing.assert_array_equal(s[:, -1], [1, 0, 1])
    assert not s[:, :-1].any()  # nothing around, nobody looking
    p = predicted_state(SPEC, snap.extrapolate(1.0), pos, head, -1, standing=np.array([0, 1, 0]))
    np.testing.assert_array_equal(p[:, -1], [0, 1, 0])


def test_decision_states_equal_the_separate_states_with_the_bit():
    crate = Crate((1.0, 1.0), Track.static((1.0, 0.0)))
    moving = Crate((1.5, 0.8), Track.slide((-2.0, 1.5), (2.0, 1.5), 4.0))
    world = World(crates=[crate, moving], enemies=[Enemy(Track.static((0.0, 4.0)))])
    snap = world.at(0.0)
    ahead = snap.extrapolate(1.0)
    rng = np.random.default_rng(3)
    now_p, now_h = rng.uniform(-2, 2, (2, 2)), rng.uniform(-3, 3, 2)
    fut_p, fut_h = rng.uniform(-2, 2, (5, 2)), rng.uniform(-3, 3, 5)
    now_b, fut_b = np.array([True, False]), np.array([False, True, True, False, True])
    mem = np.array([0, -1, 0, 0, -1])
    s_now, s_next = decision_states(
        SPEC, snap, ahead, now_p, now_h, fut_p, fut_h, mem, standing=(now_b, fut_b)
    )
    np.testing.assert_array_equal(s_now, current_state(SPEC, snap, now_p, now_h, now_b))
    np.testing.assert_array_equal(
        s_next, predicted_state(SPEC, ahead, fut_p, fut_h, mem, standing=fut_b)
    )


def _travel_one_second(sim: SimGraph, node: int, k: int) -> float:
    """Root travel (m) one second after taking alternative k at `node`, by playing it (then the
    first alternative at each node, the toy graph's default successor) in a Simulation."""
    s = Simulation(sim, World(), SPEC, (0, 50), (0.0, 0.0, 0.0), node, n_agents=1)
    start = s.root[0, :2].copy()
    for j in range(int(round(sim.fps))):
        waiting = s.observe()
        if len(waiting):
            s.choose(waiting, np.array([k if j == 0 else 0]))
        s.advance()
    return float(np.hypot(*(s.root[0, :2] - start)))


def test_predicted_bit_is_whether_the_alternative_travels_under_the_speed(sim):
    for node in (0, 1, 5):  # stand, walk, turn-left (on the spot)
        s = Simulation(sim, World(), SPEC, (0, 50), (0.0, 0.0, 0.0), node, n_agents=1)
        s.observe()
        alts = s.alternatives(np.array([0]))
        bits = alts.s_next[0, alts.valid[0], -1]
        travel = [_travel_one_second(sim, node, k) for k in range(int(sim.n_alts[node]))]
        np.testing.assert_array_equal(bits, np.array(travel) < STANDING_SPEED * 1.0)
        # The toy gaits: stand and turn on the spot stand, walks, run and step-back do not.
        np.testing.assert_array_equal(bits, [1, 0, 0, 0, 0, 1, 1, 0])


def test_current_bit_follows_the_played_frames(sim):
    s = Simulation(sim, World(), SPEC, (0, 50), (0.0, 0.0, 0.0), 0, n_agents=2)
    s.observe()
    assert s.current_state(np.arange(2))[:, -1].tolist() == [1, 1]  # waiting at the stand node
    s.choose(np.arange(2), np.array([0, 4]))  # keep standing / run
    s.advance()
    s.observe()
    assert s.current_state(np.arange(2))[:, -1].tolist() == [1, 0]
    # The run plays 3.5 m/s: its root moved 3.5 / 30 m in the frame.
    assert np.hypot(*s.root[1, :2]) == pytest.approx(3.5 / 30, rel=1e-6)


def test_prior_samples_a_standing_weight_before_alpha_n():
    rng = np.random.default_rng(0)
    a = AlphaPrior(standing=(-2.0, 1.0)).sample(rng, 4000, SPEC)
    assert a.shape == (4000, SPEC.dim + 1)
    w = a[:, SPEC.dim - 1]
    assert w.min() >= -2 and w.max() <= 1 and abs(w.mean() + 0.5) < 0.05
    np.testing.assert_array_equal(a[:, -1], -1.0)
    # Without the bit, the draws (and so old trainings) are unchanged.
    plain = AlphaPrior().sample(np.random.default_rng(0), 10, StateSpec())
    assert plain.shape == (10, 26)


def test_settings_and_controllers_carry_the_bit(tmp_path):
    assert TrainSettings().spec.standing and not StateSpec().standing  # training's, the paper's
    for spec in (StateSpec("no-enemies", standing=True), StateSpec("no-enemies")):
        ctl = Controller(spec, np.zeros((1, spec.dim)), np.zeros((1, spec.dim + 1)), np.zeros(1))
        assert Controller.load(ctl.save(tmp_path / "c.npz")).spec == spec
        settings = TrainSettings(spec=spec)
        assert TrainSettings.from_json(settings.to_json()).spec.standing == spec.standing
