"""Scenes: a world plus an agent's start and target, read from TOML files with a schema check.

The paper's three scenes ship in control/world/scenes/*.toml (`list_scenes()`);
`load_scene(name_or_path)` reads one of them by name or any user file by path. Any problem gives
one ConfigError line naming the file, the key and the problem, e.g.
`hide.toml: crates[2].size: expected [x, z] numbers`.

Schema (lengths in meters, times in seconds, angles in degrees; headings: 0 faces +Z, positive
turns toward +X):

    name = "hide"                    # required
    description = "..."              # optional
    frames = 2000                    # length of an evaluation run, required
    fps = 30.0                       # optional (the motion graph's rate)
    agent_radius = 0.3               # optional
    view = [xmin, xmax, zmin, zmax]  # optional extent for pictures

    [agent]                          # required
    start = [x, z]
    heading = 90.0                   # optional, default: facing the target
    target = [x, z]

    [[crates]]                       # any number up to MAX_CRATES (256)
    size = [width, depth]            # along the crate's own x and z
    position = [x, z]                # where it is (at t = 0)
    heading = 0.0                    # optional
    motion = "static"                # or "slide", "push", "keyframes"
    # slide:     to = [x, z], period = 6.0, phase = 0.0    (back and forth position <-> to)
    # push:      pushes = [{at = 2.0, to = [x, z], duration = 0.5}, ...]   (a user pushing it)
    # keyframes: times = [...], positions = [[x, z], ...], headings = [...], wrap = "clamp"
    #            (wrap: "clamp", "loop" or "pingpong")

    [[enemies]]                      # any number up to MAX_ENEMIES (64)
    position = [x, z]                # static enemies; heading = ... (degrees, optional)
    motion = "static"                # or "patrol", "keyframes"
    # patrol:    path = [[x, z], ...], speed = 1.2, closed = false, pause = 0.0, start = 0.0
    # keyframes: times, positions, headings, wrap (as for crates)
    fov = 360.0                      # optional full field of view
    view_range = 1e9                 # optional, meters (default unlimited)
    present = [[0.0, 20.0]]          # optional [on, off) intervals; default always
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mocap.errors import ConfigError, not_a_file

from .geometry import heading_of
from .model import DEFAULT_AGENT_RADIUS, DEFAULT_FPS, WRAPS, Crate, Enemy, Track, World

SCENES_DIR = Path(__file__).with_name("scenes")
# Most crates a scene may hold: far above any real scene (the shipped ones have a handful, random
# scenarios at most ScenarioSpec.crates[1], 8 by default), far below what makes the planner's
# per-crate arrays run out of memory (the audit's 5000 crates asked for TiBs).
MAX_CRATES = 256
MAX_ENEMIES = 64
MAX_EXTENT = 1e4  # |x| and |z| of every place, size and view: a scene within 10 km
MAX_NUMBER = 1e9  # any other number (times, speeds, ranges)
MAX_FILE_BYTES = 4 << 20  # a scene file of a few thousand crates' worth of text at most
MAX_KEYFRAMES = 10_000
MAX_FRAMES = 86400 * 30  # frames of a run: a day at 30 fps


@dataclass
class Scene:
    """A world with an agent's task: start (2,) m, start_heading rad, target (2,) m, frames."""

    name: str
    world: World
    start: np.ndarray
    start_heading: float
    target: np.ndarray
    frames: int
    description: str = ""
    view: tuple[float, float, float, float] | None = None
    source: str = ""

    @property
    def fps(self) -> float:
        return self.world.fps

    @property
    def duration(self) -> float:
        """Seconds of an evaluation run."""
        return self.frames / self.world.fps

    def extent(self, pad: float = 1.5) -> tuple[float, float, float, float]:
        """(xmin, xmax, zmin, zmax) m for pictures: `view`, else everything the scene touches."""
        if self.view is not None:
            return self.view
        pts = [self.start[None], self.target[None]]
        for c in self.world.crates:
            r = 0.5 * math.hypot(*c.size)
            v = c.track.values[:, :2]
            pts.append(np.vstack([v - r, v + r]))
        for e in self.world.enemies:
            pts.append(e.track.values[:, :2])
        allp = np.vstack(pts)
        lo, hi = allp.min(axis=0) - pad, allp.max(axis=0) + pad
        return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def list_scenes() -> list[str]:
    """Names of the scenes shipped with skulk."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


def scene_path(name_or_path: str | os.PathLike) -> Path:
    """The file of a shipped scene name, or the given path."""
    p = Path(name_or_path)
    try:
        given = p.suffix == ".toml" or p.exists() or os.sep in str(name_or_path)
    except OSError as exc:  # e.g. a name inside a folder we may not search
        raise ConfigError(f"{p}: cannot read scene file ({exc.strerror or exc})") from None
    if given:
        return p
    shipped = SCENES_DIR / f"{name_or_path}.toml"
    if not shipped.is_file():
        known = ", ".join(list_scenes())
        raise ConfigError(f"no scene named {str(name_or_path)!r} (shipped scenes: {known})")
    return shipped


def load_scene(name_or_path: str | os.PathLike) -> Scene:
    """Read a scene by shipped name ("hide") or by path to a TOML file."""
    path = scene_path(name_or_path)
    try:
        if not path.is_file():  # (an unsearchable folder raises PermissionError here)
            raise ConfigError(f"{path}: {not_a_file(path, 'scene', 'no such scene file')}")
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_FILE_BYTES >> 20} MiB, not a scene file")
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path.name}: not valid TOML ({str(exc).splitlines()[0]})") from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise ConfigError(
            f"{path.name}: not valid TOML (arrays or tables nested too deeply)"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read scene file ({exc.strerror or exc})") from None
    return parse_scene(data, source=path.name)


class _Reader:
    """Typed access to one TOML table with errors naming file and key."""

    def __init__(self, table, where: str, source: str):
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: {where}: expected a table")
        self.t, self.where, self.source = table, where, source
        self.used: set[str] = set()

    def fail(self, key: str, problem: str):
        key = f"{self.where}.{key}" if self.where else key
        raise ConfigError(f"{self.source}: {key}: {problem}")

    def has(self, key: str) -> bool:
        return key in self.t

    def get(self, key: str, default=None, required: bool = False):
        self.used.add(key)
        if key not in self.t:
            if required:
                self.fail(key, "missing")
            return default
        return self.t[key]

    def number(self, key, default=None, required=False, positive=False, minimum=None) -> float:
        if key not in self.t and not required:
            self.used.add(key)
            return default
        v = self.get(key, default, required)
        if not _is_num(v):
            self.fail(key, f"expected a finite number within +-{MAX_NUMBER:g}, got {_show(v)}")
        if positive and not v > 0:
            self.fail(key, f"must be > 0, got {_show(v)}")
        if minimum is not None and v < minimum:
            self.fail(key, f"must be >= {minimum}, got {_show(v)}")
        return float(v)

    def text(self, key, default=None, required=False, choices=None) -> str:
        v = self.get(key, default, required)
        if not isinstance(v, str):
            self.fail(key, f"expected a string, got {_show(v)}")
        if choices is not None and v not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}, got {_show(v)}")
        return v

    def flag(self, key, default=False) -> bool:
        v = self.get(key, default)
        if not isinstance(v, bool):
            self.fail(key, f"expected true or false, got {_show(v)}")
        return v

    def vec2(self, key, default=None, required=False) -> np.ndarray:
        v = self.get(key, default, required)
        if v is None:
            return v
        if not _is_vec(v, 2):
            self.fail(key, f"expected [x, z] numbers within +-{MAX_EXTENT:g} m, got {_show(v)}")
        return np.array(v, dtype=float)

    def numbers(self, key, required=False, length=None, bound=MAX_NUMBER) -> np.ndarray:
        v = self.get(key, None, required)
        if v is None:
            return v
        if not isinstance(v, list) or not v or not all(_is_num(x, bound) for x in v):
            self.fail(key, f"expected a list of numbers within +-{bound:g}, got {_show(v)}")
        if len(v) > MAX_KEYFRAMES:
            self.fail(key, f"{len(v)} numbers, at most {MAX_KEYFRAMES}")
        if length is not None and len(v) != length:
            self.fail(key, f"expected {length} numbers, got {len(v)}")
        return np.array(v, dtype=float)

    def points(self, key, required=False, minimum=1) -> np.ndarray:
        v = self.get(key, None, required)
        if v is None:
            return v
        if not isinstance(v, list) or len(v) < minimum or not all(_is_vec(p, 2) for p in v):
            self.fail(
                key,
                f"expected a list of at least {minimum} [x, z] points within +-{MAX_EXTENT:g} m, "
                f"got {_show(v)}",
            )
        if len(v) > MAX_KEYFRAMES:
            self.fail(key, f"{len(v)} points, at most {MAX_KEYFRAMES}")
        return np.array(v, dtype=float).reshape(-1, 2)

    def tables(self, key) -> list:
        v = self.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            self.fail(key, "expected an array of tables ([[...]])")
        return v

    def done(self):
        extra = sorted(set(self.t) - self.used)
        if extra:
            self.fail(extra[0], "unknown key")


def _is_num(x, bound: float = MAX_NUMBER) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and abs(x) <= bound


def _is_vec(v, n) -> bool:
    return isinstance(v, list) and len(v) == n and all(_is_num(x, MAX_EXTENT) for x in v)


def _is_interval(p) -> bool:
    return isinstance(p, list) and len(p) == 2 and all(map(_is_num, p)) and p[0] < p[1]


def _show(v, limit: int = 60) -> str:
    """repr of a value for a message, cut to `limit` characters (a value may be a huge list)."""
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _keyframed(r: _Reader, heading: float) -> Track:
    times = r.numbers("times", required=True)
    pts = r.points("positions", required=True)
    if len(pts) != len(times):
        r.fail("positions", f"expected {len(times)} points (one per time), got {len(pts)}")
    heads = r.numbers("headings", length=len(times))
    heads = np.full(len(times), heading) if heads is None else np.radians(heads)
    wrap = r.text("wrap", "clamp", choices=WRAPS)
    if np.any(np.diff(times) <= 0):
        r.fail("times", "must strictly increase")
    return Track.keyframes(times, pts, heads, wrap)


def _crate(table, i: int, source: str) -> Crate:
    r = _Reader(table, f"crates[{i}]", source)
    size = r.vec2("size", required=True)
    if not np.all(size > 0):
        r.fail("size", f"width and depth must be > 0, got {size.tolist()}")
    heading = math.radians(r.number("heading", 0.0))
    motion = r.text("motion", "static", choices=("static", "slide", "push", "keyframes"))
    name = r.text("name", "")
    if motion == "keyframes":
        track = _keyframed(r, heading)
    else:
        pos = r.vec2("position", required=True)
        if motion == "static":
            track = Track.static(pos, heading)
        elif motion == "slide":
            to = r.vec2("to", required=True)
            period = r.number("period", required=True, positive=True)
            track = Track.slide(pos, to, period, heading, r.number("phase", 0.0))
        else:
            moves = []
            pushes = r.tables("pushes")
            if not pushes:
                r.fail("pushes", "a pushed crate needs at least one push")
            last = -math.inf
            for j, push in enumerate(pushes):
                p = _Reader(push, f"crates[{i}].pushes[{j}]", source)
                at = p.number("at", required=True, minimum=0.0)
                to = p.vec2("to", required=True)
                duration = p.number("duration", 0.5, positive=True)
                p.done()
                if at < last:
                    p.fail("at", "starts before the previous push has ended")
                last = at + duration
                moves.append((at, to, duration))
            track = Track.pushes(pos, heading, moves)
    r.done()
    return Crate(tuple(size), track, name)


def _enemy(table, i: int, source: str) -> Enemy:
    r = _Reader(table, f"enemies[{i}]", source)
    name = r.text("name", "")
    motion = r.text("motion", "static", choices=("static", "patrol", "keyframes"))
    heading = r.number("heading", None)
    face = heading is None
    heading = math.radians(heading or 0.0)
    if motion == "static":
        track = Track.static(r.vec2("position", required=True), heading)
    elif motion == "patrol":
        track = Track.patrol(
            r.points("path", required=True, minimum=2),
            r.number("speed", required=True, positive=True),
            closed=r.flag("closed", False),
            pause=r.number("pause", 0.0, minimum=0.0),
            start=r.number("start", 0.0),
        )
    else:
        track = _keyframed(r, heading)
    fov = r.number("fov", 360.0, positive=True)
    if fov > 360:
        r.fail("fov", f"must be at most 360 degrees, got {fov}")
    view_range = r.number("view_range", math.inf, positive=True)
    present = r.get("present")
    if present is not None:
        if not isinstance(present, list) or not all(_is_interval(p) for p in present):
            problem = f"expected a list of [on, off] seconds with on < off, got {_show(present)}"
            r.fail("present", problem)
        present = tuple((float(a), float(b)) for a, b in present)
    r.done()
    return Enemy(track, present, math.radians(fov), view_range, face_motion=face, name=name)


def _located(build, table, i: int, kind: str, source: str):
    """Build one crate or enemy; a problem found deeper down still names the file and entry."""
    try:
        return build(table, i, source)
    except ConfigError as exc:
        if str(exc).startswith(f"{source}:"):
            raise
        raise ConfigError(f"{source}: {kind}[{i}]: {exc}") from None


def parse_scene(data: dict, source: str = "<scene>") -> Scene:
    """A Scene from parsed TOML data; `source` names the file in error messages."""
    r = _Reader(data, "", source)
    name = r.text("name", required=True)
    description = r.text("description", "")
    frames = r.number("frames", required=True, positive=True)
    if frames != int(frames):
        r.fail("frames", f"expected a whole number of frames, got {frames}")
    if frames > MAX_FRAMES:  # longer runs go on for days (the --frames flags stop there too)
        r.fail("frames", f"at most {MAX_FRAMES} (a day at 30 fps), got {frames:g}")
    fps = r.number("fps", DEFAULT_FPS, positive=True)
    radius = r.number("agent_radius", DEFAULT_AGENT_RADIUS, positive=True)
    view = r.numbers("view", length=4, bound=MAX_EXTENT)
    if view is not None and not (view[0] < view[1] and view[2] < view[3]):
        r.fail("view", f"expected [xmin, xmax, zmin, zmax] with min < max, got {view.tolist()}")
    a = _Reader(r.get("agent", required=True), "agent", source)
    start = a.vec2("start", required=True)
    target = a.vec2("target", required=True)
    head = a.number("heading", None)
    a.done()
    start_heading = float(heading_of(target - start)) if head is None else math.radians(head)
    crate_tables = r.tables("crates")
    if len(crate_tables) > MAX_CRATES:
        r.fail("crates", f"{len(crate_tables)} crates, at most {MAX_CRATES} are supported")
    crates = [_located(_crate, t, i, "crates", source) for i, t in enumerate(crate_tables)]
    enemy_tables = r.tables("enemies")
    if len(enemy_tables) > MAX_ENEMIES:
        r.fail("enemies", f"{len(enemy_tables)} enemies, at most {MAX_ENEMIES} are supported")
    enemies = [_located(_enemy, t, i, "enemies", source) for i, t in enumerate(enemy_tables)]
    r.done()
    try:
        world = World(crates, enemies, fps=fps, agent_radius=radius)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    return Scene(
        name,
        world,
        start,
        start_heading,
        target,
        int(frames),
        description,
        None if view is None else tuple(float(v) for v in view),
        source,
    )
