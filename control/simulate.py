"""Batched lock-step rollouts of agents over the motion graph in one world.

All A agents of a `Simulation` share one world, one clock and one planner; each has its own place
in the motion graph, root (x, z, heading) and memory of the last enemy it saw. One frame costs one
`world.at(t)`, one shared `Navigator.update`, and a handful of (A, ...) numpy operations; agents
that reach a branch point on this frame are selected by a mask and decided together, never one
by one.

Frame semantics (graph.motion_graph): an agent either plays store frame `frame[a]` or waits at
node `node[a]` (frame -1) for a choice. At a node its root is the pose every out-edge starts with,
so choosing edge e sets frame = edge_start[e] without moving. Per frame j (time t0 + j / fps):

1. `observe()`: snapshot, waypoints (replanned every `replan_every` s), enemy memory; agents at a
   node with one out-edge take it;
2. the agents still at a node (branch points) choose: `alternatives(idx)` predicts for each
   alternative the root at the graph's look-ahead (edge_offset_1s; 2 s by default, the paper's
   1 s with `pipeline annotate --seconds 1`), and along the spec's extra continuations
   (`SimGraph.prediction_offsets`), the state s_{t+1} there in the world extrapolated as far
   (control.agent.state.predicted_state), and ||y - p|| to the current waypoint;
   a chooser picks one, `choose(idx, k)` applies it (`decision(idx)`: the alternatives and the
   current states s_t together, for the run-time rule);
3. `advance()`: the reward of Eq. 1 at the current roots, then every root moves by its frame's
   delta and agents that finished an edge wait at its end node.

Grouped rollouts (`grouped_run`, the default of `rollout` for one start and an AlphaChooser):
agents that have made the same choices so far are at the same place with the same memory and
waypoint, so the simulation holds one entry per group and does every world query (planner,
sight, reward, prediction) once per group; only Eq. 2 and the choice are per agent, and a group
splits when its agents choose differently. With common random numbers most of a sample state's
3000 rollouts share a few hundred groups, which is where the training speed comes from. The
result equals the agent-by-agent batch exactly (tested).

    sim = SimGraph.from_graph(load_graph("graph.npz"))
    out = rollout(sim, world, spec, AlphaChooser(alphas, temperature=0.05, rng=rng),
                  target=(10, 0), root=(0, 0, 0), node=start_node, n_agents=3000, n_frames=120)
    out.score   # (A,) sum_j gamma^j r_j (Eq. 1, discounted as in section 5)
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from graph.motion_graph import STANDING_SPEED
from mocap.errors import ConfigError

from .agent.layout import StateSpec
from .agent.state import alert, current_state, decision_states, predicted_state, set_patience
from .agent.value import goodness, greedy_choice, stochastic_choice
from .world.planner import Navigator
from .world.reward import RewardTerms, RewardWeights, combine, reward_terms
from .world.sight import enemy_sees_one, nearest_seen_enemy


@dataclass(frozen=True, eq=False)
class SimGraph:
    """The arrays of a motion graph a rollout needs (N frames, V nodes, K = max out-degree).

    frame_delta (N, 3) (dx, dz, dyaw) to the next frame played, in the frame's heading frame;
    frame_next (N,) next store frame of the same edge, -1 after an edge's last frame;
    frame_node (N,) the node the frame's edge arrives at; alt_edge (V, K) out-edges padded with -1;
    alt_start (V, K) their first store frame; alt_offset (V, K, 3) root at the look-ahead along each
    (edge_offset_1s); n_alts (V,); branch_nodes (B,); checksum of the source graph; horizon: the
    seconds those offsets look ahead (the graph's annotation: graph.branches.LOOK_AHEAD = 2 s by
    default, 1 s in the paper), over which crates and enemies are extrapolated too.
    alt_still (V, K): the alternative stands (travels under STANDING_SPEED x horizon);
    frame_speed (N,) root speed m/s from each frame to the next (both derived, not checksummed).
    node_kind (V,) str: the kind of each node's clip ("walk", "standing", ...), when known, so that
    control.evaluation.start_node picks the same start node as on the MotionGraph.
    """

    fps: float
    frame_delta: np.ndarray
    frame_next: np.ndarray
    frame_node: np.ndarray
    alt_edge: np.ndarray
    alt_start: np.ndarray
    alt_offset: np.ndarray
    n_alts: np.ndarray
    branch_nodes: np.ndarray
    checksum: str
    horizon: float = 1.0
    node_kind: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "alt_still", self._stands(_ground_length(self.alt_offset)))
        speed = np.hypot(self.frame_delta[:, 0], self.frame_delta[:, 1]) * self.fps
        object.__setattr__(self, "frame_speed", speed)
        object.__setattr__(self, "_predictions", {})

    def prediction_offsets(self, rules: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
        """(V, K, 1 + C, 3) roots at the look-ahead along each alternative, in the node's frame:
        [..., 0, :] the annotated one (alt_offset), [..., 1 + c, :] the one where every later
        branch point on the way takes the alternative of rule c
        (control.agent.layout.CONTINUATIONS); zeros for padding. And (V, K, 1 + C) whether each
        stands there. Once per rule set."""
        return self._prediction(rules)[:2]

    def prediction_lengths(self, rules: tuple[str, ...] = ()) -> np.ndarray:
        """(V, K, 1 + C) m: how far each prediction of `prediction_offsets(rules)` is from the
        root where its agent waits (the ground length of its offset). Once per rule set."""
        return self._prediction(rules)[2]

    def _prediction(self, rules: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The offsets, standing flags and lengths of `prediction_offsets` and
        `prediction_lengths`, made together once per rule set."""
        rules = tuple(rules)
        if rules not in self._predictions:
            off = np.concatenate(
                [self.alt_offset[:, :, None, :], _continuation_offsets(self, rules)], axis=2
            )
            lengths = _ground_length(off)
            self._predictions[rules] = (off, self._stands(lengths), lengths)
        return self._predictions[rules]

    def _stands(self, lengths: np.ndarray) -> np.ndarray:
        """(...) bool: roots `lengths` (...) m away at the look-ahead travel under standing
        speed."""
        return lengths < STANDING_SPEED * self.horizon

    def standing_at(self, nodes: np.ndarray) -> np.ndarray:
        """(...) bool: an agent waiting at nodes (...) stands (its first alternative does)."""
        return self.alt_still[nodes, 0]

    @property
    def n_nodes(self) -> int:
        return int(self.alt_edge.shape[0])

    @property
    def n_frames(self) -> int:
        return int(self.frame_delta.shape[0])

    @property
    def max_alternatives(self) -> int:
        return int(self.alt_edge.shape[1])

    @classmethod
    def from_arrays(
        cls,
        fps: float,
        frame_delta: np.ndarray,
        edge_start: np.ndarray,
        edge_len: np.ndarray,
        edge_dst: np.ndarray,
        edge_offset_1s: np.ndarray,
        node_out_ptr: np.ndarray,
        node_out_edges: np.ndarray,
        checksum: str | None = None,
        horizon: float = 1.0,
        node_kind: np.ndarray | None = None,
    ) -> SimGraph:
        """From the MotionGraph layout (graph.motion_graph); checksum defaults to these arrays."""
        frame_delta = np.asarray(frame_delta, dtype=float)
        edge_start = np.asarray(edge_start, dtype=np.int64)
        edge_len = np.asarray(edge_len, dtype=np.int64)
        edge_dst = np.asarray(edge_dst, dtype=np.int64)
        ptr = np.asarray(node_out_ptr, dtype=np.int64)
        out = np.asarray(node_out_edges, dtype=np.int64)
        n = len(frame_delta)
        v = len(ptr) - 1
        n_alts = np.diff(ptr)
        if v < 1 or n_alts.min() < 1:
            raise ConfigError("motion graph: every node needs an out-edge (prune the graph first)")
        frame_next = np.arange(1, n + 1, dtype=np.int64)
        frame_node = np.full(n, -1, dtype=np.int64)
        last = edge_start + edge_len - 1
        frame_next[last] = -1
        for e in range(len(edge_start)):  # once per graph, E small
            frame_node[edge_start[e] : last[e] + 1] = edge_dst[e]
        k = int(n_alts.max())
        col = np.arange(k)
        valid = col[None, :] < n_alts[:, None]
        pos = np.minimum(ptr[:-1, None] + col[None, :], len(out) - 1)
        alt_edge = np.where(valid, out[pos], -1)
        safe = np.maximum(alt_edge, 0)
        alt_start = np.where(valid, edge_start[safe], -1)
        alt_offset = np.where(valid[..., None], np.asarray(edge_offset_1s, dtype=float)[safe], 0.0)
        if checksum is None:
            h = hashlib.sha256()
            for a in (frame_delta, edge_start, edge_len, edge_dst, edge_offset_1s, ptr, out):
                h.update(np.ascontiguousarray(a).tobytes())
            checksum = h.hexdigest()
        return cls(
            float(fps),
            frame_delta,
            frame_next,
            frame_node,
            alt_edge,
            alt_start,
            alt_offset,
            n_alts,
            np.flatnonzero(n_alts >= 2),
            checksum,
            float(horizon),
            None if node_kind is None else np.asarray(node_kind),
        )

    @classmethod
    def from_graph(cls, g) -> SimGraph:
        """From a graph.motion_graph.MotionGraph (checksum: `graph_checksum(g)`)."""
        return cls.from_arrays(
            g.fps,
            g.frame_delta,
            g.edge_start,
            g.edge_len,
            g.edge_dst,
            g.edge_offset_1s,
            g.node_out_ptr,
            g.node_out_edges,
            checksum=graph_checksum(g),
            horizon=float(g.info.get("annotation_seconds", 1.0)),
            node_kind=np.asarray(g.clip_kinds)[np.asarray(g.node_clip)],
        )


def _continuation_offsets(sim: SimGraph, rules: tuple[str, ...]) -> np.ndarray:
    """(V, K, C, 3) the continuations of SimGraph.prediction_offsets: every alternative walked
    frame by frame over the look-ahead, all of them in lock step, once per rule."""
    off, valid = sim.alt_offset, sim.alt_edge >= 0
    score = {
        "stop": -np.hypot(off[..., 0], off[..., 1]),
        "left": off[..., 2],  # headings grow from +Z toward +X: to the character's left
        "right": -off[..., 2],
    }
    steps = max(1, int(round(sim.horizon * sim.fps)))
    nodes, cols = np.nonzero(valid)
    out = np.zeros(off.shape[:2] + (len(rules), 3))
    for c, rule in enumerate(rules):
        if rule not in score:
            raise ConfigError(f"unknown continuation rule {rule!r}")
        best = np.where(valid, score[rule], -np.inf).argmax(axis=1)
        pick = sim.alt_start[np.arange(sim.n_nodes), best]  # (V,) first frame of the rule's edge
        root = np.zeros((len(nodes), 3))
        f = sim.alt_start[nodes, cols]
        for _ in range(steps):
            root = _move(root, sim.frame_delta[f])
            nxt = sim.frame_next[f]
            end = nxt < 0
            nxt[end] = pick[sim.frame_node[f[end]]]
            f = nxt
        out[nodes, cols, c] = root
    return out


def graph_checksum(g) -> str:
    """sha256 hex digest of a MotionGraph's arrays (what a controller was trained on)."""
    h = hashlib.sha256()
    for name in (
        "frame_delta",
        "edge_src",
        "edge_dst",
        "edge_start",
        "edge_len",
        "edge_offset_1s",
        "node_out_ptr",
        "node_out_edges",
        "node_default_edge",
        "positions",
        "rotations",
    ):
        a = np.ascontiguousarray(getattr(g, name))
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    h.update(repr(float(g.fps)).encode())
    return h.hexdigest()


@dataclass
class Alternatives:
    """The choice facing agents `idx` (m,) at their branch points, K padded alternatives each.

    edges (m, K) edge ids (-1 padding), valid (m, K), predicted (m, K, 3) root at the look-ahead;
    states (m, K, W, D) predicted states and distances (m, K, W) m from the predicted positions to
    the waypoint, for W = 1 + C ways past each alternative: the annotated one, then the spec's C
    extra continuations. s_next / distance: the annotated one's; more_s_next / more_distance:
    the continuations' (None without them).
    """

    idx: np.ndarray
    edges: np.ndarray
    valid: np.ndarray
    predicted: np.ndarray
    states: np.ndarray
    distances: np.ndarray

    @property
    def s_next(self) -> np.ndarray:
        return self.states[:, :, 0]

    @property
    def distance(self) -> np.ndarray:
        return self.distances[:, :, 0]

    @property
    def more_s_next(self) -> np.ndarray | None:
        return self.states[:, :, 1:] if self.states.shape[2] > 1 else None

    @property
    def more_distance(self) -> np.ndarray | None:
        return self.distances[:, :, 1:] if self.distances.shape[2] > 1 else None

    def goodness(self, alpha: np.ndarray) -> np.ndarray:
        """(m, K) Eq. 2 with alpha (m, P) or (P,); with extra continuations, the best f among
        an alternative's ways on (what the choices after it can still make of it)."""
        f = goodness(np.asarray(alpha)[..., None, :], self.states, self.distances)
        return f[..., 0] if f.shape[-1] == 1 else f.max(axis=-1)

    def rows(self, agents: np.ndarray, rows: np.ndarray) -> Alternatives:
        """The alternatives of `rows`, relabelled as agents `agents`."""
        return Alternatives(
            agents,
            self.edges[rows],
            self.valid[rows],
            self.predicted[rows],
            self.states[rows],
            self.distances[rows],
        )


class Chooser(Protocol):
    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        """(m,) index into each agent's alternatives."""


def _ground_length(offsets: np.ndarray) -> np.ndarray:
    """(...) m: the ground length of root offsets (..., 3) (x, z, heading)."""
    return np.hypot(offsets[..., 0], offsets[..., 1])


def _move(root: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """graph.motion_graph.apply_delta for (..., 3) roots and deltas, inlined for the hot path."""
    h = root[..., 2]
    c, s = np.cos(h), np.sin(h)
    dx, dz = delta[..., 0], delta[..., 1]
    x = root[..., 0] + dx * c + dz * s
    out = np.empty(x.shape + (3,))
    out[..., 0] = x
    out[..., 1] = root[..., 1] - dx * s + dz * c
    out[..., 2] = h + delta[..., 2]
    return out


class Simulation:
    """A agents in lock step over a SimGraph in one world; see the module docstring for a frame.

    root: (A, 3) or (3,) start (x, z, heading) m / rad; node: (A,) or int start node (agents start
    waiting there for a choice). target (2,) m. t0: world time s of frame 0.
    """

    def __init__(
        self,
        sim: SimGraph,
        world,
        spec: StateSpec,
        target,
        root,
        node,
        n_agents: int | None = None,
        t0: float = 0.0,
        weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen, immutable)
        replan_every: float = 0.5,
    ):
        root = np.asarray(root, dtype=float)
        node = np.asarray(node, dtype=np.int64)
        a = n_agents if n_agents is not None else (len(root) if root.ndim == 2 else node.size)
        self.sim = sim
        self.world = world
        self.spec = spec
        self.weights = weights
        self.t0 = float(t0)
        self.target = np.asarray(target, dtype=float).reshape(2)
        self.root = np.array(np.broadcast_to(root, (a, 3)), dtype=float)
        self.node = np.array(np.broadcast_to(node, (a,)), dtype=np.int64)
        if np.any((self.node < 0) | (self.node >= sim.n_nodes)):
            raise ConfigError(f"start node out of range 0..{sim.n_nodes - 1}")
        self.frame = np.full(a, -1, dtype=np.int64)
        self.memory = np.full(a, -1, dtype=np.int64)
        self.edge = np.full(a, -1, dtype=np.int64)  # edge being played (for recording decisions)
        self.standing = sim.standing_at(self.node)  # (A,) the agent's standing bit now
        self.j = 0
        self.navigator = Navigator(world, self.target, replan_every=replan_every, requery=True)
        self.snapshot = None
        self.waypoints = np.zeros((a, 2))
        self._ahead = self._halfway = None

    @property
    def n_agents(self) -> int:
        return int(self.root.shape[0])

    @property
    def t(self) -> float:
        """World time in seconds of the current frame."""
        return self.t0 + self.j / self.sim.fps

    def observe(self) -> np.ndarray:
        """Start frame j: snapshot, waypoints, memory; returns the agents (m,) at branch points."""
        t = self.t
        snap = self.world.at(t)
        pos = self.root[:, :2]
        if self.j == 0 or self.navigator.plan is None:
            self.waypoints = self.navigator.reset(t, pos, snap)
        else:
            self.waypoints = self.navigator.update(t, pos, snap)
        if snap.n_enemies:
            self.memory = nearest_seen_enemy(snap, pos, self.memory, aware=self.spec.aware)
        self.snapshot = snap
        self._ahead = self._halfway = None
        waiting = np.flatnonzero(self.frame < 0)
        if len(waiting):
            nodes = self.node[waiting]
            single = self.sim.n_alts[nodes] == 1
            if single.any():
                self._take(waiting[single], np.zeros(int(single.sum()), dtype=np.int64))
            waiting = waiting[~single]
        return waiting

    @property
    def ahead(self):
        """The current snapshot extrapolated over the graph's look-ahead (`horizon`), shared by
        every decision this frame."""
        if self._ahead is None:
            self._ahead = self.snapshot.extrapolate(self.sim.horizon)
        return self._ahead

    @property
    def halfway(self):
        """The current snapshot extrapolated over half the look-ahead (StateSpec.midway)."""
        if self._halfway is None:
            self._halfway = self.snapshot.extrapolate(0.5 * self.sim.horizon)
        return self._halfway

    def current_state(self, idx: np.ndarray) -> np.ndarray:
        """s_t (m, D) of agents idx (m,) now."""
        r = self.root[idx]
        return current_state(
            self.spec, self.snapshot, r[:, :2], r[:, 2], self.standing[idx], self.memory[idx]
        )

    def alternatives(self, idx: np.ndarray) -> Alternatives:
        """Predictions for the alternatives of agents idx (m,) waiting at branch nodes."""
        return self._alternatives(idx, False)[0]

    def decision(self, idx: np.ndarray) -> tuple[Alternatives, np.ndarray]:
        """`alternatives(idx)` and `current_state(idx)` (m, D) together: what a decision needs,
        with the states now and at the look-ahead computed side by side (decision_states)."""
        return self._alternatives(idx, True)

    def _alternatives(self, idx: np.ndarray, now: bool) -> tuple[Alternatives, np.ndarray | None]:
        nodes = self.node[idx]
        edges = self.sim.alt_edge[nodes]
        valid = edges >= 0
        root = self.root[idx]
        offsets, still_at = self.sim.prediction_offsets(self.spec.continuations)
        w = offsets.shape[2]  # ways past each alternative: annotated + continuations
        pred = _move(root[:, None, None, :], offsets[nodes])  # (m, K, W, 3)
        gap = self.waypoints[idx, None, None, :] - pred[..., :2]
        dist = np.hypot(gap[..., 0], gap[..., 1])
        # Agents of a batch often stand at the same place (a training batch starts as one):
        # predict each distinct (root, node, memory) once, and only its real alternatives.
        if len(idx) > 8:
            key = np.column_stack([root, nodes, self.memory[idx]])
            _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
            inv = inv.reshape(-1)
            rows, cols = np.nonzero(valid[first])
            rows = first[rows]
        else:  # a handful of agents (run time): not worth the sort
            inv = None
            rows, cols = np.nonzero(valid)
        p = pred[rows, cols].reshape(-1, 3)  # (n W, 3) distinct real predictions
        memory = self.memory[idx[rows]].repeat(w)
        # Whether each prediction stands at the horizon (layouts with the standing bit only).
        still = still_at[nodes[rows], cols].reshape(-1) if self.spec.standing else None
        travelled = None  # how far each prediction is from its agent (a sight spread widens it)
        if self.spec.sight_spread and self.spec.uses_enemy:
            lengths = self.sim.prediction_lengths(self.spec.continuations)
            travelled = lengths[nodes[rows], cols].reshape(-1)
        if now:
            now_at = (root[:, :2], root[:, 2])
            s_now, s_pairs = decision_states(
                self.spec,
                self.snapshot,
                self.ahead,
                *now_at,
                p[:, :2],
                p[:, 2],
                memory,
                standing=(self.standing[idx], still),
                travelled=travelled,
            )
        else:
            s_now = None
            s_pairs = predicted_state(
                self.spec,
                self.ahead,
                p[:, :2],
                p[:, 2],
                memory,
                standing=still,
                travelled=travelled,
            )
        if self.spec.midway and self.spec.uses_enemy:
            # Seen on the way there counts too: a walk across a sight line through a gap can end
            # out of sight. Halfway along the line to each predicted place, at half the look-ahead.
            e = self.spec.enemy_index
            open_ = (s_pairs[:, e] == 0).nonzero()[0]  # seen at the end already: nothing to add
            if len(open_):
                mid = 0.5 * (root[rows[open_ // w], :2] + p[open_, :2])
                s_pairs[open_, e] = enemy_sees_one(self.halfway, mid, memory[open_])
        if self.spec.has_patience:
            alerted = alert(self.snapshot, self.memory[idx])  # (m,), mostly all False: no work
            if alerted.any():
                # Waiting is the alternative itself standing, not a way past it that stops later:
                # the annotated way of each real alternative only (a view: filled in place).
                set_patience(self.spec, s_pairs[::w], alerted[rows], still[::w])
                if s_now is not None:
                    set_patience(self.spec, s_now, alerted, self.standing[idx])
        states = np.zeros(valid.shape + (w, self.spec.dim))
        states[rows, cols] = s_pairs.reshape(len(rows), w, -1)
        if inv is not None:  # agents of one place share its predictions
            states = states[first[inv]]
        return Alternatives(idx, edges, valid, pred[:, :, 0], states, dist), s_now

    def _take(self, idx: np.ndarray, k: np.ndarray) -> None:
        nodes = self.node[idx]
        self.frame[idx] = self.sim.alt_start[nodes, k]
        self.edge[idx] = self.sim.alt_edge[nodes, k]
        self.node[idx] = -1

    def choose(self, idx: np.ndarray, k: np.ndarray) -> None:
        """Agents idx (m,) take their k-th (m,) alternative."""
        nodes = self.node[idx]
        if np.any(nodes < 0) or np.any((k < 0) | (k >= self.sim.n_alts[np.maximum(nodes, 0)])):
            raise ConfigError("choose: an agent is not at a node or the alternative does not exist")
        self._take(idx, np.asarray(k, dtype=np.int64))

    def _split(self, parents: np.ndarray) -> np.ndarray:
        """Append agents copying agents `parents` (k,) (same place, memory, waypoint);
        returns their indices. Used by grouped rollouts, where an "agent" is a group."""
        n = self.n_agents
        for name in ("root", "node", "frame", "memory", "edge", "waypoints", "standing"):
            a = getattr(self, name)
            setattr(self, name, np.concatenate([a, a[parents]]))
        self.navigator.extend(parents)
        return np.arange(n, n + len(parents))

    def advance(self) -> tuple[np.ndarray, RewardTerms]:
        """Finish frame j: reward (A,) of Eq. 1 at the current roots and its terms; then move."""
        if np.any(self.frame < 0):
            raise ConfigError("advance: some agents still wait for a choice at a branch point")
        terms = reward_terms(self.snapshot, self.root[:, :2], self.waypoints)
        r = combine(terms, self.weights)
        f = self.frame
        self.root = _move(self.root, self.sim.frame_delta[f])
        self.standing = self.sim.frame_speed[f] < STANDING_SPEED
        nxt = self.sim.frame_next[f]
        done = nxt < 0
        self.node = np.where(done, self.sim.frame_node[f], -1)
        self.frame = nxt
        self.j += 1
        return r, terms


def choose_by_goodness(
    alpha: np.ndarray,
    alts: Alternatives,
    temperature: float | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """(m,) choice by Eq. 2 with alpha (m, P) or (P,): greedy, or softmax(f / T) with `rng`."""
    f = alts.goodness(alpha)
    if temperature is None:
        return greedy_choice(f, alts.valid)
    return stochastic_choice(f, temperature, rng.random(len(alts.idx)), alts.valid)


@dataclass
class AlphaChooser:
    """Eq. 2 with fixed control parameters alphas (A, P) per agent (or (P,) for all).

    temperature None: greedy (run time); else softmax(f / T) with uniforms from `rng` (training).
    common=True draws common random numbers: the uniform of an agent's d-th decision is the same
    for every agent of the batch (table `rng.random(max_decisions)`), so agents with equal alphas
    in equal situations choose alike and score differences between alphas come from the alphas,
    not from luck (variance reduction; each agent's choices are still random draws of softmax).
    """

    alphas: np.ndarray
    temperature: float | None = None
    rng: np.random.Generator | None = None
    common: bool = False
    max_decisions: int = 1024
    _table: np.ndarray | None = field(default=None, repr=False)
    _count: np.ndarray | None = field(default=None, repr=False)

    def _uniforms(self, idx: np.ndarray, n_agents: int) -> np.ndarray:
        if not self.common:
            return self.rng.random(len(idx))
        if self._table is None:
            self._table = self.rng.random(self.max_decisions)
            self._count = np.zeros(n_agents, dtype=np.int64)
        u = self._table[self._count[idx] % self.max_decisions]
        self._count[idx] += 1
        return u

    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        a = np.asarray(self.alphas, dtype=float)
        alpha = a if a.ndim == 1 else a[alts.idx]
        f = alts.goodness(alpha)
        if self.temperature is None:
            return greedy_choice(f, alts.valid)
        u = self._uniforms(alts.idx, sim.n_agents)
        return stochastic_choice(f, self.temperature, u, alts.valid)


@dataclass
class InterpolatedChooser:
    """Eq. 2 with alpha(s_t) from a fitted interpolator (Eq. 3-4): the learned controller."""

    interpolator: object
    temperature: float | None = None
    rng: np.random.Generator | None = None

    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        alpha = self.interpolator.predict(sim.current_state(alts.idx))
        return choose_by_goodness(alpha, alts, self.temperature, self.rng)


@dataclass
class RandomChooser:
    """A random walk over the motion graph: uniform among the alternatives."""

    rng: np.random.Generator

    def __call__(self, sim: Simulation, alts: Alternatives) -> np.ndarray:
        n = alts.valid.sum(axis=1)
        return np.minimum((self.rng.random(len(n)) * n).astype(np.int64), n - 1)


@dataclass
class RolloutResult:
    """Per agent (A,): score = sum_j gamma^j r_j, reward_sum (undiscounted), frames in collision,
    frames seen, distance_sum (m summed over frames), decisions taken at branch points.
    With record=True: roots (T + 1, A, 3), frames (T, A) store frames played, rewards (T, A),
    waypoints (T, A, 2)."""

    score: np.ndarray
    reward_sum: np.ndarray
    intersect_frames: np.ndarray
    seen_frames: np.ndarray
    distance_sum: np.ndarray
    decisions: np.ndarray
    n_frames: int
    roots: np.ndarray | None = None
    frames: np.ndarray | None = None
    rewards: np.ndarray | None = None
    waypoints: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def mean_reward(self) -> np.ndarray:
        """(A,) average reward per frame."""
        return self.reward_sum / max(self.n_frames, 1)


class _Tally:
    """Per-agent sums of a rollout (and, with record, its per-frame log). `rows` maps the A
    agents to the simulation's entries: all of them in `run`, their groups in `grouped_run`."""

    def __init__(self, n_agents: int, n_frames: int, gamma: float, record: bool):
        a = n_agents
        self.n_frames, self.gamma, self.disc = n_frames, gamma, 1.0
        self.score, self.total, self.dist = np.zeros(a), np.zeros(a), np.zeros(a)
        self.hit = np.zeros(a, dtype=np.int64)
        self.seen = np.zeros(a, dtype=np.int64)
        self.decisions = np.zeros(a, dtype=np.int64)
        self.rec = (
            dict(
                roots=np.empty((n_frames + 1, a, 3)),
                frames=np.empty((n_frames, a), dtype=np.int64),
                rewards=np.empty((n_frames, a)),
                waypoints=np.empty((n_frames, a, 2)),
            )
            if record
            else {}
        )

    def before(self, j: int, sim: Simulation, rows) -> None:
        """Log frame j's roots, frames and waypoints (record only), before it is played."""
        if self.rec:
            self.rec["roots"][j] = sim.root[rows]
            self.rec["frames"][j] = sim.frame[rows]
            self.rec["waypoints"][j] = sim.waypoints[rows]

    def add(self, j: int, r: np.ndarray, terms, rows) -> None:
        """Count frame j's reward r (entries,) and its terms."""
        self.score += self.disc * r[rows]
        self.disc *= self.gamma
        self.total += r[rows]
        self.hit += terms.intersect[rows]
        self.seen += terms.seen[rows]
        self.dist += terms.distance[rows]
        if self.rec:
            self.rec["rewards"][j] = r[rows]

    def result(self, sim: Simulation, rows) -> RolloutResult:
        if self.rec:
            self.rec["roots"][self.n_frames] = sim.root[rows]
        return RolloutResult(
            self.score,
            self.total,
            self.hit,
            self.seen,
            self.dist,
            self.decisions,
            self.n_frames,
            **self.rec,
        )


def run(sim: Simulation, chooser: Chooser, n_frames: int, gamma: float = 1.0, record: bool = False):
    """Run a Simulation n_frames frames with a chooser at branch points; returns a RolloutResult."""
    tally = _Tally(sim.n_agents, n_frames, gamma, record)
    every = slice(None)
    for j in range(n_frames):
        idx = sim.observe()
        if len(idx):
            alts = sim.alternatives(idx)
            sim.choose(idx, chooser(sim, alts))
            tally.decisions[idx] += 1
        tally.before(j, sim, every)
        r, terms = sim.advance()
        tally.add(j, r, terms, every)
    return tally.result(sim, every)


class _Count:
    """What an AlphaChooser needs to know of the simulation in a grouped rollout."""

    def __init__(self, n_agents: int):
        self.n_agents = n_agents


def grouped_run(
    sim: Simulation,
    chooser: AlphaChooser,
    n_agents: int,
    n_frames: int,
    gamma: float = 1.0,
    record: bool = False,
) -> RolloutResult:
    """`run` for n_agents agents that all start as the single agent of `sim` (one place, one
    node), each with its own alphas in `chooser`: the simulation holds one entry per *group* of
    agents that have made the same choices so far (same place, memory, waypoint), so world
    queries (sight, reward, planner, prediction) are done once per group; only the choice
    (Eq. 2 with each agent's alpha) is per agent. A group splits when its agents choose
    differently. Results equal `run` over the n_agents agents exactly (same random draws)."""
    if sim.n_agents != 1:
        raise ConfigError("grouped_run starts from one simulated agent (one start for all)")
    a = int(n_agents)
    group = np.zeros(a, dtype=np.int64)
    proxy = _Count(a)
    k_max = sim.sim.max_alternatives
    tally = _Tally(a, n_frames, gamma, record)
    for j in range(n_frames):
        widx = sim.observe()
        if len(widx):
            alts = sim.alternatives(widx)
            row_of = np.full(sim.n_agents, -1, dtype=np.int64)
            row_of[widx] = np.arange(len(widx))
            rows_all = row_of[group]
            agents = np.flatnonzero(rows_all >= 0)
            rows = rows_all[agents]
            sub = alts.rows(agents, rows)
            k = np.asarray(chooser(proxy, sub), dtype=np.int64)
            tally.decisions[agents] += 1
            # Split: one group per distinct (group, choice); the first keeps the group's id.
            key = group[agents] * k_max + k
            uk, inv = np.unique(key, return_inverse=True)
            pg, pk = uk // k_max, uk % k_max
            first = np.r_[True, pg[1:] != pg[:-1]]
            ids = pg.copy()
            if not first.all():
                ids[~first] = sim._split(pg[~first])
            group[agents] = ids[inv.reshape(-1)]
            sim._take(ids, pk)
        tally.before(j, sim, group)
        r, terms = sim.advance()
        tally.add(j, r, terms, group)
    out = tally.result(sim, group)
    out.extra["groups"] = sim.n_agents
    return out


def rollout(
    sim: SimGraph,
    world,
    spec: StateSpec,
    chooser: Chooser,
    *,
    target,
    root,
    node,
    n_frames: int,
    n_agents: int | None = None,
    t0: float = 0.0,
    gamma: float = 1.0,
    weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen, immutable)
    replan_every: float = 0.5,
    record: bool = False,
    grouped: bool | None = None,
) -> RolloutResult:
    """A batch of agents from one start, n_frames in lock step: see Simulation and run.

    grouped (default: when every agent starts at one root and node and the chooser is an
    AlphaChooser): simulate groups of agents that chose alike once (`grouped_run`), same result.
    """
    root = np.asarray(root, dtype=float)
    node = np.asarray(node, dtype=np.int64)
    one_start = root.ndim == 1 and node.ndim == 0
    if grouped is None:
        grouped = one_start and isinstance(chooser, AlphaChooser) and n_agents is not None
    if grouped:
        if not one_start:
            raise ConfigError("a grouped rollout needs one start root and node for every agent")
        s = Simulation(sim, world, spec, target, root, node, 1, t0, weights, replan_every)
        return grouped_run(s, chooser, int(n_agents), n_frames, gamma, record)
    s = Simulation(sim, world, spec, target, root, node, n_agents, t0, weights, replan_every)
    return run(s, chooser, n_frames, gamma, record)


# Gaits of the procedural toy graph: name, speed m/s (negative: backwards), turn rate rad/s.
TOY_GAITS = (
    ("stand", 0.0, 0.0),
    ("walk", 1.4, 0.0),
    ("walk-left", 1.2, 0.9),
    ("walk-right", 1.2, -0.9),
    ("run", 3.5, 0.0),
    ("turn-left", 0.0, 1.6),
    ("turn-right", 0.0, -1.6),
    ("step-back", -0.7, 0.0),
)


def toy_graph(edge_frames: int = 15, fps: float = 30.0, gaits=TOY_GAITS):
    """A procedural MotionGraph without mocap, for tests and demos: one node per gait (G nodes),
    an edge from every node to every node (G * G) playing `edge_frames` frames of the target gait
    at constant speed and turn rate, branch offsets annotated. Skeleton: pelvis and two legs."""
    from graph.branches import annotate
    from graph.motion_graph import SEGMENT, TRANSITION, MotionGraph
    from mocap import quat
    from mocap.skeleton import Skeleton

    n_g = len(gaits)
    L = int(edge_frames)
    src = np.repeat(np.arange(n_g), n_g)
    dst = np.tile(np.arange(n_g), n_g)
    e = n_g * n_g
    n = e * L
    gait_of_frame = np.repeat(dst, L)
    speed = np.array([g[1] for g in gaits])[gait_of_frame]
    turn = np.array([g[2] for g in gaits])[gait_of_frame]
    delta = np.stack([np.zeros(n), speed / fps, turn / fps], axis=1)
    # Each edge in its own coordinates, starting at the origin facing +Z.
    heading = np.zeros(n)
    pos = np.zeros((n, 2))
    for k in range(1, L):  # L steps, vectorized over edges
        prev = np.arange(e) * L + k - 1
        nxt = prev + 1
        pos[nxt] = _move(np.column_stack([pos[prev], heading[prev]]), delta[prev])[:, :2]
        heading[nxt] = heading[prev] + delta[prev, 2]
    skel = Skeleton(
        names=("Hips", "LeftLeg", "RightLeg"),
        parents=np.array([-1, 0, 0]),
        offsets=np.array([[0.0, 0.0, 0.0], [0.1, -0.5, 0.0], [-0.1, -0.5, 0.0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ),
        end_sites=np.array([1, 2]),
        end_offsets=np.array([[0.0, -0.5, 0.0], [0.0, -0.5, 0.0]]),
    )
    positions = np.zeros((n, 3, 3), dtype=np.float32)
    positions[:, 0] = np.column_stack([pos[:, 0], np.full(n, 1.0), pos[:, 1]])
    positions[:, 1:] = skel.offsets[1:]
    rotations = np.zeros((n, 3, 4), dtype=np.float32)
    rotations[:] = quat.identity()
    rotations[:, 0] = quat.from_angle_y(heading)
    ptr = np.arange(0, e + 1, n_g, dtype=np.int64)
    g = MotionGraph(
        fps=float(fps),
        skeleton=skel,
        forward=np.array([0.0, 0.0, 1.0]),
        window=5,
        threshold=0.1,
        positions=positions,
        rotations=rotations,
        frame_delta=delta,
        frame_edge=np.repeat(np.arange(e), L).astype(np.int64),
        frame_clip=gait_of_frame.astype(np.int64),
        frame_clip_frame=np.tile(np.arange(L), e).astype(np.int64),
        edge_src=src.astype(np.int64),
        edge_dst=dst.astype(np.int64),
        edge_start=(np.arange(e) * L).astype(np.int64),
        edge_len=np.full(e, L, dtype=np.int64),
        edge_kind=np.where(src == dst, SEGMENT, TRANSITION).astype(np.int8),
        edge_cost=np.where(src == dst, 0.0, 0.05),
        edge_offset_1s=np.zeros((e, 3)),
        node_clip=np.arange(n_g, dtype=np.int64),
        node_frame=np.zeros(n_g, dtype=np.int64),
        node_out_ptr=ptr,
        node_out_edges=np.arange(e, dtype=np.int64),
        node_default_edge=np.zeros(n_g, dtype=np.int64),
        branch_nodes=np.zeros(0, dtype=np.int64),
        clip_names=np.array([f"toy_{g[0]}" for g in gaits]),
        clip_kinds=np.array(["standing" if g[1] == 0 else "walk" for g in gaits]),
        clip_frames=np.full(n_g, L, dtype=np.int64),
    )
    return annotate(g)
