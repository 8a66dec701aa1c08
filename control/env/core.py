"""One agent's episode in the hostile world, played from branch point to branch point.

    episode = AgentEpisode(graph, spec, max_frames=600)
    episode.start(scene, node)         # the agent waits at `node`, at the scene's start pose
    obs = episode.observation()        # dict of arrays (control.env's observation)
    reward = episode.play(action)      # Eq. 1 summed over the frames up to the next branch point

No gymnasium here: control.env.single and control.env.vector put one or N of these behind
Gymnasium's interfaces. The frame order is control.sim.episode.play's (observe, decide, advance),
cut at the decision so that the caller decides.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np

from mocap.errors import ConfigError

from ..agent.layout import StateSpec
from ..evaluate.runs import DEFAULT_ARRIVE_RADIUS
from ..sim.simgraph import SimGraph
from ..sim.simulation import Simulation
from ..world.reward import RewardWeights
from ..world.scenes import Scene

ONE = np.zeros(1, dtype=np.int64)  # the index of the one agent of an episode's Simulation


@functools.cache
def default_graph() -> SimGraph:
    """The graph `pipeline demo` builds from the built-in synthetic clips (mocap.synth, written
    under $SKULK_CACHE on first use), built once per process (about a second)."""
    from graph.build import build_graph
    from mocap.motions import load_folder
    from mocap.synth import default_clips_dir

    clips, _ = load_folder(default_clips_dir())
    return SimGraph.from_graph(build_graph(clips).graph)


class AgentEpisode:
    """One agent in one scene, its own Simulation and clock; see the module docstring.

    max_frames: frames of an episode; max_distance: m, where the observed distances are clipped.
    """

    def __init__(
        self,
        graph: SimGraph,
        spec: StateSpec,
        max_frames: int,
        weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen)
        replan_every: float = 0.5,
        max_distance: float = 1000.0,
    ):
        if int(max_frames) < 1:
            raise ConfigError(f"max_frames must be >= 1, got {max_frames}")
        self.graph = graph
        self.spec = spec
        self.max_frames = int(max_frames)
        self.weights = weights
        self.replan_every = replan_every
        self.max_distance = float(max_distance)
        self.simulation: Simulation | None = None
        self.scene: Scene | None = None
        self.trail: list[np.ndarray] = []
        self._obs: dict[str, np.ndarray] = {}

    def start_nodes(self) -> np.ndarray:
        """The nodes (B,) an episode may start waiting at: the branch points (every node when the
        graph has none)."""
        g = self.graph
        return g.branch_nodes if len(g.branch_nodes) else np.arange(g.n_nodes)

    def start(self, scene: Scene, node: int) -> None:
        """Put the agent at the scene's start pose, waiting at `node`, at frame 0."""
        root = np.array([scene.start[0], scene.start[1], scene.start_heading], dtype=float)
        self.scene = scene
        self.simulation = Simulation(
            self.graph,
            scene.world,
            self.spec,
            scene.target,
            root,
            np.array([int(node)]),
            1,
            0.0,
            self.weights,
            self.replan_every,
        )
        self.trail = [root[:2].copy()]
        if not len(self.simulation.observe()):
            raise ConfigError(f"start node {node} has one out-edge: start at a branch point")
        self._observe(True)

    @property
    def started(self) -> bool:
        return self.simulation is not None

    @property
    def ended(self) -> bool:
        """The episode has played max_frames frames (truncation; there is no terminal state)."""
        return self.simulation.j >= self.max_frames

    @property
    def arrived(self) -> bool:
        """The root is within control.evaluate.runs.DEFAULT_ARRIVE_RADIUS (0.5 m) of the target."""
        s = self.simulation
        return bool(np.hypot(*(s.root[0, :2] - s.target)) <= DEFAULT_ARRIVE_RADIUS)

    @property
    def mask(self) -> np.ndarray:
        """(K,) bool: the alternatives the agent can take now (none once the episode ended)."""
        return self._obs["action_mask"].astype(bool)

    def observation(self) -> dict[str, np.ndarray]:
        """A fresh copy of the current observation (control.env's keys, shapes and dtypes)."""
        return {k: v.copy() for k, v in self._obs.items()}

    def info(self) -> dict:
        """The step's extra information: action_mask (K,) int8, t s, arrived."""
        return {
            "action_mask": self._obs["action_mask"].copy(),
            "t": float(self.simulation.t),
            "arrived": self.arrived,
        }

    def play(self, action: int) -> float:
        """Take alternative `action`, play until the next branch point or the end; Eq. 1 summed
        over the frames played."""
        if self.simulation is None:
            raise ConfigError("call reset() before step()")
        if self.ended:
            raise ConfigError("the episode has ended: call reset()")
        k = int(action)
        mask = self._obs["action_mask"]
        if not (0 <= k < len(mask)) or not mask[k]:
            have = np.flatnonzero(mask).tolist()
            raise ConfigError(
                f"action {action} is not an alternative at this branch point (valid: {have}; "
                "the other slots of Discrete(K) pad nodes with fewer out-edges)"
            )
        s = self.simulation
        s.choose(ONE, np.array([k]))
        total = 0.0
        while True:
            r, _ = s.advance()
            total += float(r[0])
            self.trail.append(s.root[0, :2].copy())
            waiting = s.observe()
            if len(waiting) or self.ended:
                break
        self._observe(bool(len(waiting)) and not self.ended)
        return total

    def _observe(self, waiting: bool) -> None:
        """Compute the observation of the current frame (after Simulation.observe); waiting:
        the agent is at a branch point."""
        s = self.simulation
        k, d = self.graph.max_alternatives, self.spec.dim
        alternatives = np.zeros((k, d), dtype=np.float32)
        distance = np.zeros(k, dtype=np.float32)
        mask = np.zeros(k, dtype=np.int8)
        if waiting:
            alts, now = s.decision(ONE)
            ok = alts.valid[0]
            alternatives[ok] = alts.s_next[0][ok]
            distance[ok] = np.minimum(alts.distance[0][ok], self.max_distance)
            mask[ok] = 1
        else:
            now = s.current_state(ONE)
        self._obs = {
            "state": now[0].astype(np.float32),
            "alternatives": alternatives,
            "distance": distance,
            "action_mask": mask,
            "frame": np.array([s.j], dtype=np.int64),
        }

    def render(self, size: tuple[int, int]) -> np.ndarray:
        """(H, W, 3) uint8 top view of the scene now: crates, enemies and their sight, the agent,
        its bins and planner path, the way it walked; size (W, H) pixels."""
        # Lazy import, on purpose: the top view is pipeline.plots.world's plot_scene (pyvista,
        # off-screen), and control must not depend on pipeline; only render() reaches it, so
        # importing control.env, reset and step never load pipeline or pyvista.
        import imageio.v3 as iio

        from pipeline.plots.world import plot_scene

        s = self.simulation
        trail = np.array(self.trail)
        with tempfile.TemporaryDirectory(prefix="skulk-render-") as tmp:
            path = plot_scene(
                self.scene,
                s.t,
                Path(tmp) / "frame.png",
                agent=s.root[0, :2],
                heading=float(s.root[0, 2]),
                spec=self.spec,
                trajectories={"walked": trail} if len(trail) > 1 else None,
                title=f"{self.scene.name}: t = {s.t:.2f} s",
                window=(int(size[0]), int(size[1])),
            )
            image = iio.imread(path)
        return np.ascontiguousarray(image[..., :3], dtype=np.uint8)
