"""The live session (control.live): user-moved crates, immediate replans, scripted events, and the
live demo's acceptance: three pushes onto the agent's path, on a real Bandai Namco graph with a
controller trained by `pipeline train`."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import train_on_clips

from control.evaluate.runs import evaluate
from control.evaluate.starts import start_node
from control.live.events import Event, load_script, parse_events
from control.live.session import BLOCK_ROOM, LiveSession
from control.live.world import LiveWorld, path_distance, point_along
from control.world.geometry import segments_hit_boxes
from control.world.scenes import list_scenes, load_scene
from graph.branches import LOOKAHEAD
from mocap import quat
from mocap.errors import ConfigError

# Walking and both kinds of turn (runs left out: a graph with a few runs lets the agent run off
# in a straight line it has no transition out of).
CLIPS = (
    [f"dataset-2_walk_normal_{i:03d}.bvh" for i in range(1, 7)]
    + [f"dataset-2_walk-turn-left_normal_{i:03d}.bvh" for i in range(1, 7)]
    + [f"dataset-2_walk-turn-right_normal_{i:03d}.bvh" for i in range(1, 7)]
)
PUSH_TIMES = (2.0, 7.0, 12.0)
AHEAD = 4.5  # m along the agent's path where each push lands the crate
FRAMES = 1200  # 40 s


@pytest.fixture(scope="module")
def trained(tmp_path_factory, bandai_dir):
    """(graph, SimGraph, controller, graph path, controller path): a graph of 18 real clips and
    a controller trained on it by `pipeline train` (30 states x 100 alphas, no Dask)."""
    args = ("--states", "30", "--alphas", "100", "--seed", "0")
    return train_on_clips(tmp_path_factory.mktemp("live"), bandai_dir, CLIPS, *args)


def _session(trained, events=(), **kw):
    g, sim, ctl, _, _ = trained
    kw.setdefault("hold_crates", True)
    kw.setdefault("node", start_node(sim, ("walk",)))
    s = LiveSession(ctl, sim, kw.pop("scene", "crate-push"), **kw)
    s.schedule(list(events))
    return s


def _pushes():
    return [Event(t, "block", crate="pushed", ahead=AHEAD, duration=0.3) for t in PUSH_TIMES]


# --- scripts ---------------------------------------------------------------------------------


def test_script_toml_and_json_give_the_same_sorted_events(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text(
        '[[events]]\nt = 4.0\naction = "target"\nto = [1, -2.5]\n\n'
        '[[events]]\nt = 1.5\naction = "move"\ncrate = "pushed"\nto = [0, 0]\nduration = 0.5\n\n'
        '[[events]]\nt = 2.0\naction = "block"\ncrate = 0\nahead = 3\n'
    )
    js = tmp_path / "s.json"
    js.write_text(
        json.dumps(
            [
                {"t": 4.0, "action": "target", "to": [1, -2.5]},
                {"t": 1.5, "action": "move", "crate": "pushed", "to": [0, 0], "duration": 0.5},
                {"t": 2, "action": "block", "crate": 0, "ahead": 3},
            ]
        )
    )
    a, b = load_script(toml), load_script(js)
    assert a == b
    assert [e.t for e in a] == [1.5, 2.0, 4.0]
    assert a[0] == Event(1.5, "move", "pushed", (0.0, 0.0), 0.5)
    assert a[1].ahead == 3.0 and a[2].to == (1.0, -2.5)


@pytest.mark.parametrize(
    "items, problem",
    [
        ([{"t": 1, "action": "fly"}], "action must be one of"),
        ([{"t": 1, "action": "move", "crate": 0}], "needs to = [x, z]"),
        ([{"t": 1, "action": "block"}], "needs a crate"),
        ([{"action": "pause"}], "events[0].t: missing"),
        ([{"t": -1, "action": "pause"}], ">= 0"),
        ([{"t": 1, "action": "pause", "when": 2}], "unknown key 'when'"),
        ([{"t": 1, "action": "target", "to": [1, "a"]}], "events[0].to: expected [x, z]"),
        ([{"t": "soon", "action": "pause"}], "events[0].t: expected a number"),
        ([{"t": 1, "action": "block", "crate": 0, "ahead": 0}], "ahead must be > 0"),
    ],
)
def test_script_errors_name_the_file_entry_and_problem(items, problem):
    with pytest.raises(ConfigError) as err:
        parse_events(items, "bad.json")
    assert str(err.value).startswith("bad.json: events[0]")
    assert problem in str(err.value)


def test_script_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[events]\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_script(bad)
    with pytest.raises(ConfigError, match="no such script"):
        load_script(tmp_path / "none.json")
    other = tmp_path / "events.yaml"
    other.write_text("x")
    with pytest.raises(ConfigError, match="must be a .toml or .json"):
        load_script(other)


# --- the world the user moves --------------------------------------------------------------


def test_live_world_slides_a_moved_crate_then_holds_it():
    scene = load_scene("crate-push")
    w = LiveWorld(scene.world)
    before = w.at(3.0).crates.centers[1].copy()
    here = w.at(2.0).crates.centers[0].copy()
    w.move_crate(0, (1.0, -2.0), t=2.0, duration=0.5)
    mid = w.at(2.25)
    np.testing.assert_allclose(mid.crates.centers[0], (here + np.array([1.0, -2.0])) / 2)
    np.testing.assert_allclose(mid.crate_velocity[0], (np.array([1.0, -2.0]) - here) / 0.5)
    late = w.at(9.5)  # the scene's own push at 9.5 s is overridden: the crate stays put
    np.testing.assert_allclose(late.crates.centers[0], [1.0, -2.0])
    np.testing.assert_allclose(late.crate_velocity[0], [0.0, 0.0])
    np.testing.assert_allclose(w.at(3.0).crates.centers[1], before)  # others untouched
    assert w.crate_at((1.0, -2.0), 3.0) == 0 and w.crate_at((0.0, 5.5), 3.0) == -1
    assert w.settle == 2.5


def test_hold_keeps_pushed_crates_still_and_sliders_moving():
    push = LiveWorld(load_scene("crate-push").world, hold=True)
    np.testing.assert_allclose(push.at(3.0).crates.centers[0], [-3.5, 3.5])  # scene: (-3.5, 0)
    patrol = LiveWorld(load_scene("patrol").world, hold=True)
    a, b = patrol.at(0.0).crates.centers[2], patrol.at(2.0).crates.centers[2]
    assert np.hypot(*(a - b)) > 1.0  # sliding crates are not held


def test_point_along_and_path_distance_by_hand():
    line = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])
    np.testing.assert_allclose(point_along(line, 2.0), [2.0, 0.0])
    np.testing.assert_allclose(point_along(line, 5.0), [3.0, 2.0])
    np.testing.assert_allclose(point_along(line, 99.0), [3.0, 4.0])
    assert path_distance(line, line) == 0.0
    # The straight line to (3, 4) is 2.4 m from the corner (3, 0) at its closest.
    assert path_distance(line, np.array([[0.0, 0.0], [3.0, 4.0]])) == pytest.approx(2.4, abs=0.02)


# --- the session -----------------------------------------------------------------------------


def test_without_input_the_session_plays_exactly_the_evaluation_run(trained):
    g, sim, ctl, _, _ = trained
    node = start_node(sim, ("walk",))
    scene = load_scene("hide")
    run = evaluate(ctl, sim, scene, 300, node=node)
    s = LiveSession(ctl, sim, scene, node=node)
    recs = s.run(300)
    np.testing.assert_allclose(np.array([r.root for r in recs]), run.roots[:-1], atol=1e-12)
    np.testing.assert_array_equal([r.frame for r in recs], run.frames)
    np.testing.assert_array_equal([r.collide for r in recs], run.collide)
    np.testing.assert_array_equal([r.seen for r in recs], run.seen)
    assert sum(r.decided for r in recs) == len(run.decision_frame)


def test_a_moved_crate_replans_at_once_around_it(trained):
    s = _session(trained)
    s.run(45)
    path = s.last.path
    to = point_along(s.current_path(), 3.0)
    s.move_crate("pushed", to)  # a jump onto the way 3 m ahead
    rec = s.step()
    grown = s.world.at(rec.t).crates.subset([0]).inflated(s.world.agent_radius)
    old_hits = segments_hit_boxes(path[:-1], path[1:], grown).any()
    new_hits = segments_hit_boxes(rec.path[:-1], rec.path[1:], grown).any()
    assert old_hits and not new_hits
    assert rec.replanned and s.plan.t == rec.t
    assert path_distance(path, rec.path) > 0.5


def test_a_crate_moved_while_paused_shows_the_new_plan_at_once(trained):
    s = _session(trained)
    s.run(30)
    s.pause()
    s.step()
    t, root = s.t, s.root
    s.move_crate("pushed", point_along(s.current_path(), 3.0))
    rec = s.step()
    assert rec.paused and rec.replanned and s.t == t
    np.testing.assert_array_equal(s.root, root)  # the agent did not move
    grown = s.world.at(t).crates.subset([0]).inflated(s.world.agent_radius)
    assert not segments_hit_boxes(rec.path[:-1], rec.path[1:], grown).any()


def test_a_block_covers_neither_the_target_nor_the_agent(trained):
    s = _session(trained)
    s.run(30)
    size = np.array(s.world.crates[0].size)
    clear = 0.5 * math.hypot(*size) + s.world.agent_radius + 0.3  # 1.73 m for this crate
    target = point_along(s.current_path(), 5.0)
    s.set_target(target)
    s.step()
    to = s.block("pushed", ahead=4.5)  # beyond the path's end, less the clearance
    rec = s.step()
    assert np.hypot(*(to - target)) == pytest.approx(clear, abs=0.02)
    assert s.plan.target_free and np.allclose(rec.path[-1], target)
    # Asked to land right in front of the agent, it lands the clearance + BLOCK_ROOM ahead.
    s = _session(trained)
    s.run(30)
    path = s.current_path()
    to = s.block("pushed", ahead=0.2)
    np.testing.assert_allclose(to, point_along(path, clear + BLOCK_ROOM), atol=1e-9)
    # No room between an agent 3 m from the target and the target: the crate stays.
    s = _session(trained)
    s.run(30)
    s.set_target(point_along(s.current_path(), 3.0))
    s.step()
    before = s.world.at(s.t).crates.centers[0].copy()
    assert s.block("pushed", ahead=4.5) is None
    s.step()
    np.testing.assert_allclose(s.world.at(s.t).crates.centers[0], before)


def test_pause_resume_restart_and_scene_switch_by_script(trained):
    events = [
        Event(1.0, "pause"),
        Event(2.0, "resume"),
        Event(3.0, "target", to=(-8.0, 1.0)),
        Event(3.5, "restart"),
        Event(4.0, "scene", scene="hide"),
    ]
    s = _session(trained, events, hold_crates=False)
    fps = s.fps
    by_clock = {}
    for _ in range(int(5 * fps)):
        rec = s.step()
        by_clock[round(rec.clock * fps)] = rec
    paused = [r for r in s.records if r.paused]
    assert len(paused) == round(fps)  # one second of frames
    assert paused[0].clock == 1.0 and paused[0].t == 1.0
    assert by_clock[round(2.5 * fps)].t == pytest.approx(1.5)  # world time stopped for 1 s
    after_target = by_clock[round(3.0 * fps)]  # applied before this frame planned
    np.testing.assert_allclose(after_target.path[-1], [-8.0, 1.0])
    restarted = by_clock[round(3.5 * fps)]
    assert restarted.t == 0.0
    np.testing.assert_allclose(restarted.root[:2], load_scene("crate-push").start)
    np.testing.assert_allclose(restarted.target, load_scene("crate-push").target)
    assert s.scene.name == "hide" and len(s.world.crates) == 4
    assert s.t == pytest.approx(1.0)  # the scene switched 1 s of frames ago
    assert by_clock[round(4.0 * fps)].t == 0.0
    assert [e.action for _, _, e in s.fired] == [e.action for e in events]
    assert "hide" in list_scenes()


def test_scheduled_events_are_checked_against_their_scenes(trained):
    s = _session(trained)
    with pytest.raises(
        ConfigError, match=r"event 0 \(move at 1 s\): scene crate-push has no crate 'lid'"
    ):
        s.schedule([Event(1.0, "move", crate="lid", to=(0.0, 0.0))])
    with pytest.raises(ConfigError, match="event 1 .*has no crate 7"):
        s.schedule([Event(1.0, "scene", scene="hide"), Event(2.0, "block", crate=7)])
    with pytest.raises(ConfigError, match="event 0 .*no scene named 'moon'"):
        s.schedule([Event(1.0, "scene", scene="moon")])
    s.schedule([Event(1.0, "scene", scene="hide"), Event(2.0, "block", crate="corner")])
    assert len(s.queue) == 2


def test_arrival_is_the_first_frame_within_the_radius(trained):
    s = _session(trained)
    s.run(10)
    near = s.root[:2] + np.array([0.2, 0.0])
    s.set_target(near)
    rec = s.step()
    assert s.reached_at == rec.t  # 0.2 m < 0.5 m on the first frame after
    np.testing.assert_allclose(rec.path[-1], near)


def test_skeleton_is_posed_at_the_agent(trained):
    g = trained[0]
    s = _session(trained)
    for rec in s.run(60)[::7]:
        joints = s.joints(rec)
        p = g.skeleton.pelvis
        np.testing.assert_allclose(joints[p, [0, 2]], rec.root[:2], atol=1e-6)
        assert 0.7 < joints[p, 1] < 1.2  # a standing adult's pelvis height in meters
        assert -0.05 < joints[:, 1].min() < 0.2  # the feet on the ground
        # The pelvis faces the root heading.
        from graph.walk import place_frames
        from mocap.skeleton import forward_kinematics

        pos, rot = place_frames(g, np.array([rec.frame]), rec.root[None])
        wr, _ = forward_kinematics(g.skeleton, pos, rot)
        h = quat.heading(wr[0, p], g.forward)
        assert math.remainder(float(h - rec.root[2]), 2 * math.pi) == pytest.approx(0, abs=1e-6)


def test_each_push_changes_the_planned_path_within_one_second(trained):
    s = _session(trained, _pushes())
    recs = s.run(int(PUSH_TIMES[-1] * s.fps) + 31)
    for t in PUSH_TIMES:
        j = int(round(t * s.fps))
        assert recs[j].events and recs[j].events[0].action == "block"
        change = [path_distance(recs[j - 1].path, recs[k].path) for k in range(j, j + 31)]
        assert max(change) > 0.5, f"push at {t} s: the plan moved only {max(change):.2f} m"
        assert all(recs[k].replanned for k in range(j, j + 9))  # every frame of the slide


def test_acceptance_three_pushes_no_collision_and_arrival(trained):
    """The crate pushed onto the agent's current path three times (4.5 m ahead, a 0.3 s
    shove each): the planned path changes within one second of each push, the agent never
    touches a crate, and it reaches the target (within 0.5 m) after the last push, in 40 s
    (training seed 0 of 30 states x 100 alphas; seeds 1, 3 and 4 pass too, seed 2 touches the
    crate in 14 frames; at 60 x 200, seeds 1-4 pass and seed 0 touches it in 33 frames)."""
    s = _session(trained, _pushes())
    assert trained[1].lookahead == LOOKAHEAD == 2.0  # the default look-ahead (graph.branches)
    recs = s.run(FRAMES)
    for t in PUSH_TIMES:
        j = int(round(t * s.fps))
        change = max(path_distance(recs[j - 1].path, recs[k].path) for k in range(j, j + 31))
        assert change > 0.5, f"push at {t} s: the plan moved only {change:.2f} m"
    hits = [r.t for r in recs if r.collide]
    assert not hits, f"{len(hits)} frames in collision, first at {hits[0]:.2f} s"
    assert s.reached_at is not None, (
        f"never reached: closest {min(np.hypot(*(r.root[:2] - s.target)) for r in recs):.2f} m"
    )
    assert s.reached_at > PUSH_TIMES[-1]


def test_the_live_skeleton_inertializes_transitions_as_an_exported_run_does(trained):
    """LiveSession(inertial=True, feet as played): joints() of each frame played is the batch
    inertialization (graph.inertia) of the frames and roots the session played."""
    from graph.inertia import inertialize
    from graph.walk import place_frames
    from mocap.skeleton import forward_kinematics

    g = trained[0]
    s = _session(trained, foot_lock=False, inertial=True)
    shown, frames, roots = [], [], []
    for _ in range(240):
        rec = s.step()
        shown.append(s.joints())
        frames.append(rec.frame)
        roots.append(rec.root)
    frames, roots = np.array(frames), np.array(roots)
    assert ((g.edge_kind[g.frame_edge[frames]] == 1) & (np.diff(frames, prepend=-1) == 1)).any()
    pos, rot, _ = inertialize(g, frames, *place_frames(g, frames, roots))
    want = forward_kinematics(g.skeleton, pos, rot)[1]
    np.testing.assert_allclose(np.array(shown), want, atol=1e-6)
    # ... and not the frames as stored: the transitions played were changed.
    assert not np.allclose(want, forward_kinematics(g.skeleton, *place_frames(g, frames, roots))[1])
