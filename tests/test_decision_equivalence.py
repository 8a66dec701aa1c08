"""The fast paths of a run-time decision give the batched answers: the same choices and the same
goodness f, agent by agent, on a real Bandai Namco graph in every scene; and the small-size
geometry behind them (plain-float sight lines, the dense bin test, the states of one decision
computed side by side) equals the batched geometry exactly, grazing cases included."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.layout import MODES, StateSpec
from control.agent.state import current_state, decision_states, occupancy, predicted_state
from control.learn.controller import greedy_path_following, random_samples_controller
from control.learn.settings import TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.world.geometry import (
    _blocked_floats,
    box_corners,
    lines_blocked,
    make_boxes,
    segments_hit_boxes,
)
from control.world.model import Crate, Enemy, Track, World
from control.world.scenes import list_scenes, load_scene

SPEC = StateSpec()


@pytest.fixture(scope="module")
def bandai_sim(bandai_dir):
    """A motion graph of 20 Bandai Namco locomotion clips (the runtime benchmark's)."""
    from graph.build import build_graph
    from mocap.bvh import read_bvh
    from mocap.resample import resample

    files = sorted(p for p in bandai_dir.glob("*.bvh") if "wave" not in p.name)[::7][:20]
    g = build_graph([resample(read_bvh(p), 30.0) for p in files]).graph
    return SimGraph.from_graph(g)


def _learned(sim, seed=0, m=200):
    """A controller with m random sample states (as the benchmark's): Eq. 3-4 at run time."""
    return random_samples_controller(SPEC, m, seed, graph_checksum=sim.checksum)


def _crowd(sim, scene, rng, n: int, t: float, spec: StateSpec = SPEC) -> Simulation:
    """n agents at random places around the scene's crates and enemies, random headings, branch
    nodes and remembered enemies, observed at time t s."""
    snap = scene.world.at(t)
    things = np.concatenate([snap.crates.centers, snap.enemy_position, [scene.start]])
    xy = things[rng.integers(0, len(things), n)] + rng.uniform(-3.5, 3.5, (n, 2))
    root = np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)])
    node = rng.choice(sim.branch_nodes, n)
    s = Simulation(sim, scene.world, spec, scene.target, root, node, n, t)
    s.observe()
    s.memory = rng.integers(-1, snap.n_enemies, n) if snap.n_enemies else s.memory
    return s


def _not_the_fast_path(*args, **kwargs):
    raise AssertionError("one agent's decision left the side-by-side states")


@pytest.mark.parametrize("scene_name", list_scenes())
def test_one_agent_decides_as_in_a_batch(bandai_sim, scene_name, monkeypatch):
    import control.agent.state

    sim = bandai_sim
    scene = load_scene(scene_name)
    rng = np.random.default_rng(7)
    decisions = 0
    trained_layout = random_samples_controller(
        TrainSettings().spec, 200, 1, graph_checksum=sim.checksum
    )  # the default training layout: patience, contact, awareness, the sight spread
    for ctl in (_learned(sim), trained_layout, greedy_path_following()):
        for _ in range(6):
            s = _crowd(sim, scene, rng, 60, float(rng.uniform(0, 40)), ctl.spec)
            idx = np.flatnonzero(s.frame < 0)
            # The reference: every waiting agent decided together, through the batched paths
            # (distinct places predicted once, crates near each agent, numpy sight lines).
            alts, f, k = ctl.decide(s, idx)
            with monkeypatch.context() as mp:  # one agent: only the small-size paths
                if ctl is not trained_layout:  # its four ways a branch may be too many for them
                    mp.setattr(control.agent.state, "current_state", _not_the_fast_path)
                    mp.setattr(control.agent.state, "predicted_state", _not_the_fast_path)
                one = [ctl.decide(s, idx[j : j + 1]) for j in range(len(idx))]
            for j, (one_alts, one_f, one_k) in enumerate(one):
                np.testing.assert_array_equal(one_alts.s_next[0], alts.s_next[j])
                np.testing.assert_array_equal(one_alts.distance[0], alts.distance[j])
                np.testing.assert_allclose(one_f[0], f[j], rtol=1e-12, atol=1e-12)
                assert one_k[0] == k[j], (scene_name, int(idx[j]))
            decisions += len(idx)
    assert decisions > 300


@pytest.mark.parametrize("scene_name", list_scenes())
def test_decision_states_equal_the_states_now_and_ahead(bandai_sim, scene_name):
    sim = bandai_sim
    scene = load_scene(scene_name)
    rng = np.random.default_rng(11)
    seen = occupied = 0
    for _ in range(40):
        s = _crowd(sim, scene, rng, 3, float(rng.uniform(0, 40)))
        root = s.root
        future = root + np.column_stack([rng.normal(0, 1.0, (3, 2)), rng.normal(0, 0.5, 3)])
        mem = s.memory
        touch = StateSpec(contact=True, sight_spread=0.2)  # and contact, last; a sight spread
        travelled = np.hypot(*(future[:, :2] - root[:, :2]).T)
        for spec in (touch, touch.with_mode("no-enemies"), SPEC, *map(SPEC.with_mode, MODES[1:])):
            now, nxt = decision_states(
                spec,
                s.snapshot,
                s.ahead,
                root[:, :2],
                root[:, 2],
                future[:, :2],
                future[:, 2],
                mem,
                travelled=travelled,
            )
            want_now = current_state(spec, s.snapshot, root[:, :2], root[:, 2])
            want_next = predicted_state(
                spec, s.ahead, future[:, :2], future[:, 2], mem, travelled=travelled
            )
            np.testing.assert_array_equal(now, want_now)
            np.testing.assert_array_equal(nxt, want_next)
        seen += int(want_now[:, -1].sum() + want_next[:, -1].sum())
        occupied += int(want_now[:, :-1].sum() + want_next[:, :-1].sum())
    assert occupied > 0
    if scene.world.enemies:
        assert seen > 0


def test_crates_left_out_of_a_decision_change_no_state():
    # decision_states tests only the crates within the outer bins' radius plus their reach of a
    # place. Crates at random (one sliding, so the look-ahead's are elsewhere), places at random
    # out to well beyond that distance, and bins put just inside a crate's corner from just inside
    # the distance: the states equal the separate ones, which test every crate.
    rng = np.random.default_rng(8)
    spec = StateSpec(contact=True)
    far = spec.outer_bin_radius
    crates = [
        Crate(
            tuple(rng.uniform(0.3, 2.0, 2)), Track.static(rng.uniform(-6, 6, 2), rng.uniform(-3, 3))
        )
        for _ in range(4)
    ]
    crates.append(Crate((1.0, 0.6), Track.slide((-5.0, -5.0), (5.0, 5.0), 6.0, 0.3)))
    world = World(crates, agent_radius=0.3)
    left_out = edge = edge_hit = occupied = 0
    for trial in range(300):
        snap = world.at(float(rng.uniform(0, 6)))
        ahead = snap.extrapolate(2.0)
        now = rng.uniform(-12, 12, (1, 2))
        nxt = now + rng.normal(0, 2.0, (int(rng.integers(2, 20)), 2))
        hn, hx = rng.uniform(-np.pi, np.pi, 1), rng.uniform(-np.pi, np.pi, len(nxt))
        if trial % 3 == 0:  # a bin of the outer ring 1 um inside a corner of the first crate
            b = ahead.crates
            c, s = np.cos(b.headings[0]), np.sin(b.headings[0])
            hx_, hz_ = b.halves[0] * (1 - 1e-6)
            corner = b.centers[0] + [hx_ * c + hz_ * s, -hx_ * s + hz_ * c]
            u = (corner - b.centers[0]) / np.hypot(*(corner - b.centers[0]))
            nxt[0] = corner + far * u  # sector 0 of the outer ring looks back along -u
            hx[0] = np.arctan2(-u[0], -u[1])
            edge += 1
        s_now, s_next = decision_states(spec, snap, ahead, now, hn, nxt, hx, np.full(len(nxt), -1))
        np.testing.assert_array_equal(s_now, current_state(spec, snap, now, hn))
        np.testing.assert_array_equal(s_next, predicted_state(spec, ahead, nxt, hx))
        if trial % 3 == 0:  # sector 0 of the outer ring is in the crate
            edge_hit += int(s_next[0, (spec.rings - 1) * spec.sectors])
        reach = np.hypot(*snap.crates.halves.T)
        gap = np.hypot(*(nxt[:, None] - ahead.crates.centers).transpose(2, 0, 1))
        left_out += int((gap.min(axis=0) > far + reach).any())
        occupied += int(s_next[:, : spec.n_bins].any())
    assert edge == edge_hit == 100 and left_out > 100 and occupied > 100


def test_dense_bins_equal_the_crates_near_each_agent():
    # Bins exactly on crate edges and corners: a crate's half size is a multiple of the bin grid.
    rng = np.random.default_rng(3)
    crates = [Crate((1.5, 1.5), Track.static((0.75, 0.0)))]
    crates += [
        Crate(
            tuple(rng.uniform(0.3, 2, 2)), Track.static(rng.uniform(-4, 4, 2), rng.uniform(-3, 3))
        )
        for _ in range(5)
    ]
    snap = World(crates).at(0)
    pos = np.vstack([np.zeros((1, 2)), rng.uniform(-4, 4, (400, 2))])
    head = np.concatenate([[0.0], rng.uniform(-np.pi, np.pi, 400)])
    batched = occupancy(SPEC, snap, pos, head)  # 401 agents: the crates near each one
    assert batched[0].any() and 0.02 < batched.mean() < 0.5
    for i in range(len(pos)):  # one agent: every bin against every crate
        np.testing.assert_array_equal(
            occupancy(SPEC, snap, pos[i : i + 1], head[i : i + 1])[0], batched[i]
        )


def test_plain_float_sight_lines_equal_the_slab_test():
    rng = np.random.default_rng(5)
    boxes = make_boxes(
        rng.uniform(-4, 4, (6, 2)), rng.uniform(0.3, 2.5, (6, 2)), rng.uniform(-3, 3, 6)
    )
    a = rng.uniform(-6, 6, (3000, 2))
    b = a + rng.normal(0, 3, (3000, 2))
    # Grazing and degenerate ones: through corners, along edges, zero length, axis-parallel.
    corners = box_corners(boxes).reshape(-1, 2)
    c = corners[rng.integers(0, len(corners), 600)]
    a = np.vstack([a, c, c, c - [2.0, 0.0], c, boxes.centers])
    b = np.vstack(
        [b, c + rng.normal(0, 2, (600, 2)), c, c + [2.0, 0.0], c + [0.0, 3.0], boxes.centers]
    )
    edge = make_boxes([[0.0, 0.0]], [[2.0, 1.0]])
    grazing = np.array(
        [[-3.0, 0.5, 3.0, 0.5], [1.0, -2.0, 1.0, 2.0], [0.0, 1.5, 2.0, -0.5], [2.0, 0.0, 1.0, 0.0]]
    )
    for segs, bx in (((a, b), boxes), ((grazing[:, :2], grazing[:, 2:]), edge)):
        want = segments_hit_boxes(*segs, bx).any(axis=-1)
        np.testing.assert_array_equal(_blocked_floats(*segs, bx), want)
    assert 0.2 < want.mean() <= 1.0
    # From one eye to many points, a few at a time (one decision's lines): the same answers.
    for i, eye in enumerate((*a[:40], *c[:40], *corners)):
        ends = b[rng.integers(0, len(b), 12 if i % 2 else 20)]  # 20 x 6 pairs: the array test
        want = segments_hit_boxes(eye, ends, boxes).any(axis=-1)
        np.testing.assert_array_equal(lines_blocked(eye, ends, boxes), want)


def test_one_enemy_sight_equals_all_enemies():
    from control.world.sight import enemy_sees, enemy_sees_one

    rng = np.random.default_rng(9)
    crates = [
        Crate(tuple(rng.uniform(0.5, 2, 2)), Track.static(rng.uniform(-4, 4, 2))) for _ in range(4)
    ]
    enemies = [
        Enemy(Track.static((-5.0, 0.0), 1.2), fov=np.radians(120), view_range=7.0),
        Enemy(Track.static((4.0, 4.0)), present=((0.0, 1.0),)),
        Enemy(Track.static((0.0, -5.0))),
    ]
    pts = rng.uniform(-6, 6, (500, 2))
    # The first enemy's eye, and its field of view's edges at 3 m and at its range.
    edge = 1.2 + np.array([-1, 1, -1, 1]) * np.radians(60) * (1 + np.array([0, 0, 1, -1]) * 1e-12)
    reach = np.array([3.0, 3.0, 7.0, 7.0])
    pts[:5] = [[-5.0, 0.0], *np.column_stack([-5 + reach * np.sin(edge), reach * np.cos(edge)])]
    for t in (0.5, 2.0):
        snap = World(crates, enemies).at(t)
        every = enemy_sees(snap, pts)
        assert every.any()
        for e in range(3):
            np.testing.assert_array_equal(enemy_sees_one(snap, pts, e), every[:, e])
            for i in range(500):  # one point: plain floats throughout
                assert enemy_sees_one(snap, pts[i : i + 1], e)[0] == every[i, e], (t, e, i)
        mem = rng.integers(-1, 3, 500)
        want = np.where(mem >= 0, every[np.arange(500), np.maximum(mem, 0)], False)
        np.testing.assert_array_equal(enemy_sees_one(snap, pts, mem), want)
