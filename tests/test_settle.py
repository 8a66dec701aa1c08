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


def test_the_final_approach_judges_each_way_where_it_leaves_the_agent_standing(sim):
    from control.sim.choice import ARRIVE_RADIUS, BRAKE, STAND_OFF, Alternatives, approach

    spec = StateSpec(standing=True, settle=3.0)
    s = Simulation(sim, World(), spec, (0.0, 2.0), (0.0, 0.0, 0.0), 0, n_agents=1)
    s.observe()
    # Three ways of one alternative that walks: on at z = 0.5 facing +Z (stops BRAKE m on), a
    # stop 0.3 m short of the target (arrived), a stop 1 m short (counts STAND_OFF m worse).
    ends = np.array([[[[0.0, 0.5, 0.0], [0.0, 1.7, 0.0], [0.0, 1.0, 0.0]]]])
    states = np.zeros((1, 1, 3, spec.dim))
    states[0, 0, 1:, spec.standing_index] = 1.0
    alts = Alternatives(np.arange(1), np.zeros((1, 1), int), np.ones((1, 1), bool), ends,
                        states, np.full((1, 1, 3), 9.0))  # fmt: skip
    alpha, d = approach(s, alts, _alpha(spec, 1))
    assert ARRIVE_RADIUS == 0.5 and BRAKE == 0.6 and STAND_OFF == 3.0
    np.testing.assert_allclose(d[0, 0], [2.0 - 0.5 - 0.6, 0.3, 1.0 + 3.0])
    np.testing.assert_array_equal(alpha[0, spec.standing_index], 0.0)
    # Off the final approach (the target 10 m away) the waypoint distances are kept.
    far = Simulation(sim, World(), spec, (0.0, 10.0), (0.0, 0.0, 0.0), 0, n_agents=1)
    far.observe()
    assert approach(far, alts, _alpha(spec, 1))[1] is None
    # An alternative that stands now counts STAND_OFF m worse on every way.
    states[0, 0, 0, spec.standing_index] = 1.0
    ends[0, 0, 0, :2] = (0.0, 0.0)
    np.testing.assert_allclose(approach(s, alts, _alpha(spec, 1))[1][0, 0], [5.0, 3.3, 4.0])


def _forward_runs(start_heading: float, frames: int = 600) -> dict:
    """Runs of the prior-mean controller with the final approach (3 m) and without (0) on a toy
    graph like Bandai's (stand, walk and walking turns; no turning on the spot, no backing),
    from standing 1.2 m from the target at `start_heading` (pi: facing away)."""
    from control.evaluate.benchmark import prior_mean_controller
    from control.evaluate.runs import evaluate
    from control.learn.settings import TrainSettings
    from control.sim.simgraph import SimGraph
    from control.sim.toy import TOY_GAITS
    from control.world.scenes import Scene

    forward = SimGraph.from_graph(toy_graph(gaits=TOY_GAITS[:4]))
    scene = Scene("toy", World(), start=(0.0, 0.0), start_heading=start_heading,
                  target=(0.0, 1.2), frames=frames)  # fmt: skip
    runs = {}
    for settle in (3.0, 0.0):
        spec = StateSpec(standing=True, continuations=("stop", "left", "right"), settle=settle)
        ctl = prior_mean_controller(TrainSettings(spec=spec))
        runs[settle] = evaluate(ctl, forward, scene, node=0)  # node 0: standing
    return runs


def test_an_agent_facing_the_target_steps_in_and_stays():
    from control.evaluate.benchmark import settle_frame

    run = _forward_runs(0.0, 150)[3.0]
    assert settle_frame(run) is not None and settle_frame(run) < 60
    assert run.target_distance[-1] <= 0.5


def test_an_agent_that_stopped_facing_away_does_not_stand_there():
    runs = _forward_runs(np.pi)
    # The paper's rule: every walk ends farther from the target than standing does: it stands.
    np.testing.assert_allclose(runs[0.0].target_distance, 1.2, atol=1e-9)
    # The final approach walks on and comes round, again and again: this graph turns 0.9 rad/s
    # at 1.2 m/s (1.33 m radius) and stops only every 0.7 m, so it passes 0.69 m from the
    # target without a stop inside 0.5 m; it never stands facing away.
    moving = runs[3.0]
    assert moving.target_distance[300:].min() < 0.75 and moving.target_distance[-1] > 0.5
    assert np.hypot(*np.diff(moving.roots[300:, :2], axis=0).T).min() > 0


def test_on_the_final_approach_a_way_through_a_crate_counts_its_contact(sim):
    from control.sim.choice import BRAKE, Alternatives, approach
    from control.world.model import Crate, Track

    spec = StateSpec(standing=True, contact=True, settle=3.0)
    # Beside the straight way to the target (the waypoint stays the target), halfway along a way.
    post = Crate((0.2, 0.2), Track.static((0.5, 1.4)))
    s = Simulation(sim, World(crates=[post]), spec, (0.0, 2.0), (0.0, 0.0, 0.0), 0, n_agents=1)
    s.observe()
    ends = np.array([[[[1.0, 2.8, 0.0]], [[-1.2, 1.4, 0.0]]]])  # (1, 2, 1, 3): through it, not
    alts = Alternatives(np.arange(1), np.zeros((1, 2), int), np.ones((1, 2), bool), ends,
                        np.zeros((1, 2, 1, spec.dim)), np.full((1, 2, 1), 9.0))  # fmt: skip
    alpha = np.zeros((1, spec.dim + 1))
    alpha[0, spec.contact_index], alpha[0, -1] = -8.0, -1.0
    assert np.all(s.waypoints[0] == s.target)
    d = approach(s, alts, alpha)[1]
    # Through the post: stopping BRAKE m past its end (1, 2.8), plus the 8 m of contact.
    np.testing.assert_allclose(d[0, 0, 0], np.hypot(1.0, 0.8 + BRAKE) + 8.0)
    np.testing.assert_allclose(d[0, 1, 0], np.hypot(1.2, 0.6 - BRAKE))  # the other way: clear


def test_an_agent_standing_idle_away_from_the_target_prices_standing_on(sim):
    from control.sim.choice import IDLE_FOR, STAND_OFF, approach

    spec = StateSpec(standing=True, settle=3.0)
    s = Simulation(sim, World(), spec, (0.0, 10.0), (0.0, 0.0, 0.0), 0, n_agents=1)
    alts = s.alternatives(s.observe())  # node 0: the toy's stand node
    stands = alts.states[0, :, 0, spec.standing_index] > 0
    assert stands[0] and not stands[1:].all()
    alpha = _alpha(spec, 1)
    assert approach(s, alts, alpha)[1] is None  # just stopped: nothing changes
    s.stood[:] = int(IDLE_FOR * sim.fps)  # stood IDLE_FOR s, no enemy about
    d = approach(s, alts, alpha)[1]
    want = alts.distances + STAND_OFF * stands[None, :, None]
    np.testing.assert_allclose(d, want)
    # The paper's rule (no final approach) leaves it standing.
    paper = Simulation(sim, World(), StateSpec(standing=True), (0.0, 10.0), (0, 0, 0), 0, 1)
    paper_alts = paper.alternatives(paper.observe())
    paper.stood[:] = int(IDLE_FOR * sim.fps)
    assert approach(paper, paper_alts, alpha)[1] is None
