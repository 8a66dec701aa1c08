"""Batched lock-step simulation of agents over the motion graph in one world.

All A agents of a `Simulation` share one world, one clock and one planner; each has its own place
in the motion graph, root (x, z, heading) and memory of the last enemy it saw. One frame costs one
`world.at(t)`, one shared `Navigator.update`, and a handful of (A, ...) numpy operations; agents
that reach a branch point on this frame are selected by a mask and decided together, never one
by one.

Frame semantics (graph.motion_graph): an agent either plays store frame `frame[a]` or waits at
node `node[a]` (frame -1) for a choice. At a node its root is the pose every out-edge starts with,
so choosing edge e sets frame = edge_start[e] without moving. Per frame j (time t0 + j / fps):

1. `observe()`: snapshot, enemy memory and the enemies each agent knows (layouts that use
   enemies), waypoints (replanned every `replan_every` s, and round the known enemies' views);
   agents at a node with one out-edge take it;
2. the agents still at a node (branch points) choose: `alternatives(idx)` predicts for each
   alternative the root at the graph's look-ahead (SimGraph.lookahead; 2 s by default, the paper's
   1 s with `pipeline annotate --seconds 1`), and along the spec's extra continuations
   (`SimGraph.prediction_offsets`), the state s_{t+1} there in the world extrapolated as far
   (control.agent.state.predicted_state), and ||y - p|| to the current waypoint;
   a chooser picks one, `choose(idx, k)` applies it (`decision(idx)`: the alternatives and the
   current states s_t together, for the run-time rule);
3. `advance()`: the reward of Eq. 1 at the current roots, then every root moves by its frame's
   delta and agents that finished an edge wait at its end node.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from graph.motion_graph import STANDING_SPEED
from mocap.errors import ConfigError

from ..agent.layout import StateSpec
from ..agent.state import alert, current_state, decision_states, predicted_state, set_patience
from ..world.geometry import Boxes, discs_hit_boxes
from ..world.model import crates_ahead
from ..world.navigator import Navigator
from ..world.reward import RewardTerms, RewardWeights, combine, reward_terms
from ..world.sight import enemy_sees_one, known_enemies, nearest_seen_enemy, noticed
from .choice import Alternatives
from .simgraph import SimGraph, _move

# Patience (waiting for a known enemy to go) applies, for an enemy that stands, only while more
# than this many meters of the agent's way ahead lie in known enemies' sight: where the planner
# found a way out of sight, walking it beats waiting, and a sentry that never leaves is walked
# round (docs/experiments.md). A moving enemy's view moves too: waiting for it can always pay.
PATIENCE_SEEN = 1.0
STILL_FOR = 10.0  # s an enemy has neither moved nor turned before it counts as standing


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
        self.known = np.zeros(a, dtype=np.uint64)  # bit e: the agent knows enemy e (sight.py)
        self.edge = np.full(a, -1, dtype=np.int64)  # edge being played (for recording decisions)
        self.standing = sim.standing_at(self.node)  # (A,) the agent's standing bit now
        self.stood = np.zeros(a, dtype=np.int64)  # (A,) frames it has stood for, on end
        self.j = 0
        self.navigator = Navigator(world, self.target, replan_every=replan_every, requery=True)
        self.snapshot = None
        self.waypoints = np.zeros((a, 2))
        self._ahead = self._halfway = None
        self._via: tuple[np.ndarray, ...] | None = None
        self._moved_at, self._headings = np.zeros(0), None  # Simulation._note_motion
        # Crate centres (C, 2) seen on the last StateSpec.crate_memory s of frames, oldest first.
        self._trail: deque[np.ndarray] = deque(maxlen=int(round(spec.crate_memory * sim.fps)) + 1)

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
        if snap.n_enemies:
            self._note_motion(snap)
            vis = noticed(snap, pos, aware=self.spec.aware)
            self.memory = nearest_seen_enemy(snap, pos, self.memory, visible=vis)
            if self.spec.uses_enemy:  # the planner routes round the enemies the agent knows
                self.known = known_enemies(snap, vis, self.known)
        if self.j == 0 or self.navigator.plan is None:
            self.waypoints = self.navigator.reset(t, pos, snap, self.known)
        else:
            self.waypoints = self.navigator.update(t, pos, snap, self.known)
        self.snapshot = snap
        self._ahead = self._halfway = None
        self._via = None
        if self.spec.crate_memory and snap.n_crates:
            self._trail.append(snap.crates.centers)
        waiting = np.flatnonzero(self.frame < 0)
        if len(waiting):
            nodes = self.node[waiting]
            single = self.sim.n_alts[nodes] == 1
            if single.any():
                self._take(waiting[single], np.zeros(int(single.sum()), dtype=np.int64))
            waiting = waiting[~single]
        return waiting

    def _note_motion(self, snap) -> None:
        """When each enemy was last seen moving or turning (the world's, not an agent's)."""
        if len(self._moved_at) != snap.n_enemies:
            self._moved_at = np.full(snap.n_enemies, -np.inf)
            self._headings = None
        moving = np.any(snap.enemy_velocity != 0, axis=1)
        if self._headings is not None:
            moving |= snap.enemy_heading != self._headings
        self._moved_at[moving] = self.t
        self._headings = snap.enemy_heading.copy()

    @property
    def ahead(self):
        """The current snapshot extrapolated over the graph's look-ahead (SimGraph.lookahead),
        shared by every decision this frame (with StateSpec.crate_memory, its crates predicted
        from what was seen of them: `_predicted`)."""
        if self._ahead is None:
            self._ahead = self._predicted(self.sim.lookahead)
        return self._ahead

    @property
    def halfway(self):
        """The current snapshot extrapolated over half the look-ahead (StateSpec.midway)."""
        if self._halfway is None:
            self._halfway = self._predicted(0.5 * self.sim.lookahead)
        return self._halfway

    def via(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The crates of the current snapshot extrapolated to k / (n + 1) of the look-ahead, k =
        1..n (as `_predicted`): centres (n, C, 2) m, half sizes (n, C, 2) m, headings (n, C) rad."""
        if self._via is None or len(self._via[0]) != n:
            crates = [
                self._predicted(k / (n + 1) * self.sim.lookahead).crates for k in range(1, n + 1)
            ]
            self._via = tuple(np.stack(a) for a in zip(*crates, strict=True))
        return self._via

    def _contact_on_way(self, root, nodes, rows, cols, s_pairs) -> None:
        """Set the contact component of predictions s_pairs (r W, D) of agents' rows (r,) (root
        (m, 3), nodes (m,)) and alternatives cols (r,) in place where the disc touches a crate at
        one of the StateSpec.contact_via places along the way (a walk past a wall's end or round
        a crate's corner can touch it and still end clear)."""
        n = self.spec.contact_via
        via = self.sim.prediction_via(self.spec.continuations, n)[nodes[rows], cols]  # (r,W,n,3)
        pts = _move(root[rows, None, None, :], via).reshape(-1, n, 3)
        hit = discs_hit_boxes(pts[..., :2], self.snapshot.agent_radius, Boxes(*self.via(n)))
        s_pairs[hit.any(axis=(1, 2)), self.spec.contact_index] = 1.0

    def _predicted(self, dt: float):
        """The current snapshot `dt` s on: extrapolated, its crates by what was seen of them over
        the last StateSpec.crate_memory s (control.world.model.crates_ahead)."""
        snap = self.snapshot
        if not self._trail or not snap.crate_velocity.any():
            return snap.extrapolate(dt)
        return snap.extrapolate(dt, crates_ahead(snap, dt, np.stack(self._trail)))

    def current_state(self, idx: np.ndarray) -> np.ndarray:
        """s_t (m, D) of agents idx (m,) now."""
        r = self.root[idx]
        alerted = self.alerted(idx) if self.spec.has_patience else None
        return current_state(
            self.spec,
            self.snapshot,
            r[:, :2],
            r[:, 2],
            self.standing[idx],
            self.memory[idx],
            alerted,
        )

    def alerted(self, idx: np.ndarray) -> np.ndarray:
        """(m,) bool: agents idx (m,) know an enemy is about (control.agent.state.alert) and
        waiting can pay: the enemy moved or turned within the last STILL_FOR s (its view will
        move again), or more than PATIENCE_SEEN m of their way ahead lies in known enemies'
        sight (where the planner found a way out of the sight of enemies that stand, walking it
        beats waiting)."""
        on = alert(self.snapshot, self.memory[idx])
        if not on.any():
            return on
        rows = np.flatnonzero(on)
        rows = rows[self.t - self._moved_at[self.memory[idx[rows]]] > STILL_FOR]
        if len(rows):
            seen = self.navigator.seen_ahead(idx[rows], self.root[idx[rows], :2])
            on[rows] = seen > PATIENCE_SEEN
        return on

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
        # Whether each prediction stands at the look-ahead (layouts with the standing bit only).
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
        if self.spec.has_contact and self.spec.contact_via and self.snapshot.n_crates:
            self._contact_on_way(root, nodes, rows, cols, s_pairs)
        if self.spec.has_patience:
            alerted = self.alerted(idx)  # (m,), mostly all False: no work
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
        stops = self.sim.prediction_stops(self.spec.continuations)[nodes]
        return Alternatives(idx, edges, valid, pred, states, dist, stops), s_now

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
        for name in (
            *("root", "node", "frame", "memory", "known", "edge", "waypoints"),
            *("standing", "stood"),
        ):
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
        self.stood = np.where(self.standing, self.stood + 1, 0)
        nxt = self.sim.frame_next[f]
        done = nxt < 0
        self.node = np.where(done, self.sim.frame_node[f], -1)
        self.frame = nxt
        self.j += 1
        return r, terms
