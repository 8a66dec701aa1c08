"""The live session (the paper's Figure 1 demo): one agent runs a scene while the user moves crates.

    session = LiveSession(controller, sim, "crate-push")   # sim: a SimGraph
    session.schedule(load_script("events.toml"))   # control.live.events
    for _ in range(600):
        rec = session.step()          # FrameRecord: what was played, the path, the timings
        joints = session.joints()     # (J, 3) m skeleton of the frame just played, in the world

The agent plays as in an evaluation run (Controller.decide at every branch point, the
shared planner replanning every `replan_every` s). Between frames the user can `move_crate(i,
(x, z), duration)` (crate i slides there in `duration` s, 0: it jumps, and stays; LiveWorld),
`block(i, ahead)` (crate i lands on the agent's planned path `ahead` m on), `set_target((x, z))`,
`pause()` / `resume()`, `restart()` and `load(scene)`; a change to the world or the target
replans at once. Clocks: `clock` s counts every frame stepped, paused or not (scripted events run
on it); `t` s is the world time of the scene run and stops while paused.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from graph.footlock import OnlineLock
from graph.inertia import OnlineInertia
from mocap.errors import ConfigError
from mocap.skeleton import forward_kinematics

from ..evaluate.runs import DEFAULT_ARRIVE_RADIUS
from ..evaluate.starts import start_node
from ..sim.episode import play
from ..sim.simgraph import SimGraph
from ..sim.simulation import Simulation
from ..world.planner import Plan
from ..world.reward import RewardWeights
from ..world.scenes import Scene, load_scene
from .events import DEFAULT_AHEAD, Event
from .world import LiveWorld, point_along

BLOCK_ROOM = 1.0  # m of free way a `block` leaves the agent, beyond the crate and agent radii
PATH_CHANGE = 0.25  # m: a plan whose polyline moves by more than this counts as a new path


@dataclass
class FrameRecord:
    """One stepped frame. clock / t s; root (3,) (x, z, heading) the frame was played from;
    frame: store frame played (-1 when paused); waypoint (2,), path (K, 2) m planned from the
    root; collide / seen: Eq. 1's I and F; decided: a branch point was decided this frame;
    decide_ms: its cost (state, prediction, alpha, goodness, choice); sim_ms: the whole frame's
    simulation including the decision; replanned: the plan is new this frame; events: the user
    actions applied at the start of this frame."""

    clock: float
    t: float
    root: np.ndarray
    frame: int
    waypoint: np.ndarray
    path: np.ndarray
    target: np.ndarray
    collide: bool = False
    seen: bool = False
    reward: float = 0.0
    decided: bool = False
    n_alternatives: int = 0
    decide_ms: float = 0.0
    sim_ms: float = 0.0
    replanned: bool = False
    paused: bool = False
    events: list = field(default_factory=list)


class LiveSession:
    """One agent, one controller, one scene at a time, stepped frame by frame with user input.

    controller: control.learn.controller.Controller (trained on `sim`); sim: the motion graph
    (poses come from the frame store of its MotionGraph, `sim.motion`); scene: Scene or a scene
    name / path.
    hold_crates: pushed crates wait for the user (see LiveWorld). node: start node (default
    control.evaluate.starts.start_node). Every frame's record is kept in `records` (cleared on
    restart / scene switch unless keep_records). foot_lock, inertial: how `joints` finishes the
    frame played (planted feet locked; transitions inertialized, graph.inertia).
    """

    def __init__(
        self,
        controller,
        sim: SimGraph,
        scene: Scene | str | os.PathLike,
        *,
        replan_every: float = 0.5,
        arrive_radius: float = DEFAULT_ARRIVE_RADIUS,
        hold_crates: bool = False,
        node: int | None = None,
        weights: RewardWeights = RewardWeights(),  # noqa: B008 (frozen dataclass)
        keep_records: bool = True,
        foot_lock: bool = True,
        inertial: bool = False,
    ):
        self.controller = controller
        self.sim = sim
        controller.check_graph(sim)
        self.replan_every = float(replan_every)
        self.arrive_radius = float(arrive_radius)
        self.hold_crates = bool(hold_crates)
        self.weights = weights
        self.keep_records = keep_records
        self.node0 = start_node(sim) if node is None else int(node)
        self._own = sim.motion.root_states()  # (N, 3) each stored frame's root in its own frame
        self._pelvis = sim.motion.skeleton.pelvis
        # Planted feet locked frame by frame in `joints()` of the frame just played.
        self._lock = OnlineLock(sim.motion) if foot_lock else None
        # Transitions inertialized frame by frame (graph.inertia.OnlineInertia) before the lock.
        self._inertia = OnlineInertia(sim.motion) if inertial else None
        self._locked: tuple[FrameRecord | None, np.ndarray] | None = None
        self.clock_frames = 0
        self.paused = False
        self.queue: list[Event] = []
        self.records: list[FrameRecord] = []
        self.fired: list[tuple[float, float, Event]] = []  # (clock, world t, event) applied
        self.restarts = -1
        self.load(scene)

    # --- the scene and the agent -------------------------------------------------------------
    def load(self, scene: Scene | str | os.PathLike) -> None:
        """Switch to another scene (by Scene, shipped name or path) and restart in it."""
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.restart()

    def restart(self) -> None:
        """Back to the scene's start: the scene's own crates and target, the agent at its start."""
        self.world = LiveWorld(self.scene.world, self.hold_crates)
        self.target = np.asarray(self.scene.target, dtype=float).copy()
        root = np.array([*self.scene.start, self.scene.start_heading], dtype=float)
        self.simulation = Simulation(
            self.sim,
            self.world,
            self.controller.spec,
            self.target,
            root,
            self.node0,
            1,
            0.0,
            self.weights,
            self.replan_every,
        )
        self.reached_at: float | None = None
        self._replan_now = False
        self._plan_seen: Plan | None = None
        self.last: FrameRecord | None = None
        if self._lock is not None:
            self._lock.reset()
        if self._inertia is not None:
            self._inertia.reset()
        self._locked = None
        if not self.keep_records:
            self.records = []
        self.restarts += 1

    @property
    def fps(self) -> float:
        return self.sim.fps

    @property
    def clock(self) -> float:
        """Session clock, seconds (every frame stepped, paused or not)."""
        return self.clock_frames / self.sim.fps

    @property
    def t(self) -> float:
        """World time of the scene run, seconds."""
        return self.simulation.t

    @property
    def root(self) -> np.ndarray:
        """(3,) the agent's root (x, z, heading) now (before the next frame is played)."""
        return self.simulation.root[0].copy()

    @property
    def plan(self) -> Plan | None:
        return self.simulation.navigator.plan

    def current_path(self) -> np.ndarray:
        """(K, 2) the planned path from the agent now: its waypoint, then the plan to the goal."""
        nav = self.simulation.navigator
        pos = self.simulation.root[0, :2]
        if nav.plan is None:
            return np.array([pos, self.target])
        if len(nav.node) == 0 or nav.node[0] < 0:
            return nav.plan.path(pos)
        pts = [pos, nav.waypoints[0]]
        n = int(nav.node[0])
        for _ in range(nav.plan.n_nodes):  # succ is a shortest-path tree: at most N steps
            if n <= 0:
                break
            n = int(nav.plan.succ[n])
            pts.append(nav.plan.nodes[n])
        line = np.array(pts)
        keep = np.r_[True, np.any(np.diff(line, axis=0) != 0, axis=1)]
        return line[keep]

    # --- user actions ------------------------------------------------------------------------
    def crate_index(self, crate: int | str) -> int:
        """Index of a crate given by index or name (ConfigError if there is none)."""
        crates = self.world.crates
        if isinstance(crate, str):
            names = [c.name for c in crates]
            if crate in names:
                return names.index(crate)
            raise ConfigError(f"scene {self.scene.name}: no crate named {crate!r}")
        if not 0 <= int(crate) < len(crates):
            raise ConfigError(
                f"scene {self.scene.name}: no crate {crate} (it has {len(crates)} crates)"
            )
        return int(crate)

    def move_crate(self, crate: int | str, to, duration: float = 0.0) -> None:
        """Crate (index or name) slides to (x, z) m in `duration` s from now; replans at once."""
        i = self.crate_index(crate)
        self.world.move_crate(i, to, self.t, duration)
        self._replan_now = True

    def block(self, crate: int | str, ahead: float = DEFAULT_AHEAD, duration: float = 0.0):
        """Move the crate onto the agent's current path, `ahead` m along it, as an adversary, not
        a cheat: never over the target (at most the crate's half diagonal + the agent's radius +
        0.3 m short of the path's end) and never onto the agent (at least that + BLOCK_ROOM from
        it). Returns the crate's new centre (x, z), or None when the agent is too near the target
        to leave room for both (the crate stays where it is)."""
        i = self.crate_index(crate)
        path = self.current_path()
        length = float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0
        clear = 0.5 * math.hypot(*self.world.crates[i].size) + self.world.agent_radius + 0.3
        near, far = clear + BLOCK_ROOM, length - clear
        if far < near:
            return None
        to = point_along(path, min(max(ahead, near), far))
        self.move_crate(i, to, duration)
        return to

    def set_target(self, to) -> None:
        """A new target (x, z) m; replans at once."""
        self.target = np.asarray(to, dtype=float).reshape(2).copy()
        self.simulation.target = self.target
        self.simulation.navigator.target = self.target
        self.reached_at = None
        self._replan_now = True

    def pause(self) -> None:
        self.paused = True

    def resume(self) -> None:
        self.paused = False

    def toggle_pause(self) -> None:
        self.paused = not self.paused

    def schedule(self, events) -> None:
        """Queue timed events (session clock) to be applied as the clock reaches them; checks
        first that every scene they switch to exists and every crate they name is there."""
        events = sorted(events, key=lambda e: e.t)
        self.check(events)
        self.queue = sorted([*self.queue, *events], key=lambda e: e.t)

    def check(self, events) -> None:
        """ConfigError naming the event if a crate or scene it refers to does not exist."""
        scene = self.scene
        for i, e in enumerate(events):
            where = f"event {i} ({e.action} at {e.t:g} s)"
            if e.action == "scene":
                try:
                    scene = load_scene(e.scene)
                except ConfigError as exc:
                    raise ConfigError(f"{where}: {exc}") from None
            elif e.action in ("move", "block"):
                names = [c.name for c in scene.world.crates]
                ok = e.crate in names if isinstance(e.crate, str) else 0 <= e.crate < len(names)
                if not ok:
                    raise ConfigError(
                        f"{where}: scene {scene.name} has no crate {e.crate!r} "
                        f"(crates: {', '.join(repr(n) for n in names) or 'none'})"
                    )

    def apply(self, event: Event) -> None:
        """Apply one user action now."""
        a = event.action
        if a == "move":
            self.move_crate(event.crate, event.to, event.duration)
        elif a == "block":
            self.block(event.crate, event.ahead, event.duration)
        elif a == "target":
            self.set_target(event.to)
        elif a == "pause":
            self.pause()
        elif a == "resume":
            self.resume()
        elif a == "toggle-pause":
            self.toggle_pause()
        elif a == "restart":
            self.restart()
        elif a == "scene":
            self.load(event.scene)
        self.fired.append((self.clock, self.t, event))

    # --- the loop ----------------------------------------------------------------------------
    def step(self) -> FrameRecord:
        """Apply due events, then play one frame (unless paused); returns its record (clock and
        t are those at the start of the frame, when the events were applied)."""
        due = []
        while self.queue and self.queue[0].t <= self.clock + 1e-9:
            ev = self.queue.pop(0)
            self.apply(ev)
            due.append(ev)
        rec = self._paused_record(due) if self.paused else self._play(due)
        self.clock_frames += 1
        self.last = rec
        self.records.append(rec)
        return rec

    def _paused_record(self, due) -> FrameRecord:
        s = self.simulation
        last = self.last
        path = self.current_path() if last is None else last.path
        replanned = False
        if self._replan_now and s.j > 0:
            # The user moved a crate or the target while paused: show the new plan at once.
            s.waypoints = s.navigator.reset(s.t, s.root[:, :2], self.world.at(s.t))
            path, replanned = self.current_path(), True
            self._replan_now = False
        return FrameRecord(
            clock=self.clock,
            t=s.t,
            root=s.root[0].copy() if last is None else last.root,
            frame=-1 if last is None else last.frame,
            waypoint=s.waypoints[0].copy() if len(s.waypoints) else self.target.copy(),
            path=path,
            target=self.target.copy(),
            replanned=replanned,
            paused=True,
            events=due,
        )

    def _play(self, due) -> FrameRecord:
        s = self.simulation
        t0 = time.perf_counter()
        # The user changed the world (or a crate the user shoved is still sliding): plan from the
        # crates as they are now, before observing, so this frame's waypoints already see them.
        sliding = s.t <= self.world.settle + 0.5 / self.sim.fps
        if (self._replan_now or sliding) and s.j > 0:
            s.navigator.reset(s.t, s.root[:, :2], self.world.at(s.t))
        self._replan_now = False
        got: dict = {"decided": False, "n_alts": 0, "decide_ms": 0.0}

        def decide(idx: np.ndarray) -> None:
            t1 = time.perf_counter()
            alts, _, k = self.controller.decide(s, idx)
            s.choose(idx, k)
            got.update(decide_ms=1e3 * (time.perf_counter() - t1), decided=True)
            got["n_alts"] = int(alts.valid[0].sum())

        def before(j: int) -> None:
            got.update(plan=s.navigator.plan, root=s.root[0].copy(), frame=int(s.frame[0]))
            got.update(waypoint=s.waypoints[0].copy(), path=self.current_path(), t=s.t)

        def after(j: int, r: np.ndarray, terms) -> None:
            got.update(r=r, terms=terms)

        play(s, 1, decide, before, after)
        sim_ms = 1e3 * (time.perf_counter() - t0)
        decided, n_alts, decide_ms = got["decided"], got["n_alts"], got["decide_ms"]
        plan, root, frame, t = got["plan"], got["root"], got["frame"], got["t"]
        waypoint, path, r, terms = got["waypoint"], got["path"], got["r"], got["terms"]
        replanned = plan is not self._plan_seen
        self._plan_seen = plan
        if self.reached_at is None and np.hypot(*(root[:2] - self.target)) <= self.arrive_radius:
            self.reached_at = t
        return FrameRecord(
            clock=self.clock,
            t=t,
            root=root,
            frame=frame,
            waypoint=waypoint,
            path=path,
            target=self.target.copy(),
            collide=bool(terms.intersect[0]),
            seen=bool(terms.seen[0]),
            reward=float(r[0]),
            decided=decided,
            n_alternatives=n_alts,
            decide_ms=decide_ms,
            sim_ms=sim_ms,
            replanned=replanned,
            events=due,
        )

    def joints(self, record: FrameRecord | None = None) -> np.ndarray:
        """(J, 3) world joint positions (m) of a record's frame (default: the last one played),
        for the last one played with transitions inertialized (graph.inertia.OnlineInertia,
        when asked) and planted feet locked (graph.footlock.OnlineLock)."""
        rec = self.last if record is None else record
        if rec is None or rec.frame < 0:
            f, root = int(self.sim.alt_start[self.node0, 0]), self.root
        else:
            f, root = rec.frame, rec.root
        if (self._lock is None and self._inertia is None) or rec is not self.last:
            return pose_at(self.sim.motion, self._own, f, root)
        if self._locked is None or self._locked[0] is not rec:  # each frame finished once
            pos, rot = pose_at(self.sim.motion, self._own, f, root, local=True)
            contact = None
            if self._inertia is not None:
                pos, rot, contact = self._inertia.step(f, pos, rot)
            if self._lock is not None:
                pos, rot = self._lock.step(f, pos, rot, contact)
            self._locked = (rec, forward_kinematics(self.sim.motion.skeleton, pos, rot)[1])
        return self._locked[1]

    def run(self, n_frames: int, on_frame=None) -> list[FrameRecord]:
        """Step n_frames frames; on_frame(session, record) after each. Returns their records."""
        out = []
        for _ in range(int(n_frames)):
            rec = self.step()
            out.append(rec)
            if on_frame is not None:
                on_frame(self, rec)
        return out

    # --- summaries ---------------------------------------------------------------------------
    def summary(self, records: list[FrameRecord] | None = None) -> dict:
        """Collisions, sightings, arrival and timing figures over records (default: all)."""
        recs = [r for r in (self.records if records is None else records) if not r.paused]
        sim_ms = np.array([r.sim_ms for r in recs]) if recs else np.zeros(1)
        dec = np.array([r.decide_ms for r in recs if r.decided])
        return {
            "frames": len(recs),
            "collision_frames": int(sum(r.collide for r in recs)),
            "seen_frames": int(sum(r.seen for r in recs)),
            "mean_reward": float(np.mean([r.reward for r in recs])) if recs else 0.0,
            "reached_at": self.reached_at,
            "decisions": int(len(dec)),
            "sim_ms_median": float(np.median(sim_ms)),
            "decide_ms_median": float(np.median(dec)) if len(dec) else 0.0,
            "replans": int(self.simulation.navigator.replans),
        }


def pose_at(graph, own_roots: np.ndarray, frame: int, root, local: bool = False):
    """(J, 3) world joint positions of store frame `frame` moved rigidly so its root (x, z,
    heading) is `root`, or with `local` its local positions (J, 3) and rotations (J, 4);
    own_roots (N, 3) = graph.root_states() (computed once by the caller)."""
    from graph.blend import move_frames

    own = own_roots[frame]
    theta = float(root[2] - own[2])
    c, s = math.cos(theta), math.sin(theta)
    x0 = root[0] - (c * own[0] + s * own[1])
    z0 = root[1] - (-s * own[0] + c * own[1])
    pos, rot = move_frames(
        graph.positions[frame],
        graph.rotations[frame],
        graph.skeleton.pelvis,
        np.array([theta, x0, z0]),
    )
    if local:
        return pos, rot
    _, world = forward_kinematics(graph.skeleton, pos, rot)
    return world
