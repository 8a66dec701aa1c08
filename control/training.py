"""Training the controller by stochastic optimization (section 5), one Dask task per sample state.

For each sample state: a random scenario (control.world.scenario, seeded), a random skeletal
configuration (a branch node of the motion graph), a start place, heading and scenario time;
s_0 is recorded; `n_alphas` control parameter vectors are drawn, each held fixed for one rollout of
`horizon` s with stochastic choices at branch points (softmax(f / T), control.agent.value); the
score of a rollout is sum_j gamma^j r_j with the reward of Eq. 1; the best alpha is kept: (s_0,
alpha*). All rollouts of one sample state run in lock step as one batch (control.sim.rollout).

Choices (why):
- Alpha distribution (`AlphaPrior`). Eq. 2's argmax is invariant to a positive scale of alpha, so
  we fix the units: alpha_n = -1 per meter of waypoint distance, and every other weight is in
  "meters of detour" that a predicted occupied bin or being seen is worth: bin weights
  ~ U(-3, 1), enemy-bit weight ~ U(-16, 0). The predicted positions of a branch point's
  alternatives differ by 0.1-3 m, so these ranges let either term overrule the distance. Bin
  weights are centred on penalising crates (mean -1) but allow the opposite sign (hiding close to
  a crate can pay): in the interpolator (Eq. 3) a component that did not matter for a sample
  state averages back to the prior mean instead of to zero, which matters because most
  components are irrelevant in most sample states. Measured on held-out random scenarios
  (Bandai graph, 100 x 600): symmetric U(-1, 1)-style priors learned alphas no better than
  greedy path following (-392 vs -400 reward/frame); this bin prior -361. Being seen is never
  worth anything (the paper's w_F is "very large"), so the enemy weight is <= 0 and centred on
  8 m (it was U(-8, 2), mean -3). Measured with one constant alpha (bins -1, standing -0.5) in
  hide from 10 start poses: enemy weight 0 keeps 4 runs out of sight until the enemy leaves, -3
  keeps 6, -8 and below 7 (docs/results/notes.md).
- Standing bit (control.agent.layout): on by default (`standing`); its weight ~ U(-2, 1) meters of
  detour, centred on "standing costs half a meter" so an agent leaves a standing loop unless the
  predicted state (an enemy) makes waiting pay. Measured (3 seeds, 154-clip Bandai graph with
  half-second cells, default budget): patrol reached 3/3 vs 1/3 without the bit, hide 2/3 vs 0/3,
  crate-push 3/3 both.
- Temperature T = 0.05 (units of f, i.e. 5 cm of predicted distance): near-greedy but smooth, as
  the paper asks of the stochastic choice (control.agent.value: softmax(f / T), as f / sum f is not
  a distribution for negative f).
- Common random numbers (`common_random`): the uniform deciding an agent's d-th stochastic
  choice is shared by all rollouts of a sample state, so score differences between alphas are
  caused by the alphas, not by luck; with independent draws the best of N rollouts is mostly the
  luckiest one. Each rollout's choices are still softmax draws.
- The mean of the best `elite` = 30 alphas (5% of the default 600) is kept, not the single best
  (the paper's rule, `elite=1`). Each alpha is scored by one stochastic rollout, so the single
  best is mostly the luckiest, and the interpolator then averages noise. Measured (5 seeds,
  Bandai graph, default budget, extra continuations): in hide every full controller with elite 30
  stays out of sight and arrives after the enemy left; with elite 1, two of 5 do, and the others
  are seen 11-132 frames. Before the continuations, elite > 1 showed no clear gain.
- Extra continuations (control.agent.layout.CONTINUATIONS, `continuations`): each alternative is
  also judged by where stopping or turning hard at the branch points after it would take the agent
  within the look-ahead, and counts as its best (control.sim.choice.Alternatives.goodness). Our
  addition: Bandai's graph steers at about 30 degrees a second and stops only through several
  choices in a row, which one annotated prediction per alternative does not show. Measured with
  the constant alpha above (enemy weight -8) in hide from 10 start poses: 7 runs stay out of
  sight until the enemy leaves either way, but with the continuations all 7 then arrive, without
  them 2 (the other 5 never reach the target).
- Midway sight test (`midway`, control.agent.layout.StateSpec): an alternative's enemy bit is also 1
  when the agent would be seen halfway along the line to its predicted place, half the
  look-ahead on. Our addition: in patrol the agent crosses the sight line through the opening
  between two out-of-sight places. Measured with 10 seeds (Bandai graph, default budget, patrol,
  default start pose): full controllers -15.5 reward per frame with it, -24.3 without
  (no-enemies: -27.3); better for 6 seeds, worse for 2. Hide: unchanged (8 of 10 unseen and
  arriving after the enemy left, either way).
- Patience component (`patience`, control.agent.layout.StateSpec): 1 in s_t while the agent
  remembers a present enemy and stands out of its sight, and in s_{t+1} for an alternative whose own
  way stands out of the enemy's predicted sight; its weight ~ U(0, 8) meters of detour (waiting in
  hiding is never a cost in itself). Our addition: the paper's state cannot tell an unseen enemy
  from none, and the two-second prediction cannot see a patrol come back, so an agent hidden
  from a guard left its cover whenever a way on looked out of sight for two seconds. Measured
  over 10 seeds (Bandai graph, default budget, default start pose): patrol full -10.8 reward per
  frame with it, -15.5 without (no-enemies -27.3), 8 of 10 seen 16 frames or less (without: 6);
  hide -3.7 vs -3.3 (7 vs 8 of 10 unseen and arriving after the enemy left; docs/results).
- Contact component (`contact`, control.agent.layout.StateSpec): 1 where the agent's disc touches a
  crate, now and at the look-ahead (the reward's I(p) there); its weight ~ U(-16, 0) (a
  collision is never a gain). Our addition: the bins' centres lie inside a crate only once it is
  nearer than 0.25 m, the disc touches it at 0.3 m, so nothing in s_{t+1} priced a collision,
  and with patience an agent hidden behind a wall stood pressed 4 cm into it. Measured over 10
  seeds (aware agents, patience, default budget): patrol full controllers in collision at most
  0.94% of frames with it; without it two of ten stand in contact 2.3% and 21.9% of frames
  (patrol -14.4 vs -36.3 reward per frame).
- Aware agents (`aware`, control.agent.layout.StateSpec): the memory is the nearest present enemy,
  seen or not. Our addition: the paper's agent predicts sight only from an enemy it has seen, so one
  that had not yet seen the guard walked into its view, and in hide two of ten never waited.
  Measured over 10 seeds (contact component on): hide 10 of 10 full controllers out of sight
  until the skull left, then arriving, with it; 5 of 9 without it.
- Sight spread (`sight_spread` = 0.2 m per m, control.agent.layout.StateSpec): an alternative's
  enemy bit is also 1 when the enemy would see a point 0.2 m per meter between the agent and its
  predicted place to either side of that place, across the line of sight (a two-second walk:
  about 0.5 m; standing: the centre only). Our addition: a predicted place is an estimate,
  less sure the further it is, and in patrol the caught agents walked to places out of sight
  by centimetres (sight lines grazing the wall's south end) and on from there. Measured over 10
  seeds (default budget), trained in: patrol full -3.06 reward per frame from the default start
  pose (off: -14.39; no-enemies -31.92), 9 of 10 seen 0 frames; hide 10 of 10 out of sight
  until the skull left, then arriving, either way. A constant margin (`sight_margin` = 0.3 m,
  off) also mended those seeds (-5.76) but from ten start poses lost (-41.8 against -33.4 off):
  it also made a standing agent's hiding places by the opening look seen
  (docs/results/notes.md, session 9).
- gamma = 0.98 per frame (half-life 1.1 s): the score is about what happens soon after s_0,
  which is what alpha(s_0) controls, while the 4-s horizon still shows the cost of a dead end.
- State layout: control.agent.layout's bins with an extra inner ring at 0.25 m (`RING_EDGES`; 4
  rings x 8 sectors + enemy bit + standing bit = 34 components, 36 with patience and contact):
  measured on held-out random scenarios -460 vs -471 reward/frame, crate-push collisions 2.2% vs
  2.9% of frames (before patience).
- Sample states: scenarios of control.world.scenario (crates near the way, enemies aimed at it,
  moving things); the start is, in equal parts, the scenario's own start, a point 0.35-2.5 m from a
  crate (bins occupied) or a point an enemy sees (enemy bit 1), so both kinds of state are
  covered; the heading is uniform, the scenario time uniform in [0, t0_max = 4] s so moving
  things are caught at every phase; the start node is a uniform branch node (the paper's
  "skeletal configuration").
- Budgets (`BUDGETS`): paper = 25 scenarios x 30 configurations x 3000 alphas x 4 s; default =
  150 states (30 scenarios x 5) x 600 alphas (20-40 s on two cores); small = 12 x 64 (smoke
  tests). `states` need not be a multiple of `configurations` (the last scenario gets fewer).
- Determinism: sample state i of scenario s uses SeedSequence(seed, spawn_key=(s, ...)) only, so
  results do not depend on the number of workers or the order tasks finish in.
- Dask: one task per sample state; the compact SimGraph is scattered to every worker once;
  LocalCluster with one single-threaded worker process per core and BLAS pinned to one thread
  (`BLAS_ENV`), or any scheduler by address. The checkpoint (atomic .npz) is rewritten after
  every finished state, so Ctrl-C (or a kill) loses at most the states in flight.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from mocap.artifacts import load_npz, save_npz
from mocap.errors import ArtifactError, ConfigError

from .agent.layout import CONTINUATIONS, MODES, StateSpec
from .agent.state import current_state
from .sim.choice import AlphaChooser
from .sim.rollout import rollout
from .sim.simgraph import SimGraph
from .world.geometry import point_box_distance
from .world.reward import RewardWeights
from .world.scenario import ScenarioSpec, random_scenario
from .world.sight import nearest_seen_enemy, seen

CHECKPOINT_KIND = "training-checkpoint"
CHECKPOINT_VERSION = 1
# control.agent.layout's log-polar rings (0.5, 1, 2, 4 m) plus an inner ring 0-0.5 m: its bins (0.25
# m from the root) fall inside a crate the agent is predicted to touch, so a predicted collision
# shows in s_{t+1} (without it, bins start 0.75 m out and Eq. 2 cannot see one).
RING_EDGES = (0.0, 0.5, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class Budget:
    """Sampling budget: sample states, `configurations` of them per random scenario, alphas per
    state, rollout horizon s."""

    states: int
    configurations: int
    alphas: int
    horizon: float = 4.0

    @property
    def scenarios(self) -> int:
        return -(-self.states // self.configurations)


BUDGETS = {
    "paper": Budget(25 * 30, 30, 3000),
    "default": Budget(150, 5, 600),
    "small": Budget(12, 2, 64),
}


@dataclass(frozen=True)
class AlphaPrior:
    """Distribution of random control parameters (see module docstring), uniform in ranges:
    alpha_n ~ U(distance), each bin weight ~ U(bins), the enemy-bit weight ~ U(enemy), the
    standing-bit weight ~ U(standing), the patience weight ~ U(patience)."""

    distance: tuple[float, float] = (-1.0, -1.0)
    bins: tuple[float, float] = (-3.0, 1.0)
    enemy: tuple[float, float] = (-16.0, 0.0)
    standing: tuple[float, float] = (-2.0, 1.0)
    patience: tuple[float, float] = (0.0, 8.0)
    contact: tuple[float, float] = (-16.0, 0.0)

    def sample(self, rng: np.random.Generator, n: int, spec: StateSpec) -> np.ndarray:
        """(n, D + 1) alphas for states laid out by `spec`."""
        cols = []
        if spec.uses_bins:
            cols.append(rng.uniform(self.bins[0], self.bins[1], (n, spec.n_bins)))
        if spec.uses_enemy:
            cols.append(rng.uniform(self.enemy[0], self.enemy[1], (n, 1)))
        if spec.standing:
            cols.append(rng.uniform(self.standing[0], self.standing[1], (n, 1)))
        if spec.has_patience:
            cols.append(rng.uniform(self.patience[0], self.patience[1], (n, 1)))
        if spec.has_contact:
            cols.append(rng.uniform(self.contact[0], self.contact[1], (n, 1)))
        cols.append(rng.uniform(self.distance[0], self.distance[1], (n, 1)))
        return np.concatenate(cols, axis=1)


@dataclass(frozen=True)
class TrainSettings:
    """Everything a training run depends on (saved in the checkpoint and the controller)."""

    budget: Budget = BUDGETS["default"]
    state: str = "full"
    ring_edges: tuple[float, ...] = RING_EDGES
    sectors: int = StateSpec().sectors
    standing: bool = True
    continuations: tuple[str, ...] = CONTINUATIONS
    midway: bool = True
    patience: bool = True
    contact: bool = True
    aware: bool = True
    sight_margin: float = 0.0
    sight_spread: float = 0.2
    prior: AlphaPrior = AlphaPrior()
    temperature: float = 0.05
    elite: int = 30
    common_random: bool = True
    gamma: float = 0.98
    t0_max: float = 4.0
    replan_every: float = 0.5
    weights: RewardWeights = RewardWeights()
    scenario: ScenarioSpec = field(default_factory=ScenarioSpec)
    seed: int = 0

    def __post_init__(self):
        if self.state not in MODES:
            raise ConfigError(f"--state must be one of {', '.join(MODES)}, got {self.state!r}")
        b = self.budget
        if min(b.states, b.configurations, b.alphas) < 1 or not b.horizon > 0:
            raise ConfigError(f"budget needs positive counts and horizon, got {b}")
        if not self.temperature > 0:
            raise ConfigError(f"temperature must be > 0, got {self.temperature}")
        if not 0 < self.gamma <= 1:
            raise ConfigError(f"gamma must be in (0, 1], got {self.gamma}")

    @property
    def spec(self) -> StateSpec:
        return StateSpec(
            self.state,
            self.ring_edges,
            self.sectors,
            self.standing,
            tuple(self.continuations),
            self.midway,
            self.patience,
            self.contact,
            self.aware,
            self.sight_margin,
            self.sight_spread,
        )

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainSettings:
        d = json.loads(text)
        d.setdefault("standing", False)  # settings written before the standing bit existed
        d["continuations"] = tuple(d.get("continuations", ()))  # ... or the continuations
        d.setdefault("midway", False)  # ... or the midway sight test
        d.setdefault("patience", False)  # ... or the patience component
        d.setdefault("contact", False)  # ... or the contact component
        d.setdefault("aware", False)  # ... or aware agents
        d.setdefault("sight_margin", 0.0)  # ... or the sight margin
        d.setdefault("sight_spread", 0.0)  # ... or its spread
        sc = d.pop("scenario")
        return cls(
            budget=Budget(**d.pop("budget")),
            prior=AlphaPrior(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("prior").items()}
            ),
            weights=RewardWeights(**d.pop("weights")),
            scenario=ScenarioSpec(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in sc.items()}
            ),
            ring_edges=tuple(d.pop("ring_edges")),
            **d,
        )


@dataclass
class SampleResult:
    """One trained sample state: its index, s_0 (D,), best alpha (P,), best score, mean score
    over all alphas, and how it was made (scenario index, node, start (x, z, heading), t0 s)."""

    index: int
    state: np.ndarray
    alpha: np.ndarray
    score: float
    mean_score: float
    scenario: int
    node: int
    start: np.ndarray
    t0: float


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(key)))


def _start_place(rng, scene, snap, radius: float, half: float) -> np.ndarray:
    """A start point (2,): the scenario's own, near a crate, or in an enemy's sight (1/3 each)."""
    kind = rng.integers(3)
    if kind == 0 or snap.n_crates == 0 and snap.n_enemies == 0:
        return np.asarray(scene.start, dtype=float)
    # Candidates around the scene; keep the ones clear of crates and of the wanted kind.
    cand = rng.uniform(-half, half, (256, 2))
    if snap.n_crates:
        gap = point_box_distance(cand, snap.crates).min(axis=1)
    else:
        gap = np.full(len(cand), np.inf)
    ok = gap > radius + 0.05
    if kind == 1 and snap.n_crates:
        ok &= gap < 2.5
    elif kind == 2 and snap.n_enemies:
        ok &= seen(snap, cand)
    good = np.flatnonzero(ok)
    if len(good) == 0:
        return np.asarray(scene.start, dtype=float)
    return cand[good[rng.integers(len(good))]]


def make_sample(sim: SimGraph, settings: TrainSettings, index: int):
    """The scenario and start of sample state `index`: (scene, start root (3,), node, t0 s)."""
    b = settings.budget
    s, c = divmod(index, b.configurations)
    spec = replace(settings.scenario, fps=sim.fps, frames=int(round(b.horizon * sim.fps)))
    scene = random_scenario(_rng(settings.seed, s, 0), spec)
    rng = _rng(settings.seed, s, 1 + c)
    t0 = float(rng.uniform(0.0, settings.t0_max))
    snap = scene.world.at(t0)
    xy = _start_place(rng, scene, snap, scene.world.agent_radius, 0.5 * spec.size)
    heading = float(rng.uniform(-math.pi, math.pi))
    nodes = sim.branch_nodes if len(sim.branch_nodes) else np.arange(sim.n_nodes)
    node = int(nodes[rng.integers(len(nodes))])
    return scene, np.array([xy[0], xy[1], heading]), node, t0


def train_sample(sim: SimGraph, settings: TrainSettings, index: int) -> SampleResult:
    """Sample state `index`: n_alphas rollouts in lock step, the best alpha kept."""
    b = settings.budget
    spec = settings.spec
    scene, root, node, t0 = make_sample(sim, settings, index)
    snap0 = scene.world.at(t0)
    standing0 = sim.standing_at(np.array([node]))
    # The rollout's first frame remembers the enemy in sight, or knows the nearest (aware).
    memory0 = nearest_seen_enemy(snap0, root[None, :2], aware=spec.aware)
    s0 = current_state(spec, snap0, root[None, :2], root[None, 2], standing0, memory0)[0]
    s, c = divmod(index, b.configurations)
    rng = _rng(settings.seed, s, 1 + c, 1)
    alphas = settings.prior.sample(rng, b.alphas, spec)
    out = rollout(
        sim,
        scene.world,
        spec,
        AlphaChooser(alphas, settings.temperature, rng, settings.common_random),
        target=scene.target,
        root=root,
        node=node,
        n_agents=b.alphas,
        n_frames=int(round(b.horizon * sim.fps)),
        t0=t0,
        gamma=settings.gamma,
        weights=settings.weights,
        replan_every=settings.replan_every,
    )
    order = np.argsort(-out.score, kind="stable")
    best = order[: max(1, min(settings.elite, len(order)))]
    return SampleResult(
        index,
        s0,
        alphas[best].mean(axis=0),
        float(out.score[best[0]]),
        float(out.score.mean()),
        s,
        node,
        root,
        t0,
    )


def fingerprint(settings: TrainSettings, checksum: str) -> str:
    """What a checkpoint belongs to: the settings and the graph."""
    return hashlib.sha256((settings.to_json() + checksum).encode()).hexdigest()


@dataclass
class TrainResult:
    """All sample states of a run, in index order (n,): states (n, D), alphas (n, P), scores,
    mean scores; nodes, starts (n, 3), t0s, scenario indices; the settings and graph checksum."""

    settings: TrainSettings
    graph_checksum: str
    states: np.ndarray
    alphas: np.ndarray
    scores: np.ndarray
    mean_scores: np.ndarray
    scenarios: np.ndarray
    nodes: np.ndarray
    starts: np.ndarray
    t0s: np.ndarray
    done: np.ndarray

    @classmethod
    def empty(cls, settings: TrainSettings, checksum: str) -> TrainResult:
        n = settings.budget.states
        d = settings.spec.dim
        return cls(
            settings,
            checksum,
            np.zeros((n, d)),
            np.zeros((n, d + 1)),
            np.full(n, np.nan),
            np.full(n, np.nan),
            np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64),
            np.zeros((n, 3)),
            np.zeros(n),
            np.zeros(n, dtype=bool),
        )

    def add(self, r: SampleResult) -> None:
        i = r.index
        self.states[i], self.alphas[i] = r.state, r.alpha
        self.scores[i], self.mean_scores[i] = r.score, r.mean_score
        self.scenarios[i], self.nodes[i], self.starts[i], self.t0s[i] = (
            r.scenario,
            r.node,
            r.start,
            r.t0,
        )
        self.done[i] = True

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    _ARRAYS = (
        "states",
        "alphas",
        "scores",
        "mean_scores",
        "scenarios",
        "nodes",
        "starts",
        "t0s",
        "done",
    )

    def save_checkpoint(self, path: str | os.PathLike) -> Path:
        """Atomic checkpoint of the finished sample states."""
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update(
            settings=np.array(self.settings.to_json()),
            graph_checksum=np.array(self.graph_checksum),
            fingerprint=np.array(fingerprint(self.settings, self.graph_checksum)),
        )
        return save_npz(path, CHECKPOINT_KIND, CHECKPOINT_VERSION, arrays)

    @classmethod
    def load_checkpoint(cls, path, settings: TrainSettings, checksum: str) -> TrainResult:
        """Read a checkpoint and check it belongs to these settings and this graph."""
        d = load_npz(
            path,
            CHECKPOINT_KIND,
            CHECKPOINT_VERSION,
            (*cls._ARRAYS, "settings", "graph_checksum", "fingerprint"),
        )
        if str(d["graph_checksum"]) != checksum:
            raise ArtifactError(str(path), "checkpoint was made with a different motion graph")
        if str(d["fingerprint"]) != fingerprint(settings, checksum):
            raise ArtifactError(
                str(path),
                "checkpoint was made with different training settings "
                "(budget, state, seed, ...); remove it or use the same options",
            )
        out = cls.empty(settings, checksum)
        for k in cls._ARRAYS:
            a = d[k]
            if a.shape != getattr(out, k).shape:
                raise ArtifactError(str(path), f"checkpoint array {k!r} has shape {a.shape}")
            setattr(out, k, a.astype(getattr(out, k).dtype))
        return out


def _worker_task(sim: SimGraph, settings: TrainSettings, index: int) -> SampleResult:
    return train_sample(sim, settings, index)


BLAS_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}


def local_cluster(workers: int | None = None):
    """A dask LocalCluster: one single-threaded worker process per core, BLAS pinned to 1 thread.

    The worker processes are started with SIGINT ignored (a disposition they inherit), so a
    Ctrl-C at a terminal, which reaches the whole process group, interrupts only this process,
    which then shuts the cluster down; the workers do not die printing tracebacks.
    """
    import signal
    import threading

    from dask.distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        return LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            worker_dashboard_address=None,
            env=dict(BLAS_ENV),
            silence_logs=50,
        )
    finally:
        if main:
            signal.signal(signal.SIGINT, old)


def _connect(address: str, timeout: float = 20.0):
    """A dask Client of the scheduler at `address`; ConfigError when there is none to reach."""
    from dask.distributed import Client

    try:
        return Client(address, timeout=timeout)
    except (OSError, ValueError, TypeError, MemoryError) as exc:  # TimeoutError is an OSError
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"--scheduler {address}: cannot connect ({reason})") from None


def train(
    sim: SimGraph,
    settings: TrainSettings = TrainSettings(),
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoint: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[SampleResult, TrainResult], None] | None = None,
    stop_after: int | None = None,
) -> TrainResult:
    """Train every sample state of `settings.budget` and return them in index order.

    workers: LocalCluster workers (default one per core); 0 runs in this process without Dask.
    scheduler: address of an existing Dask scheduler (overrides workers). checkpoint: written
    atomically after each finished state; resume=True starts from it (no state is redone).
    progress(result, so_far) is called after each state. stop_after: stop (checkpoint kept) after
    this many new states (for tests of --resume); the returned result is then incomplete.
    """
    result = None
    if resume:
        if checkpoint is None:
            raise ConfigError("--resume needs a checkpoint path")
        if Path(checkpoint).exists():
            result = TrainResult.load_checkpoint(checkpoint, settings, sim.checksum)
    if result is None:
        result = TrainResult.empty(settings, sim.checksum)
    todo = [int(i) for i in np.flatnonzero(~result.done)]
    if stop_after is not None:
        todo = todo[: max(int(stop_after), 0)]

    def finish(r: SampleResult) -> None:
        result.add(r)
        if checkpoint is not None:
            result.save_checkpoint(checkpoint)
        if progress is not None:
            progress(r, result)

    if not todo:
        return result
    if workers == 0 and scheduler is None:
        for i in todo:
            finish(train_sample(sim, settings, i))
        return result

    from dask.distributed import Client, as_completed

    cluster = None if scheduler else local_cluster(workers)
    client = _connect(scheduler) if scheduler else Client(cluster)
    try:
        sim_f = client.scatter(sim, broadcast=True)
        tag = fingerprint(settings, sim.checksum)[:12]
        futures = [
            client.submit(
                _worker_task, sim_f, settings, i, key=f"skulk-sample-{tag}-{i}", pure=False
            )
            for i in todo
        ]
        for fut in as_completed(futures):
            finish(fut.result())
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM) or failed: the checkpoint already holds every finished
        # state. Tasks still in flight then report to a client that is closing, which Dask's
        # scheduler logs as CRITICAL with a traceback: noise, not news, so shut down silently.
        with _logging_off():
            client.close()
            if cluster is not None:
                cluster.close()
        raise
    client.close()
    if cluster is not None:
        cluster.close()
    return result


@contextmanager
def _logging_off() -> Iterator[None]:
    """Every log record of every thread dropped while the block runs."""
    before = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.disable(before)
