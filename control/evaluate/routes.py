"""The hidden-route check of the held-out benchmark: can the target be reached, and stayed at,
without ever being in an enemy's sight?

    check = route_check(scene)       # RouteCheck: reachable, hidden, seen_frames, earliest, path

A dynamic programme over a grid of 0.25 m cells and time steps of 0.5 s, walking at up to 1.3 m/s in
any direction, waiting allowed. A cell is blocked where the agent's disc there touches a crate, and
seen where an enemy sees its centre (control.world.sight), both sampled on `world.at(t)` every half
step; a step needs its middle and end cells free, and costs the frames (half a step each) its middle
and end are seen. The result is the fewest seen frames of a route that reaches the target (within
the arrival radius) and stays there to the time limit: 0 means a hidden route exists. Coarse by
design: gaps narrower than a cell, or sight sweeping past between samples, are not resolved. The
moves reach 1.0 m/s along the grid's axes and up to 1.12 m/s at other angles (cell centres within
1.3 m/s x 0.5 s): slower than the agent walks, so a route found is one it can walk."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..world.geometry import discs_hit_boxes
from ..world.model import World
from ..world.scenes import Scene
from ..world.sight import seen
from .runs import DEFAULT_ARRIVE_RADIUS


@dataclass(frozen=True)
class RouteGrid:
    """The hidden-route check's resolution: cell m, time step s, walking speed m/s, margin m
    round the scene's view, arrival radius m."""

    cell: float = 0.25
    step: float = 0.5
    speed: float = 1.3
    pad: float = 2.0
    arrive_radius: float = DEFAULT_ARRIVE_RADIUS


@dataclass(frozen=True, eq=False)
class RouteCheck:
    """What the space-time search found: a route reaching the target by the time limit and
    staying there exists (`reachable`), one never in sight does (`hidden`), the fewest frames in
    sight on such a route (`seen_frames`, 0 when hidden; -1 when unreachable), and the earliest
    time s any route reaches the target (`earliest`, inf when unreachable); `path` (K + 1, 2) m:
    the cell centres of one such fewest-seen route at times 0, step, 2 step, ... (empty when
    unreachable)."""

    reachable: bool
    hidden: bool
    seen_frames: int
    earliest: float
    path: np.ndarray


TRAVEL = 1e-4  # frames per meter walked: the route check's tie-break (route_check)


def static_world(world: World) -> bool:
    """Nothing in `world` moves, appears or leaves."""
    return all(len(c.track.times) == 1 for c in world.crates) and all(
        len(e.track.times) == 1 and e.present is None for e in world.enemies
    )


def _moves(reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell offsets (M, 2) of one step (within `reach` cells, staying included) and the offsets
    (M, 2) of their middle cells."""
    r = int(math.floor(reach))
    d = np.array([(i, j) for i in range(-r, r + 1) for j in range(-r, r + 1)])
    d = d[np.hypot(d[:, 0], d[:, 1]) <= reach + 1e-9]
    return d, np.trunc(d / 2).astype(int)


def route_check(scene: Scene, grid: RouteGrid = RouteGrid()) -> RouteCheck:  # noqa: B008 (frozen)
    """The hidden-route check of `scene` over its duration (see the module docstring)."""
    world = scene.world
    x0, x1, z0, z1 = scene.extent()
    xs = np.arange(x0 - grid.pad, x1 + grid.pad + 1e-9, grid.cell)
    zs = np.arange(z0 - grid.pad, z1 + grid.pad + 1e-9, grid.cell)
    centres = np.stack(np.meshgrid(xs, zs, indexing="ij"), axis=-1)  # (X, Z, 2)
    shape = centres.shape[:2]
    n_steps = int(round(scene.duration / grid.step))
    frames = 0.5 * grid.step * scene.fps  # frames a half-step sample stands for
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    still = static_world(world)

    def sample(j: int) -> tuple[np.ndarray, np.ndarray]:
        """(free, seen) (X, Z) bool at half step j."""
        j = 0 if still else j
        if j not in cache:
            snap = world.at(0.5 * j * grid.step)
            free = np.ones(shape, dtype=bool)
            if snap.n_crates:
                free = ~discs_hit_boxes(centres, world.agent_radius, snap.crates).any(axis=-1)
            cache[j] = (free, seen(snap, centres) if snap.n_enemies else np.zeros(shape, bool))
        return cache[j]

    moves, mids = _moves(grid.speed * grid.step / grid.cell)
    # Among routes seen equally long, the shortest: a walked meter costs TRAVEL frames, so a
    # whole run's walking adds up to well under one frame (seen frames come in `frames` units).
    travel = TRAVEL * grid.cell * np.hypot(moves[:, 0], moves[:, 1])
    pad = int(np.abs(moves).max())
    start = np.unravel_index(np.argmin(np.hypot(*np.moveaxis(centres - scene.start, -1, 0))), shape)
    at_target = np.hypot(*np.moveaxis(centres - scene.target, -1, 0)) <= grid.arrive_radius
    cost = np.full(shape, np.inf)
    cost[start] = 0.0
    earliest = math.inf
    nx, nz = shape
    came = np.zeros((n_steps, *shape), dtype=np.int8)  # the move that reached each cell
    for k in range(n_steps):
        free_mid, seen_mid = (np.pad(a, pad) for a in sample(2 * k + 1))
        free_end, seen_end = sample(2 * k + 2)
        padded = np.pad(cost, pad, constant_values=np.inf)
        steps = np.empty((len(moves), *shape))
        for m, ((di, dj), (mi, mj)) in enumerate(zip(moves, mids, strict=True)):
            src = padded[pad - di : pad - di + nx, pad - dj : pad - dj + nz]
            mi, mj = pad - di + mi, pad - dj + mj
            ok = free_mid[mi : mi + nx, mj : mj + nz]
            seen_m = seen_mid[mi : mi + nx, mj : mj + nz]
            steps[m] = np.where(ok, src + frames * seen_m + travel[m], np.inf)
        came[k] = np.argmin(steps, axis=0)
        best = np.take_along_axis(steps, came[k][None].astype(np.int64), axis=0)[0]
        cost = np.where(free_end, best + frames * seen_end, np.inf)
        if math.isinf(earliest) and np.isfinite(cost[at_target]).any():
            earliest = (k + 1) * grid.step
    final = float(cost[at_target].min()) if at_target.any() else math.inf
    if not math.isfinite(final):
        return RouteCheck(False, False, -1, math.inf, np.zeros((0, 2)))
    cell = np.array(
        np.unravel_index(np.flatnonzero(at_target.ravel())[np.argmin(cost[at_target])], shape)
    )
    path = [cell]
    for k in range(n_steps - 1, -1, -1):  # back from the end along the moves taken
        cell = cell - moves[came[k][tuple(cell)]]
        path.append(cell)
    cells = np.array(path[::-1])
    route = centres[cells[:, 0], cells[:, 1]]
    seen_frames = int(math.ceil(final - 0.5))  # the travel part is under half a frame
    return RouteCheck(True, seen_frames == 0, seen_frames, earliest, route)
