"""The sight margin of the prediction (StateSpec.sight_margin, sight_spread): a predicted place
counts as seen when the enemy sees its centre or a point `margin` m to either side across the line
of sight, the margin growing with the distance from the agent to the place."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from control.agent.layout import StateSpec
from control.agent.state import decision_states, predicted_state
from control.learn.controller import Controller
from control.learn.settings import TrainSettings
from control.world.model import Crate, Enemy, Track, World
from control.world.sight import enemy_sees, enemy_sees_one, one_enemy_sees
from mocap.errors import ConfigError

# An enemy at the origin; a crate 0.2 m square at (2, 0) hides z in [-0.1, 0.1] at x = 2 m.
WORLD = World([Crate((0.2, 0.2), Track.static((2.0, 0.0)))], [Enemy(Track.static((0.0, 0.0)))])


def test_a_place_hidden_by_a_few_centimetres_is_seen_with_the_margin():
    snap = WORLD.at(0.0)
    # (4, 0.1): the sight line passes x = 2 at z = 0.05, inside the crate: the centre is hidden.
    p = np.array([[4.0, 0.1]])
    assert not one_enemy_sees(snap, 0, p)[0]
    # 0.3 m across the line (normal (-0.1, 4) / |d|), the left point's line passes x = 2 at
    # z = 0.05 + 0.3 * 4 / |d| / 2 = 0.20 m: clear of the crate, so the agent is seen.
    d = np.hypot(4.0, 0.1)
    left = p + 0.3 * np.array([-0.1, 4.0]) / d
    assert 0.5 * left[0, 1] > 0.1 and enemy_sees(snap, left)[0, 0]
    assert one_enemy_sees(snap, 0, p, 0.3)[0]
    # 0.05 m: both side lines pass x = 2 at z = 0.05 +- 0.025, still inside the crate.
    assert not one_enemy_sees(snap, 0, p, 0.05)[0]
    # A place the crate hides deep inside its shadow stays hidden with the margin.
    assert not one_enemy_sees(snap, 0, np.array([[6.0, 0.0]]), 0.3)[0]


def test_the_margin_is_the_centre_or_either_side_point():
    rng = np.random.default_rng(4)
    crates = [
        Crate(tuple(rng.uniform(0.4, 2, 2)), Track.static(rng.uniform(-4, 4, 2)), 0.3 * i)
        for i in range(5)
    ]
    enemies = [
        Enemy(Track.static((-5.0, 0.0), 1.2), fov=np.radians(120), view_range=7.0),
        Enemy(Track.static((0.0, -5.0))),
    ]
    snap = World(crates, enemies).at(0.0)
    pts = rng.uniform(-6, 6, (400, 2))
    mem = rng.integers(-1, 2, 400)
    got = enemy_sees_one(snap, pts, mem, 0.3)
    want = np.zeros(400, dtype=bool)
    for e in range(2):  # an independent construction of the three points, per enemy
        d = pts - snap.enemy_position[e]
        n = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
        three = np.stack([pts, pts + 0.3 * n, pts - 0.3 * n])
        want |= (mem == e) & enemy_sees(snap, three)[..., e].any(axis=0)
    np.testing.assert_array_equal(got, want)
    centre = enemy_sees_one(snap, pts, mem)
    assert np.all(got >= centre) and (got & ~centre).sum() > 5  # it only ever adds sight
    for i in range(0, 400, 7):  # one point at a time (the run-time path)
        assert enemy_sees_one(snap, pts[i : i + 1], mem[i : i + 1], 0.3)[0] == got[i]


def test_the_prediction_uses_the_margin_and_the_present_state_does_not():
    snap = WORLD.at(0.0)
    ahead = snap.extrapolate(2.0)
    p, h = np.array([[4.0, 0.1], [6.0, 0.0]]), np.zeros(2)
    mem = np.zeros(2, dtype=int)
    for spec in (StateSpec(), StateSpec(standing=True, patience=True, contact=True)):
        wide = replace(spec, sight_margin=0.3)
        e = spec.enemy_index
        st = [0, 0] if not spec.standing else [True, True]
        kw = {"standing": st} if spec.standing else {}
        assert predicted_state(spec, ahead, p, h, mem, **kw)[:, e].tolist() == [0, 0]
        assert predicted_state(wide, ahead, p, h, mem, **kw)[:, e].tolist() == [1, 0]
        assert predicted_state(wide, ahead, p, h, mem, enemies="all", **kw)[:, e].tolist() == [
            1,
            0,
        ]
        pair = (np.array(st[:1]), np.array(st)) if spec.standing else None
        now, nxt = decision_states(wide, snap, ahead, p[:1], h[:1], p, h, mem, standing=pair)
        assert nxt[:, e].tolist() == [1, 0]
        assert now[0, e] == 0  # s_t is the reward's F(p): the centre, as observed
        if spec.has_patience:  # standing hidden by a few centimetres is not waiting in hiding
            from control.agent.state import alert, set_patience

            set_patience(wide, nxt, alert(ahead, mem), np.array([True, True]))
            assert nxt[:, wide.patience_index].tolist() == [0, 1]


def test_the_spread_widens_the_margin_with_the_distance_travelled():
    ahead = WORLD.at(0.0).extrapolate(2.0)
    spec = StateSpec(sight_spread=0.2)
    assert spec.margin(np.array([0.0, 1.5])).tolist() == [0.0, pytest.approx(0.3)]
    assert StateSpec(sight_margin=0.1).margin(None) == 0.1
    with pytest.raises(ConfigError, match="travelled"):
        spec.margin(None)
    p, h, mem = np.array([[4.0, 0.1], [4.0, 0.1]]), np.zeros(2), np.zeros(2, dtype=int)
    # The same place hidden by 5 cm: 0.25 m away (margin 0.05 m) hidden, 1.5 m away (0.3 m) seen.
    got = predicted_state(spec, ahead, p, h, mem, travelled=np.array([0.25, 1.5]))
    assert got[:, spec.enemy_index].tolist() == [0, 1]
    _, nxt = decision_states(
        spec, WORLD.at(0.0), ahead, p[:1], h[:1], p, h, mem, travelled=np.array([0.25, 1.5])
    )
    assert nxt[:, spec.enemy_index].tolist() == [0, 1]


def test_a_decision_widens_each_prediction_by_its_own_way():
    from control.sim.simgraph import SimGraph
    from control.sim.simulation import Simulation
    from control.sim.toy import toy_graph

    # A guard at (0, 8) facing the agent near the origin; a wall at z = 4 hides it for |x| < 1.
    world = World([Crate((2.0, 0.2), Track.static((0.0, 4.0)))], [Enemy(Track.static((0.0, 8.0)))])
    spec = replace(TrainSettings().spec, midway=False)  # the bit at the end of each way only
    plain = replace(spec, sight_spread=0.0)
    sim = SimGraph.from_graph(toy_graph())
    widened = 0
    for x in np.linspace(-1.4, 1.4, 29):
        for heading in (-0.6, 0.0, 0.6):
            s = Simulation(sim, world, spec, (0, -9), (x, 0.0, heading), 0, 1)
            alts, _ = s.decision(s.observe())
            ok = alts.valid[0]
            pred, n = alts.predicted[0, ok], int(ok.sum())
            travelled = np.hypot(*(pred[:, :2] - [x, 0.0]).T)  # from where the agent stands
            args = (s.ahead, pred[:, :2], pred[:, 2], np.zeros(n, int))
            kw = {"standing": np.zeros(n, bool)}
            want = predicted_state(spec, *args, **kw, travelled=travelled)[:, spec.enemy_index]
            np.testing.assert_array_equal(alts.states[0, ok, 0, spec.enemy_index], want)
            centre = predicted_state(plain, *args, **kw)[:, spec.enemy_index]
            widened += int((want != centre).sum())
    assert widened > 0  # some places hidden at the centre are seen with the spread


def test_margin_is_validated_saved_and_defaults_to_the_paper(tmp_path):
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="sight_margin"):
            StateSpec(sight_margin=bad)
        with pytest.raises(ConfigError, match="sight_spread"):
            StateSpec(sight_spread=bad)
    assert TrainSettings().spec.sight_margin == 0.0 == StateSpec().sight_margin  # off: the paper's
    assert TrainSettings().spec.sight_spread == 0.2 and StateSpec().sight_spread == 0.0
    spec = replace(TrainSettings().spec, sight_margin=0.3, sight_spread=0.0)
    ctl = Controller(spec, np.zeros((1, spec.dim)), np.zeros((1, spec.dim + 1)), np.zeros(1))
    assert Controller.load(ctl.save(tmp_path / "c.npz")).spec == spec
    back = TrainSettings.from_json(TrainSettings(spec=spec).to_json()).spec
    assert back.sight_margin == 0.3 and back.sight_spread == 0.0
