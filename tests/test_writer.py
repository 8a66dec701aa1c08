"""write_bvh: real and toolkit-made clips read back by read_bvh with the same FK (1e-5 m)."""

from __future__ import annotations

import numpy as np
import pytest

from mocap import quat
from mocap.bvh import read_bvh
from mocap.errors import ConfigError
from mocap.skeleton import Clip, Skeleton, end_site_positions
from mocap.writer import DEFAULT_JOINT_CHANNELS, DEFAULT_ROOT_CHANNELS, bvh_text, write_bvh

TOL = 1e-5  # meters


def fk_gap(a: Clip, b: Clip) -> float:
    """Largest distance in meters between the joints and End Sites of two clips, over all frames."""
    ra, pa = a.world()
    rb, pb = b.world()
    ea = end_site_positions(a.skeleton, ra, pa)
    eb = end_site_positions(b.skeleton, rb, pb)
    return float(max(np.abs(pa - pb).max(), np.abs(ea - eb).max() if ea.size else 0.0))


def random_clip(n_frames: int = 40, seed: int = 0, channels=None) -> Clip:
    """A toolkit-made clip: a 6-joint chain with a branch, wild rotations, a moving root."""
    rng = np.random.default_rng(seed)
    names = ("pelvis", "spine", "head", "leg", "shin", "foot")
    parents = np.array([-1, 0, 1, 0, 3, 4])
    offsets = np.array(
        [[0, 1.0, 0], [0, 0.3, 0], [0, 0.5, 0], [0.1, -0.05, 0], [0, -0.45, 0], [0, -0.45, 0.02]]
    )
    sk = Skeleton(
        names=names,
        parents=parents,
        offsets=offsets,
        channels=channels if channels is not None else ((),) * 6,
        end_sites=np.array([2, 5]),
        end_offsets=np.array([[0, 0.2, 0], [0, -0.05, 0.15]]),
    )
    pos = np.broadcast_to(offsets, (n_frames, 6, 3)).copy()
    pos[:, 0] = np.cumsum(rng.normal(0, 0.05, (n_frames, 3)), axis=0) + [0, 1.0, 0]
    rot = quat.normalize(rng.normal(size=(n_frames, 6, 4)))
    # Include exact and near gimbal-lock poses for the ZXY order the defaults use.
    lock = rng.uniform(-3, 3, (6, 3))
    lock[:, 1] = np.pi / 2 - np.array([0, 1e-9, 1e-6, 1e-3, 0, 1e-7])
    rot[:6, 1] = quat.from_euler(lock, "ZXY")
    rot[6, 2] = quat.identity()
    return Clip(sk, pos, rot, frame_time=1 / 30, name="random")


@pytest.mark.parametrize("name", ["16_31.bvh", "05_11.bvh"])
@pytest.mark.parametrize("unit", ["m", "cm"])
def test_round_trip_cmu(cmu_dir, tmp_path, name, unit):
    clip = read_bvh(cmu_dir / name)
    out = write_bvh(clip, tmp_path / f"x_{unit}.bvh", unit=unit)
    back = read_bvh(out)
    assert fk_gap(clip, back) < TOL
    assert back.skeleton.names == clip.skeleton.names
    # Mixed orders kept: root ZYX, joints ZXY.
    assert back.skeleton.channels == clip.skeleton.channels
    assert back.skeleton.rotation_order(0) == "ZYX" and back.skeleton.rotation_order(1) == "ZXY"
    assert back.skeleton.end_sites.tolist() == clip.skeleton.end_sites.tolist()
    np.testing.assert_allclose(back.skeleton.end_offsets, clip.skeleton.end_offsets, atol=1e-8)
    assert back.n_frames == clip.n_frames
    assert back.frame_time == pytest.approx(clip.frame_time, rel=1e-9)


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_round_trip_bandai_six_channels_everywhere(bandai_dir, tmp_path, unit):
    clip = read_bvh(bandai_dir / "dataset-2_walk-turn-left_normal_001.bvh")
    back = read_bvh(write_bvh(clip, tmp_path / "b.bvh", unit=unit))
    assert fk_gap(clip, back) < TOL
    assert back.skeleton.channels == clip.skeleton.channels
    assert all(len(c) == 6 for c in back.skeleton.channels)
    hips = clip.skeleton.index("Hips")
    np.testing.assert_allclose(back.positions[:, hips], clip.positions[:, hips], atol=1e-7)


def test_units_in_the_file(bandai_dir, tmp_path):
    clip = read_bvh(bandai_dir / "dataset-2_run_normal_001.bvh")
    hips = clip.skeleton.index("Hips")
    for unit, factor in (("m", 1.0), ("cm", 100.0)):
        text = bvh_text(clip, unit)
        rows = text.split("Frame Time:")[1].splitlines()[1:]
        first = np.array(rows[0].split(), dtype=float)
        # Hips' Yposition is column 6 * hips + 1 of the row (6 channels on each joint).
        assert first[6 * hips + 1] == pytest.approx(clip.positions[0, hips, 1] * factor, abs=1e-6)
        assert read_bvh(write_bvh(clip, tmp_path / f"{unit}.bvh", unit=unit)).skeleton.same_as(
            clip.skeleton
        )
    with pytest.raises(ConfigError, match="unit"):
        write_bvh(clip, tmp_path / "bad.bvh", unit="furlong")
    assert not (tmp_path / "bad.bvh").exists()


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_toolkit_clip_without_channels_gets_defaults(tmp_path, unit):
    clip = random_clip()
    back = read_bvh(write_bvh(clip, tmp_path / "r.bvh", unit=unit))
    assert fk_gap(clip, back) < TOL
    assert back.skeleton.channels[0] == DEFAULT_ROOT_CHANNELS
    assert all(c == DEFAULT_JOINT_CHANNELS for c in back.skeleton.channels[1:])
    assert back.frame_time == pytest.approx(1 / 30, rel=1e-9)


def test_missing_channels_are_completed(tmp_path):
    # Root declares rotations only but moves; a joint declares nothing but rotates; a still joint
    # without channels stays without.
    xyz = ("Xrotation", "Yrotation", "Zrotation")
    chans = (("Yrotation", "Xrotation", "Zrotation"), (), (), xyz, xyz, xyz)
    clip = random_clip(channels=chans)
    clip.rotations[:, 2] = quat.identity()
    back = read_bvh(write_bvh(clip, tmp_path / "c.bvh"))
    assert fk_gap(clip, back) < TOL
    assert back.skeleton.channels[0] == ("Xposition", "Yposition", "Zposition") + chans[0]
    assert back.skeleton.channels[1] == DEFAULT_JOINT_CHANNELS
    assert back.skeleton.channels[2] == ()
    assert back.skeleton.channels[3] == chans[3]


def test_writes_are_atomic(tmp_path):
    target = tmp_path / "keep.bvh"
    good = random_clip(10)
    write_bvh(good, target)
    before = target.read_bytes()
    bad = random_clip(10)
    bad.rotations[3, 2] = np.nan
    with pytest.raises(ConfigError, match="NaN"):
        write_bvh(bad, target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.bvh"]


def test_angle_tracks_are_continuous(tmp_path):
    # A root spinning about Y through +-180 degrees writes an unwrapped, continuous track.
    n = 90
    clip = random_clip(n)
    clip.rotations[:] = quat.identity()
    clip.rotations[:, 0] = quat.from_angle_y(np.linspace(0, 4 * np.pi, n))
    text = bvh_text(clip)
    rows = np.array([r.split() for r in text.split("Frame Time:")[1].splitlines()[1:]], dtype=float)
    yrot = rows[:, 5]  # root: X Y Z position, then Z X Y rotation
    assert np.abs(np.diff(yrot)).max() < 10.0
    assert yrot[-1] - yrot[0] == pytest.approx(720.0, abs=1e-3)
    assert fk_gap(clip, read_bvh(write_bvh(clip, tmp_path / "spin.bvh"))) < TOL


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_round_trip_synthetic_clips(tmp_path, unit):
    from mocap.synth import synth_clips

    for clip in synth_clips(seed=0):
        back = read_bvh(write_bvh(clip, tmp_path / f"{clip.name}.bvh", unit=unit))
        assert fk_gap(clip, back) < TOL, clip.name
        assert back.skeleton.channels == clip.skeleton.channels
        assert back.frame_time == clip.frame_time  # 1/30 exactly, not 0.0333333


def test_bad_clips_are_refused_with_one_line(tmp_path):
    from mocap.errors import SkulkError

    good = random_clip(10)
    cases = {
        "no frames": Clip(good.skeleton, good.positions[:0], good.rotations[:0], 1 / 30, "empty"),
        "do not match": Clip(good.skeleton, good.positions[:, :3], good.rotations, 1 / 30, "bad"),
        "must be positive": Clip(good.skeleton, good.positions, good.rotations, 0.0, "zero"),
    }
    for message, clip in cases.items():
        with pytest.raises(ConfigError, match=message):
            write_bvh(clip, tmp_path / "x.bvh")
    two_roots = Skeleton(
        names=("a", "b"), parents=np.array([-1, -1]), offsets=np.zeros((2, 3)), channels=((), ())
    )
    clip = Clip(two_roots, np.zeros((3, 2, 3)), quat.identity((3, 2)), 1 / 30, "forest")
    with pytest.raises(ConfigError, match="exactly one root"):
        write_bvh(clip, tmp_path / "x.bvh")
    spaced = Skeleton(
        names=("a", "left hand"),
        parents=np.array([-1, 0]),
        offsets=np.zeros((2, 3)),
        channels=((), ()),
    )
    clip = Clip(spaced, np.zeros((3, 2, 3)), quat.identity((3, 2)), 1 / 30, "spaced")
    with pytest.raises(ConfigError, match="whitespace"):
        write_bvh(clip, tmp_path / "x.bvh")
    # A folder that cannot exist (its parent is a file): SkulkError naming the path.
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(SkulkError, match="cannot write") as info:
        write_bvh(good, blocker / "x.bvh")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "x.bvh").exists()


def test_joints_not_in_depth_first_order_come_back_depth_first(tmp_path):
    # Breadth-first order: pelvis, spine, leg, head, shin, foot (parents still come first).
    clip = random_clip(8)
    order = [0, 1, 3, 2, 4, 5]
    sk = clip.skeleton
    new_index = {old: new for new, old in enumerate(order)}
    bfs = Skeleton(
        names=tuple(sk.names[o] for o in order),
        parents=np.array([new_index[sk.parents[o]] if sk.parents[o] >= 0 else -1 for o in order]),
        offsets=sk.offsets[order],
        channels=tuple(sk.channels[o] for o in order),
        end_sites=np.array([new_index[e] for e in sk.end_sites]),
        end_offsets=sk.end_offsets,
    )
    shuffled = Clip(bfs, clip.positions[:, order], clip.rotations[:, order], clip.frame_time)
    back = read_bvh(write_bvh(shuffled, tmp_path / "bfs.bvh"))
    assert back.skeleton.names == sk.names  # depth-first, as the original
    assert fk_gap(clip, back) < TOL


def test_an_independent_reader_agrees(tmp_path):
    # bvhio (another BVH reader) sees in our files the motion we wrote: synthetic and toolkit clips.
    import bvhio

    from mocap.synth import synth_clips

    walk = [c for c in synth_clips(seed=0) if c.name == "synth_turn_left_000"][0]
    for clip in (walk, random_clip(30)):
        path = write_bvh(clip, tmp_path / f"{clip.name}.bvh", unit="cm")
        root = bvhio.readAsHierarchy(str(path))
        joints = {joint.Name: joint for joint, _, _ in root.layout()}
        _, ours = clip.world()
        for f in np.linspace(0, clip.n_frames - 1, 6).round().astype(int):
            root.loadPose(int(f), recursive=True)
            theirs = np.array([list(joints[n].PositionWorld) for n in clip.skeleton.names]) * 0.01
            np.testing.assert_allclose(theirs, ours[f], atol=1e-5)


def test_still_toolkit_clip_and_file_mode(tmp_path):
    # A skeleton with no channel info that never moves: the root still gets its 6 channels (a
    # BVH needs numbers in every motion row); the still child gets none. Files are shareable.
    sk = Skeleton(
        names=("root", "kid"),
        parents=np.array([-1, 0]),
        offsets=np.array([[0, 1.0, 0], [0, 0.7, 0]]),
        channels=((), ()),
    )
    clip = Clip(sk, np.broadcast_to(sk.offsets, (4, 2, 3)).copy(), quat.identity((4, 2)), 0.04)
    path = write_bvh(clip, tmp_path / "still.bvh")
    back = read_bvh(path, scale=1.0)
    assert back.skeleton.channels == (DEFAULT_ROOT_CHANNELS, ())
    assert fk_gap(clip, back) < TOL
    assert path.stat().st_mode & 0o777 == 0o644
