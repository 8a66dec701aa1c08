"""Seeded random scenarios for training (section 5: "we first randomly distribute obstacles and
enemies, then pick arbitrary starting and target positions for the agent").

    scene = random_scenario(seed)                 # a Scene, the same for the same seed
    scenes = [random_scenario(s) for s in seeds]  # one per sample state

Training rolls out for four seconds (about 5-12 m of walking or running), so the generator puts
about half of the crates near the straight way from start to target, where the agent's bins will
see them, and aims enemies at that way; the rest are scattered over the square. Some crates move
(slide back and forth, or are pushed once across the way) and some enemies patrol, appear or leave
within the first seconds, so the prediction sees moving things. The start and the target
are always clear of every crate at t = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mocap.errors import ConfigError

from .geometry import discs_hit_boxes, heading_of
from .model import DEFAULT_AGENT_RADIUS, DEFAULT_FPS, Crate, Enemy, Track, World
from .scenes import MAX_CRATES, Scene


@dataclass(frozen=True)
class ScenarioSpec:
    """Ranges of the random scenario generator (meters, seconds, counts as inclusive ranges)."""

    size: float = 16.0
    crates: tuple[int, int] = (3, 8)
    enemies: tuple[int, int] = (0, 2)
    crate_size: tuple[float, float] = (0.5, 2.5)
    distance: tuple[float, float] = (4.0, 12.0)
    moving: float = 0.3
    patrolling: float = 0.4
    scheduled: float = 0.5
    limited_view: float = 0.5
    agent_radius: float = DEFAULT_AGENT_RADIUS
    fps: float = DEFAULT_FPS
    frames: int = 120

    def __post_init__(self):
        if not self.size > 2:
            raise ConfigError(f"scenario size must be > 2 m, got {self.size}")
        for name in ("crates", "enemies"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ConfigError(f"scenario {name} range must be 0 <= low <= high, got {(lo, hi)}")
        if self.crates[1] > MAX_CRATES:
            raise ConfigError(f"scenario crates: at most {MAX_CRATES}, got {self.crates[1]}")
        lo, hi = self.distance
        if not 0 < lo <= hi:
            raise ConfigError(f"scenario distance range must be 0 < low <= high, got {(lo, hi)}")
        for name in ("moving", "patrolling", "scheduled", "limited_view"):
            if not 0 <= getattr(self, name) <= 1:
                raise ConfigError(f"scenario {name} must be a probability in [0, 1]")


def random_scenario(seed: int | np.random.Generator, spec: ScenarioSpec = ScenarioSpec()) -> Scene:
    """A random Scene (crates, enemies, start, target); the same seed gives the same scene."""
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    half = 0.5 * spec.size
    r = spec.agent_radius
    start = rng.uniform(-half + 1, half - 1, 2)
    for _ in range(100):
        ang = rng.uniform(-math.pi, math.pi)
        target = start + rng.uniform(*spec.distance) * np.array([math.sin(ang), math.cos(ang)])
        if np.all(np.abs(target) <= half - 0.5):
            break
    else:
        target = np.clip(target, -half + 0.5, half - 0.5)
    way = target - start
    normal = np.array([way[1], -way[0]]) / max(np.hypot(*way), 1e-9)

    crates: list[Crate] = []
    n_crates = int(rng.integers(spec.crates[0], spec.crates[1] + 1))
    tries = 0
    while len(crates) < n_crates and tries < 50 * max(n_crates, 1):
        tries += 1
        size = rng.uniform(*spec.crate_size, 2)
        heading = rng.uniform(0, math.pi)
        if rng.random() < 0.5:
            pos = start + rng.uniform(0.15, 0.95) * way + rng.normal(0, 1.5) * normal
        else:
            pos = rng.uniform(-half, half, 2)
        track = Track.static(pos, heading)
        if rng.random() < spec.moving:
            if rng.random() < 0.6:
                d = rng.uniform(-math.pi, math.pi)
                to = pos + rng.uniform(2, 5) * np.array([math.sin(d), math.cos(d)])
                track = Track.slide(pos, to, rng.uniform(3, 8), heading, rng.uniform(0, 4))
            else:
                # Pushed across the way: to the mirror side of the straight line.
                off = float((pos - start) @ normal)
                to = pos - 2 * off * normal + rng.normal(0, 0.5, 2)
                track = Track.pushes(
                    pos, heading, [(rng.uniform(0.3, 3), to, rng.uniform(0.4, 1.2))]
                )
        # Clear of the agent's start and target (with room to turn) where it is at t = 0.
        now = World([Crate(tuple(size), track)]).at(0.0).crates
        if discs_hit_boxes(np.stack([start, target]), r + 0.4, now).any():
            continue
        crates.append(Crate(tuple(size), track))

    enemies: list[Enemy] = []
    n_enemies = int(rng.integers(spec.enemies[0], spec.enemies[1] + 1))
    for _ in range(n_enemies):
        for _ in range(50):
            pos = rng.uniform(-half, half, 2)
            if np.hypot(*(pos - start)) > 3.0:
                break
        aim = start + rng.uniform(0.2, 1.0) * way - pos
        heading = float(heading_of(aim)) + rng.normal(0, 0.4)
        fov = (
            rng.uniform(math.radians(90), math.radians(200))
            if rng.random() < spec.limited_view
            else 2 * math.pi
        )
        if rng.random() < spec.patrolling:
            d = heading + math.pi / 2 + rng.normal(0, 0.5)
            end = pos + rng.uniform(3, 8) * np.array([math.sin(d), math.cos(d)])
            track = Track.patrol([pos, end], rng.uniform(0.8, 1.6), pause=rng.uniform(0, 2))
            face = True
        else:
            track, face = Track.static(pos, heading), False
        present = None
        if rng.random() < spec.scheduled:
            if rng.random() < 0.5:
                present = ((0.0, float(rng.uniform(0.5, 6.0))),)  # leaves
            else:
                present = ((float(rng.uniform(0.5, 4.0)), 1e9),)  # appears
        enemies.append(Enemy(track, present, fov, math.inf, face_motion=face))

    world = World(crates, enemies, fps=spec.fps, agent_radius=r)
    name = f"random-{seed}" if not isinstance(seed, np.random.Generator) else "random"
    return Scene(
        name,
        world,
        start,
        float(rng.uniform(-math.pi, math.pi)),
        target,
        spec.frames,
        "seeded random training scenario",
        (-half - 1, half + 1, -half - 1, half + 1),
        "control.world.scenario",
    )
