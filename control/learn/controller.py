"""The trained controller (the `controller.npz` artifact) and two baselines that need no training.

    ctl = Controller.from_training(result)          # a TrainResult of control.learn.runner.train
    ctl.save("controller.npz"); ctl = Controller.load("controller.npz", graph=sim)
    ctl.alpha(states)                               # (Q, P) alpha(s) by Eq. 3-4
    alts, f, k = ctl.decide(simulation, idx)        # run-time choice at branch points (greedy)
    out = ctl.run(sim, scene, n_frames=2000)        # a whole evaluation run (control.sim)

Kinds: "learned" (sample states and their best alphas in an Eq. 3-4 interpolator),
"greedy-path" (greedy path following: alpha = 0 except alpha_n = -1, i.e. take the alternative
whose predicted position at the look-ahead is closest to the waypoint), "random" (a random walk).
The artifact stores plain arrays (no pickle): states (M, D), alphas (M, P), scores (M,), the state
layout as JSON (`StateSpec.to_dict`), the interpolator's k (-1 = all) and eps, the training
settings as JSON (`TrainSettings.to_json`, "{}" for a controller made without training) and the
sha256 checksum of the motion graph it was trained on; `load(..., graph=...)` refuses a controller
made for another graph with a clear one-line error.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mocap.artifacts import describe_value, load_npz, save_npz
from mocap.errors import ArtifactError, ConfigError

from ..agent.interpolator import InverseDistanceInterpolator
from ..agent.layout import StateSpec
from ..sim.rollout import RolloutResult, run
from ..sim.simgraph import SimGraph
from ..sim.simulation import Simulation
from ..world.reward import RewardWeights
from .policies import KINDS, POLICIES
from .settings import TrainSettings

KIND = "controller"
VERSION = 4


@dataclass
class Controller:
    """A controller for one motion graph: see the module docstring.

    states (M, D) sample states, alphas (M, P = D + 1) their control parameters, scores (M,) the
    best discounted score of each; spec: the state layout; k / eps of the interpolator.
    """

    spec: StateSpec
    states: np.ndarray
    alphas: np.ndarray
    scores: np.ndarray
    graph_checksum: str = ""
    kind: str = "learned"
    k: int | None = None
    eps: float = 1e-6
    settings_json: str = "{}"
    seed: int = 0
    interpolator: InverseDistanceInterpolator = field(init=False, repr=False)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigError(
                f"controller kind must be one of {', '.join(KINDS)}, got {self.kind!r}"
            )
        self.states = np.asarray(self.states, dtype=float)
        self.alphas = np.asarray(self.alphas, dtype=float)
        self.scores = np.asarray(self.scores, dtype=float)
        d = self.spec.dim
        if self.states.ndim != 2 or self.states.shape[1] != d:
            raise ConfigError(f"controller states must be (M, {d}), got {self.states.shape}")
        if self.alphas.shape != (len(self.states), d + 1):
            raise ConfigError(f"controller alphas must be (M, {d + 1}), got {self.alphas.shape}")
        self.interpolator = InverseDistanceInterpolator(self.k, self.eps).fit(
            self.states, self.alphas
        )

    @property
    def policy(self):
        """The kind as an object (control.learn.policies): its decision and its chooser."""
        return POLICIES[self.kind]

    @property
    def name(self) -> str:
        return self.policy.label(self.spec)

    @classmethod
    def from_training(cls, result, k: int | None = None, eps: float = 1e-6) -> Controller:
        """The controller of a complete control.learn.checkpoints.TrainResult."""
        if not result.complete:
            raise ConfigError(
                f"training is incomplete: {int(result.done.sum())} of {len(result.done)} states"
            )
        return cls(
            result.settings.spec,
            result.states,
            result.alphas,
            result.scores,
            result.graph_checksum,
            "learned",
            k,
            eps,
            result.settings.to_json(),
            result.settings.seed,
        )

    def alpha(self, states: np.ndarray) -> np.ndarray:
        """alpha(s) (Q, P) for states (Q, D) (Eq. 3-4)."""
        return self.interpolator.predict(states)

    def chooser(self, rng: np.random.Generator | None = None, temperature: float | None = None):
        """A chooser for control.sim rollouts: greedy by default (the run-time rule)."""
        return self.policy.chooser(self, rng, temperature)

    def decide(self, simulation: Simulation, idx: np.ndarray, rng=None):
        """The run-time decision for agents idx (m,) waiting at branch points of `simulation`:
        (alternatives, f (m, K), choice (m,)), not yet applied (control.learn.policies)."""
        return self.policy.decide(self, simulation, idx, rng)

    def check_graph(self, sim: SimGraph | None, where: str = "controller") -> None:
        """Raise ArtifactError unless `sim` is the motion graph this controller was trained on
        (baselines, and controllers made by hand without a checksum, fit any graph)."""
        if self.policy.fits_any_graph or sim is None or not self.graph_checksum:
            return
        checksum = sim.checksum
        if checksum != self.graph_checksum:
            raise ArtifactError(
                where,
                "controller was trained on a different motion graph "
                f"(checksum {self.graph_checksum[:12]}, this graph {checksum[:12]}); retrain it",
            )

    def run(
        self,
        sim: SimGraph,
        scene,
        n_frames: int | None = None,
        *,
        node: int | np.ndarray | None = None,
        n_agents: int = 1,
        weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen dataclass)
        replan_every: float = 0.5,
        record: bool = True,
        rng: np.random.Generator | None = None,
    ) -> RolloutResult:
        """Run greedily in a control.world.scenes.Scene from its start (n_frames default: the
        scene's).

        node: start node(s) (default: the first branch node)."""
        self.check_graph(sim)
        if node is None:
            node = int(sim.branch_nodes[0]) if len(sim.branch_nodes) else 0
        root = np.array([scene.start[0], scene.start[1], scene.start_heading], dtype=float)
        s = Simulation(
            sim,
            scene.world,
            self.spec,
            scene.target,
            root,
            node,
            n_agents,
            0.0,
            weights,
            replan_every,
        )
        return run(s, self.chooser(rng), int(n_frames or scene.frames), 1.0, record)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the controller.npz artifact atomically."""
        return save_npz(
            path,
            KIND,
            VERSION,
            {
                "kind": np.array(self.kind),
                "states": self.states,
                "alphas": self.alphas,
                "scores": self.scores,
                "state_spec": np.array(json.dumps(self.spec.to_dict(), sort_keys=True)),
                "k": np.array(-1 if self.k is None else self.k, dtype=np.int64),
                "eps": np.array(self.eps),
                "settings": np.array(self.settings_json),
                "graph_checksum": np.array(self.graph_checksum),
                "seed": np.array(self.seed, dtype=np.int64),
            },
        )

    @classmethod
    def load(cls, path: str | os.PathLike, graph=None) -> Controller:
        """Read and validate controller.npz; with `graph` (a SimGraph), also check that it is the
        graph the controller was trained on."""
        d = load_npz(path, KIND, VERSION, _MEMBERS, optional=(), remake=_RETRAIN)
        p = str(path)
        text = {name: _scalar(p, d, name, "U") for name in _TEXT_FIELDS}
        spec = _state_spec(p, text["state_spec"])
        _check_settings(p, text["settings"], spec)
        k = _scalar(p, d, "k", "iu")
        eps = _scalar(p, d, "eps", "fiu")
        seed = _scalar(p, d, "seed", "iu")
        if seed < 0:  # numpy generators take only seeds >= 0
            raise ArtifactError(p, f"controller field 'seed' must be >= 0, got {seed}")
        for name in ("states", "alphas", "scores"):
            a = d[name]
            if a.dtype.kind not in "fiu" or not np.all(np.isfinite(a)):
                raise ArtifactError(p, f"controller array {name!r} is not finite numbers")
        try:
            ctl = cls(
                spec,
                d["states"],
                d["alphas"],
                d["scores"],
                text["graph_checksum"],
                text["kind"],
                None if k < 0 else k,
                eps,
                text["settings"],
                seed,
            )
        except ConfigError as exc:
            raise ArtifactError(p, f"corrupt controller: {exc}") from None
        ctl.check_graph(graph, p)
        return ctl


_MEMBERS = (
    "kind",
    "states",
    "alphas",
    "scores",
    "state_spec",
    "k",
    "eps",
    "settings",
    "graph_checksum",
    "seed",
)
_TEXT_FIELDS = ("kind", "state_spec", "graph_checksum", "settings")
_RETRAIN = "retrain it with pipeline train"
_WHAT = {"U": "a string", "iu": "a whole number", "fiu": "a finite number"}


def _scalar(path: str, d: dict[str, np.ndarray], name: str, kinds: str):
    """The Python value of the single (0-d) entry `name` of dtype kind in `kinds`, else an
    ArtifactError naming the file and the field."""
    a = d[name]
    ok = a.ndim == 0 and a.dtype.kind in kinds
    if ok and a.dtype.kind == "f":
        ok = bool(np.isfinite(a))
    if not ok:
        got = describe_value(a)
        raise ArtifactError(path, f"controller field {name!r} must be {_WHAT[kinds]}, got {got}")
    if kinds == "U":
        return str(a)
    return float(a) if a.dtype.kind == "f" else int(a)


def _state_spec(path: str, text: str) -> StateSpec:
    """The layout stored as JSON text (`StateSpec.to_dict`), else an ArtifactError."""
    try:
        return StateSpec.from_dict(json.loads(text))
    except (ValueError, RecursionError) as exc:  # (ConfigError and JSONDecodeError are ones)
        raise ArtifactError(path, f"bad state layout: {exc}") from None


def _check_settings(path: str, text: str, spec: StateSpec) -> None:
    """ArtifactError unless `text` is "{}" (no training) or training settings of layout `spec`."""
    if text == "{}":
        return
    try:
        settings = TrainSettings.from_json(text)
    except ConfigError as exc:
        raise ArtifactError(path, str(exc)) from None
    if settings.spec != spec:
        raise ArtifactError(path, "the state layout is not the one of its training settings")


def greedy_path_following(spec: StateSpec | None = None) -> Controller:
    """The baseline with the distance term only: alpha = (0, ..., 0, -1) in every state."""
    spec = spec or StateSpec()
    a = np.zeros((1, spec.dim + 1))
    a[0, -1] = -1.0
    return Controller(spec, np.zeros((1, spec.dim)), a, np.zeros(1), kind="greedy-path")


def random_walk(spec: StateSpec | None = None, seed: int = 0) -> Controller:
    """The baseline that picks uniformly among the alternatives at every branch point."""
    spec = spec or StateSpec()
    return Controller(
        spec,
        np.zeros((1, spec.dim)),
        np.zeros((1, spec.dim + 1)),
        np.zeros(1),
        kind="random",
        seed=seed,
    )


def random_samples_controller(
    spec: StateSpec,
    m: int,
    seed: int = 0,
    *,
    occupied: float = 0.1,
    distance: tuple[float, float] = (0.0, 1.0),
    graph_checksum: str = "",
) -> Controller:
    """A "learned" controller of m random sample states (each component 1 with probability
    `occupied`) and alphas ~ U(-2, 2), alpha_n ~ -U(distance): Eq. 3-4 at run time without
    training, for benchmarks and tests of the run-time cost and paths."""
    rng = np.random.default_rng(seed)
    states = (rng.random((m, spec.dim)) < occupied).astype(float)
    alphas = rng.uniform(-2, 2, (m, spec.dim + 1))
    alphas[:, -1] = -rng.uniform(distance[0], distance[1], m)
    return Controller(spec, states, alphas, np.zeros(m), graph_checksum=graph_checksum)
