"""Hostile BVH input: each problem is one BVHError naming the file (or a correct read), never a
traceback, a hang or memory far beyond the file's size.

Every file is written here in tmp_path: Unicode digits, outlandish OFFSETs, huge hierarchies,
clips that would resample to gigabytes, CR-only line endings, FIFOs and broken links.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest

from mocap import bvh
from mocap.bvh import MAX_JOINTS, MAX_NAME, MAX_OFFSET, read_bvh
from mocap.errors import BVHError, ConfigError
from mocap.motions import load_folder
from mocap.resample import MAX_RESAMPLED_BYTES, MAX_SECONDS, resample
from mocap.units import MAX_BONE_RATIO, UNITS, skeleton_size, unit_name

# Line numbers: 1 HIERARCHY, 4 root OFFSET, 5 root CHANNELS, 8 Spine OFFSET, 9 Spine CHANNELS,
# 12 End Site OFFSET, 16 MOTION, 17 Frames, 18 Frame Time, 19 first row.
TWO_JOINTS = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS {root_count} Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {{
    OFFSET {spine}
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {{
      OFFSET {end}
    }}
  }}
}}
MOTION
Frames: {frames}
Frame Time: {ft}
{rows}
"""
ROWS = ["0 90 0 0 0 0 0 0 0", "1 90 0 0 0 0 0 0 0"]


def two_joints(
    tmp_path: Path,
    name: str = "clip.bvh",
    root_count: str = "6",
    spine: str = "0 50 0",
    end: str = "0 40 0",
    frames: str | None = None,
    ft: str = "0.0333333",
    rows: list[str] = ROWS,
) -> Path:
    path = tmp_path / name
    text = TWO_JOINTS.format(
        root_count=root_count,
        spine=spine,
        end=end,
        frames=str(len(rows)) if frames is None else frames,
        ft=ft,
        rows="\n".join(rows),
    )
    path.write_bytes(text.encode())
    return path


def refused(path: Path, line: int | None, *words: str, **kw) -> BVHError:
    with pytest.raises(BVHError) as info:
        read_bvh(path, **kw)
    err = info.value
    text = str(err)
    assert err.path == str(path) and err.line == line, text
    assert "\n" not in text and text.startswith(str(path)), text
    for w in words:
        assert w in err.problem, text
    return err


def test_the_good_file_reads(tmp_path):
    clip = read_bvh(two_joints(tmp_path))
    # A longest path of 50 + 40 = 90 file units reads as inches (40-125 units, mocap.units).
    assert unit_name(clip.skeleton.offsets[1, 1] / 50) == "in"
    assert clip.n_frames == 2


# --- 1. ASCII digits only ------------------------------------------------------------------


@pytest.mark.parametrize("digits", ["\u00b2", "\u0662", "\u06f2", "\uff12", "\u2082"])
def test_a_unicode_frame_count_is_not_a_number(tmp_path, digits):
    # Superscript two, Arabic-Indic two, extended Arabic-Indic two, fullwidth two, subscript two.
    path = two_joints(tmp_path, frames=digits)
    refused(path, 17, f"Frames count {digits!r} is not a whole number (ASCII digits)")


@pytest.mark.parametrize("digits", ["\u00b3", "\u0666", "\uff16"])
def test_a_unicode_channel_count_is_not_a_number(tmp_path, digits):
    path = two_joints(tmp_path, root_count=digits)
    refused(path, 5, f"CHANNELS count {digits!r} is not a whole number (ASCII digits)")


@pytest.mark.parametrize(
    "spine", ["0 \u0665\u0660 0", "0 \uff15\uff10 0", "0 5_0 0", "0 \u00b9 0", "0 50\u00b2 0"]
)
def test_unicode_digits_and_underscores_in_an_offset(tmp_path, spine):
    path = two_joints(tmp_path, spine=spine)
    refused(path, 8, "joint 'Spine': OFFSET needs 3 numbers")


@pytest.mark.parametrize("ft", ["0.0\u0663", "\u0660.1", "0.0_3"])
def test_unicode_digits_in_the_frame_time(tmp_path, ft):
    refused(two_joints(tmp_path, ft=ft), 18, "expected 'Frame Time: seconds'")


def test_unicode_digits_in_a_motion_row(tmp_path):
    path = two_joints(tmp_path, rows=[ROWS[0], "1 9\u0660 0 0 0 0 0 0 0"])
    refused(path, 20, "not a number")


def test_a_frame_count_too_long_to_be_a_number(tmp_path):
    # 5000 digits: past Python's int() digit limit, and no file has that many frames.
    refused(two_joints(tmp_path, frames="9" * 5000), 17, "Frames count '99999", "not a whole")


def test_leading_zeros_are_still_a_number(tmp_path):
    clip = read_bvh(two_joints(tmp_path, root_count="006", frames="0002"))
    assert clip.n_frames == 2


# --- 2. Units and outlandish lengths --------------------------------------------------------


@pytest.mark.parametrize("value", ["1e308", "-2e5", "100000.5"])
def test_an_offset_past_the_plausible_bound(tmp_path, value):
    path = two_joints(tmp_path, spine=f"0 {value} 0")
    refused(path, 8, f"joint 'Spine': OFFSET {value} is implausible", f"{MAX_OFFSET:g}")


def test_an_end_site_offset_past_the_bound(tmp_path):
    refused(two_joints(tmp_path, end="1e29 0 0"), 12, "End Site OFFSET 1e29 is implausible")


def test_an_offset_at_the_bound_is_read(tmp_path):
    # |offset| = 1e5 exactly is allowed; with an explicit unit the bone is 1e5 * 1 mm = 100 m.
    clip = read_bvh(two_joints(tmp_path, spine="0 0 100000", end="0 0 50000"), scale=0.001)
    assert clip.skeleton.offsets[1, 2] == pytest.approx(100.0)


def test_one_long_bone_does_not_pick_the_unit(tmp_path):
    # A 170-unit figure (hips -> spine 60 -> neck 60 -> crown 50) with a 600-unit prop on the
    # hips. The plain longest path, 600 + 170 = 770 units, says mm (over 632); the robust one caps
    # every bone at 4 times the 75th percentile of bone lengths (4 * 60 = 240): 240 + 170 = 410
    # units, centimeters.
    text = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT spine
  {
    OFFSET 0 60 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT neck
    {
      OFFSET 0 60 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 50 0
      }
    }
  }
  End Site
  {
    OFFSET 600 0 0
  }
}
MOTION
Frames: 1
Frame Time: 0.04
0 0 0 0 0 0 0 0 0 0 0 0
"""
    path = tmp_path / "prop.bvh"
    path.write_text(text)
    clip = read_bvh(path, scale=1.0)
    assert skeleton_size(clip.skeleton) == pytest.approx(770.0)  # mm by the plain rule
    detected = read_bvh(path)
    assert unit_name(detected.skeleton.offsets[1, 1] / 60) == "cm"
    np.testing.assert_allclose(detected.skeleton.end_offsets[1], [600 * UNITS["cm"], 0, 0])


def test_a_bone_far_longer_than_the_figure_is_refused(tmp_path):
    # Figure 90 units (spine 50, crown 40); capped at 4 * 50 = 200, the figure's robust size is
    # 50 + 200 = 250 units, and an End Site of 5e4 units is 200 times that.
    path = two_joints(tmp_path, end="50000 0 0")
    err = refused(path, None, "End Site of joint 'Spine'", "implausible", "50000")
    assert f"over {MAX_BONE_RATIO:g} times the figure's size of 250" in err.problem
    # Just under the ratio: 740 units against a robust size of 50 + 200 = 250 (2.96 times).
    clip = read_bvh(two_joints(tmp_path, end="740 0 0"), scale=0.01)
    assert clip.skeleton.end_offsets[0, 0] == pytest.approx(7.4)
    refused(two_joints(tmp_path, end="760 0 0"), None, "a bone of 760 file units is implausible")


@pytest.mark.parametrize("value", ["1e200", "-3e9"])
def test_a_position_channel_value_no_unit_makes_plausible(tmp_path, value):
    path = two_joints(tmp_path, rows=[ROWS[0], f"{value} 90 0 0 0 0 0 0 0"])
    refused(path, 20, "position channel value", "implausible in any unit")


# --- 3. Cost far above size -----------------------------------------------------------------


def star_hierarchy(n_joints: int, name_length: int = 0) -> str:
    """A root with n_joints - 1 children, each with an End Site, then one frame of motion."""
    pad = "x" * max(0, name_length - 6)
    kids = "".join(
        f"JOINT j{i:05d}{pad}\n{{\nOFFSET 0 {1 + i % 7} 0\nCHANNELS 0\n"
        "End Site\n{\nOFFSET 0 1 0\n}\n}\n"
        for i in range(n_joints - 1)
    )
    return (
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition "
        f"Zrotation Xrotation Yrotation\n{kids}}}\nMOTION\nFrames: 1\nFrame Time: 0.04\n"
        "0 90 0 0 0 0\n"
    )


def test_a_thousand_joints_read(tmp_path):
    path = tmp_path / "star.bvh"
    path.write_text(star_hierarchy(MAX_JOINTS))
    clip = read_bvh(path)
    sk = clip.skeleton
    assert sk.n_joints == MAX_JOINTS and len(sk.end_sites) == MAX_JOINTS - 1
    assert sk.parents[0] == -1 and set(sk.parents[1:].tolist()) == {0}
    assert sk.names[-1] == f"j{MAX_JOINTS - 2:05d}"


@pytest.mark.parametrize("n", [MAX_JOINTS + 1, 20_000])
def test_more_joints_than_the_bound(tmp_path, n):
    path = tmp_path / "star.bvh"
    path.write_text(star_hierarchy(n))
    # Joint 1001 is the root's 1000th child: 5 lines of root, then 9 lines per child.
    refused(path, 6 + 9 * (MAX_JOINTS - 1), f"more than {MAX_JOINTS} joints")


def test_a_joint_name_past_the_bound(tmp_path):
    path = tmp_path / "long.bvh"
    path.write_text(star_hierarchy(3, name_length=MAX_NAME + 1))
    refused(path, 6, f"joint name of {MAX_NAME + 1} characters", f"at most {MAX_NAME}")


def test_end_sites_past_the_bound(tmp_path):
    ends = "End Site\n{\nOFFSET 0 1 0\n}\n" * (MAX_JOINTS + 1)
    text = (
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        f"{ends}}}\nMOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n"
    )
    path = tmp_path / "ends.bvh"
    path.write_text(text)
    refused(path, 6 + 4 * MAX_JOINTS, f"more than {MAX_JOINTS} End Sites")


def slow_clip(tmp_path: Path, frames: int, joints: int = 2, name: str = "slow.bvh") -> Path:
    """`frames` frames one second apart (1 fps) of a star skeleton of `joints` joints."""
    text = star_hierarchy(joints).split("MOTION")[0]
    rows = "".join(f"{i % 5} 90 0 0 0 0\n" for i in range(frames))
    path = tmp_path / name
    path.write_text(f"{text}MOTION\nFrames: {frames}\nFrame Time: 1.0\n{rows}")
    return path


def test_a_clip_longer_than_an_hour_is_not_resampled(tmp_path):
    # 3602 frames 1 s apart: 3601 s, 108031 frames at 30 fps, over the 108000 of one hour.
    path = slow_clip(tmp_path, 3602)
    clip = read_bvh(path)
    with pytest.raises(ConfigError) as info:
        resample(clip, 30.0)
    msg = str(info.value)
    assert str(path) in msg and "3601 s" in msg and f"at most {MAX_SECONDS:g} s" in msg
    assert resample(clip.slice(0, 3601), 30.0).n_frames == 108_001  # exactly one hour: kept


def test_a_resampled_size_past_the_bound(tmp_path):
    # 1000 joints * 7 floats * 8 bytes = 56 kB a frame; 700 s at 30 fps is 20971 frames, 1.17 GB.
    path = slow_clip(tmp_path, 700, joints=MAX_JOINTS)
    with pytest.raises(BVHError) as info:
        load_folder(tmp_path, strict=True)
    err = info.value
    assert err.path == str(path)
    assert "20971 frames" in err.problem and f"{MAX_RESAMPLED_BYTES / 2**30:g} GiB" in err.problem
    clips, skipped = load_folder(tmp_path)
    assert clips == [] and skipped == [(str(path), err.problem)]


# --- 6. Line endings, special files, memory -------------------------------------------------


def test_cr_only_line_endings_read_as_lines(tmp_path):
    lf = two_joints(tmp_path, name="lf.bvh")
    cr = tmp_path / "cr.bvh"
    cr.write_bytes(lf.read_bytes().replace(b"\n", b"\r"))
    a, b = read_bvh(lf), read_bvh(cr)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.rotations, b.rotations)
    # Line numbers count CRs as line breaks, as an editor shows them.
    bad = tmp_path / "crbad.bvh"
    bad.write_bytes(cr.read_bytes().replace(b"OFFSET 0 50 0", b"OFFSET 0 fifty 0"))
    refused(bad, 8, "OFFSET needs 3 numbers, found 'fifty'")


def test_a_mix_of_cr_and_lf_line_endings(tmp_path):
    lf = two_joints(tmp_path, name="lf.bvh")
    mixed = tmp_path / "mixed.bvh"
    data = lf.read_bytes()
    head, motion = data.split(b"MOTION")
    mixed.write_bytes(head.replace(b"\n", b"\r") + b"MOTION" + motion.replace(b"\n", b"\r\n"))
    np.testing.assert_array_equal(read_bvh(mixed).positions, read_bvh(lf).positions)


def _returns(fn, *args):
    """fn(*args)'s result or exception; a hang guard for files that must never be opened."""
    out: list = []

    def run():
        try:
            out.append(fn(*args))
        except BaseException as exc:  # noqa: BLE001 (handed back to the test)
            out.append(exc)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(60)
    assert out, f"{fn.__name__} did not return (blocked on a FIFO?)"
    return out[0]


def test_a_fifo_named_bvh_is_never_read(tmp_path):
    good = two_joints(tmp_path, name="a.bvh")
    fifo = tmp_path / "b.bvh"
    os.mkfifo(fifo)
    exc = _returns(read_bvh, fifo)
    assert isinstance(exc, BVHError) and exc.path == str(fifo), exc
    assert "not a regular file (a FIFO)" in exc.problem
    exc = _returns(lambda p: load_folder(p, strict=True), tmp_path)
    assert isinstance(exc, BVHError) and exc.path == str(fifo), exc
    clips, skipped = _returns(load_folder, tmp_path)
    assert [c.source for c in clips] == [str(good)]
    assert skipped == [(str(fifo), "not a regular file (a FIFO)")]


def test_a_broken_link_named_bvh(tmp_path):
    two_joints(tmp_path, name="a.bvh")
    link = tmp_path / "b.bvh"
    link.symlink_to(tmp_path / "gone.bvh")
    with pytest.raises(BVHError) as info:
        load_folder(tmp_path, strict=True)
    assert info.value.path == str(link)
    assert info.value.problem == f"a broken link (to {tmp_path / 'gone.bvh'})"
    clips, skipped = load_folder(tmp_path)
    assert len(clips) == 1 and skipped == [(str(link), info.value.problem)]


def test_one_fifo_named_on_its_own(tmp_path):
    fifo = tmp_path / "only.bvh"
    os.mkfifo(fifo)
    exc = _returns(load_folder, fifo)
    assert isinstance(exc, BVHError) and exc.path == str(fifo), exc


def test_running_out_of_memory_names_the_file(tmp_path, monkeypatch):
    path = two_joints(tmp_path)

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(bvh, "channels_to_local", no_memory)
    refused(path, None, "out of memory")
