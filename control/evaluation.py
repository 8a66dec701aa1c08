"""Evaluation runs: controllers driven greedily (the run-time rule) through a scene, per frame.

    g = load_graph("graph.npz"); sim = SimGraph.from_graph(g)
    run = evaluate(controller, sim, load_scene("hide"), n_frames=2000)  # a Run (per-frame log)
    run.metrics()                                  # dict: average reward per frame and its parts
    table, runs = compare([full, reduced], sim, scene)  # pandas DataFrame, one row each

A run starts the agent at the scene's start (position, heading) waiting at a start node of the
motion graph (`start_node`: the first branch node of a walking clip) and plays `n_frames` frames
in lock step with the world (control.sim): every frame the shared Navigator replans every
`replan_every` s and at once when a crate blocks the way, and at every branch point the
controller takes the alternative with the largest goodness f (Eq. 2) with alpha(s_t) from its
interpolator (Eq. 3-4). Nothing here looks into the future.
`compare(..., names=...)` returns (table, runs); `table1` trains and evaluates the paper's Table 1.

Per-frame log (T frames; frame j is played from `roots[j]`, which `roots[j + 1]` follows):
roots (T + 1, 3) (x, z, heading) m / rad, frames (T,) motion-graph store frames played,
waypoints (T, 2) m, collide / seen (T,) bool (the I and F of Eq. 1), distance (T,) m to the
waypoint, reward (T,) per frame (Eq. 1), target_distance (T,) m. Decisions at branch points:
decision_frame (Q,), decision_node (Q,), decision_edges (Q, K) alternatives (-1 padding),
decision_f (Q, K) their goodness (NaN for padding; random walk: all 0), decision_choice (Q,).

Metrics (`Run.metrics`): mean_reward (average reward per frame, Table 1's figure) and its parts
reward_collision = -w_I * collision fraction, reward_seen = -w_F * seen fraction, reward_distance
= -w_Y * mean distance; collision_frames, seen_frames, mean_waypoint_distance m, arrival_frame
(first frame within `arrive_radius` m of the target, NaN if never), final_target_distance m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocap.errors import ConfigError

from .agent.value import greedy_choice
from .sim.choice import RandomChooser
from .sim.simgraph import SimGraph
from .sim.simulation import Simulation
from .world.reward import RewardWeights, combine

DEFAULT_ARRIVE_RADIUS = 0.5  # m: the target counts as reached within this distance of the root


def _node_kinds(graph) -> np.ndarray | None:
    """(V,) str clip kind of every node, or None when the graph does not know them."""
    kinds = getattr(graph, "node_kind", None)  # a SimGraph
    if kinds is None and getattr(graph, "clip_kinds", None) is not None:  # a MotionGraph
        kinds = np.asarray(graph.clip_kinds)[np.asarray(graph.node_clip)]
    return None if kinds is None else np.asarray(kinds)


def start_node(graph, kinds: tuple[str, ...] = ("walk", "standing")) -> int:
    """A deterministic start node: the first branch node of a clip of the first kind in `kinds`
    the graph has (walking, then standing), else the first branch node, else node 0. Walking
    first: standing stretches of a motion graph are often loops a short look-ahead cannot
    leave (every alternative predicts the root staying put).

    graph: a MotionGraph, or a SimGraph (the same node when made by SimGraph.from_graph; the first
    branch node when it knows no clip kinds)."""
    branch = np.asarray(graph.branch_nodes, dtype=np.int64)
    if len(branch) == 0:
        return 0
    node_kind = _node_kinds(graph)
    if node_kind is not None:
        for kind in kinds:
            hit = np.flatnonzero(node_kind[branch] == kind)
            if len(hit):
                return int(branch[hit[0]])
    return int(branch[0])


def start_nodes(graph, n: int = 1, kinds: tuple[str, ...] = ("walk", "standing")) -> list[int]:
    """n deterministic start nodes (start poses): `start_node(graph, kinds)` first, then n - 1
    other branch nodes of its clip kind, evenly spaced over them in node order (so over the
    clips). For how much a result owes to the one start pose a single run uses."""
    if n < 1:
        raise ConfigError(f"need at least one start node, got {n}")
    first = start_node(graph, kinds)
    if n == 1:
        return [first]
    pool = np.asarray(graph.branch_nodes, dtype=np.int64)
    node_kind = _node_kinds(graph)
    if node_kind is not None:
        pool = pool[node_kind[pool] == node_kind[first]]
    pool = pool[pool != first]
    if len(pool) < n - 1:
        raise ConfigError(f"the graph has only {len(pool) + 1} start nodes of that kind, not {n}")
    pick = ((np.arange(n - 1) + 0.5) * len(pool) / (n - 1)).astype(np.int64)
    return [first, *(int(v) for v in pool[pick])]


def _alpha_source(controller):
    """alpha(s_t) for agents (m, D) -> (m, P) of a learned or greedy-path controller."""
    if controller.kind == "greedy-path":
        a = controller.alphas[0]
        return lambda s: np.broadcast_to(a, (len(s), len(a)))
    return controller.alpha


def decide(controller, simulation: Simulation, idx: np.ndarray, alpha_of=None, rng=None):
    """The run-time decision for agents idx (m,) at branch points of `simulation`.

    State s_t, prediction of every alternative at the look-ahead, alpha(s_t) (Eq. 3-4), goodness
    (Eq. 2) and the largest f. Returns (alternatives, f (m, K), choice (m,)); not yet applied.
    A random-walk controller chooses uniformly with `rng` (f all 0)."""
    if controller.kind == "random":
        if rng is None:
            raise ConfigError("a random-walk controller needs an rng")
        alts = simulation.alternatives(idx)
        k = RandomChooser(rng)(simulation, alts)
        return alts, np.where(alts.valid, 0.0, np.nan), k
    alts, s_t = simulation.decision(idx)
    alpha = (alpha_of or _alpha_source(controller))(s_t)
    f = alts.goodness(alpha)
    k = greedy_choice(f, alts.valid)
    return alts, np.where(alts.valid, f, np.nan), k


@dataclass
class Run:
    """One evaluation run of one controller in one scene (see the module docstring)."""

    controller: str
    scene: str
    fps: float
    weights: RewardWeights
    target: np.ndarray
    roots: np.ndarray
    frames: np.ndarray
    waypoints: np.ndarray
    collide: np.ndarray
    seen: np.ndarray
    distance: np.ndarray
    reward: np.ndarray
    decision_frame: np.ndarray
    decision_node: np.ndarray
    decision_edges: np.ndarray
    decision_f: np.ndarray
    decision_choice: np.ndarray
    arrive_radius: float = DEFAULT_ARRIVE_RADIUS
    start_node: int = 0
    info: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(len(self.frames))

    @property
    def positions(self) -> np.ndarray:
        """(T, 2) root ground position of every frame played."""
        return self.roots[:-1, :2]

    @property
    def headings(self) -> np.ndarray:
        """(T,) root heading (rad) of every frame played."""
        return self.roots[:-1, 2]

    @property
    def times(self) -> np.ndarray:
        """(T,) seconds of every frame."""
        return np.arange(self.n_frames) / self.fps

    @property
    def target_distance(self) -> np.ndarray:
        """(T,) m from the root to the target."""
        d = self.positions - self.target
        return np.hypot(d[:, 0], d[:, 1])

    @property
    def arrival_frame(self) -> int | None:
        """First frame within arrive_radius m of the target (None if never)."""
        hit = np.flatnonzero(self.target_distance <= self.arrive_radius)
        return int(hit[0]) if len(hit) else None

    def metrics(self) -> dict:
        """Average reward per frame and its parts, counts, distances (see the module docstring)."""
        t = max(self.n_frames, 1)
        w = self.weights
        arrival = self.arrival_frame
        return {
            "controller": self.controller,
            "scene": self.scene,
            "frames": self.n_frames,
            "mean_reward": float(self.reward.sum() / t),
            # 0.0 - x: a part that is zero reads 0.0, not -0.0.
            "reward_collision": float(0.0 - w.intersect * self.collide.sum() / t),
            "reward_seen": float(0.0 - w.seen * self.seen.sum() / t),
            "reward_distance": float(0.0 - w.waypoint * self.distance.sum() / t),
            "collision_frames": int(self.collide.sum()),
            "collision_pct": float(100.0 * self.collide.sum() / t),
            "seen_frames": int(self.seen.sum()),
            "mean_waypoint_distance": float(self.distance.mean()) if self.n_frames else 0.0,
            "arrival_frame": float("nan") if arrival is None else float(arrival),
            "final_target_distance": float(self.target_distance[-1]) if self.n_frames else 0.0,
            "decisions": int(len(self.decision_frame)),
        }


def _sim_graph(graph) -> SimGraph:
    return graph if isinstance(graph, SimGraph) else SimGraph.from_graph(graph)


def evaluate(
    controller,
    graph,
    scene,
    n_frames: int | None = None,
    *,
    node: int | None = None,
    weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen dataclass)
    replan_every: float = 0.5,
    arrive_radius: float = DEFAULT_ARRIVE_RADIUS,
    seed: int = 0,
    name: str | None = None,
) -> Run:
    """Run `controller` greedily for n_frames (default: the scene's) frames of `scene`.

    graph: MotionGraph or SimGraph (a learned controller must have been trained on it);
    node: start node (default `start_node(graph)`); seed: the random walk's choices only."""
    sim = _sim_graph(graph)
    controller.check_graph(sim)
    n = int(scene.frames if n_frames is None else n_frames)
    if n < 1:
        raise ConfigError(f"an evaluation needs at least one frame, got {n}")
    node = start_node(graph) if node is None else int(node)
    root = np.array([scene.start[0], scene.start[1], scene.start_heading], dtype=float)
    s = Simulation(
        sim, scene.world, controller.spec, scene.target, root, node, 1, 0.0, weights, replan_every
    )
    rng = np.random.default_rng(seed)
    alpha_of = None if controller.kind == "random" else _alpha_source(controller)
    roots = np.empty((n + 1, 3))
    frames = np.empty(n, dtype=np.int64)
    waypoints = np.empty((n, 2))
    collide = np.empty(n, dtype=bool)
    seen = np.empty(n, dtype=bool)
    dist = np.empty(n)
    reward = np.empty(n)
    d_frame, d_node, d_edges, d_f, d_k = [], [], [], [], []
    k_max = sim.max_alternatives
    for j in range(n):  # frames are sequential: the world and the agent move in lock step
        idx = s.observe()
        if len(idx):
            d_node.append(int(s.node[idx[0]]))
            alts, f, k = decide(controller, s, idx, alpha_of, rng)
            s.choose(idx, k)
            d_frame.append(j)
            d_edges.append(alts.edges[0])
            d_f.append(f[0])
            d_k.append(int(k[0]))
        roots[j] = s.root[0]
        frames[j] = s.frame[0]
        waypoints[j] = s.waypoints[0]
        r, terms = s.advance()
        collide[j] = terms.intersect[0]
        seen[j] = terms.seen[0]
        dist[j] = terms.distance[0]
        reward[j] = r[0]
    roots[n] = s.root[0]
    q = len(d_frame)
    return Run(
        controller=name or controller.name,
        scene=scene.name,
        fps=sim.fps,
        weights=weights,
        target=np.asarray(scene.target, dtype=float).copy(),
        roots=roots,
        frames=frames,
        waypoints=waypoints,
        collide=collide,
        seen=seen,
        distance=dist,
        reward=reward,
        decision_frame=np.array(d_frame, dtype=np.int64),
        decision_node=np.array(d_node, dtype=np.int64),
        decision_edges=np.array(d_edges, dtype=np.int64).reshape(q, k_max),
        decision_f=np.array(d_f, dtype=float).reshape(q, k_max),
        decision_choice=np.array(d_k, dtype=np.int64),
        arrive_radius=float(arrive_radius),
        start_node=node,
        info={"replans": s.navigator.replans},
    )


def reward_check(run: Run) -> float:
    """Largest |reward - Eq. 1 from the logged terms| over the run (0 for a consistent log)."""
    from .world.reward import RewardTerms

    again = combine(RewardTerms(run.collide, run.seen, run.distance), run.weights)
    return float(np.max(np.abs(again - run.reward), initial=0.0))


def compare(controllers, graph, scene, n_frames: int | None = None, names=None, **kw):
    """A pandas DataFrame of `Run.metrics()`, one row per controller (evaluated in order), and
    the runs: (table, runs)."""
    import pandas as pd

    sim = _sim_graph(graph)
    node = kw.pop("node", None)
    node = start_node(graph) if node is None else node
    runs = []
    for i, c in enumerate(controllers):
        nm = None if names is None else names[i]
        runs.append(evaluate(c, sim, scene, n_frames, node=node, name=nm, **kw))
    return pd.DataFrame([r.metrics() for r in runs]), runs


@dataclass
class Batch:
    """A batched evaluation: A agents of one controller in one scene in lock step (no log)."""

    simulation: Simulation
    controller: object
    rng: np.random.Generator

    def step(self) -> np.ndarray:
        """One frame for every agent; returns the reward (A,)."""
        s = self.simulation
        idx = s.observe()
        if len(idx):
            _, _, k = decide(self.controller, s, idx, None, self.rng)
            s.choose(idx, k)
        r, _ = s.advance()
        return r


def batch(
    controller,
    graph,
    scene,
    n_agents: int,
    *,
    spread: float = 1.0,
    seed: int = 0,
    weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen dataclass)
    replan_every: float = 0.5,
) -> Batch:
    """A agents starting around the scene's start (uniform within `spread` m, random heading and
    branch node, seeded), driven greedily by `controller`: the crowd of the runtime benchmark."""
    sim = _sim_graph(graph)
    controller.check_graph(sim)
    rng = np.random.default_rng(seed)
    xy = np.asarray(scene.start, dtype=float) + rng.uniform(-spread, spread, (n_agents, 2))
    heads = rng.uniform(-np.pi, np.pi, n_agents)
    nodes = sim.branch_nodes if len(sim.branch_nodes) else np.arange(sim.n_nodes)
    node = rng.choice(nodes, n_agents)
    s = Simulation(
        sim,
        scene.world,
        controller.spec,
        scene.target,
        np.column_stack([xy, heads]),
        node,
        n_agents,
        0.0,
        weights,
        replan_every,
    )
    return Batch(s, controller, rng)


# Table 1 of the paper: average reward per frame, 2000 frames of the Figure 2 scene ("hide") and
# 5000 of the Figure 5 scene ("patrol").
PAPER_TABLE1 = {
    "hide": {"full": -351.33, "no-obstacles": -3761.20, "no-enemies": -9253.00},
    "patrol": {"full": -215.00, "no-obstacles": -1602.97, "no-enemies": -1935.4},
}
TABLE1_SCENES = (("hide", 2000), ("patrol", 5000))
TABLE1_MODES = ("full", "no-obstacles", "no-enemies")


def trained_controller(
    sim: SimGraph,
    settings,
    path,
    *,
    workers: int | None = None,
    progress=None,
):
    """The controller of `settings` on `sim`: loaded from `path` when it holds one trained with
    exactly these settings on this graph, else trained (control.learn.runner.train, checkpointed
    next to `path`, resumable) and saved there. Returns (controller, reused: bool)."""
    from pathlib import Path

    from mocap.errors import ArtifactError

    from .learn.controller import Controller
    from .learn.runner import train

    path = Path(path)
    if path.exists():
        try:
            ctl = Controller.load(path, graph=sim)
            if ctl.settings_json == settings.to_json():
                return ctl, True
        except ArtifactError:
            pass  # stale or foreign: retrain over it
    ckpt = path.with_suffix(".ckpt.npz")
    result = train(sim, settings, workers=workers, checkpoint=ckpt, resume=True, progress=progress)
    ctl = Controller.from_training(result)
    ctl.save(path)
    if ckpt.exists():
        ckpt.unlink()
    return ctl, False


def table1(
    graph,
    *,
    seeds: int = 5,
    settings=None,
    cache_dir=None,
    scenes=TABLE1_SCENES,
    modes=TABLE1_MODES,
    workers: int | None = None,
    progress=None,
    node: int | None = None,
    starts: int = 1,
):
    """Train (or reuse) the paper's three controllers over `seeds` seeds and evaluate them with
    the greedy-path and random-walk baselines on hide (2000 frames) and patrol (5000 frames).
    Every run starts at `node` (default `start_node(graph)`); starts > 1 runs each controller
    from that node and starts - 1 more (`start_nodes`) too.

    settings: a control.learn.settings.TrainSettings (its state and seed are replaced per
    controller; default TrainSettings()); cache_dir: where controllers are kept as
    `{mode}-seed{s}.npz` (default: no cache, train in memory). progress(message) is called before
    each training. Returns (runs_table, summary, runs): one row per (scene, controller, seed, start)
    with Run.metrics and the start node; the summary (see `summarize`);
    runs[(scene, controller, seed)] -> the Run from the first start node,
    runs[(scene, controller, seed, i)] from start i >= 1."""
    from dataclasses import replace
    from pathlib import Path

    import pandas as pd

    from .learn.controller import Controller, greedy_path_following, random_walk
    from .learn.runner import train
    from .learn.settings import TrainSettings
    from .world.scenes import load_scene

    if seeds < 1:
        raise ConfigError(f"table1 needs at least one seed, got {seeds}")
    sim = _sim_graph(graph)
    nodes = start_nodes(graph, starts)
    if node is not None:
        nodes[0] = int(node)
    base = settings or TrainSettings()
    controllers: list[tuple[str, int, object]] = []
    for mode in modes:
        for seed in range(seeds):
            st = replace(base, state=mode, seed=seed)
            if progress is not None:
                progress(f"controller {mode}, seed {seed}")
            if cache_dir is None:
                ctl = Controller.from_training(train(sim, st, workers=workers))
            else:
                path = Path(cache_dir) / f"{mode}-seed{seed}.npz"
                ctl, _ = trained_controller(sim, st, path, workers=workers)
            controllers.append((mode, seed, ctl))
    controllers.append(("greedy path", 0, greedy_path_following()))
    for seed in range(seeds):
        controllers.append(("random walk", seed, random_walk(seed=seed)))
    rows, runs = [], {}
    for scene_name, frames in scenes:
        scene = load_scene(scene_name)
        for name, seed, ctl in controllers:
            if progress is not None:
                progress(f"evaluate {name} seed {seed} on {scene_name}")
            for i, v in enumerate(nodes):
                run = evaluate(ctl, sim, scene, frames, node=v, seed=seed, name=name)
                runs[(scene_name, name, seed) if i == 0 else (scene_name, name, seed, i)] = run
                rows.append({**run.metrics(), "seed": seed, "start": v})
    table = pd.DataFrame(rows)
    return table, summarize(table), runs


def summarize(table):
    """Per (scene, controller): mean and standard deviation over runs (seeds, and start nodes when
    the table has a "start" column) of the average reward per frame, the paper's figure, how many
    times worse than the full controller (reduced / full, rewards are negative), collision % (mean,
    and the share of runs at 1% or more), seen frames, arrivals and mean arrival frame."""
    import pandas as pd

    out = []
    for (scene, name), grp in table.groupby(["scene", "controller"], sort=False):
        full = table[(table.scene == scene) & (table.controller == "full")]
        full_mean = full.mean_reward.mean() if len(full) else float("nan")
        mean = grp.mean_reward.mean()
        counts = run_counts(grp)
        out.append(
            {
                "scene": scene,
                "controller": name,
                "seeds": int(grp.seed.nunique()) if "seed" in grp else len(grp),
                "starts": int(grp.start.nunique()) if "start" in grp else 1,
                "reward_mean": mean,
                "reward_std": grp.mean_reward.std(ddof=0),
                "paper": PAPER_TABLE1.get(scene, {}).get(name, float("nan")),
                "x_worse_than_full": mean / full_mean if full_mean < 0 else float("nan"),
                "paper_x_worse": (
                    PAPER_TABLE1[scene][name] / PAPER_TABLE1[scene]["full"]
                    if name in PAPER_TABLE1.get(scene, {})
                    else float("nan")
                ),
                "collision_pct": grp.collision_pct.mean(),
                "runs_colliding_1pct": counts["runs_colliding_1pct"],
                "seen_frames": grp.seen_frames.mean(),
                "waypoint_m": grp.mean_waypoint_distance.mean(),
                "arrived": counts["arrived"],
                "arrival_frame": counts["arrival_frame"],
            }
        )
    return pd.DataFrame(out)


def run_counts(runs) -> dict:
    """Over the runs (a DataFrame of Run.metrics rows): the share in collision 1% of frames or
    more ("runs_colliding_1pct"), arrivals as "k/n" ("arrived") and the arrival frame averaged
    over the runs that arrived ("arrival_frame", NaN when none did)."""
    arrived = runs.arrival_frame.notna()
    return {
        "runs_colliding_1pct": float((runs.collision_pct >= 1.0).mean()),
        "arrived": f"{int(arrived.sum())}/{len(runs)}",
        "arrival_frame": runs.arrival_frame[arrived].mean() if arrived.any() else float("nan"),
    }


def table1_markdown(summary, note: str = "") -> str:
    """Table 1 as markdown: ours (mean +- std over seeds) beside the paper's figure."""
    several = "starts" in summary and (summary.starts > 1).any()
    lines = [
        "| scene | controller | seeds | avg reward / frame (ours) | x worse than full | paper | "
        "paper x worse | collision % | "
        + ("runs >= 1% collision | " if several else "")
        + "seen frames | waypoint m | arrived | arrival frame |",
        "|---" * (13 if several else 12) + "|",
    ]

    def num(v, fmt):
        return "-" if v != v else format(v, fmt)  # NaN -> "-"

    def runs(r) -> str:
        starts = getattr(r, "starts", 1)
        return str(r.seeds) if starts == 1 else f"{r.seeds} x {starts} starts"

    for r in summary.itertuples():
        lines.append(
            f"| {r.scene} | {r.controller} | {runs(r)} | {r.reward_mean:.2f} +- {r.reward_std:.2f} "
            f"| {num(r.x_worse_than_full, '.1f')} | {num(r.paper, ',.2f')} "
            f"| {num(r.paper_x_worse, '.1f')} | {r.collision_pct:.2f} "
            + (f"| {100 * r.runs_colliding_1pct:.0f}% " if several else "")
            + f"| {r.seen_frames:.1f} "
            f"| {r.waypoint_m:.2f} | {r.arrived} | {num(r.arrival_frame, '.0f')} |"
        )
    return "\n".join(lines) + ("\n\n" + note if note else "") + "\n"


def markdown_table(df, digits: int = 2) -> str:
    """A pandas DataFrame as a GitHub markdown table (floats to `digits` places, NaN as "-")."""

    def cell(v) -> str:
        if isinstance(v, float | np.floating):
            if v != v:
                return "-"
            text = f"{v:.{digits}f}"
            return f"{0.0:.{digits}f}" if float(text) == 0 else text  # no "-0.00"
        return str(v)

    head = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])
