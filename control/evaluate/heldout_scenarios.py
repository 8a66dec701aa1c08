"""Held-out scenarios for the generalization benchmark: seven kinds a user would build, many seeded
variants of each, each with its hidden-route check (control.evaluate.routes).

    scenarios = heldout_scenarios(10, seed_base=0)   # 70 HeldoutScenario, kind by kind
    sc = scenarios[0]; sc.kind, sc.scene, sc.seen_allowed, sc.route.hidden
    node = sc.start_node(graph)                      # the start pose on a given motion graph

Kinds (`KINDS`, each an object with a `build(rng, layout)` of crates and enemies):
- sentry: static enemies that never leave, 4-8 m view range, 60-120 degree field of view, aimed
  at the way, with cover crates; only variants where a route wholly out of sight exists are kept;
- watcher: an enemy overlooking the way (unlimited range) that leaves after 4-16 s; a crate
  shelters the start;
- patrol: an enemy walking a closed loop round a crate, 0.8-1.4 m/s, limited view;
- corridor: walls of long thin crates: baffles across the way with gaps, or a walled corridor;
- sliders: crates sliding back and forth across the way, periods 2-10 s (those under 4 s
  reverse inside the 2 s look-ahead, so the prediction extrapolates the wrong way);
- pushed: crates beside the way pushed into it once, 1-8 s in;
- mixed: two or three of the ingredients above in one scene.
Every variant: start and target 7-12 m apart in a 16 m square, a random start heading, the start
clear of crates (with room to turn) at t = 0 and the target clear of crates at every time; a
40 s time limit (the straight way takes at most 9 s at walking speed); a route to the target
exists. The start node is drawn among the motion graph's walking and standing branch nodes.

Seeds: variant i of kind k is drawn from SeedSequence(HELDOUT_TAG, spawn_key=(seed_base, k,
i, attempt)), the first attempt that passes its checks. HELDOUT_TAG is a 128-bit number whose top
32 bits are not zero, so the words SeedSequence hashes for it can never be those of a training
stream: training (control.learn, control.world.scenario) seeds SeedSequence with integers
below 2**63, whose fourth word is always 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mocap.errors import SkulkError

from ..sim.simgraph import SimGraph
from ..world.geometry import discs_hit_boxes, heading_of
from ..world.model import DEFAULT_AGENT_RADIUS, DEFAULT_FPS, Crate, Enemy, Track, World
from ..world.scenes import Scene
from ..world.sight import seen
from .routes import RouteCheck, RouteGrid, route_check, static_world

# "skulk-heldout-v1" as a 128-bit number: no training stream hashes these words (module docstring).
HELDOUT_TAG = int.from_bytes(b"skulk-heldout-v1", "little")
TIME_LIMIT = 40.0  # s of every run
SIZE = 16.0  # m, side of the square start and target lie in
DISTANCE = (7.0, 12.0)  # m from start to target
MAX_ATTEMPTS = 200  # draws per variant before giving up (a handful is typical)
START_KINDS = ("walk", "standing")  # clip kinds a start node is drawn from


def heldout_rng(seed_base: int, kind: int, index: int, attempt: int) -> np.random.Generator:
    """The generator of one attempt at variant `index` of kind number `kind` (module docstring)."""
    key = (int(seed_base), int(kind), int(index), int(attempt))
    return np.random.default_rng(np.random.SeedSequence(HELDOUT_TAG, spawn_key=key))


@dataclass(frozen=True)
class Layout:
    """Start (2,) and target (2,) m of a variant, and the frame of the straight way between them."""

    start: np.ndarray
    target: np.ndarray

    @property
    def length(self) -> float:
        return float(np.hypot(*(self.target - self.start)))

    @property
    def normal(self) -> np.ndarray:
        """(2,) unit vector across the way, at the way's heading plus 90 degrees."""
        u = (self.target - self.start) / max(self.length, 1e-9)
        return np.array([u[1], -u[0]])

    def at(self, along: float, across: float = 0.0) -> np.ndarray:
        """(2,) m: `along` (0 start, 1 target) the way, `across` m along `normal`."""
        return self.start + along * (self.target - self.start) + across * self.normal

    @property
    def across_heading(self) -> float:
        """Heading (rad) of a crate whose local x runs across the way."""
        return float(heading_of(self.target - self.start))


def _layout(rng: np.random.Generator) -> Layout:
    half = 0.5 * SIZE
    start = rng.uniform(-half + 1.0, half - 1.0, 2)
    for _ in range(100):
        ang = rng.uniform(-math.pi, math.pi)
        target = start + rng.uniform(*DISTANCE) * np.array([math.sin(ang), math.cos(ang)])
        if np.all(np.abs(target) <= half - 0.5):
            break
    return Layout(start, target)


def _side(rng: np.random.Generator) -> float:
    return 1.0 if rng.random() < 0.5 else -1.0


def _away(rng, lay: Layout, along: tuple[float, float], across: tuple[float, float]):
    """(2,) m: a point `along` x `across` the way (either side), 3 m or more from start and
    target (the last draw when 50 fail)."""
    for _ in range(50):
        p = lay.at(rng.uniform(*along), _side(rng) * rng.uniform(*across))
        if min(np.hypot(*(p - lay.start)), np.hypot(*(p - lay.target))) >= 3.0:
            break
    return p


def _shield(eye: np.ndarray, point: np.ndarray, share: float, size) -> Crate:
    """A crate `share` of the way from `eye` to `point`, its width (size[0]) across that line."""
    pos = eye + share * (point - eye)
    return Crate(size, Track.static(pos, float(heading_of(point - eye))))


def _cover(rng, lay: Layout, n: int) -> list[Crate]:
    """n static crates near the straight way (the cover a user scatters)."""
    out = []
    for _ in range(n):
        pos = lay.at(rng.uniform(0.15, 0.85), rng.normal(0.0, 1.5))
        size = (rng.uniform(0.8, 2.5), rng.uniform(0.5, 1.5))
        out.append(Crate(size, Track.static(pos, rng.uniform(0, math.pi))))
    return out


def _sentry(rng, lay: Layout) -> tuple[list[Crate], list[Enemy]]:
    """A static guard that never leaves, aimed at the way, with a crate in front of it."""
    eye = _away(rng, lay, (0.3, 0.7), (2.5, 5.0))
    aim = lay.at(rng.uniform(0.2, 0.8))
    heading = float(heading_of(aim - eye)) + rng.normal(0.0, 0.2)
    fov = math.radians(rng.uniform(60, 120))
    guard = Enemy(Track.static(eye, heading), None, fov, rng.uniform(4.0, 8.0), face_motion=False)
    # Near the way, so it shades part of it rather than blinding the guard.
    shield = _shield(eye, aim, rng.uniform(0.6, 0.85), (rng.uniform(1.5, 3.0), rng.uniform(0.5, 1)))
    return [shield], [guard]


def _watcher(rng, lay: Layout) -> tuple[list[Crate], list[Enemy]]:
    """An enemy overlooking the way (unlimited range) that leaves after 4-16 s; a crate between
    it and the start to wait behind."""
    eye = _away(rng, lay, (0.4, 0.8), (3.0, 6.0))
    fov = 2 * math.pi if rng.random() < 0.5 else math.radians(rng.uniform(180, 300))
    heading = float(heading_of(lay.at(0.5) - eye))
    leave = float(rng.uniform(4.0, 16.0))
    enemy = Enemy(Track.static(eye, heading), ((0.0, leave),), fov, math.inf, face_motion=False)
    toward = (eye - lay.start) / max(np.hypot(*(eye - lay.start)), 1e-9)
    shelter = _shield(
        lay.start, lay.start + toward, 1.2, (rng.uniform(1.6, 2.6), rng.uniform(0.5, 0.9))
    )
    return [shelter], [enemy]


def _patrol(rng, lay: Layout) -> tuple[list[Crate], list[Enemy]]:
    """An enemy walking a closed rectangle round a crate near the way, limited view."""
    centre = lay.at(rng.uniform(0.3, 0.7), _side(rng) * rng.uniform(1.0, 4.0))
    hx, hz = rng.uniform(1.2, 3.0, 2)
    turn = rng.uniform(0, math.pi)
    c, s = math.cos(turn), math.sin(turn)
    corners = np.array([[-hx, -hz], [hx, -hz], [hx, hz], [-hx, hz]]) @ np.array([[c, -s], [s, c]])
    if rng.random() < 0.5:
        corners = corners[::-1]
    speed = rng.uniform(0.8, 1.4)
    loop = 2 * (2 * hx + 2 * hz) / speed
    track = Track.patrol(
        centre + corners, speed, closed=True, pause=rng.uniform(0, 1.5), start=-rng.uniform(0, loop)
    )
    fov = math.radians(rng.uniform(90, 180))
    walker = Enemy(track, None, fov, rng.uniform(5.0, 9.0), face_motion=True)
    block = Crate((2 * hx - 1.2, 2 * hz - 1.2), Track.static(centre, turn))
    return [block], [walker]


def _walls(rng, lay: Layout) -> list[Crate]:
    """Long thin crates: baffles across the way leaving gaps on alternate sides, or two walls
    along it making a corridor."""
    thick = rng.uniform(0.2, 0.4)
    if rng.random() < 0.5:
        n = int(rng.integers(2, 4))
        side = _side(rng)
        out = []
        for along in np.linspace(0.25, 0.75, n):
            length = rng.uniform(5.0, 9.0)
            # The wall crosses the way and ends 1.4-2.2 m past it on one side (room for the
            # agent's 0.6 m disc and a cell): the way through is round that end, and the next
            # baffle's is on the other side.
            end = side * rng.uniform(1.4, 2.2)
            mid = end - side * 0.5 * length
            out.append(Crate((length, thick), Track.static(lay.at(along, mid), lay.across_heading)))
            side = -side
        return out
    width = rng.uniform(1.6, 3.0)
    a, b = sorted(rng.uniform(0.15, 0.85, 2))
    b = max(b, a + 0.35)
    length = (b - a) * lay.length
    heading = lay.across_heading + 0.5 * math.pi  # local x along the way
    out = [
        Crate((length, thick), Track.static(lay.at(0.5 * (a + b), s * 0.5 * width), heading))
        for s in (-1.0, 1.0)
    ]
    if rng.random() < 0.5:  # a post inside the corridor to step round
        out.append(Crate((0.6, 0.6), Track.static(lay.at(0.5 * (a + b), rng.normal(0, 0.3)))))
    return out


def _sliders(rng, lay: Layout, n: int | None = None) -> list[Crate]:
    """Crates sliding back and forth across the way, periods 2-10 s, random phases."""
    n = int(rng.integers(2, 5)) if n is None else n
    out = []
    for along in np.sort(rng.uniform(0.2, 0.8, n)):
        reach = rng.uniform(1.5, 3.5)
        a, b = lay.at(along, -reach), lay.at(along, reach)
        period = rng.uniform(2.0, 10.0)
        size = (rng.uniform(0.8, 1.8), rng.uniform(0.8, 1.8))
        out.append(
            Crate(size, Track.slide(a, b, period, lay.across_heading, -rng.uniform(0, period)))
        )
    return out


def _pushed(rng, lay: Layout, n: int | None = None) -> list[Crate]:
    """Crates beside the way pushed onto it once, 1-8 s in, over 0.4-1.2 s."""
    n = int(rng.integers(1, 4)) if n is None else n
    out = []
    for along in np.sort(rng.uniform(0.25, 0.75, n)):
        pos = lay.at(along, _side(rng) * rng.uniform(1.5, 3.5))
        to = lay.at(along, rng.normal(0.0, 0.3))
        size = (rng.uniform(1.0, 2.5), rng.uniform(0.6, 1.2))
        heading = lay.across_heading + rng.normal(0, 0.3)
        push = (rng.uniform(1.0, 8.0), to, rng.uniform(0.4, 1.2))
        out.append(Crate(size, Track.pushes(pos, heading, [push])))
    return out


Build = Callable[[np.random.Generator, Layout], tuple[list[Crate], list[Enemy]]]


@dataclass(frozen=True)
class Kind:
    """A scenario kind: its name, what it tests, how a variant's crates and enemies are drawn,
    and which variants are kept: only those with a route wholly out of sight (`hidden_route`),
    only those where an enemy sees part of the straight way at some time (`way_in_sight`)."""

    name: str
    description: str
    build: Build
    hidden_route: bool = False
    way_in_sight: bool = False


def _with_cover(core, low: int, high: int) -> Build:
    def build(rng, lay):
        crates, enemies = core(rng, lay)
        return crates + _cover(rng, lay, int(rng.integers(low, high + 1))), enemies

    return build


def _sentries(rng, lay):
    crates, enemies = [], []
    for _ in range(int(rng.integers(1, 3))):
        c, e = _sentry(rng, lay)
        crates += c
        enemies += e
    return crates, enemies


_INGREDIENTS: tuple[Build, ...] = (
    _sentry,
    _watcher,
    _patrol,
    lambda rng, lay: (_walls(rng, lay), []),
    lambda rng, lay: (_sliders(rng, lay, 2), []),
    lambda rng, lay: (_pushed(rng, lay, 1), []),
)


def _mixed(rng, lay):
    crates, enemies = [], []
    for k in rng.choice(len(_INGREDIENTS), int(rng.integers(2, 4)), replace=False):
        c, e = _INGREDIENTS[int(k)](rng, lay)
        crates += c
        enemies += e
    return crates + _cover(rng, lay, int(rng.integers(0, 3))), enemies


# In this order for good: a kind's number is part of its variants' seeds.
KINDS: tuple[Kind, ...] = (
    Kind(
        "sentry",
        "static guards, limited range and view; a hidden route exists",
        _with_cover(_sentries, 2, 4),
        hidden_route=True,
        way_in_sight=True,
    ),
    Kind(
        "watcher",
        "a guard overlooking the way leaves after 4-16 s",
        _with_cover(_watcher, 1, 3),
        way_in_sight=True,
    ),
    Kind(
        "patrol",
        "a guard walking a loop round a crate",
        _with_cover(_patrol, 1, 3),
        way_in_sight=True,
    ),
    Kind(
        "corridor",
        "baffles or a corridor of long thin crates",
        lambda rng, lay: (_walls(rng, lay), []),
    ),
    Kind(
        "sliders",
        "crates sliding across the way, periods 2-10 s",
        lambda rng, lay: (_sliders(rng, lay), []),
    ),
    Kind(
        "pushed",
        "crates pushed into the way once",
        lambda rng, lay: (_pushed(rng, lay) + _cover(rng, lay, int(rng.integers(0, 3))), []),
    ),
    Kind("mixed", "two or three of the above in one scene", _mixed),
)
KIND_NAMES = tuple(k.name for k in KINDS)


def kind_named(name: str) -> Kind:
    """The Kind called `name` (SkulkError naming the known kinds otherwise)."""
    if name not in KIND_NAMES:
        raise SkulkError(f"no scenario kind {name!r} (kinds: {', '.join(KIND_NAMES)})")
    return KINDS[KIND_NAMES.index(name)]


@dataclass(frozen=True, eq=False)
class HeldoutScenario:
    """One held-out variant: its kind, index (the seed within the kind), the attempt kept, the
    Scene, the route check, the frames in sight a successful run may have (`seen_allowed`: 0 when
    a hidden route exists, else the route check's fewest), the draw u in [0, 1) that picks the
    start node, and the seed of a random walk's choices."""

    kind: str
    index: int
    attempt: int
    scene: Scene
    route: RouteCheck
    node_draw: float
    walk_seed: int

    @property
    def seen_allowed(self) -> int:
        return 0 if self.route.hidden else self.route.seen_frames

    def start_node(self, sim: SimGraph) -> int:
        """The start node on `sim`: the branch node at `node_draw` among its walking and standing
        ones (all branch nodes when it has none)."""
        pool = start_pool(sim)
        return int(pool[min(int(self.node_draw * len(pool)), len(pool) - 1)])


def start_pool(sim: SimGraph) -> np.ndarray:
    """(B,) branch nodes of `sim` on clips of START_KINDS (all when none is)."""
    branch = np.asarray(sim.branch_nodes, dtype=np.int64)
    if len(branch) == 0:
        raise SkulkError("the motion graph has no branch points: no start node to draw")
    mine = branch[np.isin(sim.node_kind[branch], START_KINDS)]
    return mine if len(mine) else branch


def _clear(world: World, start, target, duration: float, step: float) -> bool:
    """The start (room to turn) at t = 0 and the target at every `step` s are clear of crates."""
    r = world.agent_radius
    if not world.crates:
        return True
    if discs_hit_boxes(np.asarray(start), r + 0.4, world.at(0.0).crates).any():
        return False
    times = [0.0] if static_world(world) else np.arange(0.0, duration + 1e-9, step)
    return not any(
        discs_hit_boxes(np.asarray(target), r + 0.3, world.at(t).crates).any() for t in times
    )


def _way_in_sight(world: World, start, target, duration: float, step: float) -> bool:
    """Some enemy sees part of the straight way from start to target at some `step` s."""
    way = np.asarray(start) + np.linspace(0.0, 1.0, 64)[:, None] * (np.subtract(target, start))
    times = [0.0] if static_world(world) else np.arange(0.0, duration + 1e-9, step)
    return any(seen(world.at(t), way).any() for t in times)


def heldout_scenario(
    kind: Kind | str,
    index: int,
    seed_base: int = 0,
    *,
    fps: float = DEFAULT_FPS,
    time_limit: float = TIME_LIMIT,
    grid: RouteGrid = RouteGrid(),  # noqa: B008 (frozen)
) -> HeldoutScenario:
    """Variant `index` of `kind` with runs of `time_limit` s at `fps`: the first attempt whose
    start and target are clear, whose target can be reached in time, and which passes the kind's
    checks (Kind). The draws of an attempt do not depend on fps or the time limit."""
    kind = kind_named(kind) if isinstance(kind, str) else kind
    number = KIND_NAMES.index(kind.name)
    frames = max(1, int(round(time_limit * fps)))
    for attempt in range(MAX_ATTEMPTS):
        rng = heldout_rng(seed_base, number, index, attempt)
        lay = _layout(rng)
        heading = float(rng.uniform(-math.pi, math.pi))
        node_draw = float(rng.random())
        walk_seed = int(rng.integers(2**31))
        crates, enemies = kind.build(rng, lay)
        world = World(crates, enemies, fps=fps, agent_radius=DEFAULT_AGENT_RADIUS)
        if not _clear(world, lay.start, lay.target, time_limit, 0.5 * grid.step):
            continue
        if kind.way_in_sight and not _way_in_sight(
            world, lay.start, lay.target, time_limit, grid.step
        ):
            continue
        half = 0.5 * SIZE + 1.0
        scene = Scene(
            f"{kind.name}-{index}",
            world,
            lay.start,
            heading,
            lay.target,
            frames,
            f"held-out {kind.name}: {kind.description}",
            (-half, half, -half, half),
            "control.evaluate.heldout_scenarios",
        )
        route = route_check(scene, grid)
        if route.reachable and (route.hidden or not kind.hidden_route):
            return HeldoutScenario(kind.name, index, attempt, scene, route, node_draw, walk_seed)
    raise SkulkError(
        f"held-out {kind.name} {index}: no valid variant in {MAX_ATTEMPTS} attempts (seed base "
        f"{seed_base})"
    )


def heldout_scenarios(
    n_per_kind: int,
    seed_base: int = 0,
    kinds: tuple[str, ...] = KIND_NAMES,
    *,
    fps: float = DEFAULT_FPS,
    time_limit: float = TIME_LIMIT,
    progress: Callable[[HeldoutScenario], None] | None = None,
) -> list[HeldoutScenario]:
    """n_per_kind variants of each of `kinds` (in KINDS order), variant 0 first; runs of
    `time_limit` s at `fps`."""
    if n_per_kind < 1:
        raise SkulkError(f"need at least one scenario per kind, got {n_per_kind}")
    for name in kinds:
        kind_named(name)
    out = []
    for kind in KINDS:
        if kind.name not in kinds:
            continue
        for i in range(n_per_kind):
            out.append(heldout_scenario(kind, i, seed_base, fps=fps, time_limit=time_limit))
            if progress is not None:
                progress(out[-1])
    return out
