"""The lock-step simulator: motion-graph bookkeeping, root motion, rewards, batching."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.layout import StateSpec
from control.sim.choice import AlphaChooser
from control.sim.rollout import rollout, run
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.sim.toy import toy_graph
from control.world.model import Crate, Enemy, Track, World
from control.world.reward import reward
from graph.motion_graph import compose_deltas
from mocap.errors import ConfigError

SPEC = StateSpec()
P = SPEC.dim + 1


@pytest.fixture(scope="module")
def toy():
    g = toy_graph()
    return g, SimGraph.from_graph(g)


def _world():
    return World(
        crates=[
            Crate((1.0, 1.0), Track.static((0.3, 4.0))),
            Crate((1.5, 0.8), Track.slide((-2.0, 6.0), (2.0, 6.0), 4.0)),
        ],
        enemies=[Enemy(Track.static((5.0, 8.0)), present=((0.0, 3.0),))],
    )


def _alphas(n, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-2, 2, (n, P))
    a[:, -1] = -1.0
    return a


def test_simgraph_layout(toy):
    g, sim = toy
    # Toy: 8 gaits, 64 edges of 15 frames; edge e = 8 * src + dst.
    assert sim.n_nodes == 8 and sim.max_alternatives == 8
    assert sim.frame_next[14] == -1 and sim.frame_next[13] == 14
    assert sim.frame_node[15 * 10] == 2  # edge 10 = 1 -> 2
    np.testing.assert_array_equal(sim.alt_start[3], 15 * (8 * 3 + np.arange(8)))
    np.testing.assert_allclose(sim.alt_offset[3], g.edge_offset[8 * 3 : 8 * 4])
    assert len(sim.branch_nodes) == 8


def test_roots_follow_the_frames_played(toy):
    g, sim = toy
    start = np.array([1.0, -2.0, 0.3])
    out = rollout(
        sim,
        _world(),
        SPEC,
        AlphaChooser(_alphas(4)),
        target=(0, 10),
        root=start,
        node=1,
        n_agents=4,
        n_frames=90,
        record=True,
    )
    for a in range(4):
        want = compose_deltas(g.frame_delta[out.frames[:, a]], start)
        np.testing.assert_allclose(out.roots[:, a], want, atol=1e-9)
    # Every 15-frame edge ends at a branch point: one decision per edge.
    np.testing.assert_array_equal(out.decisions, 6)


def test_rewards_equal_eq1_recomputed_from_the_record(toy):
    _, sim = toy
    world = _world()
    out = rollout(
        sim,
        world,
        SPEC,
        AlphaChooser(_alphas(5, 1)),
        target=(0, 10),
        root=(0, 0, 0),
        node=4,
        n_agents=5,
        n_frames=60,
        gamma=0.97,
        record=True,
    )
    want = np.stack(
        [reward(world.at(j / 30.0), out.roots[j, :, :2], out.waypoints[j]) for j in range(60)]
    )
    np.testing.assert_allclose(out.rewards, want)
    np.testing.assert_allclose(out.score, (0.97 ** np.arange(60)) @ want)
    np.testing.assert_allclose(out.reward_sum, want.sum(axis=0))
    assert out.seen_frames.max() > 0  # the enemy sees some of them: the test exercises F


def test_lock_step_batch_equals_one_rollout_at_a_time(toy):
    _, sim = toy
    world = _world()
    alphas = _alphas(6, 2)
    kw = dict(target=(1, 9), root=(0, 0, 0.2), node=1, n_frames=75, gamma=0.99, record=True)
    batch = rollout(sim, world, SPEC, AlphaChooser(alphas), n_agents=6, **kw)
    for a in range(6):
        one = rollout(sim, world, SPEC, AlphaChooser(alphas[a : a + 1]), n_agents=1, **kw)
        np.testing.assert_allclose(one.roots[:, 0], batch.roots[:, a])
        assert one.score[0] == pytest.approx(batch.score[a], rel=1e-12)
    assert len({round(s, 6) for s in batch.score}) > 1  # the alphas really act differently


def test_prediction_is_where_the_default_path_goes(toy):
    _, sim = toy
    s = Simulation(sim, World(), SPEC, (0, 20), (2.0, 1.0, 0.7), 2, n_agents=1)
    idx = s.observe()
    alts = s.alternatives(idx)

    def stay(sim_, a):  # keep the gait: at node v take the edge v -> v
        return sim_.node[a.idx].copy()

    s.choose(idx, np.array([5]))  # switch to gait 5 (turn left on the spot) ...
    s.advance()
    assert sim.lookahead == 2.0  # the default look-ahead
    for _ in range(59):
        i = s.observe()
        if len(i):
            s.choose(i, stay(s, s.alternatives(i)))
        s.advance()
    np.testing.assert_allclose(s.root[0], alts.predicted[0, 5], atol=1e-9)  # ... 2 s later


@pytest.mark.parametrize("lookahead, within", [(1.0, 0.8), (2.0, 1.4)])
def test_greedy_path_following_reaches_the_target_in_an_empty_world(lookahead, within):
    """Closest predicted position to the waypoint: it walks up and stops near the target, within
    about the distance its look-ahead can resolve (two seconds: a second of walking, 1.4 m)."""
    from graph.branches import annotate

    sim = SimGraph.from_graph(annotate(toy_graph(), lookahead))
    a = np.zeros(P)
    a[-1] = -1.0
    out = rollout(
        sim,
        World(),
        SPEC,
        AlphaChooser(a),
        target=(6.0, 8.0),
        root=(0, 0, 0),
        node=0,
        n_agents=1,
        n_frames=300,
        record=True,
    )
    assert np.hypot(*(out.roots[-1, 0, :2] - [6.0, 8.0])) < within


def test_stochastic_choices_are_seeded(toy):
    _, sim = toy
    kw = dict(target=(0, 10), root=(0, 0, 0), node=1, n_agents=50, n_frames=45)
    runs = [
        rollout(
            sim, _world(), SPEC, AlphaChooser(_alphas(50), 0.3, np.random.default_rng(s)), **kw
        ).score
        for s in (7, 7, 8)
    ]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_bad_start_and_choice(toy):
    _, sim = toy
    with pytest.raises(ConfigError):
        Simulation(sim, World(), SPEC, (0, 1), (0, 0, 0), 99, n_agents=1)
    s = Simulation(sim, World(), SPEC, (0, 1), (0, 0, 0), 0, n_agents=1)
    s.observe()
    with pytest.raises(ConfigError):
        s.advance()  # still waiting at a branch point
    with pytest.raises(ConfigError):
        s.choose(np.array([0]), np.array([8]))
    run(s, AlphaChooser(np.zeros(P)), 3)


@pytest.mark.parametrize("common", [False, True])
def test_grouped_rollout_equals_the_agent_by_agent_batch(toy, common):
    _, sim = toy
    world = _world()
    alphas = _alphas(60, 4)
    alphas[30:] = alphas[:30]  # equal alphas: with common random numbers they share a group
    kw = dict(
        target=(1, 9),
        root=(0.5, 0, 0.2),
        node=1,
        n_agents=60,
        n_frames=100,
        gamma=0.98,
        t0=0.7,
        record=True,
    )

    def chooser():
        return AlphaChooser(alphas, 0.3, np.random.default_rng(11), common)

    flat = rollout(sim, world, SPEC, chooser(), grouped=False, **kw)
    grouped = rollout(sim, world, SPEC, chooser(), grouped=True, **kw)
    np.testing.assert_array_equal(grouped.frames, flat.frames)
    np.testing.assert_allclose(grouped.roots, flat.roots, atol=1e-12)
    np.testing.assert_allclose(grouped.score, flat.score, rtol=1e-12)
    np.testing.assert_array_equal(grouped.seen_frames, flat.seen_frames)
    np.testing.assert_array_equal(grouped.decisions, flat.decisions)
    assert 1 < grouped.extra["groups"] < 60
    if common:
        np.testing.assert_array_equal(grouped.score[:30], grouped.score[30:])


def test_a_longer_annotation_is_the_lookahead_of_every_prediction():
    from graph.branches import annotate

    g1 = annotate(toy_graph(), 1.0)  # the paper's look-ahead
    g2 = toy_graph()  # the default, graph.branches.LOOKAHEAD
    s1, s2 = SimGraph.from_graph(g1), SimGraph.from_graph(g2)
    assert s1.lookahead == 1.0 and s2.lookahead == 2.0 and s1.checksum != s2.checksum
    # The walk alternative at the walk node (1.4 m/s, walking on by default) travels 1.4 m in the
    # one-second annotation and 2.8 m in the two-second one.
    walk = 1
    np.testing.assert_allclose(np.hypot(*s1.alt_offset[walk, walk, :2]), 1.4, rtol=1e-6)
    np.testing.assert_allclose(np.hypot(*s2.alt_offset[walk, walk, :2]), 2.8, rtol=1e-6)
    # Crates are extrapolated over the same look-ahead as the agent.
    world = _world()
    for sim, h in ((s1, 1.0), (s2, 2.0)):
        s = Simulation(sim, world, SPEC, (0, 20), (0.0, 0.0, 0.0), walk, n_agents=1, t0=0.5)
        s.observe()
        want = world.at(0.5).extrapolate(h).crates.centers
        np.testing.assert_allclose(s.ahead.crates.centers, want)
        assert not np.allclose(s.ahead.crates.centers, world.at(0.5).crates.centers)
