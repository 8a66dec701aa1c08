"""Diagnostic (not part of the toolkit): can any path through a motion graph meet a scene's bar?

A beam search over the graph in a scene: at every branch point each kept agent is split into all
of its alternatives; after every frame the best B agents by (frames in collision or seen so far,
distance to the target) are kept. The world does not react to the agent, so this is exact for the
shipped scenes. Prints the first frame at which some agent is within 0.5 m of the target having
never collided nor been seen, and the closest such agent came.

    python docs/results/oracle.py bandai.npz crate-push 300
    python docs/results/oracle.py bandai.npz hide 1000
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from control.agent.layout import StateSpec
from control.evaluate.runs import DEFAULT_ARRIVE_RADIUS
from control.evaluate.starts import start_node
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.world.scenes import load_scene
from graph.io import load_graph


def _keep(s: Simulation, idx: np.ndarray) -> None:
    """Keep agents idx of `s` (private state of Simulation and its navigator)."""
    for name in ("root", "node", "frame", "memory", "edge", "waypoints", "standing"):
        setattr(s, name, getattr(s, name)[idx])
    nav = s.navigator
    for name in ("node", "waypoints", "reachable"):
        a = getattr(nav, name)
        if len(a) > int(idx.max()):
            setattr(nav, name, a[idx])


def search(g, scene, beam: int, frames: int | None = None) -> tuple[int | None, float, float]:
    """(first clean arrival frame or None, closest clean distance m, seconds taken)."""
    sim = SimGraph.from_graph(g)
    root = np.array([*scene.start, scene.start_heading], dtype=float)
    s = Simulation(sim, scene.world, StateSpec(), scene.target, root, start_node(sim), 1, 0.0)
    bad = np.zeros(1, dtype=int)
    closest, t0 = np.inf, time.perf_counter()
    for j in range(scene.frames if frames is None else frames):
        idx = s.observe()
        if len(idx):
            n = sim.n_alts[s.node[idx]]
            parents = np.repeat(idx, n - 1)
            k = np.concatenate([np.arange(1, m) for m in n]) if len(parents) else parents
            if len(parents):
                new = s._split(parents)
                bad = np.concatenate([bad, bad[parents]])
                s.choose(new, k)
            s.choose(idx, np.zeros(len(idx), dtype=np.int64))
        _, terms = s.advance()
        bad += terms.intersect.astype(int) + terms.seen.astype(int)
        d = np.hypot(*(s.root[:, :2] - scene.target).T)
        clean = bad == 0
        if clean.any():
            closest = min(closest, float(d[clean].min()))
            if np.any(clean & (d < DEFAULT_ARRIVE_RADIUS)):
                return j, closest, time.perf_counter() - t0
        if s.n_agents > beam:
            order = np.sort(np.lexsort((d, bad))[:beam])
            _keep(s, order)
            bad = bad[order]
    return None, closest, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graph")
    ap.add_argument("scene")
    ap.add_argument("beam", type=int, nargs="?", default=300)
    args = ap.parse_args()
    arrived, closest, secs = search(load_graph(args.graph), load_scene(args.scene), args.beam)
    print(
        f"{args.scene}: beam {args.beam}: clean arrival at frame {arrived}; "
        f"closest clean {closest:.2f} m ({secs:.0f} s)"
    )


if __name__ == "__main__":
    main()
