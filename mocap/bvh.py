"""The strict BVH reader: any problem is a one-line BVHError naming the file, the line and what.

HIERARCHY is tokenized lazily and holds at most MAX_JOINTS joints and End Sites (a huge one fails
at its first problem, in time linear in what was read). Keywords and channel names are read in
any letter case. MOTION is parsed in one pass by the compiled kernels (mocap._native, built at
install: C, since no library parses these rows exactly and fast enough; docs/benchmarks.md),
which take exactly the rows the per-line pass below takes, or, without them, by np.loadtxt,
which also checks that every row has the same number of columns. Only when that fast pass fails
(or finds NaN) does a second, per-line pass run to name the exact line and problem. (np.fromstring
(sep=" ") is not used: its separator matches zero or more blanks, so "1-2" reads as two numbers,
and it loses the row structure that the check on each row's length needs.) Euler angles become
quaternions in the compiled kernels too, or in numpy, with the same bits.

Hostile input is refused by name, with the bound in the message: counts and numbers are ASCII
only (str.isdigit() and float() also take superscripts, Arabic-Indic digits and underscores);
|OFFSET| <= MAX_OFFSET file units; joint names of at most MAX_NAME characters; files of at most
MAX_BVH_BYTES; Frame Time within MIN_FRAME_TIME..MAX_FRAME_TIME; no bone over MAX_BONE_RATIO
times the figure (mocap.units); joints at most MAX_POSITION m from the origin. Only regular files
are read (a FIFO is opened non-blocking and never read, so it cannot hang the reader); CR-only
line endings are line breaks; running out of memory is a BVHError too.

Semantics: a joint's position channels replace its OFFSET (CMU roots, Bandai Namco's every joint);
rotation channels compose in file order, R = R_first R_second R_third (intrinsic), as bvhio and
Blender read them; each joint keeps its own order (CMU mixes ZYX on the root and ZXY elsewhere).
"""

from __future__ import annotations

import io
import os
import re
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import BVHError, absent
from .resample import nominal_fps, unroll_frames
from .skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Clip, Skeleton
from .units import (
    HUMAN_HEIGHT,
    UNITS,
    detect_scale,
    figure_height,
    implausible_bone,
    robust_size,
    skeleton_size,
)

try:  # the compiled kernels, built at install; without them numpy computes the same
    from . import _native
except ImportError:
    _native = None

__all__ = [
    "HUMAN_HEIGHT",
    "KNOWN_CHANNELS",
    "MAX_BVH_BYTES",
    "MAX_FRAME_TIME",
    "MAX_JOINTS",
    "MAX_NAME",
    "MAX_OFFSET",
    "MAX_POSITION",
    "MAX_POSITION_UNITS",
    "MIN_FRAME_TIME",
    "UNITS",
    "detect_scale",
    "figure_height",
    "read_bvh",
    "read_bvh_scaled",
    "skeleton_size",
]

KNOWN_CHANNELS = POSITION_CHANNELS + ROTATION_CHANNELS
# Keywords and channel names are read in any letter case (XPOSITION, xrotation), as bvhio and
# Blender read them; channels are stored under their usual spelling.
_CHANNEL_NAMES = {c.upper(): c for c in KNOWN_CHANNELS}
_KEYWORDS = {"ROOT", "JOINT", "END", "OFFSET", "CHANNELS", "{", "}", "MOTION"}
# Tokens that cannot be a joint's name, in the spelling files use ("Root" and "end" are names).
_NOT_NAMES = {"ROOT", "JOINT", "End", "OFFSET", "CHANNELS", "{", "}", "MOTION"}
_MOTION_LINE = re.compile(rb"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE | re.IGNORECASE)
_NUMBER = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
# The same for text: ASCII digits only (float() also takes "\u0662" and "5_0", isdigit() "\u00b2").
_DECIMAL = re.compile(_NUMBER.pattern.decode())
_DIGITS = re.compile(r"[0-9]+")
_TOKEN = re.compile(rb"\S+")
_BLANK = rb"[ \t\r\f\v]"
_ROW = re.compile(  # a whole line of numbers and blanks, checked with one C-level match
    rb"%s*(?:%s%s+)*%s%s*" % (_BLANK, _NUMBER.pattern, _BLANK, _NUMBER.pattern, _BLANK)
)
_NONFINITE = {b"nan", b"inf", b"infinity"}
MAX_POSITION = 1e5  # m: farther than this from the origin is no motion capture
# A position channel value over this many file units is over MAX_POSITION in every unit of UNITS.
MAX_POSITION_UNITS = MAX_POSITION / min(UNITS.values())
MAX_OFFSET = 1e5  # file units: |OFFSET| over this (1 km in cm, 100 m in mm) is no skeleton
MAX_JOINTS = 1000  # joints (and End Sites) per skeleton: people with fingers and faces have ~300
MAX_NAME = 256  # characters per joint name (names are stored as fixed-width text arrays)
MAX_BVH_BYTES = 2 * 2**30  # a BVH file over 2 GiB is not read (parsing needs ~4x its size)
# Plausible `Frame Time:` seconds (1 to 10,000 fps): outside, the header is wrong, and resampling
# would make absurd clips (100 s per frame read at 30 fps is 3000 frames per source frame).
MIN_FRAME_TIME = 1e-4
MAX_FRAME_TIME = 1.0
_MAX_CACHED_HEAD = 2**20  # bytes: longer HIERARCHY texts are parsed but not kept


def _shown(tok: str) -> str:
    """repr of a token for a message, cut at 40 characters."""
    return repr(tok if len(tok) <= 40 else tok[:37] + "...")


def _whole(tok: str) -> int | None:
    """The count an ASCII-digit token spells (at most 18 significant digits), else None."""
    if not _DIGITS.fullmatch(tok):
        return None
    digits = tok.lstrip("0") or "0"
    return int(digits) if len(digits) <= 18 else None


def _decimal(tok: str) -> float | None:
    """The number an ASCII decimal token spells (inf for one past the float range), else None."""
    return float(tok) if _DECIMAL.fullmatch(tok) else None


class _Tokens:
    """Whitespace tokens of the HIERARCHY part with their 1-based line numbers, read lazily (a
    huge HIERARCHY fails at its first problem without being split whole)."""

    def __init__(self, path: str, head: bytes, end_problem: str, end_line: int | None = None):
        self.path = path
        self.head = head
        self._matches = _TOKEN.finditer(head)
        self._pos, self._line = 0, 1  # byte offset and line of the last token read
        self._ahead: tuple[str, int] | None = None
        self.last_line = 1  # last line holding text (once the end is reached)
        self.end_problem, self.end_line = end_problem, end_line

    def error(self, problem: str, line: int) -> BVHError:
        return BVHError(self.path, problem, line)

    def _read(self) -> tuple[str, int] | None:
        m = next(self._matches, None)
        if m is None:
            return None
        self._line += self.head.count(b"\n", self._pos, m.start())
        self._pos = m.start()
        self.last_line = self._line
        return m.group().decode("utf-8", "replace"), self._line

    def at_end(self) -> bool:
        if self._ahead is None:
            self._ahead = self._read()
        return self._ahead is None

    def peek(self) -> tuple[str, int]:
        if self.at_end():
            raise self.error(self.end_problem, self.end_line or self.last_line)
        assert self._ahead is not None
        return self._ahead

    def next(self) -> tuple[str, int]:
        item = self.peek()
        self._ahead = None
        return item

    def expect(self, word: str, what: str = "") -> int:
        """The line of the next token, which must be `word` (in any letter case)."""
        tok, line = self.next()
        if tok.upper() != word.upper():
            raise self.error(f"{what}expected {word!r}, found {_shown(tok)}", line)
        return line

    def vector(self, what: str) -> list[float]:
        """Three finite numbers after OFFSET, each within MAX_OFFSET."""
        out = []
        for _ in range(3):
            tok, line = self.next()
            value = _decimal(tok)
            if value is None:
                if tok.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                    raise self.error(
                        f"{what} OFFSET holds {_shown(tok)}, not a finite number", line
                    )
                raise self.error(f"{what} OFFSET needs 3 numbers, found {_shown(tok)}", line)
            if not abs(value) <= MAX_OFFSET:
                raise self.error(
                    f"{what} OFFSET {tok[:40]} is implausible (at most {MAX_OFFSET:g} file units)",
                    line,
                )
            out.append(value)
        return out


def _parse_channels(tokens: _Tokens, joint: str) -> tuple[str, ...]:
    tok, line = tokens.next()
    if tok.upper() != "CHANNELS":
        raise tokens.error(f"joint {joint!r}: expected 'CHANNELS', found {_shown(tok)}", line)
    count_tok, count_line = tokens.next()
    count = _whole(count_tok)
    if count is None:
        raise tokens.error(
            f"joint {joint!r}: CHANNELS count {_shown(count_tok)} is not a whole number "
            "(ASCII digits)",
            count_line,
        )
    if count > len(KNOWN_CHANNELS):
        raise tokens.error(f"joint {joint!r}: CHANNELS {count} (at most 6)", count_line)
    chans: list[str] = []
    for k in range(count):
        given, c_line = tokens.next()
        if given.upper() in _KEYWORDS:
            raise tokens.error(f"joint {joint!r}: CHANNELS says {count} but lists {k}", c_line)
        c = _CHANNEL_NAMES.get(given.upper())
        if c is None:
            raise tokens.error(f"joint {joint!r}: unknown channel name {_shown(given)}", c_line)
        if c in chans:
            raise tokens.error(f"joint {joint!r}: channel {c!r} listed twice", c_line)
        chans.append(c)
    n_rot = sum(c in ROTATION_CHANNELS for c in chans)
    if n_rot not in (0, 3):
        raise tokens.error(
            f"joint {joint!r} has {n_rot} rotation channels (need 0 or 3)", count_line
        )
    return tuple(chans)


def _parse_hierarchy(tokens: _Tokens):
    """Joint names, parents, offsets, channels, End Site parents and offsets, in file order.

    Linear in the joints (names are checked against a set) and stops at MAX_JOINTS joints or
    End Sites."""
    names: list[str] = []
    seen: set[str] = set()
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_parents: list[int] = []
    end_offsets: list[list[float]] = []

    tokens.expect("HIERARCHY")
    tok, line = tokens.peek()
    if tok.upper() != "ROOT":
        raise tokens.error(f"expected 'ROOT', found {_shown(tok)}", line)
    stack: list[int] = []  # joints whose braces we are inside
    while True:
        given, line = tokens.next()
        tok = given.upper()
        if tok in ("ROOT", "JOINT"):
            if tok == "ROOT" and names:
                raise tokens.error("a second ROOT; only one skeleton per file is supported", line)
            if tok == "JOINT" and not stack:
                raise tokens.error("JOINT outside the ROOT's braces", line)
            if len(names) == MAX_JOINTS:
                raise tokens.error(f"more than {MAX_JOINTS} joints (at most {MAX_JOINTS})", line)
            name, name_line = tokens.next()
            if name in _NOT_NAMES:
                raise tokens.error(f"{tok} without a name (found {name!r})", name_line)
            if len(name) > MAX_NAME:
                raise tokens.error(
                    f"joint name of {len(name)} characters (at most {MAX_NAME})", name_line
                )
            if name in seen:
                raise tokens.error(f"duplicate joint name {name!r}", name_line)
            names.append(name)
            seen.add(name)
            parents.append(stack[-1] if stack else -1)
            tokens.expect("{", f"joint {name!r}: ")
            stack.append(len(names) - 1)
            tokens.expect("OFFSET", f"joint {name!r}: ")
            offsets.append(tokens.vector(f"joint {name!r}:"))
            channels.append(_parse_channels(tokens, name))
        elif tok == "END":
            tokens.expect("Site", "after 'End': ")
            if not stack:
                raise tokens.error("End Site outside a joint", line)
            if len(end_parents) == MAX_JOINTS:
                raise tokens.error(f"more than {MAX_JOINTS} End Sites (at most {MAX_JOINTS})", line)
            tokens.expect("{", "End Site: ")
            tokens.expect("OFFSET", "End Site: ")
            end_parents.append(stack[-1])
            end_offsets.append(tokens.vector("End Site"))
            tokens.expect("}", "End Site: ")
        elif tok == "}":
            if not stack:
                raise tokens.error("unbalanced '}'", line)
            stack.pop()
            if not stack:
                return names, parents, offsets, channels, end_parents, end_offsets
        else:
            raise tokens.error(f"unexpected {_shown(given)} in HIERARCHY", line)


def _motion_header(path: str, lines: list[bytes], first_line: int) -> tuple[int, float, int]:
    """Frames and Frame Time from the lines after MOTION; returns (frames, seconds, lines used)."""
    used = 0
    seen = first_line - 1  # the MOTION line

    def next_line() -> tuple[str, int]:
        nonlocal used, seen
        while used < len(lines) and not lines[used].strip():
            used += 1
        if used >= len(lines):
            raise BVHError(path, "file ends inside the MOTION header", seen)
        seen = first_line + used
        text = lines[used].decode("utf-8", "replace").strip()
        used += 1
        return text, seen

    text, line = next_line()
    words = text.split()
    if len(words) != 2 or words[0].lower() != "frames:":
        raise BVHError(path, f"expected 'Frames: N', found {_shown(text)}", line)
    n_frames = _whole(words[1])
    if n_frames is None:
        raise BVHError(
            path, f"Frames count {_shown(words[1])} is not a whole number (ASCII digits)", line
        )
    if n_frames == 0:
        raise BVHError(path, "zero frames (Frames: 0)", line)
    text, line = next_line()
    words = text.split()
    ok = len(words) == 3 and [w.lower() for w in words[:2]] == ["frame", "time:"]
    frame_time = _decimal(words[2]) if ok else None
    if frame_time is None:
        raise BVHError(path, f"expected 'Frame Time: seconds', found {_shown(text)}", line)
    shown = words[2][:40]
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise BVHError(path, f"Frame Time {shown} is not a positive number of seconds", line)
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise BVHError(
            path,
            f"Frame Time {shown} s is implausible (expected {MIN_FRAME_TIME:g} to "
            f"{MAX_FRAME_TIME:g} s, i.e. {1 / MAX_FRAME_TIME:g} to {1 / MIN_FRAME_TIME:g} fps)",
            line,
        )
    return n_frames, frame_time, used


def _motion_values(
    path: str, raw: bytes, start: int, first_line: int, n_frames: int, n_channels: int
) -> np.ndarray:
    """The motion rows of raw[start:] as (n_frames, n_channels) floats; `first_line` is the file
    line at `start`. The fast passes read in place (BytesIO shares the bytes, no copy)."""
    values = _parse_compiled(raw, start, n_frames, n_channels)
    if values is not None:
        return values
    stream = io.BytesIO(raw)
    stream.seek(start)
    values = _parse_loadtxt(stream)
    if values is not None and values.shape == (n_frames, n_channels) and np.isfinite(values).all():
        return values
    return _diagnose_motion(path, raw[start:], first_line, n_frames, n_channels)


def _parse_compiled(raw: bytes, start: int, n_frames: int, n_channels: int) -> np.ndarray | None:
    """The rows by the compiled parser (mocap._native), or None: no parser, or rows that are not
    exactly (n_frames, n_channels) finite numbers (np.loadtxt and the exact pass then decide)."""
    # Each number takes a character and a blank: more values than that cannot be in the text
    # (and a huge Frames: count allocates nothing).
    if _native is None or n_frames * n_channels > (len(raw) - start + 1) // 2:
        return None
    out = np.empty((n_frames, n_channels))
    return out if _native.parse_rows(raw, start, out, n_channels) else None


def _parse_loadtxt(stream: io.BytesIO) -> np.ndarray | None:
    """Rows of blank-separated numbers by np.loadtxt (any blanks), or None."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "empty input": the shape check reports it
            return np.loadtxt(stream, dtype=np.float64, ndmin=2, comments=None)
    except (ValueError, UnicodeError):
        return None


def _diagnose_motion(path: str, data: bytes, first_line: int, n_frames: int, n_channels: int):
    """Exact pass, one regex match per line: raise at the first bad motion line (or return the
    values if none is bad). Linear in the file size, so a huge file with a wrong Frames: count
    fails in seconds, not minutes."""
    row_lines: list[int] = []  # file line of each motion row
    for n, line in enumerate(data.split(b"\n"), start=first_line):
        if not line.strip():
            continue
        if len(row_lines) == n_frames:
            raise BVHError(path, f"more motion rows than 'Frames: {n_frames}'", n)
        row_lines.append(n)
        if not _ROW.fullmatch(line):
            _raise_bad_token(path, line, n)
        count = len(line.split())
        if count != n_channels:
            raise BVHError(
                path, f"motion row has {count} numbers, HIERARCHY has {n_channels} channels", n
            )
    if len(row_lines) < n_frames:
        last = row_lines[-1] if row_lines else first_line - 1
        raise BVHError(
            path,
            f"'Frames: {n_frames}' but only {len(row_lines)} motion rows follow (truncated?)",
            last,
        )
    values = np.array(data.split(), dtype=np.float64).reshape(n_frames, n_channels)
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if bad.size:
        raise BVHError(
            path, "motion row holds a number too large for a float", row_lines[int(bad[0])]
        )
    return values


def _raise_bad_token(path: str, line: bytes, n: int) -> None:
    for tok in line.split():
        if not _NUMBER.fullmatch(tok):
            if tok.lower().lstrip(b"+-") in _NONFINITE:
                raise BVHError(path, f"motion row holds {tok.decode()!r} (NaN or infinity)", n)
            shown = tok[:20].decode("utf-8", "replace")
            raise BVHError(path, f"motion row holds {shown!r}, not a number", n)
    raise BVHError(path, "motion row holds characters that are not numbers or blanks", n)


def _split_motion(raw: bytes) -> tuple[bytes, int]:
    """The HIERARCHY bytes and the byte offset of the MOTION line (-1 when there is none)."""
    m = _MOTION_LINE.search(raw)
    split = m.start() if m else len(raw)
    return raw[:split], (m.start() if m else -1)


@dataclass(frozen=True)
class _ChannelPlan:
    """Where each motion column goes: position columns per (joint, axis), rotation columns per
    Euler order (joints sharing an order convert in one call)."""

    n_channels: int
    pos_joint: np.ndarray
    pos_axis: np.ndarray
    pos_col: np.ndarray
    # (order, joints, their columns, the columns as a slice when consecutive (numpy then reads a
    # view), the joints as a slice when consecutive (the quaternions are then written in place))
    rot_groups: tuple[tuple[str, np.ndarray, np.ndarray, slice | np.ndarray, slice | None], ...]


def _channel_plan(skeleton: Skeleton) -> _ChannelPlan:
    pos_joint, pos_axis, pos_col = [], [], []
    by_order: dict[str, tuple[list[int], list[int]]] = {}
    col = 0
    for j, chans in enumerate(skeleton.channels):
        rot_cols = []
        for c in chans:
            if c in POSITION_CHANNELS:
                pos_joint.append(j)
                pos_axis.append(POSITION_CHANNELS.index(c))
                pos_col.append(col)
            else:
                rot_cols.append(col)
            col += 1
        if rot_cols:
            joints, cols = by_order.setdefault(skeleton.rotation_order(j), ([], []))
            joints.append(j)
            cols.extend(rot_cols)
    as_int = {"dtype": np.int64}
    groups = []
    for order, (joints, cols) in by_order.items():
        cols_array = np.array(cols, **as_int)
        out = _as_slice(np.array(joints, **as_int))
        out = out if isinstance(out, slice) else None
        groups.append((order, np.array(joints), cols_array, _as_slice(cols_array), out))
    return _ChannelPlan(
        col,
        np.array(pos_joint, **as_int),
        np.array(pos_axis, **as_int),
        np.array(pos_col, **as_int),
        tuple(groups),
    )


def _as_slice(cols: np.ndarray) -> slice | np.ndarray:
    """cols as a slice when they are consecutive (a view then reads them), else cols."""
    if cols.size and np.array_equal(cols, np.arange(cols[0], cols[0] + cols.size)):
        return slice(int(cols[0]), int(cols[0]) + cols.size)
    return cols


@dataclass(frozen=True)
class _Layout:
    """A parsed HIERARCHY: the skeleton in file units, its channel plan, and its detected scale
    (meters per unit; None when it needs the motion: all OFFSETs zero)."""

    skeleton: Skeleton
    plan: _ChannelPlan
    scale: float | None


# Parsed HIERARCHY texts: the clips of one data set share one HIERARCHY byte for byte (all 12 CMU
# and all 154 Bandai Namco files do), so a folder parses it once. Only good parses are kept.
_LAYOUTS: dict[bytes, _Layout] = {}
_MAX_LAYOUTS = 64


def _parse_head(path: str, head: bytes, motion_at: int, motion_line: int) -> _Layout:
    """Parse and check the bytes before MOTION; raises BVHError for any problem in them."""
    end_problem = (
        "HIERARCHY is not closed before MOTION (a missing '}')"
        if motion_at >= 0
        else "file ends inside HIERARCHY (truncated?)"
    )
    tokens = _Tokens(path, head, end_problem, motion_line if motion_at >= 0 else None)
    names, parents, offsets, channels, end_parents, end_offsets = _parse_hierarchy(tokens)
    if not tokens.at_end():
        tok, line = tokens.next()
        if tok.upper() == "ROOT":
            raise BVHError(path, "a second ROOT; only one skeleton per file is supported", line)
        raise BVHError(
            path, f"unexpected {_shown(tok)} after the HIERARCHY (expected MOTION)", line
        )
    if motion_at < 0:
        raise BVHError(path, "no MOTION section after the HIERARCHY", tokens.last_line)
    if not any(channels):
        raise BVHError(path, "the HIERARCHY has no channels", motion_line)
    skeleton = Skeleton(
        names=tuple(names),
        parents=np.array(parents, dtype=np.int64),
        offsets=np.array(offsets, dtype=float),
        channels=tuple(channels),
        end_sites=np.array(end_parents, dtype=np.int64),
        end_offsets=np.array(end_offsets, dtype=float).reshape(-1, 3),
    )
    problem = implausible_bone(skeleton)
    if problem is not None:
        raise BVHError(path, problem)
    scale = detect_scale(skeleton) if robust_size(skeleton) > 0 else None
    return _Layout(skeleton, _channel_plan(skeleton), scale)


_FILE_TYPES = {
    stat.S_IFIFO: "a FIFO",
    stat.S_IFSOCK: "a socket",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
}


def _read_file(path: str) -> bytes:
    """The bytes of the regular file at `path`. Anything else is refused without reading it: a
    FIFO is opened non-blocking and never read, so it cannot hang the reader."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        broken = absent(path, "")  # a broken link, named with where it points
        raise BVHError(path, broken or f"cannot read file ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise BVHError(path, "cannot read file (Is a directory)")
        if not stat.S_ISREG(info.st_mode):
            what = _FILE_TYPES.get(stat.S_IFMT(info.st_mode), "a special file")
            raise BVHError(path, f"not a regular file ({what})")
        if info.st_size > MAX_BVH_BYTES:
            raise BVHError(
                path,
                f"file of {info.st_size / 2**30:.3g} GiB is too large "
                f"(at most {MAX_BVH_BYTES / 2**30:g} GiB)",
            )
        with os.fdopen(fd, "rb", closefd=False) as fh:
            # The size read first (a read of MAX_BVH_BYTES + 1 would first reserve that much
            # memory, which takes longer than reading a 1 MB file), then what it grew by.
            raw = fh.read(info.st_size + 1)
            if len(raw) > info.st_size:
                raw += fh.read(MAX_BVH_BYTES + 1 - len(raw))
            return raw
    except OSError as exc:
        raise BVHError(path, f"cannot read file ({exc.strerror or exc})") from None
    finally:
        os.close(fd)


def read_bvh(path: str | os.PathLike, scale: float | None = None) -> Clip:
    """Read a BVH file into a Clip in meters and radians (see the module docstring).

    scale: meters per file unit; None detects it from the skeleton's size (mocap.units).
    Raises BVHError naming the file, the 1-based line and the problem for any malformed input
    (and for running out of memory while reading it).
    """
    return read_bvh_scaled(path, scale)[0]


def read_bvh_scaled(path: str | os.PathLike, scale: float | None = None) -> tuple[Clip, float]:
    """read_bvh's clip and the scale it was read at (meters per file unit, given or detected)."""
    path = str(path)
    try:
        return _read(path, _read_file(path), scale)
    except MemoryError:
        raise BVHError(path, "out of memory while reading the file") from None


def _read(path: str, raw: bytes, scale: float | None) -> tuple[Clip, float]:
    if len(raw) > MAX_BVH_BYTES:  # grew while it was read
        raise BVHError(path, f"file is too large (at most {MAX_BVH_BYTES / 2**30:g} GiB)")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if not raw or raw.isspace():  # (not raw.strip(): that copies the whole file)
        raise BVHError(path, "empty file")
    if raw.startswith(b"version https://git-lfs"):
        raise BVHError(path, "a Git LFS pointer, not BVH data (fetch it with git lfs pull)", 1)
    if b"\x00" in raw[:4096]:
        raise BVHError(path, "binary data, not a BVH text file", 1)
    if b"\r" in raw and raw.count(b"\r") != raw.count(b"\r\n"):
        raw = re.sub(rb"\r(?!\n)", b"\n", raw)  # CR-only line endings (old Mac files): lines

    head, motion_at = _split_motion(raw)
    motion_line = head.count(b"\n") + 1
    layout = _LAYOUTS.get(head) if motion_at >= 0 else None
    if layout is None:
        layout = _parse_head(path, head, motion_at, motion_line)
        if len(head) <= _MAX_CACHED_HEAD:
            if len(_LAYOUTS) >= _MAX_LAYOUTS:
                _LAYOUTS.clear()
            _LAYOUTS[head] = layout
    del head
    skeleton = layout.skeleton

    # The header is a few lines: find them without copying the (possibly huge) motion data.
    lines, ends = [], []
    pos = raw.find(b"\n", motion_at)
    while pos >= 0 and len(lines) < 11:
        nxt = raw.find(b"\n", pos + 1)
        end = len(raw) if nxt < 0 else nxt
        lines.append(raw[pos + 1 : end])
        ends.append(min(end + 1, len(raw)))
        pos = nxt
    n_frames, frame_time, used = _motion_header(path, lines, motion_line + 1)
    data_start = ends[used - 1]
    first_row_line = motion_line + used + 1
    values = _motion_values(path, raw, data_start, first_row_line, n_frames, layout.plan.n_channels)
    if scale is None and layout.plan.pos_col.size:  # (an explicit scale: checked in meters)
        far = np.abs(values[:, layout.plan.pos_col]).max(axis=1)
        if far.max() > MAX_POSITION_UNITS:
            row = int(np.argmax(far > MAX_POSITION_UNITS))
            raise BVHError(
                path,
                f"position channel value {far[row]:.3g} is implausible in any unit (over "
                f"{MAX_POSITION_UNITS:g} file units, {MAX_POSITION / 1000:g} km in mm)",
                _row_line(raw, data_start, first_row_line, row),
            )
    del raw
    positions, rotations = channels_to_local(skeleton, values, layout.plan)
    del values
    if scale is None:
        scale = layout.scale or detect_scale(skeleton, positions, rotations)
    if not (np.isfinite(scale) and scale > 0):
        raise BVHError(path, f"scale {scale} must be a positive number of meters per file unit")
    skeleton = Skeleton(
        names=skeleton.names,
        parents=skeleton.parents.copy(),  # the cached layout's arrays stay private
        offsets=skeleton.offsets * scale,
        channels=skeleton.channels,
        end_sites=skeleton.end_sites.copy(),
        end_offsets=skeleton.end_offsets * scale,
    )
    positions *= scale
    # Bones may be lengths in position channels with zero OFFSETs: test what the frames hold.
    if not (np.any(skeleton.end_offsets) or np.any(positions[:, 1:])):
        raise BVHError(path, "the skeleton has no size: every OFFSET (and bone channel) is 0")
    far = max(float(positions.max(initial=0.0)), -float(positions.min(initial=0.0)))
    if far > MAX_POSITION:
        raise BVHError(
            path, f"a joint position {far:.3g} m from the origin is implausible (over 100 km)"
        )
    clip = Clip(
        skeleton=skeleton,
        positions=positions,
        rotations=rotations,
        frame_time=frame_time,
        name=Path(path).stem,
        source=path,
        source_fps=nominal_fps(frame_time),
    )
    return clip, float(scale)


def _row_line(raw: bytes, start: int, first_line: int, row: int) -> int:
    """The file line of motion row `row` (0-based, blank lines skipped) of raw[start:]."""
    line, pos, seen = first_line, start, -1
    while True:
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        if raw[pos:end].strip():
            seen += 1
            if seen == row:
                return line
        if end >= len(raw):
            return line
        pos, line = end + 1, line + 1


_C2L_CHUNK = 512  # frames per block of the numpy conversion
_HALF_DEGREE = np.pi / 360  # radians: x * _HALF_DEGREE is 0.5 * np.radians(x) bit for bit


def channels_to_local(
    skeleton: Skeleton, values: np.ndarray, plan: _ChannelPlan | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Local translations (F, J, 3) and unit quaternions (F, J, 4) from motion rows (F, C).

    Units are the file's (degrees in, radians inside the quaternions). Joints sharing a rotation
    order are converted in one call: one compiled pass over the frames (mocap._native), or,
    without it, vectorized numpy per block of frames on views of each angle's columns. The two
    give the same bits. Quaternion signs are then unrolled along frames (consecutive frames in
    one hemisphere).
    """
    plan = plan or _channel_plan(skeleton)
    n_frames = values.shape[0]
    n_joints = skeleton.n_joints
    positions = np.empty((n_frames, n_joints, 3))
    positions[:] = skeleton.offsets
    rotations = np.empty((n_frames, n_joints, 4))
    if plan.pos_col.size:
        positions[:, plan.pos_joint, plan.pos_axis] = values[:, plan.pos_col]
    still = np.ones(n_joints, dtype=bool)  # joints without rotation channels
    if _native is not None:
        values = np.ascontiguousarray(values, dtype=np.float64)
    for order, joints, cols, take, out in plan.rot_groups:
        still[joints] = False
        target = rotations[:, out] if out is not None else np.empty((n_frames, len(joints), 4))
        if _native is not None:
            _native.euler_quats(values, values.shape[1], cols, order, _HALF_DEGREE, target)
        else:
            _euler_degrees_numpy(values, take, order, target)
        if out is None:
            rotations[:, joints] = target
    if still.any():
        rotations[:, still] = (1.0, 0.0, 0.0, 0.0)
    unroll_frames(rotations)
    return positions, rotations


def _euler_degrees_numpy(
    values: np.ndarray, take: slice | np.ndarray, order: str, out: np.ndarray
) -> None:
    """out (F, G, 4) = the quaternions of the angles values[:, take] (F, 3G), degrees, joint
    after joint, in blocks of frames whose temporaries stay in cache (linear time)."""
    for start in range(0, values.shape[0], _C2L_CHUNK):
        rows = slice(start, min(values.shape[0], start + _C2L_CHUNK))
        half = np.multiply(values[rows, take], _HALF_DEGREE, order="C")
        cos, sin = np.cos(half), np.sin(half)
        # Each joint's first, second and third angle: every third column.
        cos_sin = [(cos[:, k::3], sin[:, k::3]) for k in range(3)]
        _quat_from_halves(cos_sin, order, out=out[rows])


def _cyclic(i: int, j: int) -> float:
    """Sign of e_i e_j = +-e_k for distinct axes (X=0, Y=1, Z=2): +1 for XY, YZ, ZX."""
    return 1.0 if (j - i) % 3 == 1 else -1.0


def _euler_to_quat(angles: np.ndarray, order: str, out: np.ndarray | None = None) -> np.ndarray:
    """Quaternions (..., 4) of R = R_a(t0) R_b(t1) R_c(t2) for order "abc" (three distinct axes),
    angles (..., 3) in radians. Same result as mocap.quat.from_euler, in closed form: the product
    of three single-axis quaternions has few nonzero terms, so this is ~20 array operations
    instead of three general products (a private helper: quat.py belongs to another area)."""
    half = 0.5 * angles
    cos_sin = [(np.cos(half[..., k]), np.sin(half[..., k])) for k in range(3)]
    return _quat_from_halves(cos_sin, order, out)


def _quat_from_halves(
    cos_sin: list[tuple[np.ndarray, np.ndarray]], order: str, out: np.ndarray | None = None
) -> np.ndarray:
    """_euler_to_quat from the cosines and sines of the three half angles, each (...)."""
    i0, i1, i2 = ("XYZ".index(c) for c in order)
    (c0, s0), (c1, s1), (c2, s2) = cos_sin
    # q01 = (c0 + s0 e_i0)(c1 + s1 e_i1) = w + a e_i0 + b e_i1 + rho d e_i2, e_i0 e_i1 = rho e_i2
    w, a, b, d = c0 * c1, s0 * c1, c0 * s1, s0 * s1
    # q01 (c2 + s2 e_i2), using e_i0 e_i2 = sigma e_i1, e_i1 e_i2 = sigma' e_i0, e_i2 e_i2 = -1;
    # the signs rho, sigma, sigma' choose an addition or a subtraction (exact, like a product by
    # +-1, so mocap._native's kernel gives the same bits).
    if out is None:
        out = np.empty(np.shape(c0) + (4,))
    add = {1.0: np.add, -1.0: np.subtract}
    add[-_cyclic(i0, i1)](np.multiply(w, c2, out=out[..., 0]), d * s2, out=out[..., 0])
    add[_cyclic(i1, i2)](np.multiply(a, c2, out=out[..., 1 + i0]), b * s2, out=out[..., 1 + i0])
    add[_cyclic(i0, i2)](np.multiply(b, c2, out=out[..., 1 + i1]), a * s2, out=out[..., 1 + i1])
    add[_cyclic(i0, i1)](np.multiply(w, s2, out=out[..., 1 + i2]), d * c2, out=out[..., 1 + i2])
    return out
