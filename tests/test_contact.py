"""The contact component (the agent's disc touches a crate: I(p) now and at the look-ahead) and
aware agents (the memory is the nearest present enemy, seen or not)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from control.agent.layout import CONTINUATIONS, RING_EDGES, StateSpec
from control.agent.state import current_state, decision_states, predicted_state
from control.learn.controller import Controller
from control.learn.settings import AlphaPrior, TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.sim.toy import toy_graph
from control.world.model import Crate, Enemy, Track, World
from control.world.reward import intersects
from control.world.sight import agent_sees, nearest_seen_enemy

STAND, WALK = 0, 1  # toy gaits (control.sim.toy.TOY_GAITS)
SPEC = StateSpec(
    ring_edges=RING_EDGES, standing=True, continuations=CONTINUATIONS, patience=True, contact=True
)


@pytest.fixture(scope="module")
def sim():
    return SimGraph.from_graph(toy_graph())  # 2-s look-ahead; walking on goes 2.8 m ahead


def test_layout_puts_contact_last_and_only_with_the_bins():
    # 4 rings x 8 sectors, the enemy bit, the standing bit, patience, contact.
    assert (SPEC.dim, SPEC.patience_index, SPEC.contact_index) == (36, 34, 35)
    assert SPEC.names[-3:] == ["standing", "patience", "contact"] and len(SPEC.names) == 36
    ne = SPEC.with_mode("no-enemies")  # bins, standing, contact
    assert (ne.dim, ne.contact_index, ne.names[-1]) == (34, 33, "contact")
    no = SPEC.with_mode("no-obstacles")  # enemy, standing, patience: contact is the obstacles'
    assert not no.has_contact and no.dim == 3
    assert StateSpec(contact=True).dim == 24 + 1 + 1  # the paper's layout plus contact
    assert not StateSpec().has_contact  # off in the paper's layout


def test_contact_is_the_collision_the_bins_cannot_tell():
    # A wall 2 m wide whose face is at x = 0; agents 0.28 m and 0.32 m west of it, facing it.
    wall = World([Crate((1.0, 2.0), Track.static((0.5, 0.0)))], agent_radius=0.3).at(0.0)
    pos = np.array([[-0.28, 0.0], [-0.32, 0.0], [-0.28, 1.2]])  # the third clear of a corner
    heading = np.full(3, np.pi / 2)  # +x
    s = current_state(SPEC, wall, pos, heading, standing=True)
    c = SPEC.contact_index
    np.testing.assert_array_equal(s[:, c], [1, 0, 0])
    np.testing.assert_array_equal(s[:, c], intersects(wall, pos))  # the reward's I(p)
    # Touching or 4 cm clear, the bins are the same: the inner ring's centres lie 0.25 m out.
    np.testing.assert_array_equal(s[0, : SPEC.n_bins], s[1, : SPEC.n_bins])
    assert s[0, SPEC.n_bins // 4 : SPEC.n_bins].any() and not s[0, : SPEC.sectors].any()
    # At the look-ahead it is tested against the crates where they will be.
    ahead = World([Crate((1.0, 2.0), Track.static((0.5, 0.0)))], agent_radius=0.3).at(2.0)
    nxt = predicted_state(SPEC, ahead, pos, heading, standing=True)
    np.testing.assert_array_equal(nxt[:, c], [1, 0, 0])


def test_a_decisions_states_side_by_side_tell_contact_the_same():
    # decision_states' one pass over both snapshots' crates (the run-time path) against the
    # separate states, for places around a turned crate: touching, grazing, clear.
    world = World([Crate((1.0, 2.0), Track.static((0.5, 0.0), 0.4))], agent_radius=0.3)
    snap, ahead = world.at(0.0), world.at(2.0)
    rng = np.random.default_rng(5)
    spec = StateSpec(ring_edges=RING_EDGES, contact=True)
    touched = places = 0
    for i in range(30):
        k = 3 if i % 2 else 300  # side by side and, past 256 (place, crate) pairs, apart
        now, nxt = rng.uniform(-1.5, 2.5, (2, 2)), rng.uniform(-1.5, 2.5, (k, 2))
        hn, hx = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, k)
        s_now, s_next = decision_states(spec, snap, ahead, now, hn, nxt, hx, np.full(k, -1))
        np.testing.assert_array_equal(s_now, current_state(spec, snap, now, hn))
        np.testing.assert_array_equal(s_next, predicted_state(spec, ahead, nxt, hx))
        touched += int(s_now[:, -1].sum() + s_next[:, -1].sum())
        places += 2 + k
    assert 100 < touched < places - 100  # both answers, many times


def test_an_alternative_that_ends_against_a_crate_says_so(sim):
    # A crate across the way: the walk's annotated end (2.8 m ahead) touches it, standing does not.
    crate = Crate((2.0, 1.0), Track.static((0.0, 3.5)))  # its near face at z = 3.0
    spec = StateSpec(ring_edges=RING_EDGES, standing=True, contact=True)
    s = Simulation(sim, World([crate], agent_radius=0.3), spec, (5.0, 10.0), (0, 0, 0), STAND, 1)
    alts, s_t = s.decision(s.observe())
    c = spec.contact_index
    assert s_t[0, c] == 0
    np.testing.assert_allclose(alts.predicted[0, WALK, :2], [0.0, 2.8], atol=1e-6)
    assert alts.states[0, WALK, 0, c] == 1 and alts.states[0, STAND, 0, c] == 0


def test_the_places_along_each_way_by_hand(sim):
    via = sim.prediction_via(CONTINUATIONS, 3)  # at 0.5, 1 and 1.5 s of the 2-s look-ahead
    assert via.shape == (sim.n_nodes, sim.max_alternatives, 4, 3, 3)
    walk = via[WALK, WALK]
    # The annotated way walks on at 1.4 m/s; "stop" stands after the first edge (0.5 s); "left"
    # turns on the spot at 1.6 rad/s after it.
    np.testing.assert_allclose(walk[0], [[0, 0.7, 0], [0, 1.4, 0], [0, 2.1, 0]], atol=1e-9)
    np.testing.assert_allclose(walk[1], [[0, 0.7, 0]] * 3, atol=1e-9)
    np.testing.assert_allclose(walk[2], [[0, 0.7, 0], [0, 0.7, 0.8], [0, 0.7, 1.6]], atol=1e-9)
    np.testing.assert_allclose(walk[3], [[0, 0.7, 0], [0, 0.7, -0.8], [0, 0.7, -1.6]], atol=1e-9)
    assert not via[sim.alt_edge < 0].any()  # padding


def test_a_way_through_a_crate_that_ends_clear_of_it_is_in_contact(sim):
    # A thin crate across the way 1.3-1.5 m ahead: the walk passes through it and ends 2.8 m
    # ahead, 1.3 m clear of it; its place 0.8 s on (1.12 m ahead) touches it (0.18 m < 0.3 m).
    crate = Crate((2.0, 0.2), Track.static((0.0, 1.4)))
    world = World([crate], agent_radius=0.3)

    def contact(n):
        spec = StateSpec(ring_edges=RING_EDGES, standing=True, contact=True, contact_via=n)
        s = Simulation(sim, world, spec, (5.0, 10.0), (0, 0, 0), STAND, 1)
        return s.alternatives(s.observe()).states[0, :, 0, spec.contact_index]

    ends_only, on_the_way = contact(0), contact(4)
    assert ends_only[WALK] == 0 and on_the_way[WALK] == 1
    assert ends_only[STAND] == on_the_way[STAND] == 0


def test_aware_agents_remember_the_nearest_present_enemy_unseen():
    # Two lookouts behind a wall (out of the agent's sight), the nearer gone at t = 1 s.
    wall = Crate((4.0, 0.5), Track.static((0.0, 2.0)))
    near = Enemy(Track.static((1.0, 4.0)), present=((0.0, 1.0),), face_motion=False)
    far = Enemy(Track.static((-1.0, 6.0)), face_motion=False)
    world = World([wall], [near, far])
    agent = np.array([[0.0, 0.0]])
    assert not agent_sees(world.at(0.5), agent).any()
    assert nearest_seen_enemy(world.at(0.5), agent)[0] == -1  # the paper's agent: none seen
    assert nearest_seen_enemy(world.at(0.5), agent, aware=True)[0] == 0
    assert nearest_seen_enemy(world.at(1.5), agent, aware=True)[0] == 1  # the near one left
    # With nobody present the memory stays as it was.
    gone = World([wall], [near])
    assert nearest_seen_enemy(gone.at(1.5), agent, np.array([0]), aware=True)[0] == 0
    # A simulation of an aware layout keeps its memory so.
    spec = StateSpec(aware=True)
    s = Simulation(SimGraph.from_graph(toy_graph()), world, spec, (0, 9), (0, 0, 0), STAND, 1)
    s.observe()
    assert s.memory[0] == 0
    s = Simulation(SimGraph.from_graph(toy_graph()), world, StateSpec(), (0, 9), (0, 0, 0), 0, 1)
    s.observe()
    assert s.memory[0] == -1


def test_prior_settings_and_controller_carry_contact_and_awareness(tmp_path):
    spec = TrainSettings().spec
    assert spec.has_contact and spec.aware  # on in training, off in the paper's layout
    alphas = AlphaPrior().sample(np.random.default_rng(0), 500, spec)
    w = alphas[:, spec.contact_index]
    assert -16.0 <= w.min() and w.max() <= 0.0 and w.std() > 2.0  # a collision is never a gain
    np.testing.assert_array_equal(alphas[:, -1], -1.0)  # the distance weight stays last
    ctl = Controller(SPEC, np.zeros((1, SPEC.dim)), np.zeros((1, SPEC.dim + 1)), np.zeros(1))
    aware = Controller(
        StateSpec(contact=True, aware=True), np.zeros((1, 26)), np.zeros((1, 27)), np.zeros(1)
    )
    assert Controller.load(ctl.save(tmp_path / "c.npz")).spec == SPEC
    assert Controller.load(aware.save(tmp_path / "a.npz")).spec.aware
    plain = replace(TrainSettings().spec, contact=False, aware=False)
    back = TrainSettings.from_json(TrainSettings(spec=plain).to_json()).spec
    assert not back.contact and not back.aware and back.dim == 35  # 32 bins and 3 bits
