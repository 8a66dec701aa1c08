"""Length units of BVH files: which unit a file is written in, detected from the figure's height.

The rule (used when no --scale is given): compute the figure's height in file units (the largest
vertical extent of its joints and End Sites over up to 50 sampled frames), then pick the unit of
UNITS that makes it closest to a 1.7 m human on a log scale. A standing human is 1.6-1.9 m, so
CMU cgspeed and Bandai Namco files (heights ~150-175) read as centimeters. The boundary between
two neighbouring units a < b is the height 1.7 / sqrt(a * b) file units, which gives:

    height in file units   unit     the figure in meters
    above 537              mm       above 0.54
    107 - 537              cm       1.07 - 5.4
    34 - 107               in       0.86 - 2.7
    9.7 - 34               dm       0.97 - 3.4
    3.1 - 9.7              ft       0.94 - 3.0
    below 3.1              m        below 3.1

Children, animals or props far from human size may need an explicit --scale.
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError
from .skeleton import Skeleton, end_site_positions, forward_kinematics

# Meters per unit of the length units BVH files are written in.
UNITS: dict[str, float] = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
HUMAN_HEIGHT = 1.7  # meters: the figure's height the detection aims at
_SAMPLES = 50  # frames looked at: enough to catch a standing frame, cheap on long clips


def figure_height(
    skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray, statistic: str = "max"
) -> float:
    """Height of the figure in the clip's units: the largest vertical extent of its joints and End
    Sites over up to 50 evenly sampled frames.

    positions (F, J, 3) and rotations (F, J, 4) are local. The rest pose is not used because some
    rigs (Bandai Namco) lay every bone along X at rest. statistic "max" (the unit rule) or
    "median" (a typical frame: what a table of clips reports).
    """
    step = max(1, positions.shape[0] // _SAMPLES)
    world_rot, world = forward_kinematics(skeleton, positions[::step], rotations[::step])
    if len(skeleton.end_sites):
        world = np.concatenate([world, end_site_positions(skeleton, world_rot, world)], axis=-2)
    extent = world[..., 1].max(axis=-1) - world[..., 1].min(axis=-1)
    return float(np.median(extent) if statistic == "median" else np.max(extent))


def detect_scale(skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray) -> float:
    """Meters per file unit: the unit in UNITS that makes the figure's height closest to 1.7 m.

    Closeness is on a log scale, so a 1.5 m or 1.9 m figure in centimeters (150-190 units) reads as
    cm and never as inches (3.8-4.8 m) or millimeters. A figure with no height (all joints at one
    level) reads as meters.
    """
    height = figure_height(skeleton, positions, rotations)
    if not height > 0:
        return 1.0
    scales = np.array(list(UNITS.values()))
    return float(scales[np.argmin(np.abs(np.log(height * scales / HUMAN_HEIGHT)))])


def unit_name(scale: float) -> str:
    """The name of the unit of `scale` meters ("cm" for 0.01), or e.g. "x0.005" if none matches."""
    for name, s in UNITS.items():
        if abs(s - scale) <= 1e-9 * s:
            return name
    return f"x{scale:g}"


def parse_scale(text: str) -> float:
    """A --scale value: a unit name from UNITS ("cm") or a positive number of meters per unit."""
    key = text.strip().lower()
    if key in UNITS:
        return UNITS[key]
    try:
        value = float(key)
    except ValueError:
        raise ConfigError(
            f"--scale {text!r}: give meters per file unit (e.g. 0.01) or one of {', '.join(UNITS)}"
        ) from None
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(f"--scale {text!r}: must be a positive number of meters per file unit")
    return value
