"""Run-time speed of the greedy controller: one decision, and agents kept at 30 fps real time.

    /work/venv/bin/python benchmarks/runtime.py [--graph graph.npz] [--controller controller.npz]
                                                [--agents 100,1000,2000,3000] [--frames 90]

1. Decision: the median cost for ONE agent at a branch point of everything the run-time rule does
   (Controller.decide): the current state s_t (shape-context bins + enemy bit), the
   prediction of every alternative at the look-ahead (root from the branch annotation, crates and
   the last seen enemy extrapolated, the predicted state), alpha(s_t) from the Eq. 3-4
   interpolator, Eq. 2 for every alternative and the argmax. Reference: the goal of 200 us.
   The scene is "hide" (the paper's Figure 2); the same median in "patrol" and "crate-push" is
   printed too. Also printed: the median of the first decision at each point, cold (after the
   frame's planning), which pays as well for what a frame computes once for all its decisions:
   the snapshot extrapolated over the look-ahead and the crate constants
   (control.world.geometry.box_frame).
2. Crowd: the mean time of one frame of a batched evaluation (control.evaluate.runs.batch:
   A agents of one controller in the scene "patrol", with world sampling, the shared planner,
   decisions and Eq. 1 reward) for several A; an A keeps real time at 30 fps when a frame takes
   under 1/30 s. Reference: the goal of 1000 agents.

Data: the Bandai Namco locomotion clips in ../shared/mocap/ (walk, run and turns, 20 of them when
no --graph is given: decision cost depends on the alternatives per branch point, not the graph's
size). The controller: --controller, else one with 200 random sample states (the default training
budget's count, in its state layout; interpolation cost depends on the number of samples and state
size only).
Times are medians of this process's CPU time (time.process_time: on a machine shared with other
jobs, wall time measures their load too); the wall-clock medians are printed beside them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/graph.py would shadow the
# `graph` package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
REPO = Path(__file__).resolve().parents[1]
BANDAI = REPO.parent / "shared" / "mocap" / "bandai-namco"
DECISION_GOAL_US = 200.0
AGENTS_GOAL = 1000


def _graph(path: str | None):
    from graph.build import build_graph
    from graph.io import load_graph
    from mocap.bvh import read_bvh
    from mocap.resample import resample

    if path:
        return load_graph(path)
    files = sorted(p for p in BANDAI.glob("*.bvh") if "wave" not in p.name)[::7][:20]
    return build_graph([resample(read_bvh(p), 30.0) for p in files]).graph


def _controller(path: str | None, sim):
    from control.agent.layout import TRAINING_SPEC
    from control.learn.controller import Controller, random_samples_controller

    if path:
        return Controller.load(path, graph=sim)
    # The layout `pipeline train` gives (4 rings, enemy, standing), 200 samples as its budget.
    return random_samples_controller(TRAINING_SPEC, 200, 0, graph_checksum=sim.checksum)


def decision_cost(ctl, sim, scene, repeats: int = 2000) -> tuple[float, float, int, float]:
    """Median CPU and wall microseconds of one decision for one agent, over the branch points met
    on a greedy run in `scene` (each timed `repeats` / points times); number of timings; and the
    median CPU microseconds of the first decision at each point, which also pays for what a frame
    computes once for all its decisions (the snapshot extrapolated over the look-ahead, crate
    constants)."""
    from control.evaluate.runs import evaluate
    from control.evaluate.starts import start_node
    from control.sim.simulation import Simulation

    run = evaluate(ctl, sim, scene, 600, node=start_node(sim))
    times, first = [], []
    per = max(1, repeats // max(len(run.decision_frame), 1))
    for j, node in zip(run.decision_frame, run.decision_node, strict=True):
        root = run.roots[j]
        s = Simulation(sim, scene.world, ctl.spec, scene.target, root, int(node), 1, j / sim.fps)
        idx = s.observe()
        if len(idx) == 0:
            continue
        for i in range(per):
            t, w = time.process_time(), time.perf_counter()
            ctl.decide(s, idx)
            times.append((time.process_time() - t, time.perf_counter() - w))
            if i == 0:
                first.append(times[-1][0])
    us = np.array(times) * 1e6
    return (
        float(np.median(us[:, 0])),
        float(np.median(us[:, 1])),
        len(us),
        float(np.median(first) * 1e6),
    )


def crowd_frame_time(ctl, sim, scene, agents: int, frames: int) -> float:
    """Mean CPU and wall seconds of one frame for `agents` agents in lock step (after 5 warm-up
    frames)."""
    from control.evaluate.runs import batch

    b = batch(ctl, sim, scene, agents, spread=2.0, seed=0)
    for _ in range(5):
        b.step()
    times = []
    for _ in range(frames):
        t, w = time.process_time(), time.perf_counter()
        b.step()
        times.append((time.process_time() - t, time.perf_counter() - w))
    # The mean, not the median: replanning (twice a second) and decision frames count in full.
    cpu, wall = np.mean(np.array(times), axis=0)
    return float(cpu), float(wall)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graph", help="graph.npz (default: built from 20 Bandai locomotion clips)")
    ap.add_argument("--controller", help="controller.npz (default: 200 random sample states)")
    ap.add_argument("--agents", default="100,1000,2000,3000", help="crowd sizes to time")
    ap.add_argument("--frames", type=int, default=90, help="frames timed per crowd size (3 s)")
    ap.add_argument("--scene", default="patrol", help="scene of the crowd (default patrol)")
    args = ap.parse_args()

    from control.sim.simgraph import SimGraph
    from control.world.scenes import load_scene

    g = _graph(args.graph)
    sim = SimGraph.from_graph(g)
    ctl = _controller(args.controller, sim)
    print(
        f"graph: {g.n_nodes} nodes, {len(g.branch_nodes)} branch points, up to "
        f"{sim.max_alternatives} alternatives; controller: {len(ctl.states)} samples, "
        f"state size {ctl.spec.dim}"
    )
    med, wall, n, cold = decision_cost(ctl, sim, load_scene("hide"))
    print(
        f"one decision, one agent (state + prediction + interpolation + choice): median "
        f"{med:.0f} us CPU ({wall:.0f} us wall) over {n} timings; goal {DECISION_GOAL_US:.0f} us "
        f"-> {DECISION_GOAL_US / med:.2f}x the goal's budget "
        f"({'meets' if med < DECISION_GOAL_US else 'misses'} it)"
    )
    print(
        f"first decision at a branch point, cold (with the frame's extrapolation over the "
        f"look-ahead and crate constants): median {cold:.0f} us CPU"
    )
    others = []
    for name in ("patrol", "crate-push"):  # the other scenes: more crates near, a moving enemy
        other, _, count, _ = decision_cost(ctl, sim, load_scene(name))
        others.append(f"{name} {other:.0f} us ({DECISION_GOAL_US / other:.2f}x, {count} timings)")
    print(f"the same decision in the other scenes (median, CPU): {'; '.join(others)}")
    scene = load_scene(args.scene)
    budget = 1.0 / scene.fps
    best = 0
    for a in (int(x) for x in args.agents.split(",")):
        ft, wall = crowd_frame_time(ctl, sim, scene, a, args.frames)
        if ft < budget:
            best = max(best, a)
        print(
            f"crowd of {a:5d} agents in {args.scene}: {ft * 1e3:7.2f} ms CPU per frame "
            f"({wall * 1e3:.2f} ms wall), {ft * 1e6 / a:6.1f} us per agent-frame, "
            f"{budget / ft:5.2f}x real time at {scene.fps:.0f} fps"
        )
    print(
        f"largest crowd timed that keeps real time: {best} agents; goal {AGENTS_GOAL} -> "
        f"{best / AGENTS_GOAL:.2f}x the goal"
    )


if __name__ == "__main__":
    main()
