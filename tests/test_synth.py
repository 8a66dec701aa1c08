"""Synthetic gait clips: speeds, turns, height, planted feet, gait, shared poses, files, CLI."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mocap import quat
from mocap.bvh import read_bvh
from mocap.skeleton import end_site_positions
from mocap.synth import (
    GENERATOR_VERSION,
    default_clips_dir,
    humanoid,
    synth_clips,
    write_synthetic_clips,
)
from pipeline.cli import main

KINDS = ["stand", "walk", "run", "turn_left", "turn_right"]


@pytest.fixture(scope="module")
def clips():
    return {c.name: c for c in synth_clips(seed=0)}


def of_kind(clips, kind):
    return [c for name, c in clips.items() if name.startswith(f"synth_{kind}_")]


def window_speed(clip, start_s: float, stop_s: float) -> float:
    """Mean ground speed (m/s) of the pelvis between two times, from its net displacement."""
    a, b = (int(round(x * clip.fps)) for x in (start_s, stop_s))
    root = clip.root_positions
    return float(np.linalg.norm(root[b, [0, 2]] - root[a, [0, 2]]) / ((b - a) * clip.frame_time))


def mean_heading(clip, frames: slice) -> float:
    """Pelvis heading (rad) averaged over frames (a full stride cancels the pelvis' yaw swing)."""
    return float(np.unwrap(quat.heading(clip.rotations[:, 0]))[frames].mean())


def planted_speeds(clip, joint: int, band: float = 0.01) -> np.ndarray:
    """Horizontal speed (m/s) of a joint over the frame steps where it is within `band` m of its
    lowest height in the clip (the foot on the ground)."""
    _, world = clip.world()
    y = world[:, joint, 1]
    low = y < y.min() + band
    both = low[1:] & low[:-1]
    v = np.linalg.norm(np.diff(world[:, joint][:, [0, 2]], axis=0), axis=1) / clip.frame_time
    return v[both]


def test_set_names_rates_and_durations(clips):
    names = list(clips)
    assert names == [
        "synth_stand_000", "synth_stand_001",
        "synth_walk_000", "synth_walk_001", "synth_walk_002",
        "synth_run_000", "synth_run_001",
        "synth_turn_left_000", "synth_turn_left_001",
        "synth_turn_right_000", "synth_turn_right_001",
    ]  # fmt: skip
    sk = humanoid()
    for c in clips.values():
        assert c.fps == pytest.approx(30.0)
        assert 4.0 <= c.duration <= 8.0
        assert c.skeleton.same_as(sk)
        assert np.allclose(np.linalg.norm(c.rotations, axis=-1), 1.0)
        assert np.isfinite(c.positions).all()


def test_humanoid_skeleton_faces_z_left_is_x_and_is_175_tall(clips):
    sk = humanoid()
    assert 19 <= sk.n_joints <= 24
    assert sk.names[sk.pelvis] == "Hips"
    for n in ["Spine", "Chest", "Neck", "Head", "LeftArm", "RightForeArm", "LeftFoot", "RightToe"]:
        assert n in sk.names
    # Toes point +Z from the ankles; left limbs sit at +X.
    assert sk.offsets[sk.index("LeftToe"), 2] > 0.1
    stand = clips["synth_stand_000"]
    rot, pos = stand.world()
    ends = end_site_positions(stand.skeleton, rot, pos)
    allpts = np.concatenate([pos, ends], axis=1)
    height = allpts[..., 1].max(axis=1) - allpts[..., 1].min(axis=1)
    assert np.all(np.abs(height - 1.75) < 0.02), height.min()
    assert np.all(pos[:, sk.index("LeftUpLeg"), 0] > pos[:, sk.index("RightUpLeg"), 0])
    # Standing on the ground: lowest point within 3 cm of y = 0.
    assert np.abs(allpts[..., 1].min(axis=1)).max() < 0.03


def test_speeds(clips):
    stand = [window_speed(c, 0.5, c.duration - 0.5) for c in of_kind(clips, "stand")]
    assert max(stand) < 0.02
    # walk_002 starts standing and walks on: the second half is steady walking.
    for c in of_kind(clips, "walk"):
        mid = c.duration / 2
        assert 1.15 < window_speed(c, mid - 1.0, mid + 1.0) < 1.45, c.name
    # Runs start and end walking; the middle second is running.
    for c in of_kind(clips, "run"):
        mid = c.duration / 2
        assert 3.1 < window_speed(c, mid - 0.5, mid + 0.5) < 3.9, c.name
        assert window_speed(c, 0.0, 0.7) < 1.6, c.name


def test_walk_starts_and_stops_standing(clips):
    walk0 = clips["synth_walk_000"]  # stand, walk, stand
    assert window_speed(walk0, 0.0, 0.4) < 0.05
    assert window_speed(walk0, walk0.duration - 0.4, walk0.duration) < 0.05
    # Turns: the first of each kind stops at the end, the second starts from standing.
    for kind in ("turn_left", "turn_right"):
        stop, start = of_kind(clips, kind)
        assert window_speed(stop, stop.duration - 0.3, stop.duration) < 0.05
        assert window_speed(start, 0.0, 0.3) < 0.05
    # Standing means the same stance everywhere: feet side by side, 20 cm apart.
    sk = humanoid()
    for c in [walk0, clips["synth_stand_000"], of_kind(clips, "turn_left")[0]]:
        _, pos = c.world()
        gap = pos[-1, sk.index("LeftFoot")] - pos[-1, sk.index("RightFoot")]
        assert np.hypot(gap[0], gap[2]) == pytest.approx(0.2, abs=0.01), c.name


@pytest.mark.parametrize("kind, sign", [("turn_left", 1.0), ("turn_right", -1.0)])
def test_turns_change_heading_by_90_degrees(clips, kind, sign):
    for c in of_kind(clips, kind):
        n = int(round(1.05 * c.fps))  # about one stride
        change = np.degrees(mean_heading(c, slice(-n, None)) - mean_heading(c, slice(0, n)))
        assert 75 < sign * change < 110, (c.name, change)
        # Independent of the rotations: the direction of travel turns the same way, and a left turn
        # heads toward the side of the left hip (+X for a character facing +Z).
        root = c.root_positions[:, [0, 2]]
        # Travel over the first and last second of walking (some turns start or stop standing).
        moving = np.flatnonzero(np.linalg.norm(np.diff(root, axis=0), axis=1) * c.fps > 0.5)
        first, last = moving[0], moving[-1]
        v0, v1 = root[first + n] - root[first], root[last] - root[last - n]
        travel_change = np.degrees(np.arctan2(v1[0], v1[1]) - np.arctan2(v0[0], v0[1]))
        travel_change = (travel_change + 180) % 360 - 180
        assert abs(travel_change - change) < 15, (c.name, travel_change, change)
        _, pos = c.world()
        sk = c.skeleton
        left = pos[0, sk.index("LeftUpLeg"), [0, 2]] - pos[0, sk.index("RightUpLeg"), [0, 2]]
        assert sign * np.dot(left, v1) > 0


def test_heading_convention_on_straight_clips(clips):
    # Heading 0 faces +Z and the forward vector is (sin h, cos h): a walk travels along it.
    for c in of_kind(clips, "walk") + of_kind(clips, "run"):
        mid = c.n_frames // 2
        n = int(round(c.fps))
        h = mean_heading(c, slice(mid - n // 2, mid + n // 2))
        d = c.root_positions[mid + n // 2, [0, 2]] - c.root_positions[mid - n // 2, [0, 2]]
        d /= np.linalg.norm(d)
        np.testing.assert_allclose(d, [np.sin(h), np.cos(h)], atol=0.05)


def test_feet_stay_planted(clips):
    # Ankles and balls of the feet (toe joints) while on the ground: horizontal speed is small
    # compared with the body's (1.3-3.5 m/s). By this same measure the real Bandai Namco walks,
    # turns and runs score 0.03-0.12 m/s mean (90th percentile 0.07-0.14) on their toe joints;
    # these clips score under 0.01 (0.03).
    sk = humanoid()
    toes = [sk.index("LeftToe"), sk.index("RightToe")]
    ankles = [sk.index("LeftFoot"), sk.index("RightFoot")]
    for c in clips.values():
        for j in toes:
            v = planted_speeds(c, j)
            assert v.size > 0.25 * c.n_frames, c.name
            assert v.mean() < 0.02 and np.percentile(v, 90) < 0.05, (c.name, v.mean())
        for j in ankles:
            # Foot flat: the ankle stands still (the largest values come at the end of the heel
            # roll, when the ankle still turns about the heel 2 mm above its flat height).
            v = planted_speeds(c, j, band=0.002)
            assert v.mean() < 0.015 and v.max() < 0.1, (c.name, v.mean(), v.max())
    for c in of_kind(clips, "stand"):
        for j in toes + ankles:
            assert planted_speeds(c, j).max() < 1e-6


def knee_angle(clip, side: str) -> np.ndarray:
    _, pos = clip.world()
    sk = clip.skeleton
    hip, knee, ankle = (pos[:, sk.index(side + n)] for n in ("UpLeg", "Leg", "Foot"))
    a = (knee - hip) / np.linalg.norm(knee - hip, axis=1, keepdims=True)
    b = (ankle - knee) / np.linalg.norm(ankle - knee, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1, 1)))


def contact(clip) -> np.ndarray:
    """(F, 2) bool: left/right foot touching the ground (ankle or toe within 1 cm of its lowest)."""
    _, pos = clip.world()
    sk = clip.skeleton
    out = []
    for side in ("Left", "Right"):
        a = pos[:, sk.index(side + "Foot"), 1]
        t = pos[:, sk.index(side + "Toe"), 1]
        out.append((a < a.min() + 0.01) | (t < t.min() + 0.01))
    return np.stack(out, axis=1)


def test_gait_structure(clips):
    sk = humanoid()
    for c in of_kind(clips, "walk") + of_kind(clips, "run"):
        run = "run" in c.name
        mid = slice(c.n_frames // 2 - 20, c.n_frames // 2 + 20)
        on = contact(c)[mid]
        # Legs alternate: each foot is off the ground part of the time, never both for a walk.
        assert on[:, 0].mean() < 0.8 and on[:, 1].mean() < 0.8
        if run:
            assert np.mean(~on[:, 0] & ~on[:, 1]) > 0.1, c.name  # flight phase
            assert not np.any(on[:, 0] & on[:, 1]), c.name
        else:
            assert np.any(on[:, 0] & on[:, 1]), c.name  # double support
            assert not np.any(~on[:, 0] & ~on[:, 1]), c.name
        knees = knee_angle(c, "Left")[mid]
        assert knees.max() > (90 if run else 45) and knees.min() < 15, c.name
        # Pelvis bobs 2-10 cm (walking ~5 cm in mocap, running more).
        bob = np.ptp(c.root_positions[mid, 1])
        assert 0.02 < bob < 0.12, (c.name, bob)
        # Arms counter-swing: the left hand is forward when the left foot is back.
        rot, pos = c.world()
        inv = quat.from_angle_y(-quat.heading(rot[:, 0]))[:, None]
        local = quat.mul_vec(inv, pos - pos[:, :1])[mid]
        r = np.corrcoef(local[:, sk.index("LeftHand"), 2], local[:, sk.index("LeftFoot"), 2])[0, 1]
        assert r < -0.5, (c.name, r)


def aligned_rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) RMS joint distance (m) of poses a (n, J, 3) and b (m, J, 3) after the best rotation
    about Y and ground translation (closed form, as in Kovar et al. 2002 for one frame)."""
    a = a - a.mean(axis=1, keepdims=True) * [1, 0, 1]
    b = b - b.mean(axis=1, keepdims=True) * [1, 0, 1]

    def inner(u, v):  # (n, J) x (m, J) -> (n, m); einsum, not BLAS: tiny and thread-free
        return np.einsum("nj,mj->nm", u, v)

    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    cross = inner(ax, bz) - inner(az, bx)
    dot = inner(ax, bx) + inner(az, bz)
    norms = (a**2).sum(axis=(1, 2))[:, None] + (b**2).sum(axis=(1, 2))[None]
    sq = norms - 2 * (np.hypot(cross, dot) + inner(ay, by))
    return np.sqrt(np.maximum(sq, 0) / a.shape[1])


def test_clips_share_poses_across_kinds(clips):
    # A motion graph needs cross-clip transitions: standing appears in walks, walking in runs and
    # turns. Each pair of kinds has frames within 2 cm RMS of each other.
    world = {n: c.world()[1] for n, c in clips.items()}
    pairs = [
        ("stand", "walk"),
        ("stand", "turn_left"),
        ("stand", "turn_right"),
        ("walk", "run"),
        ("walk", "turn_left"),
        ("walk", "turn_right"),
        ("run", "turn_left"),
    ]
    for ka, kb in pairs:
        best = min(
            aligned_rms(world[a.name], world[b.name]).min()
            for a in of_kind(clips, ka)
            for b in of_kind(clips, kb)
        )
        assert best < 0.02, (ka, kb, best)
    # A sanity check of the measure: running mid-stride is far from standing.
    run = clips["synth_run_000"]
    mid = run.n_frames // 2
    assert aligned_rms(world["synth_stand_000"], world[run.name][mid : mid + 1]).min() > 0.05


def test_deterministic_by_seed():
    a, b, c = synth_clips(seed=3), synth_clips(seed=3), synth_clips(seed=4)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.rotations, y.rotations) and np.array_equal(x.positions, y.positions)
    assert any(
        x.n_frames != z.n_frames or not np.allclose(x.positions, z.positions)
        for x, z in zip(a, c, strict=True)
    )


def test_fps_parameter():
    walk = [c for c in synth_clips(seed=0, fps=60.0) if c.name == "synth_walk_000"][0]
    walk30 = [c for c in synth_clips(seed=0) if c.name == "synth_walk_000"][0]
    assert walk.fps == pytest.approx(60.0)
    assert walk.duration == pytest.approx(walk30.duration, abs=0.02)
    # Same motion at twice the rate: every other frame matches the 30 fps clip closely.
    _, p60 = walk.world()
    _, p30 = walk30.world()
    n = min(p30.shape[0], p60[::2].shape[0])
    gap = np.linalg.norm(p60[::2][:n] - p30[:n], axis=-1)
    assert gap.mean() < 0.003 and gap.max() < 0.04


def test_written_files_read_back(tmp_path, clips):
    paths = write_synthetic_clips(tmp_path / "clips", seed=0)
    assert [p.stem for p in paths] == list(clips)
    for p in paths[::3]:
        back = read_bvh(p)
        orig = clips[p.stem]
        assert back.frame_time == orig.frame_time
        assert np.abs(back.world()[1] - orig.world()[1]).max() < 1e-5


def test_default_clips_dir_is_written_once(tmp_path, monkeypatch):
    monkeypatch.setenv("SKULK_CACHE", str(tmp_path / "cache"))
    d = default_clips_dir()
    assert d == tmp_path / "cache" / "synthetic-clips" / f"v{GENERATOR_VERSION}"
    files = sorted(d.glob("*.bvh"))
    assert len(files) == 11
    stamp = {f: os.stat(f).st_mtime_ns for f in files}
    assert default_clips_dir() == d
    assert {f: os.stat(f).st_mtime_ns for f in files} == stamp
    # No temporary folders left beside it.
    assert [p.name for p in d.parent.iterdir()] == [d.name]


def test_pipeline_synth(tmp_path, capsys):
    out = tmp_path / "clips"
    assert main(["synth", "-o", str(out), "--seed", "1"]) == 0
    table = capsys.readouterr().out
    assert len(list(out.glob("*.bvh"))) == 11
    for kind in KINDS:
        assert f"synth_{kind}_000" in table
    assert "speed_m_s" in table and "turn_deg" in table
    # Centimetre files hold 100x the numbers and read back to the same motion in meters.
    cm = tmp_path / "cm"
    assert main(["synth", "-o", str(cm), "--seed", "1", "--unit", "cm"]) == 0
    capsys.readouterr()
    a, b = read_bvh(out / "synth_run_001.bvh"), read_bvh(cm / "synth_run_001.bvh")
    assert b.skeleton.offsets[0, 1] == pytest.approx(a.skeleton.offsets[0, 1])
    assert "OFFSET 0.000000 100.000000" in (cm / "synth_run_001.bvh").read_text()[:200]
    assert np.abs(a.world()[1] - b.world()[1]).max() < 1e-5
    # Bad input: exit 2 with one line naming the problem, nothing written.
    assert main(["synth", "-o", str(out), "--seed", "-1"]) == 2
    assert "--seed" in capsys.readouterr().err
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    assert main(["synth", "-o", str(a_file)]) == 2
    err = capsys.readouterr().err
    assert "file.txt" in err and "not a folder" in err and err.count("\n") == 1
