"""The midway sight test: an alternative whose way crosses an enemy's sight counts as seen."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.layout import StateSpec
from control.learn.controller import Controller
from control.learn.settings import TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.sim.toy import toy_graph
from control.world.model import Enemy, Track, World

STAND, WALK = 0, 1  # toy gaits (control.sim.toy.TOY_GAITS)


@pytest.fixture(scope="module")
def sim():
    return SimGraph.from_graph(toy_graph())  # 2-s look-ahead; walking on goes 2.8 m ahead


def _enemy_bits(sim, enemy, midway):
    spec = StateSpec(midway=midway)
    s = Simulation(sim, World(enemies=[enemy]), spec, (0.0, 20.0), (0.0, 0.0, 0.0), WALK, 1)
    s.memory[:] = 0  # it has seen the enemy
    alts = s.alternatives(s.observe())
    return alts.s_next[0, :, spec.enemy_index], alts.predicted[0]


def test_seen_halfway_counts_only_with_midway(sim):
    # A short-sighted lookout 1 m beside the middle of the walk: it sees (0, 1.4), halfway to the
    # predicted place (0, 2.8), but neither the agent now nor there (1.72 m away).
    lookout = Enemy(Track.static((1.0, 1.4)), view_range=1.05, face_motion=False)
    plain, predicted = _enemy_bits(sim, lookout, False)
    np.testing.assert_allclose(predicted[WALK, :2], [0.0, 2.8], atol=1e-9)
    assert plain[WALK] == 0
    bits, _ = _enemy_bits(sim, lookout, True)
    assert bits[WALK] == 1
    # Standing stays at the start, out of its range either way.
    np.testing.assert_allclose(predicted[STAND, :2], [0.0, 0.0], atol=1e-9)
    assert bits[STAND] == 0 and plain[STAND] == 0


def test_the_midway_world_is_half_the_look_ahead_on(sim):
    # A lookout walking +X at 1 m/s from (-1, 1.4): at half the look-ahead (1 s) it stands on the
    # midpoint (0, 1.4) and sees it within 0.2 m; at t = 0 and at 2 s it is 1 m away.
    track = Track.keyframes([0.0, 10.0], [[-1.0, 1.4], [9.0, 1.4]])
    walker = Enemy(track, view_range=0.2, face_motion=False)
    bits, _ = _enemy_bits(sim, walker, True)
    assert bits[WALK] == 1
    assert _enemy_bits(sim, walker, False)[0][WALK] == 0


def test_settings_and_controller_carry_midway(tmp_path):
    assert TrainSettings().spec.midway and TrainSettings().spec.with_mode("no-enemies").midway
    assert not StateSpec().midway  # the paper's rule
    spec = StateSpec(midway=True)
    ctl = Controller(spec, np.zeros((1, spec.dim)), np.zeros((1, spec.dim + 1)), np.zeros(1))
    assert Controller.load(ctl.save(tmp_path / "c.npz")).spec.midway
    assert not TrainSettings.from_json(TrainSettings(spec=StateSpec()).to_json()).spec.midway
