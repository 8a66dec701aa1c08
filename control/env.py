"""Gymnasium-style environments over the hostile world (no gymnasium dependency; same signatures).

An action is the choice among the alternatives at the agent's next branch point of the motion
graph. `step` applies it and plays frames until the agent reaches its next branch point (or the
episode is truncated after `max_frames`); the reward is the sum of Eq. 1 over the frames played.

Observation (dict of arrays, K = the graph's largest out-degree, D = state components):
    "state"        (D,)    s_t, the agent's current state (control.agent.state)
    "alternatives" (K, D)  s_{t+1} predicted at the look-ahead of each alternative (along its
                           annotated way; the spec's extra continuations are not observed)
    "distance"     (K,)    m from each predicted position to the current waypoint
    "valid"        (K,)    bool, which alternatives exist (the action mask; the other slots of
                           "alternatives" and "distance" are 0)
    "frame"        ()      frames played so far

    env = HostileWorldEnv(sim, scene_factory)    # scene_factory(seed) -> control.world.scenes.Scene
    obs, info = env.reset(seed=0)
    nearest = np.where(obs["valid"], obs["distance"], np.inf).argmin()  # greedy path following
    obs, r, terminated, truncated, info = env.step(int(nearest))

`VectorHostileWorldEnv(sim, scene, n)` keeps n agents in one world in lock step (one batched
simulation, as in training). Agents reach branch points at different frames, so a vector `step`
takes actions (n,), applies those of agents waiting at a branch point, then plays frames until at
least one agent waits again; `info["waiting"]` (n,) tells whose actions will be used next time.
Rewards (n,) are summed per agent over the frames played. `terminated` is always False (the task
has no terminal state: the reward keeps counting at the target); `truncated` at max_frames.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mocap.errors import ConfigError

from .agent.layout import TRAINING_SPEC, StateSpec
from .sim.simgraph import SimGraph
from .sim.simulation import Simulation
from .world.reward import RewardWeights


class Discrete:
    """A minimal stand-in for gymnasium.spaces.Discrete(n)."""

    def __init__(self, n: int, seed: int | None = None):
        self.n = int(n)
        self._rng = np.random.default_rng(seed)

    def sample(self, mask: np.ndarray | None = None) -> int:
        if mask is None:
            return int(self._rng.integers(self.n))
        return int(self._rng.choice(np.flatnonzero(mask)))

    def contains(self, x) -> bool:
        return 0 <= int(x) < self.n


class VectorHostileWorldEnv:
    """n agents in one scene in lock step; see the module docstring."""

    def __init__(
        self,
        sim: SimGraph,
        scene_factory: Callable[[int | None], object] | object,
        n_envs: int = 1,
        spec: StateSpec | None = None,
        max_frames: int | None = None,
        weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen)
        replan_every: float = 0.5,
    ):
        self.sim = sim
        self.scene_factory = scene_factory if callable(scene_factory) else (lambda s: scene_factory)
        self.num_envs = int(n_envs)
        self.spec = spec or TRAINING_SPEC  # the layout trained controllers use
        self.max_frames = max_frames
        self.weights = weights
        self.replan_every = replan_every
        self.action_space = Discrete(sim.max_alternatives)
        self.simulation: Simulation | None = None
        self.scene = None
        self._waiting = np.zeros(0, dtype=np.int64)
        self._limit = 0

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a new episode: a scene (scene_factory(seed)), agents at random branch nodes."""
        rng = np.random.default_rng(seed)
        self.scene = self.scene_factory(seed)
        nodes = self.sim.branch_nodes if len(self.sim.branch_nodes) else np.arange(self.sim.n_nodes)
        start = nodes[rng.integers(len(nodes), size=self.num_envs)]
        if options and "node" in options:
            start = np.broadcast_to(np.asarray(options["node"], dtype=np.int64), (self.num_envs,))
        root = np.array([self.scene.start[0], self.scene.start[1], self.scene.start_heading])
        self.simulation = Simulation(
            self.sim,
            self.scene.world,
            self.spec,
            self.scene.target,
            root,
            start,
            self.num_envs,
            0.0,
            self.weights,
            self.replan_every,
        )
        self._limit = int(self.max_frames or self.scene.frames)
        self._waiting = self.simulation.observe()
        return self._observe(), {"waiting": self._mask(), "t": self.simulation.t}

    def _mask(self) -> np.ndarray:
        m = np.zeros(self.num_envs, dtype=bool)
        m[self._waiting] = True
        return m

    def _observe(self) -> dict:
        s = self.simulation
        n, k, d = self.num_envs, self.sim.max_alternatives, self.spec.dim
        obs = {
            "state": s.current_state(np.arange(n)),
            "alternatives": np.zeros((n, k, d)),
            "distance": np.zeros((n, k)),
            "valid": np.zeros((n, k), dtype=bool),
            "frame": np.full(n, s.j),
        }
        if len(self._waiting):
            alts = s.alternatives(self._waiting)
            ok = alts.valid
            obs["alternatives"][self._waiting] = np.where(ok[..., None], alts.s_next, 0.0)
            obs["distance"][self._waiting] = np.where(ok, alts.distance, 0.0)
            obs["valid"][self._waiting] = ok
        return obs

    def step(self, actions):
        """Apply actions (n,) of the waiting agents, play frames until one waits again."""
        if self.simulation is None:
            raise ConfigError("call reset() before step()")
        s = self.simulation
        actions = np.broadcast_to(np.asarray(actions, dtype=np.int64), (self.num_envs,))
        if len(self._waiting):
            s.choose(self._waiting, actions[self._waiting])
        total = np.zeros(self.num_envs)
        while True:
            r, _ = s.advance()
            total += r
            if s.j >= self._limit:
                self._waiting = np.zeros(0, dtype=np.int64)
                break
            self._waiting = s.observe()
            if len(self._waiting):
                break
        truncated = np.full(self.num_envs, s.j >= self._limit)
        info = {"waiting": self._mask(), "t": s.t}
        obs = self._observe() if not truncated[0] else self._final()
        return obs, total, np.zeros(self.num_envs, dtype=bool), truncated, info

    def _final(self) -> dict:
        s = self.simulation
        s.snapshot = s.world.at(s.t)
        return self._observe()


class HostileWorldEnv:
    """One agent; `step(action)` plays until its next branch point. See the module docstring."""

    def __init__(self, sim: SimGraph, scene_factory, **kwargs):
        self._vec = VectorHostileWorldEnv(sim, scene_factory, 1, **kwargs)
        self.action_space = self._vec.action_space

    @property
    def simulation(self) -> Simulation | None:
        return self._vec.simulation

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = self._vec.reset(seed, options)
        return {k: v[0] for k, v in obs.items()}, {"t": info["t"]}

    def step(self, action: int):
        obs, r, term, trunc, info = self._vec.step(np.array([action]))
        return (
            {k: v[0] for k, v in obs.items()},
            float(r[0]),
            bool(term[0]),
            bool(trunc[0]),
            {"t": info["t"]},
        )
