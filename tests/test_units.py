"""Unit detection from the figure's height, and the --scale override."""

from __future__ import annotations

import numpy as np
import pytest

from mocap.bvh import read_bvh
from mocap.errors import ConfigError
from mocap.skeleton import Skeleton
from mocap.units import UNITS, figure_height, parse_scale, skeleton_size, unit_name

CHAIN = """HIERARCHY
ROOT hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT spine
  {{
    OFFSET 0 {half} 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT head
    {{
      OFFSET 0 {half} 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {{
        OFFSET 0 {top} 0
      }}
    }}
  }}
}}
MOTION
Frames: 2
Frame Time: 0.04
5 0 7 0 0 0 0 0 0 0 0 0
5 0 7 0 0 0 0 0 0 0 0 0
"""


def figure_file(tmp_path, height: float):
    """A straight vertical figure `height` file units tall (hips 0, spine, head, crown): its
    longest path through the skeleton is also `height`."""
    path = tmp_path / f"h{height:g}.bvh"
    path.write_text(CHAIN.format(half=0.4 * height, top=0.2 * height))
    return path


@pytest.mark.parametrize(
    ("height", "unit"),
    [
        (1.7, "m"),
        (1.6, "m"),
        (1.9, "m"),
        (170, "cm"),
        (153, "cm"),
        (190, "cm"),
        (130, "cm"),
        (1700, "mm"),
        (67, "in"),
        (17, "dm"),
        (5.6, "ft"),
    ],
)
def test_detects_unit_from_height(tmp_path, height, unit):
    clip = read_bvh(figure_file(tmp_path, height))
    assert unit_name(clip.skeleton.offsets[1, 1] / (0.4 * height)) == unit
    # After scaling, the figure (crown End Site included) is height * meters-per-unit tall.
    h = figure_height(clip.skeleton, clip.positions, clip.rotations)
    assert h == pytest.approx(height * UNITS[unit], rel=1e-12)


def test_boundaries_follow_the_documented_rule(tmp_path):
    # Between cm and in the boundary is 2.0 / sqrt(0.01 * 0.0254) = 125.5 file units.
    assert unit_name(read_bvh(figure_file(tmp_path, 125.0)).skeleton.offsets[1, 1] / 50.0) == "in"
    assert unit_name(read_bvh(figure_file(tmp_path, 126.0)).skeleton.offsets[1, 1] / 50.4) == "cm"


def test_size_is_the_longest_path_and_ignores_the_pose(tmp_path):
    # A T: hips -> spine (60) -> head (40), plus two arms of 80 from the spine, legs of 90.
    sk = Skeleton(
        names=("hips", "spine", "head", "larm", "rarm", "lleg"),
        parents=np.array([-1, 0, 1, 1, 1, 0]),
        offsets=np.array(
            [[5.0, 95, 3], [0, 60, 0], [0, 40, 0], [80, 0, 0], [-80, 0, 0], [0, -90, 0]]
        ),
        channels=((), (), (), (), (), ()),
    )
    assert skeleton_size(sk) == pytest.approx(90 + 60 + 80)  # foot to hand; hips OFFSET ignored
    # The same figure lying down (root turned 90 deg) has no height but the same size and unit.
    path = figure_file(tmp_path, 170)
    lying = path.read_text().replace("5 0 7 0 0 0", "5 0 7 0 90 0")
    (tmp_path / "lying.bvh").write_text(lying)
    clip = read_bvh(tmp_path / "lying.bvh")
    assert unit_name(clip.skeleton.offsets[1, 1] / 68.0) == "cm"
    assert figure_height(clip.skeleton, clip.positions, clip.rotations) < 0.01


def test_zero_offsets_fall_back_to_the_motion_height(tmp_path):
    # Bone lengths only in position channels: OFFSETs are zero, the motion puts the head 170 up.
    text = CHAIN.format(half=0, top=0).replace(
        "CHANNELS 3 Zrotation", "CHANNELS 6 Xposition Yposition Zposition Zrotation"
    )
    rows = "0 0 0 0 0 0 0 85 0 0 0 0 0 85 0 0 0 0"
    text = text.split("MOTION")[0] + f"MOTION\nFrames: 2\nFrame Time: 0.04\n{rows}\n{rows}\n"
    (tmp_path / "z.bvh").write_text(text)
    clip = read_bvh(tmp_path / "z.bvh")
    np.testing.assert_allclose(clip.world()[1][0, 2], [0, 1.70, 0])


def test_scale_override_beats_detection(tmp_path):
    path = figure_file(tmp_path, 170)
    clip = read_bvh(path, scale=0.0254)
    np.testing.assert_allclose(clip.skeleton.offsets[1], [0, 68 * 0.0254, 0])
    np.testing.assert_allclose(clip.positions[0, 0], [5 * 0.0254, 0, 7 * 0.0254])
    np.testing.assert_allclose(clip.skeleton.end_offsets[0], [0, 34 * 0.0254, 0])


def test_real_figures_are_human_sized(cmu_dir, bandai_dir):
    for path in (cmu_dir / "16_15.bvh", bandai_dir / "dataset-2_walk_normal_003.bvh"):
        clip = read_bvh(path)
        h = figure_height(clip.skeleton, clip.positions, clip.rotations, "median")
        assert 1.3 < h < 1.9, (path.name, h)


def test_parse_scale():
    assert parse_scale("cm") == 0.01
    assert parse_scale(" MM ") == 0.001
    assert parse_scale("0.0254") == 0.0254
    assert parse_scale("1") == 1.0
    assert parse_scale("1e-6") == 1e-6 and parse_scale("100") == 100.0
    for bad in ("-1", "0", "nan", "inf", "1e300", "1e-300", "101", "inches", ""):
        with pytest.raises(ConfigError, match="--scale"):
            parse_scale(bad)


def test_unit_name():
    assert [unit_name(v) for v in UNITS.values()] == list(UNITS)
    assert unit_name(0.005) == "x0.005"
