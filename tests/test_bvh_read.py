"""The strict BVH reader: hand-computed poses, format variants, and the malformed corpus."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocap import quat
from mocap.bvh import read_bvh
from mocap.errors import BVHError

BAD_DIR = Path(__file__).parent / "bad_bvh"

# file -> (line, words the problem must contain); None line: the error names no line.
BAD_CASES = {
    "empty.bvh": (None, "empty file"),
    "blank_lines_only.bvh": (None, "empty file"),
    "truncated_hierarchy.bvh": (8, "file ends inside HIERARCHY"),
    "missing_brace.bvh": (15, "not closed before MOTION"),
    "no_motion.bvh": (15, "no MOTION section"),
    "no_hierarchy_keyword.bvh": (1, "expected 'HIERARCHY', found 'ROOT'"),
    "fewer_rows_than_frames.bvh": (20, "'Frames: 3' but only 2 motion rows"),
    "more_rows_than_frames.bvh": (20, "more motion rows than 'Frames: 1'"),
    "short_row.bvh": (20, "row has 8 numbers, HIERARCHY has 9 channels"),
    "long_row.bvh": (20, "row has 10 numbers"),
    "truncated_last_row.bvh": (20, "row has 6 numbers"),
    "non_numeric_row.bvh": (20, "'abc', not a number"),
    "glued_numbers.bvh": (20, "'10-3', not a number"),
    "unknown_channel.bvh": (9, "unknown channel name 'Wrotation'"),
    "zero_frames.bvh": (17, "zero frames"),
    "nan_in_row.bvh": (20, "'nan' (NaN or infinity)"),
    "inf_in_row.bvh": (19, "'-inf' (NaN or infinity)"),
    "overflow_in_row.bvh": (19, "too large for a float"),
    "duplicate_joint_name.bvh": (6, "duplicate joint name 'Hips'"),
    "second_root.bvh": (16, "a second ROOT"),
    "channel_count_mismatch.bvh": (10, "CHANNELS says 4 but lists 3"),
    "two_rotation_channels.bvh": (9, "2 rotation channels"),
    "duplicate_channel.bvh": (9, "'Xrotation' listed twice"),
    "negative_channel_count.bvh": (9, "CHANNELS count '-3' is not a whole number"),
    "non_numeric_offset.bvh": (8, "OFFSET needs 3 numbers, found 'ten'"),
    "nan_offset.bvh": (8, "OFFSET holds 'nan'"),
    "bad_frames_count.bvh": (17, "Frames count 'two' is not a whole number"),
    "zero_frame_time.bvh": (18, "Frame Time 0 is not a positive number"),
    "missing_frame_time.bvh": (17, "file ends inside the MOTION header"),
    "missing_channels.bvh": (9, "expected 'CHANNELS', found 'End'"),
    "joint_without_name.bvh": (7, "JOINT without a name"),
    "text_after_hierarchy.bvh": (16, "unexpected 'JOINT' after the HIERARCHY"),
    "git_lfs_pointer.bvh": (1, "Git LFS pointer"),
}

TWO_JOINTS = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition {root_rot}
  JOINT Spine
  {{
    OFFSET 0 10 0
    CHANNELS {spine_channels}
    End Site
    {{
      OFFSET 0 10 0
    }}
  }}
}}
MOTION
Frames: {n}
Frame Time: {ft}
{rows}
"""


def write(tmp_path: Path, text: str, name: str = "clip.bvh", newline: str = "\n") -> Path:
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def two_joint_file(
    tmp_path: Path,
    rows: list[str],
    root_rot="Zrotation Xrotation Yrotation",
    spine="3 Zrotation Xrotation Yrotation",
    ft="0.0333333",
    **kw,
) -> Path:
    text = TWO_JOINTS.format(
        root_rot=root_rot, spine_channels=spine, n=len(rows), ft=ft, rows="\n".join(rows)
    )
    return write(tmp_path, text, **kw)


def test_corpus_is_covered():
    assert sorted(p.name for p in BAD_DIR.glob("*.bvh")) == sorted(BAD_CASES)


@pytest.mark.parametrize("name", sorted(BAD_CASES))
def test_malformed_file_gives_one_line_error_with_file_line_problem(name):
    line, words = BAD_CASES[name]
    path = BAD_DIR / name
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    err = info.value
    assert err.path == str(path)
    assert err.line == line
    assert words in err.problem
    text = str(err)
    assert "\n" not in text
    assert text.startswith(f"{path}:{line}: " if line else f"{path}: ")


def test_root_rotation_moves_child_hand_computed(tmp_path):
    # Root at (1, 90, 2) cm turned 90 deg about Z: the spine offset (0, 10, 0) becomes (-10, 0, 0).
    path = two_joint_file(tmp_path, ["1 90 2 90 0 0 0 0 0"])
    clip = read_bvh(path, scale=0.01)
    _, pos = clip.world()
    np.testing.assert_allclose(pos[0, 0], [0.01, 0.90, 0.02], atol=1e-12)
    np.testing.assert_allclose(pos[0, 1], [0.01 - 0.10, 0.90, 0.02], atol=1e-12)
    assert clip.frame_time == pytest.approx(0.0333333)
    assert clip.source_fps == 30.0


def test_channels_compose_in_file_order(tmp_path):
    # ZXY: R = Rz(90) Rx(90); Rx(90) takes +Y to +Z, Rz(90) leaves +Z: End Site offset ends on +Z.
    # In XZY order the same angles give Rx(90) Rz(90) (+Y -> -X -> -X): a different answer.
    from mocap.skeleton import end_site_positions

    zxy = read_bvh(two_joint_file(tmp_path, ["0 0 0 0 0 0 90 90 0"], name="a.bvh"), scale=1.0)
    rot, pos = zxy.world()
    np.testing.assert_allclose(
        end_site_positions(zxy.skeleton, rot, pos)[0, 0], [0, 10, 10], atol=1e-9
    )
    xzy = read_bvh(
        two_joint_file(
            tmp_path, ["0 0 0 0 0 0 90 90 0"], name="b.bvh", spine="3 Xrotation Zrotation Yrotation"
        ),
        scale=1.0,
    )
    rot, pos = xzy.world()
    np.testing.assert_allclose(
        end_site_positions(xzy.skeleton, rot, pos)[0, 0], [-10, 10, 0], atol=1e-9
    )
    assert zxy.skeleton.rotation_order(1) == "ZXY" and xzy.skeleton.rotation_order(1) == "XZY"


def test_position_channels_replace_offset(tmp_path):
    # The spine has its own position channels (Bandai style): they replace its OFFSET (0, 10, 0).
    path = two_joint_file(
        tmp_path,
        ["0 0 0 0 0 0 3 4 5 0 0 0"],
        spine="6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    )
    clip = read_bvh(path, scale=1.0)
    np.testing.assert_allclose(clip.positions[0, 1], [3, 4, 5])
    np.testing.assert_allclose(clip.world()[1][0, 1], [3, 4, 5])


def test_line_endings_bom_tabs_and_blank_lines_read_the_same(tmp_path):
    rows = ["0 90 0 0 0 0 0 0 0", "0 91 0 10 0 0 5 0 0"]
    ref = read_bvh(two_joint_file(tmp_path, rows, name="lf.bvh"))
    crlf = read_bvh(two_joint_file(tmp_path, rows, name="crlf.bvh", newline="\r\n"))
    text = (tmp_path / "lf.bvh").read_text()
    text = text.replace("0 91 0", "\n\n0\t91\t0").replace("Frames: 2", "Frames:\t2")
    (tmp_path / "odd.bvh").write_bytes(b"\xef\xbb\xbf" + text.encode())
    odd = read_bvh(tmp_path / "odd.bvh")
    for other in (crlf, odd):
        np.testing.assert_array_equal(other.positions, ref.positions)
        np.testing.assert_array_equal(other.rotations, ref.rotations)
    assert ref.n_frames == 2


def test_single_frame_and_unit_quaternions(tmp_path):
    clip = read_bvh(two_joint_file(tmp_path, ["0 90 0 30 -40 50 10 20 30"]))
    assert clip.n_frames == 1 and clip.duration == 0.0
    np.testing.assert_allclose(np.linalg.norm(clip.rotations, axis=-1), 1.0, atol=1e-12)
    # Root ZXY: (Zrot 30, Xrot -40, Yrot 50) composed by hand.
    expect = quat.mul(
        quat.mul(
            quat.from_axis_angle([0, 0, 1], np.radians(30)),
            quat.from_axis_angle([1, 0, 0], np.radians(-40)),
        ),
        quat.from_axis_angle([0, 1, 0], np.radians(50)),
    )
    q = clip.rotations[0, 0]
    assert min(np.abs(q - expect).max(), np.abs(q + expect).max()) < 1e-12


def test_huge_frame_count_fails_fast_without_allocating(tmp_path):
    path = two_joint_file(tmp_path, ["0 90 0 0 0 0 0 0 0"])
    path.write_text(path.read_text().replace("Frames: 1", "Frames: 999999999999"))
    with pytest.raises(BVHError, match="only 1 motion rows"):
        read_bvh(path)


def test_missing_file_and_binary_file(tmp_path):
    with pytest.raises(BVHError, match="cannot read file") as info:
        read_bvh(tmp_path / "nope.bvh")
    assert info.value.line is None
    (tmp_path / "bin.bvh").write_bytes(b"HIERARCHY\x00\x01\x02" * 10)
    with pytest.raises(BVHError, match="binary data"):
        read_bvh(tmp_path / "bin.bvh")
    with pytest.raises(BVHError, match="cannot read file"):
        read_bvh(tmp_path)  # a folder


def test_real_cmu_file_mixes_rotation_orders(cmu_dir):
    clip = read_bvh(cmu_dir / "16_36.bvh")
    sk = clip.skeleton
    assert sk.rotation_order(0) == "ZYX"
    assert {sk.rotation_order(j) for j in range(1, sk.n_joints)} == {"ZXY"}
    assert (clip.n_frames, sk.n_joints, len(sk.end_sites)) == (190, 43, 14)
    assert clip.frame_time == pytest.approx(0.00833333)
    assert clip.source_fps == 120.0
    assert sk.names[sk.pelvis] == "hip"


def test_real_bandai_file(bandai_dir):
    clip = read_bvh(bandai_dir / "dataset-2_walk_normal_001.bvh")
    sk = clip.skeleton
    assert (clip.n_frames, sk.n_joints) == (273, 22)
    assert sk.names[sk.pelvis] == "Hips"
    assert all(len(c) == 6 for c in sk.channels)
    # Frame 0, Hips position channels (1.12056, 93.1488, -543.347) cm, as written in the file.
    np.testing.assert_allclose(clip.positions[0, 1], [0.0112056, 0.931488, -5.43347], atol=1e-9)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_closed_form_euler_matches_composed_axis_rotations(order):
    from mocap.bvh import _euler_to_quat

    rng = np.random.default_rng(7)
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, (50, 4, 3))
    expect = quat.identity((50, 4))
    for k, axis in enumerate(order):
        e = np.zeros(3)
        e["XYZ".index(axis)] = 1.0
        expect = quat.mul(expect, quat.from_axis_angle(e, angles[..., k]))
    np.testing.assert_allclose(_euler_to_quat(angles, order), expect, atol=1e-12)
