"""Loaders refuse bad input with the project's one-line errors naming the file and the problem.

Every bad input is made here in tmp_path from a tiny good one (no shared data, no slow builds):
a .npy renamed .npz and bad format versions (mocap.artifacts), wrong scalar fields of a
controller, corrupt skeletons and indices of a graph, unreadable and oversized scenes, and
implausible BVH frame times.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from control.learn.controller import Controller, greedy_path_following
from control.world.scenario import ScenarioSpec
from control.world.scenes import MAX_CRATES, load_scene
from graph.io import VERSION, load_graph
from mocap.artifacts import save_npz
from mocap.bvh import read_bvh
from mocap.errors import ArtifactError, BVHError, ConfigError


def _raw(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _rewrite(path: Path, out: Path, **changes) -> Path:
    """`path`'s arrays with `changes` (including __kind__ / __format_version__), saved as `out`."""
    data = _raw(path)
    data.update({k: np.asarray(v) for k, v in changes.items()})
    with open(out, "wb") as fh:
        np.savez(fh, **data)
    return out


def _check(exc_info, path: Path, *words: str) -> None:
    msg = str(exc_info.value)
    assert "\n" not in msg
    assert str(path) in msg or path.name in msg, msg
    for w in words:
        assert w in msg, msg


# --- graph.npz -------------------------------------------------------------------------------


def _tiny_graph(tmp_path: Path) -> Path:
    """A consistent 2-joint, 4-frame, 1-clip, 1-node graph artifact (one looping segment)."""
    n = 4
    rot = np.zeros((n, 2, 4))
    rot[..., 0] = 1.0
    arrays = {
        "fps": np.float64(30.0),
        "window": np.int64(2),
        "threshold": np.float64(0.3),
        "forward": np.array([0.0, 0.0, 1.0]),
        "skel_names": np.array(["Hips", "Spine"]),
        "skel_parents": np.array([-1, 0]),
        "skel_offsets": np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]]),
        "skel_channels": np.array(
            [
                "Xposition Yposition Zposition Zrotation Xrotation Yrotation",
                "Zrotation Xrotation Yrotation",
            ]
        ),
        "skel_end_sites": np.array([1]),
        "skel_end_offsets": np.array([[0.0, 0.1, 0.0]]),
        "positions": np.zeros((n, 2, 3)),
        "rotations": rot,
        "frame_delta": np.zeros((n, 3)),
        "frame_edge": np.zeros(n, dtype=np.int64),
        "frame_clip": np.zeros(n, dtype=np.int64),
        "frame_clip_frame": np.arange(n),
        "edge_src": np.array([0]),
        "edge_dst": np.array([0]),
        "edge_start": np.array([0]),
        "edge_len": np.array([n]),
        "edge_kind": np.array([0], dtype=np.int8),
        "edge_cost": np.array([0.0]),
        "edge_offset": np.zeros((1, 3)),
        "edge_align": np.zeros((1, 3)),
        "node_clip": np.array([0]),
        "node_frame": np.array([0]),
        "node_out_ptr": np.array([0, 1]),
        "node_out_edges": np.array([0]),
        "node_default_edge": np.array([0]),
        "branch_nodes": np.zeros(0, dtype=np.int64),  # one out-edge: no branch point
        "clip_names": np.array(["walk"]),
        "clip_kinds": np.array(["walk"]),
        "clip_frames": np.array([n]),
        "lookahead": np.array([2.0]),
        "info_keys": np.zeros(0, dtype=str),
        "info_values": np.zeros(0),
        "frame_contact": np.zeros((n, 0, 2), dtype=bool),  # no legs
        "contact_ground": np.zeros((0, 2)),
        "target_positions": np.zeros((0, 2, 2, 3)),  # no transitions
        "target_rotations": np.zeros((0, 2, 2, 4)),
        "target_contact": np.zeros((0, 2, 0, 2), dtype=bool),
    }
    return save_npz(tmp_path / "graph.npz", "graph", VERSION, arrays)


def test_the_tiny_graph_is_good(tmp_path):
    g = load_graph(_tiny_graph(tmp_path))
    assert g.skeleton.n_joints == 2 and g.window == 2


def test_a_npy_file_renamed_npz_is_not_a_skulk_artifact(tmp_path):
    path = tmp_path / "plain.npz"
    with open(path, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    _check(e, path, "not a skulk artifact")


@pytest.mark.parametrize(
    "version, shown",
    [(np.array("abc"), "'abc'"), (np.array([1, 1]), "shape (2,)"), (np.array(1.7), "1.7")],
)
def test_a_format_version_that_is_not_a_whole_number(tmp_path, version, shown):
    path = _rewrite(_tiny_graph(tmp_path), tmp_path / "v.npz", __format_version__=version)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    _check(e, path, "format version must be a whole number", shown)


def test_a_whole_float_format_version_still_reads(tmp_path):
    version = np.array(float(VERSION))
    path = _rewrite(_tiny_graph(tmp_path), tmp_path / "v.npz", __format_version__=version)
    assert load_graph(path).n_nodes == 1


def test_a_kind_that_is_an_array(tmp_path):
    path = _rewrite(_tiny_graph(tmp_path), tmp_path / "k.npz", __kind__=np.array(["graph"] * 2))
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    _check(e, path, "expected a graph artifact")


def _bad_graph(tmp_path, **changes) -> Path:
    good = _tiny_graph(tmp_path)
    return _rewrite(good, tmp_path / "bad.npz", **changes)


CHANNELS = "Zrotation Xrotation Yrotation"


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"skel_channels": np.array(["bogus", "bogus"])}, "unknown channel name 'bogus'"),
        ({"skel_channels": np.array([CHANNELS, "Zrotation Xrotation"])}, "2 rotation channels"),
        ({"skel_channels": np.array([CHANNELS, "Zrotation Zrotation Yrotation"])}, "twice"),
        ({"skel_end_sites": np.array([999])}, "End Site parent 999"),
        ({"skel_end_sites": np.array([-1])}, "End Site parent -1"),
        ({"skel_parents": np.array([-1, -7])}, "joint 1 has parent -7"),
        ({"skel_parents": np.array([-1, -1])}, "one root only"),
        ({"skel_parents": np.array([-1, 1])}, "joint 1 has parent 1"),
        ({"skel_parents": np.array([0, 0])}, "root (joint 0) has parent 0"),
        ({"skel_names": np.array(["Hips", "Hips"])}, "duplicate joint name 'Hips'"),
        ({"skel_offsets": np.full((2, 3), np.nan)}, "'skel_offsets' holds NaN"),
        ({"window": np.int64(0)}, "window must be at least 1"),
        ({"frame_clip": np.full(4, 100)}, "frame_clip names a missing clip"),
        ({"frame_clip": np.full(4, -1)}, "a negative index"),
        ({"frame_clip_frame": np.array([0, 1, 2, 40])}, "frame_clip_frame runs past"),
        ({"node_frame": np.array([10**6])}, "node_frame runs past"),
        ({"edge_kind": np.array([7])}, "edge_kind is not 0 or 1"),
        # Contacts of legs the skeleton does not have (it has none).
        (
            {
                "frame_contact": np.zeros((4, 2, 2), dtype=bool),
                "contact_ground": np.zeros((2, 2)),
                "target_contact": np.zeros((0, 2, 2, 2), dtype=bool),
            },
            "frame_contact has 2 legs, the skeleton has 0",
        ),
    ],
)
def test_a_corrupt_graph_is_refused_at_load_time(tmp_path, changes, words):
    path = _bad_graph(tmp_path, **changes)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    _check(e, path, "corrupt graph" if "NaN" not in words else "graph array", words)


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"frame_contact": np.zeros((3, 0, 2), dtype=bool)}, "'frame_contact' axis 0 is 3"),
        ({"frame_contact": np.zeros((4, 0, 2))}, "'frame_contact' has dtype float64"),
        ({"contact_ground": np.zeros((1, 2))}, "'contact_ground' axis 0 is 1"),
    ],
)
def test_contacts_of_the_wrong_shape_or_dtype_are_refused(tmp_path, changes, words):
    path = _bad_graph(tmp_path, **changes)
    with pytest.raises(ArtifactError) as e:
        load_graph(path)
    _check(e, path, "graph array", words)


# --- controller.npz --------------------------------------------------------------------------


@pytest.fixture
def controller_path(tmp_path) -> Path:
    return greedy_path_following().save(tmp_path / "controller.npz")


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("k", np.array("abc"), "must be a whole number, got 'abc'"),
        ("k", np.array(2.5), "must be a whole number, got 2.5"),
        ("eps", np.array("abc"), "must be a finite number, got 'abc'"),
        ("eps", np.array(np.nan), "must be a finite number"),
        ("seed", np.array("x"), "must be a whole number, got 'x'"),
        ("seed", np.array([1, 2]), "shape (2,)"),
        ("seed", np.array(-3), "must be >= 0"),
        ("kind", np.array(3), "must be a string, got 3"),
        ("graph_checksum", np.array(["a", "b"]), "must be a string"),
        ("state_spec", np.array(8), "must be a string, got 8"),
        ("settings", np.array(["{}"]), "must be a string"),
    ],
)
def test_controller_scalar_fields_of_the_wrong_type(tmp_path, controller_path, field, value, words):
    path = _rewrite(controller_path, tmp_path / "bad.npz", **{field: value})
    with pytest.raises(ArtifactError) as e:
        Controller.load(path)
    _check(e, path, f"controller field {field!r}", words)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"sectors": "many"}, "state sectors must be a whole number, got 'many'"),
        ({"sectors": 8.0}, "state sectors must be a whole number, got 8.0"),
        ({"sectors": 0}, "state sectors must be >= 1, got 0"),
        ({"standing": "no"}, "state standing must be true or false, got 'no'"),
        ({"standing": 1}, "state standing must be true or false, got 1"),
        ({"ring_edges": "far"}, "state ring_edges must be a list of numbers, got 'far'"),
        ({"ring_edges": [0.5, 0.25]}, "state ring_edges must be >= 2 increasing finite radii"),
        ({"mode": "all"}, "state mode must be one of full, no-obstacles, no-enemies, got 'all'"),
        ({"sight_spread": -1}, "state sight_spread must be a finite number >= 0 m per m"),
        ({"colour": "red"}, "unknown colour"),
        ({"aware": None}, "state aware must be true or false, got None"),
    ],
)
def test_controller_state_layouts_of_the_wrong_form(tmp_path, controller_path, change, words):
    import json

    spec = json.loads(str(_raw(controller_path)["state_spec"]))
    spec.update(change)
    if change == {"aware": None}:
        del spec["aware"]  # a missing field is named too
        words = "missing aware"
    text = np.array(json.dumps(spec))
    path = _rewrite(controller_path, tmp_path / "bad.npz", state_spec=text)
    with pytest.raises(ArtifactError) as e:
        Controller.load(path)
    _check(e, path, "bad state layout", words)


@pytest.mark.parametrize(
    "text, words",
    [
        ("[1, 2", "bad state layout"),
        ("[]", "state layout must be an object of fields, got list"),
        ("[" * 100_000, "bad state layout"),
    ],
)
def test_controller_state_layouts_that_are_no_layout(tmp_path, controller_path, text, words):
    path = _rewrite(controller_path, tmp_path / "bad.npz", state_spec=np.array(text))
    with pytest.raises(ArtifactError) as e:
        Controller.load(path)
    _check(e, path, words)


def test_the_good_controller_still_loads(controller_path):
    ctl = Controller.load(controller_path)
    assert ctl.kind == "greedy-path" and ctl.k is None


# --- scenes ----------------------------------------------------------------------------------


def _scene_text(n_crates: int) -> str:
    crates = "".join(
        f"[[crates]]\nsize = [0.1, 0.1]\nposition = [{i * 0.5:.1f}, -12.0]\n"
        for i in range(n_crates)
    )
    head = 'name = "many"\nframes = 100\n[agent]\nstart = [0.0, 0.0]\ntarget = [50.0, 0.0]\n'
    return head + crates


def test_a_scene_with_too_many_crates(tmp_path):
    ok = tmp_path / "ok.toml"
    ok.write_text(_scene_text(MAX_CRATES))
    assert len(load_scene(ok).world.crates) == MAX_CRATES
    path = tmp_path / "many.toml"
    path.write_text(_scene_text(MAX_CRATES + 1))
    with pytest.raises(ConfigError) as e:
        load_scene(path)
    _check(e, path, "crates", f"{MAX_CRATES + 1} crates", f"at most {MAX_CRATES}")


def test_random_scenarios_stay_under_the_crate_limit():
    assert ScenarioSpec().crates[1] < MAX_CRATES


def test_an_unreadable_scene_file(tmp_path, monkeypatch):
    path = tmp_path / "locked.toml"
    path.write_text(_scene_text(1))
    real = Path.read_text

    def denied(self, *args, **kwargs):
        if self == path:
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", denied)  # (chmod 000 does not stop root)
    with pytest.raises(ConfigError) as e:
        load_scene(path)
    _check(e, path, "cannot read scene file", "Permission denied")


# --- BVH -------------------------------------------------------------------------------------

ONE_JOINT = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  End Site
  {{
    OFFSET 0 10 0
  }}
}}
MOTION
Frames: 2
Frame Time: {ft}
0 90 0 0 0 0
1 90 0 0 0 0
"""


@pytest.mark.parametrize("ft", ["100", "1.5", "1e-9", "0.00005"])
def test_an_implausible_bvh_frame_time(tmp_path, ft):
    path = tmp_path / "clip.bvh"
    path.write_text(ONE_JOINT.format(ft=ft))
    with pytest.raises(BVHError) as e:
        read_bvh(path)
    assert e.value.line == 13
    _check(e, path, f"{path}:13:", f"Frame Time {ft} s is implausible", "1 to 10000 fps")


@pytest.mark.parametrize("ft", ["1", "0.0333333", "0.00833333", "0.0001"])
def test_plausible_bvh_frame_times_still_read(tmp_path, ft):
    path = tmp_path / "clip.bvh"
    path.write_text(ONE_JOINT.format(ft=ft))
    assert read_bvh(path, scale=0.01).frame_time == float(ft)


def test_a_bvh_skeleton_without_size_or_a_root_out_of_this_world(tmp_path):
    flat = tmp_path / "flat.bvh"
    flat.write_text(ONE_JOINT.format(ft="0.0333333").replace("OFFSET 0 10 0", "OFFSET 0 0 0"))
    with pytest.raises(BVHError) as e:
        read_bvh(flat)
    _check(e, flat, str(flat), "the skeleton has no size: every OFFSET (and bone channel) is 0")
    far = tmp_path / "far.bvh"
    far.write_text(ONE_JOINT.format(ft="0.0333333").replace("1 90 0", "1e12 90 0"))
    with pytest.raises(BVHError) as e:
        read_bvh(far, scale=0.01)  # 1e12 cm = 1e10 m
    _check(e, far, str(far), "a joint position 1e+10 m from the origin is implausible")
    far.write_text(ONE_JOINT.format(ft="0.0333333").replace("1 90 0", "9e6 90 0"))
    assert read_bvh(far, scale=0.01).positions[1, 0, 0] == pytest.approx(9e4)  # 90 km: kept


def _motions(tmp_path):
    from mocap.motions import save_motions
    from mocap.synth import synth_clips

    path = tmp_path / "m.npz"
    save_motions(path, synth_clips()[:2])
    return path


@pytest.mark.parametrize(
    "key, value, problem",
    [
        ("frame_time", np.array(100.0), "frame_time 100.0 s is not between 0.0001 and 1 s"),
        ("channels", None, "unknown channel name 'bogus'"),
        ("parents", None, "joint 1 has parent -1"),
    ],
)
def test_a_motions_artifact_with_a_bad_skeleton_or_frame_time(tmp_path, key, value, problem):
    from mocap.motions import load_motions

    path = _motions(tmp_path)
    with np.load(path) as z:
        d = dict(z)
    if key == "channels":
        value = d["channels"].copy()
        value[1] = "Zrotation bogus Yrotation"
    elif key == "parents":
        value = d["parents"].copy()
        value[1] = -1
    d[key] = value
    np.savez(path, **d)
    with pytest.raises(ArtifactError) as exc:
        load_motions(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and problem in msg


def test_random_scenarios_are_held_to_the_crate_limit_too():
    from mocap.errors import ConfigError

    assert ScenarioSpec(crates=(0, MAX_CRATES)).crates == (0, MAX_CRATES)
    with pytest.raises(ConfigError, match=f"scenario crates: at most {MAX_CRATES}, got 5000"):
        ScenarioSpec(crates=(3, 5000))
