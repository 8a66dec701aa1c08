"""BVH in and out: a strict reader that names the file and line of any problem, and a writer.

The MOTION block is parsed in one vectorized pass (token counts per line from the raw bytes, then
one numpy parse of all numbers), so reading is linear in the file size with no per-frame loop.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from . import quat
from .errors import BVHError
from .skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Clip, Skeleton

KNOWN_CHANNELS = POSITION_CHANNELS + ROTATION_CHANNELS
_WS = np.zeros(256, dtype=bool)
_WS[[ord(c) for c in " \t\r\n\f\v"]] = True


class _Tokens:
    """Whitespace tokens of the HIERARCHY part with their 1-based line numbers."""

    def __init__(self, path: str, lines: list[str]):
        self.path = path
        self.items: list[tuple[str, int]] = []
        for n, line in enumerate(lines, start=1):
            self.items.extend((tok, n) for tok in line.split())
        self.i = 0

    def peek(self) -> tuple[str, int]:
        if self.i >= len(self.items):
            last = self.items[-1][1] if self.items else 1
            raise BVHError(self.path, "unexpected end of file in HIERARCHY (truncated?)", last)
        return self.items[self.i]

    def next(self) -> tuple[str, int]:
        item = self.peek()
        self.i += 1
        return item

    def expect(self, word: str) -> int:
        tok, line = self.next()
        if tok != word:
            raise BVHError(self.path, f"expected {word!r}, found {tok!r}", line)
        return line

    def number(self) -> float:
        tok, line = self.next()
        try:
            value = float(tok)
        except ValueError:
            raise BVHError(self.path, f"expected a number, found {tok!r}", line) from None
        if not np.isfinite(value):
            raise BVHError(self.path, f"non-finite number {tok!r}", line)
        return value


def _parse_hierarchy(tokens: _Tokens):
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_parents: list[int] = []
    end_offsets: list[list[float]] = []
    path = tokens.path

    tokens.expect("HIERARCHY")
    tok, line = tokens.peek()
    if tok != "ROOT":
        raise BVHError(path, f"expected 'ROOT', found {tok!r}", line)
    # Each stack entry is the joint index whose braces we are inside (-2 for an End Site).
    stack: list[int] = []
    pending_parent = -1
    while True:
        tok, line = tokens.peek()
        if tok in ("ROOT", "JOINT"):
            tokens.next()
            if tok == "ROOT" and names:
                raise BVHError(path, "a second ROOT; only one skeleton per file is supported", line)
            name_tok, name_line = tokens.next()
            if name_tok == "{":
                raise BVHError(path, f"{tok} without a name", name_line)
            if name_tok in names:
                raise BVHError(path, f"duplicate joint name {name_tok!r}", name_line)
            names.append(name_tok)
            parents.append(pending_parent)
            tokens.expect("{")
            j = len(names) - 1
            stack.append(j)
            tokens.expect("OFFSET")
            offsets.append([tokens.number() for _ in range(3)])
            ch_tok, ch_line = tokens.next()
            if ch_tok != "CHANNELS":
                raise BVHError(path, f"joint {name_tok!r}: expected 'CHANNELS', found {ch_tok!r}", ch_line)
            count_tok, count_line = tokens.next()
            if not count_tok.isdigit():
                raise BVHError(path, f"CHANNELS count {count_tok!r} is not a whole number", count_line)
            chans = []
            for _ in range(int(count_tok)):
                c, c_line = tokens.next()
                if c not in KNOWN_CHANNELS:
                    raise BVHError(path, f"unknown channel name {c!r}", c_line)
                if c in chans:
                    raise BVHError(path, f"channel {c!r} listed twice", c_line)
                chans.append(c)
            rot = [c for c in chans if c in ROTATION_CHANNELS]
            if len(rot) not in (0, 3):
                raise BVHError(path, f"joint {name_tok!r} has {len(rot)} rotation channels (0 or 3)", count_line)
            channels.append(tuple(chans))
            pending_parent = j
        elif tok == "End":
            tokens.next()
            tokens.expect("Site")
            if not stack or stack[-1] < 0:
                raise BVHError(path, "End Site outside a joint", line)
            tokens.expect("{")
            tokens.expect("OFFSET")
            end_parents.append(stack[-1])
            end_offsets.append([tokens.number() for _ in range(3)])
            tokens.expect("}")
        elif tok == "}":
            tokens.next()
            if not stack:
                raise BVHError(path, "unbalanced '}'", line)
            stack.pop()
            pending_parent = stack[-1] if stack else -1
            if not stack:
                break
        else:
            raise BVHError(path, f"unexpected {tok!r} in HIERARCHY", line)
    return names, parents, offsets, channels, end_parents, end_offsets


def _motion_rows(path: str, data: bytes, first_line: int, n_frames: int, n_channels: int) -> np.ndarray:
    """Parse the motion rows of `data` (text after 'Frame Time:') into (F, C) floats."""
    buf = np.frombuffer(data, dtype=np.uint8)
    ws = _WS[buf]
    starts = ~ws & np.concatenate([[True], ws[:-1]])
    line_of_byte = np.cumsum(buf == 10) if buf.size else np.zeros(0, dtype=int)
    line_of_byte = np.concatenate([[0], line_of_byte[:-1]]) if buf.size else line_of_byte
    per_line = np.bincount(line_of_byte[starts], minlength=int(line_of_byte[-1]) + 1 if buf.size else 0)
    rows = np.flatnonzero(per_line)
    if rows.size < n_frames:
        where = first_line + (int(rows[-1]) + 1 if rows.size else 0)
        raise BVHError(path, f"Frames: says {n_frames} but only {rows.size} motion rows follow", where)
    if rows.size > n_frames:
        raise BVHError(
            path, f"Frames: says {n_frames} but {rows.size} motion rows follow", first_line + int(rows[n_frames])
        )
    bad = np.flatnonzero(per_line[rows] != n_channels)
    if bad.size:
        r = int(rows[bad[0]])
        raise BVHError(
            path, f"motion row has {per_line[r]} numbers, expected {n_channels}", first_line + r
        )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            values = np.fromstring(data, dtype=np.float64, sep=" ")  # noqa: NPY201 (text mode is not deprecated)
        except (DeprecationWarning, ValueError):
            values = None
    if values is None or values.size != n_frames * n_channels:
        _locate_bad_number(path, data, first_line)
        raise BVHError(path, "motion rows hold text that is not a number", first_line)
    values = values.reshape(n_frames, n_channels)
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        r = int(rows[np.flatnonzero(~finite)[0]])
        raise BVHError(path, "motion row holds NaN or infinity", first_line + r)
    return values


def _locate_bad_number(path: str, data: bytes, first_line: int) -> None:
    """Error path only: find the first token that is not a number and raise at its line."""
    for n, line in enumerate(data.decode("utf-8", "replace").split("\n")):
        for tok in line.split():
            try:
                float(tok)
            except ValueError:
                raise BVHError(path, f"motion row holds {tok[:20]!r}, not a number", first_line + n) from None


def read_bvh(path: str | os.PathLike, scale: float | None = None) -> Clip:
    """Read a BVH file into a Clip in meters and radians.

    scale: meters per file unit; None detects it from the figure's height (see `detect_scale`).
    Raises BVHError naming the file and line for any malformed input.
    """
    path = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise BVHError(path, f"cannot read file ({exc.strerror or exc})") from None
    if not raw.strip():
        raise BVHError(path, "empty file")
    split = raw.find(b"MOTION")
    if split < 0:
        head_text = raw.decode("utf-8", "replace")
        tokens = _Tokens(path, head_text.splitlines())
        _parse_hierarchy(tokens)  # raises on truncation; if the hierarchy is whole, MOTION is missing
        raise BVHError(path, "no MOTION section", len(head_text.splitlines()))
    head_text = raw[:split].decode("utf-8", "replace")
    head_lines = head_text.split("\n")
    tokens = _Tokens(path, head_lines)
    names, parents, offsets, channels, end_parents, end_offsets = _parse_hierarchy(tokens)
    if tokens.i < len(tokens.items):
        tok, line = tokens.items[tokens.i]
        raise BVHError(path, f"unexpected {tok!r} after the hierarchy", line)
    motion_line = len(head_lines)

    # MOTION header: "MOTION", "Frames: N", "Frame Time: t", each on its own line.
    rest = raw[split:]
    header_lines = []
    pos = 0
    for _ in range(3):
        nl = rest.find(b"\n", pos)
        end = len(rest) if nl < 0 else nl
        header_lines.append(rest[pos:end].decode("utf-8", "replace").strip())
        pos = end + 1
    if header_lines[0] != "MOTION":
        raise BVHError(path, f"expected 'MOTION' alone on its line, found {header_lines[0]!r}", motion_line)
    frames_words = header_lines[1].split()
    if len(frames_words) != 2 or frames_words[0] != "Frames:" or not frames_words[1].isdigit():
        raise BVHError(path, f"expected 'Frames: N', found {header_lines[1]!r}", motion_line + 1)
    n_frames = int(frames_words[1])
    if n_frames == 0:
        raise BVHError(path, "zero frames", motion_line + 1)
    time_words = header_lines[2].split()
    try:
        if len(time_words) != 3 or time_words[:2] != ["Frame", "Time:"]:
            raise ValueError
        frame_time = float(time_words[2])
    except ValueError:
        raise BVHError(path, f"expected 'Frame Time: seconds', found {header_lines[2]!r}", motion_line + 2) from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise BVHError(path, f"frame time {frame_time} must be positive", motion_line + 2)

    n_channels = sum(len(c) for c in channels)
    values = _motion_rows(path, rest[pos:], motion_line + 3, n_frames, n_channels)

    parents_a = np.array(parents, dtype=np.int64)
    offsets_a = np.array(offsets, dtype=float)
    n_joints = len(names)
    positions = np.broadcast_to(offsets_a, (n_frames, n_joints, 3)).copy()
    rotations = np.zeros((n_frames, n_joints, 4))
    rotations[..., 0] = 1.0
    col = 0
    for j, chans in enumerate(channels):
        block = values[:, col : col + len(chans)]
        col += len(chans)
        for k, c in enumerate(chans):
            if c in POSITION_CHANNELS:
                positions[:, j, POSITION_CHANNELS.index(c)] = block[:, k]
        rot_cols = [k for k, c in enumerate(chans) if c in ROTATION_CHANNELS]
        if rot_cols:
            order = "".join(chans[k][0] for k in rot_cols)
            rotations[:, j] = quat.from_euler(np.radians(block[:, rot_cols]), order)

    if scale is None:
        scale = detect_scale(Skeleton(tuple(names), parents_a, offsets_a, tuple(channels)), positions, rotations)
    skeleton = Skeleton(
        names=tuple(names),
        parents=parents_a,
        offsets=offsets_a * scale,
        channels=tuple(channels),
        end_sites=np.array(end_parents, dtype=np.int64),
        end_offsets=np.array(end_offsets, dtype=float).reshape(-1, 3) * scale,
    )
    return Clip(
        skeleton=skeleton,
        positions=positions * scale,
        rotations=quat.unroll(rotations, axis=0),
        frame_time=frame_time,
        name=Path(path).stem,
        source=path,
    )


# Meters per unit of the length units BVH files are written in.
UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
HUMAN_HEIGHT = 1.7  # meters: the figure's height the detection aims at


def figure_height(skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray) -> float:
    """Height of the figure in file units: the largest vertical joint extent over sampled frames.

    The rest pose is not used because some rigs (Bandai Namco) lay every bone along X at rest.
    """
    from .skeleton import forward_kinematics

    step = max(1, positions.shape[0] // 50)
    _, world = forward_kinematics(skeleton, positions[::step], rotations[::step])
    extent = world[..., 1].max(axis=-1) - world[..., 1].min(axis=-1)
    return float(np.max(extent))


def detect_scale(skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray) -> float:
    """Meters per file unit: the unit in UNITS that makes the figure's height closest to 1.7 m.

    Closeness is on a log scale, so a 1.5 m or 1.9 m figure in centimeters (150-190 units) reads as
    cm and never as inches (3.8-4.8 m) or millimeters.
    """
    height = figure_height(skeleton, positions, rotations)
    if not height > 0:
        return 1.0
    scales = np.array(list(UNITS.values()))
    return float(scales[np.argmin(np.abs(np.log(height * scales / HUMAN_HEIGHT)))])
