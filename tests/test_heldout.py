"""The held-out benchmark: the success rule on hand-made runs, the hidden-route check against
hand-made scenes (sight checked independently with shapely), the generator's determinism and seed
streams, the prior-mean controller, and `pipeline benchmark` end to end on the toy graph."""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest
from shapely.geometry import LineString, Polygon

from control.evaluate.benchmark import (
    outcome,
    prior_mean_controller,
    seed_groups,
    settle_frame,
    success,
    summarize_benchmark,
)
from control.evaluate.heldout_scenarios import (
    HELDOUT_TAG,
    KIND_NAMES,
    heldout_rng,
    heldout_scenario,
)
from control.evaluate.routes import RouteGrid, route_check
from control.evaluate.runs import Run, evaluate
from control.learn.controller import greedy_path_following
from control.learn.settings import TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.toy import toy_graph
from control.world.geometry import box_corners, discs_hit_boxes
from control.world.model import Crate, Enemy, Track, World
from control.world.reward import RewardWeights
from control.world.scenario import random_scenario
from control.world.scenes import Scene
from graph.io import save_graph
from pipeline.argtypes import SEED_MAX
from pipeline.cli import main


def hand_run(distance: np.ndarray, collide=None, seen_frames: int = 0, fps: float = 30.0) -> Run:
    """A Run whose root is `distance` (T,) m east of the target (0, 0), colliding where `collide`
    (T,) is set and seen on its first `seen_frames` frames."""
    t = len(distance)
    roots = np.zeros((t + 1, 3))
    roots[:-1, 0] = distance
    roots[-1, 0] = distance[-1]
    flags = np.zeros(t, dtype=bool)
    seen_ = flags.copy()
    seen_[:seen_frames] = True
    return Run(
        "hand",
        "hand",
        fps,
        RewardWeights(),
        np.zeros(2),
        roots,
        np.zeros(t, np.int64),
        np.zeros((t, 2)),
        flags if collide is None else np.asarray(collide),
        seen_,
        np.zeros(t),
        np.zeros(t),
        np.zeros(0, np.int64),
        np.zeros(0, np.int64),
        np.zeros((0, 1), np.int64),
        np.zeros((0, 1)),
        np.zeros(0, np.int64),
    )


def approach(t: int, arrive: int) -> np.ndarray:
    """(t,) m: walking in from 3 m, at 0.4 m from frame `arrive` on."""
    d = np.full(t, 0.4)
    d[:arrive] = np.linspace(3.0, 0.6, arrive)
    return d


def test_arrived_and_stayed_succeeds():
    run = hand_run(approach(200, 60))
    assert settle_frame(run) == 60
    o = outcome(run, 0)
    assert o.success and o.arrived and o.arrival_s == pytest.approx(2.0)
    # The radius is inclusive: 0.5 m exactly is in.
    assert settle_frame(hand_run(np.r_[np.full(10, 0.6), np.full(10, 0.5)])) == 10


def test_leaving_again_fails_and_coming_back_counts_from_the_return():
    d = approach(200, 60)
    d[150:] = 0.8  # walks off and ends outside
    assert settle_frame(hand_run(d)) is None and not outcome(hand_run(d), 0).success
    d[180:] = 0.3  # ... and comes back for good at frame 180
    assert settle_frame(hand_run(d)) == 180
    assert outcome(hand_run(d), 0).arrival_s == pytest.approx(6.0)


def test_contact_on_one_percent_of_frames_fails():
    d = approach(200, 60)
    two = np.zeros(200, dtype=bool)
    two[[5, 6]] = True  # 2 of 200 frames: exactly 1%
    o = outcome(hand_run(d, two), 0)
    assert o.contact_pct == pytest.approx(1.0) and not o.clean and not o.success
    two[6] = False  # 0.5%
    assert outcome(hand_run(d, two), 0).success


def test_seen_one_frame_more_than_allowed_fails():
    d = approach(200, 60)
    assert outcome(hand_run(d, seen_frames=7), 7).success
    o = outcome(hand_run(d, seen_frames=8), 7)
    assert o.arrived and o.clean and not o.unseen and not o.success


# A walled 12 m x 12 m arena split by a wall at x = 0 with one door (|z| < 0.8) in it; the agent
# starts in the west room, the target is in the east room; a guard at (5, 0) looks west at the
# door (40 degree field of view, unlimited range).
WALL = 0.4


def arena(door_shield: bool, guard_heading: float = -0.5 * math.pi) -> Scene:
    static = Track.static
    crates = [
        Crate((13.0, WALL), static((0.0, 6.2))),
        Crate((13.0, WALL), static((0.0, -6.2))),
        Crate((WALL, 13.0), static((6.2, 0.0))),
        Crate((WALL, 13.0), static((-6.2, 0.0))),
        Crate((WALL, 5.2), static((0.0, 3.4))),  # the split, z from 0.8 to 6
        Crate((WALL, 5.2), static((0.0, -3.4))),
    ]
    if door_shield:  # a crate in the guard's way to the door: x 1.8-2.2, z -1.2-1.2
        crates.append(Crate((WALL, 2.4), static((2.0, 0.0))))
    guard = Enemy(static((5.0, 0.0), guard_heading), None, math.radians(40), math.inf, False)
    world = World(crates, [guard])
    return Scene("arena", world, np.array([-4.0, 4.0]), 0.0, np.array([4.0, 4.0]), 600)


def shapely_seen(scene: Scene, points: np.ndarray) -> np.ndarray:
    """(N,) bool: the guard sees each point (N, 2), computed with shapely instead of
    control.world.sight: within its field of view, and its sight line meets no crate polygon."""
    snap = scene.world.at(0.0)
    eye = snap.enemy_position[0]
    polys = [Polygon(c) for c in box_corners(snap.crates)]
    out = []
    for p in points:
        d = p - eye
        off = (math.atan2(d[0], d[1]) - snap.enemy_heading[0] + math.pi) % (2 * math.pi) - math.pi
        in_fov = abs(off) <= 0.5 * snap.enemy_fov[0]
        line = LineString([tuple(eye), tuple(p)])
        out.append(in_fov and not any(line.intersects(q) for q in polys))
    return np.array(out)


def test_a_guard_covering_the_only_door_leaves_no_hidden_route():
    scene = arena(door_shield=False)
    # Every place the agent's disc fits through the door is in the guard's sight (shapely).
    door = np.array([(x, z) for x in np.linspace(-0.2, 0.2, 5) for z in np.linspace(-0.5, 0.5, 9)])
    assert shapely_seen(scene, door).all()
    check = route_check(scene)
    assert check.reachable and not check.hidden
    # In sight: the door itself (x -0.5 to 0.5, 1 m) and, east of it, the guard's cone
    # (|z| <= (5 - x) tan 20 deg) until its edge, >= 1.07 m from the door's corner (0.5, 0.5):
    # >= 2.07 m, at the grid's fastest 1.12 m/s >= 1.85 s >= 55 frames. One way: down the wall
    # from z = 0.92 (where the sight line through the door starts), 0.42 m, the door, 1.07 m
    # out: <= 2.6 m, at the grid's slowest 1.0 m/s (plus a step of rounding) <= 90 frames.
    assert 55 <= check.seen_frames <= 90


def test_a_crate_shading_the_door_opens_a_hidden_route():
    scene = arena(door_shield=True)
    check = route_check(scene)
    assert check.reachable and check.hidden and check.seen_frames == 0
    # The route found: every point, at its time, clear of crates and out of sight (shapely),
    # steps within walking speed, from the start to the target.
    path, grid = check.path, RouteGrid()
    crates = scene.world.at(0.0).crates
    assert not discs_hit_boxes(path, scene.world.agent_radius, crates).any()
    assert not shapely_seen(scene, path).any()
    assert np.hypot(*np.diff(path, axis=0).T).max() <= grid.speed * grid.step
    assert np.hypot(*(path[0] - scene.start)) <= grid.cell
    assert np.hypot(*(path[-1] - scene.target)) <= grid.arrive_radius
    assert (path[:, 0] < 0).any() and (path[:, 0] > 0).any()  # through the door


def test_a_guard_facing_a_wall_sees_nothing():
    check = route_check(arena(door_shield=False, guard_heading=0.5 * math.pi))
    assert check.hidden and check.seen_frames == 0
    # The shortest way, through the door's free band (|z| <= 0.5): 2 x |(4, 3.5)| = 10.63 m, at
    # the grid's 1.0-1.12 m/s: 9.5-10.6 s, in whole 0.5 s steps.
    assert 9.5 <= check.earliest <= 11.0


def test_a_walled_in_target_is_unreachable():
    static = Track.static
    ring = [
        Crate((3.0, 0.4), static((4.0, 5.3))),
        Crate((3.0, 0.4), static((4.0, 2.7))),
        Crate((0.4, 3.0), static((5.3, 4.0))),
        Crate((0.4, 3.0), static((2.7, 4.0))),
    ]
    scene = Scene("boxed", World(ring), np.array([-4.0, 0.0]), 0.0, np.array([4.0, 4.0]), 300)
    check = route_check(scene)
    assert not check.reachable and check.seen_frames == -1 and len(check.path) == 0


def test_a_guard_leaving_lets_a_waiting_route_through():
    # The door guard leaves after 6 s: waiting in the west room, then walking through, is hidden.
    scene = arena(door_shield=False)
    world = scene.world
    gone = Enemy(world.enemies[0].track, ((0.0, 6.0),), world.enemies[0].fov, math.inf, False)
    scene.world = World(world.crates, [gone])
    check = route_check(scene)
    assert check.hidden
    # At the door (|x| < 0.5) only once the guard has gone.
    times = np.arange(len(check.path)) * RouteGrid().step
    assert times[np.abs(check.path[:, 0]) < 0.5].min() >= 6.0


@pytest.fixture(scope="module")
def variants() -> dict:
    """Variant 0 of every kind."""
    return {kind: heldout_scenario(kind, 0) for kind in KIND_NAMES}


def same_scene(a: Scene, b: Scene) -> bool:
    crates = len(a.world.crates) == len(b.world.crates) and all(
        ca.size == cb.size and np.array_equal(ca.track.values, cb.track.values)
        for ca, cb in zip(a.world.crates, b.world.crates, strict=False)
    )
    enemies = [e.track.values.tolist() for e in a.world.enemies] == [
        e.track.values.tolist() for e in b.world.enemies
    ]
    return (
        crates
        and enemies
        and np.array_equal(a.start, b.start)
        and np.array_equal(a.target, b.target)
        and a.start_heading == b.start_heading
    )


def test_the_generator_is_deterministic(variants):
    for kind in ("sentry", "patrol", "sliders"):  # static, moving enemies, moving crates
        again = heldout_scenario(kind, 0)
        assert again.attempt == variants[kind].attempt
        assert same_scene(again.scene, variants[kind].scene)
        assert again.node_draw == variants[kind].node_draw
    assert not same_scene(heldout_scenario("sentry", 1).scene, variants["sentry"].scene)
    assert not same_scene(heldout_scenario("sentry", 0, 1).scene, variants["sentry"].scene)


def test_every_variant_keeps_the_generators_promises(variants):
    for kind, sc in variants.items():
        scene = sc.scene
        assert sc.kind == kind and scene.name == f"{kind}-0" and scene.frames == 1200
        assert 7.0 <= np.hypot(*(scene.target - scene.start)) <= 12.0
        assert sc.route.reachable and sc.seen_allowed == (
            0 if sc.route.hidden else sc.route.seen_frames
        )
        for t in np.arange(0.0, 40.0, 0.25):
            snap = scene.world.at(t)
            if snap.n_crates:  # the target clear at every time, the start at t = 0
                assert not discs_hit_boxes(scene.target, 0.6, snap.crates).any()
                assert t > 0 or not discs_hit_boxes(scene.start, 0.7, snap.crates).any()
    assert variants["sentry"].route.hidden
    assert all(
        not e.present and e.fov < math.radians(121) for e in variants["sentry"].scene.world.enemies
    )
    assert [len(variants[k].scene.world.enemies) for k in ("corridor", "sliders", "pushed")] == [
        0,
        0,
        0,
    ]


def test_heldout_seed_streams_are_disjoint_from_trainings(variants):
    # SeedSequence hashes the entropy's 32-bit words, padded with zeros to four, then the spawn
    # key. Training seeds are integers below 2**63 (two words at most), so their fourth word is
    # 0; the held-out tag's fourth word is not: no held-out stream hashes a training stream's words.
    assert SEED_MAX < 2**63 and HELDOUT_TAG >> 96 != 0
    ss = np.random.SeedSequence(HELDOUT_TAG, spawn_key=(0, 0, 0, 0))
    assert heldout_rng(0, 0, 0, 0).random() == np.random.default_rng(ss).random()
    # And empirically: the generator states differ from every training scenario's (scenario s
    # of training seed t: SeedSequence(t, spawn_key=(s, 0))) and every random_scenario(s).
    held = {
        heldout_rng(0, k, i, 0).bit_generator.state["state"]["state"]
        for k in range(len(KIND_NAMES))
        for i in range(20)
    }
    train = {
        np.random.default_rng(np.random.SeedSequence(t, spawn_key=(s, 0))).bit_generator.state[
            "state"
        ]["state"]
        for t in range(10)
        for s in range(100)
    }
    plain = {np.random.default_rng(s).bit_generator.state["state"]["state"] for s in range(1001)}
    assert len(held) == 20 * len(KIND_NAMES) and not held & train and not held & plain
    starts = {tuple(sc.scene.start) for sc in variants.values()}
    assert not starts & {tuple(random_scenario(s).start) for s in range(1001)}


def test_prior_mean_controllers_alpha_is_the_prior_means_everywhere():
    settings = TrainSettings()
    spec = settings.spec
    ctl = prior_mean_controller(settings)
    want = np.full(spec.dim + 1, -1.0)  # bins U(-3, 1): -1; distance fixed at -1
    want[spec.enemy_index] = -8.0  # U(-16, 0)
    want[spec.standing_index] = -0.5  # U(-2, 1)
    want[spec.patience_index] = 4.0  # U(0, 8)
    want[spec.contact_index] = -8.0  # U(-16, 0)
    states = (np.random.default_rng(0).random((50, spec.dim)) < 0.3).astype(float)
    assert np.array_equal(ctl.alpha(states), np.broadcast_to(want, (50, spec.dim + 1)))
    assert ctl.kind == "learned" and ctl.spec == spec


def test_seed_groups_and_their_pooled_summary():
    ctls = [prior_mean_controller(TrainSettings(seed=s)) for s in (0, 1)]
    ctls.append(prior_mean_controller(TrainSettings(seed=0, temperature=0.1)))
    groups = seed_groups(["full-s0", "full-s1", "other"], ctls)
    assert groups == {"full": ["full-s0", "full-s1"]}
    table = pd.DataFrame(
        {
            "controller": ["full-s0"] * 2 + ["full-s1"] * 2,
            "kind": ["sentry", "patrol"] * 2,
            "success": [True, True, False, True],
            "arrived": [True, True, False, True],
            "arrival_s": [10.0, 20.0, math.nan, 30.0],
            "reached_s": [10.0, 20.0, 25.0, 30.0],
            "seen_frames": [0, 4, 10, 2],
            "contact_pct": [0.0, 0.5, 2.0, 0.0],
            "reward_per_frame": [-1.0, -3.0, -5.0, -7.0],
        }
    )
    s = summarize_benchmark(table, groups).set_index(["controller", "kind"])
    pooled = s.loc[("full (mean over 2 seeds)", "overall")]
    assert pooled.runs == 4 and pooled.success_pct == 75.0 and pooled.success_sd == 25.0
    assert pooled.arrived_pct == 75.0 and pooled.reached_pct == 100.0
    assert pooled.median_arrival_s == 20.0 and pooled.seen_frames == 4.0
    assert pooled.reward_per_frame == -4.0 and pooled.contact_pct == 0.625
    assert s.loc[("full-s1", "sentry")].success_pct == 0.0
    assert math.isnan(s.loc[("full-s1", "overall")].success_sd)


@pytest.fixture(scope="module")
def toy_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    g = toy_graph()
    gpath = save_graph(root / "toy.npz", g)
    for s in (0, 1):
        prior_mean_controller(TrainSettings(seed=s)).save(root / f"full-s{s}.npz")
    return root, gpath, SimGraph.from_graph(g)


def test_benchmark_command_end_to_end(toy_files, capsys):
    root, gpath, sim = toy_files
    out = root / "out"
    args = ["benchmark", str(gpath), str(root / "full-s0.npz"), str(root / "full-s1.npz")]
    args += ["-o", str(out), "--per-kind", "1", "--kinds", "corridor", "sentry"]
    assert main([*args, "--time-limit", "14", "--plot"]) == 0
    rows = pd.read_csv(out / "benchmark-runs.csv")
    names = ["full-s0", "full-s1", "prior mean", "greedy path", "random walk"]
    assert len(rows) == 2 * len(names) and list(rows.controller.unique()) == names
    assert list(rows.kind.unique()) == ["sentry", "corridor"] and set(rows.seed) == {0}
    # A row is the success rule over an independent evaluation of its scenario.
    sc = heldout_scenario("sentry", 0, time_limit=14.0)
    run = evaluate(greedy_path_following(), sim, sc.scene, node=sc.start_node(sim))
    row = rows[(rows.controller == "greedy path") & (rows.kind == "sentry")].iloc[0]
    assert run.n_frames == 420 and row.seen_frames == int(run.seen.sum())
    assert row.success == success(run, sc) and row.seen_allowed == sc.seen_allowed
    assert row.reward_per_frame == pytest.approx(run.reward.mean())
    md = (out / "benchmark.md").read_text()
    assert "full (mean over 2 seeds)" in md and "| random walk |" in md
    for kind in ("sentry", "corridor"):  # the first controller's worst run of each kind
        assert f"`benchmark-worst-{kind}.png`" in md
        assert (out / f"benchmark-worst-{kind}.png").stat().st_size > 10_000
    out_text, err = capsys.readouterr()
    assert "| controller | sentry | corridor | overall |" in out_text and "wrote" not in out_text
    listed = sorted(re.findall(r"^wrote (\S+)$", err, flags=re.M))  # each file, on stderr
    assert "%|" not in err and "\r" not in err  # no bar: stderr is not a terminal
    assert listed == sorted(str(p) for p in out.iterdir())


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--per-kind", "0"], "argument --per-kind"),
        (["--kinds", "bogus"], "argument --kinds: invalid choice"),
        (["--seed-base", "-1"], "argument --seed-base"),
        (["--time-limit", "nan"], "--time-limit nan: expected a number in (0, 3600]"),
        (["--no-baselines"], "nothing to run"),
        (["nothere.npz"], "nothere.npz: no such controller file"),
    ],
)
def test_benchmark_bad_input_is_one_line_and_exit_2(toy_files, capsys, extra, message):
    root, gpath, _ = toy_files
    assert main(["benchmark", str(gpath), *extra, "-o", str(root / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (root / "bad").exists()
