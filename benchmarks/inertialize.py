"""Transitions at run time: the graph's stored Kovar blend against inertialization (graph.inertia)
on evaluation runs, with and without foot locking.

    python benchmarks/inertialize.py --graph graph.npz full-s0.npz full-s1.npz full-s2.npz \
        [--scenes hide patrol] [--starts 1] [--halflife 0.1]

For each controller, scene and start node: the greedy evaluation's played frames as every output
makes them (graph.walk.synthesized), blended and inertialized, locked and not. Figures: the
largest joint jump (m) over the steps into, through and out of transitions, and over the whole
run; the planted-foot slide (m/s) by the graph's contact rule and by graph.quality.CHECK_RULE
(as quality_row measures a BVH); the largest joint second difference (m per frame^2: a pop is a
change of velocity) at transitions against the clips'; and the time of inertializing against
locking the same run. The source clips' figures come first. Needs a graph storing its
transition targets (format 4).
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]


def transition_steps(g, frames: np.ndarray) -> np.ndarray:
    """(T-1,) bool: steps t -> t+1 with frame t or t+1 in a transition edge (the departure
    frame, the blend or its target, and the step onto the arrival frame)."""
    from graph.motion_graph import TRANSITION

    tr = g.edge_kind[g.frame_edge[frames]] == TRANSITION
    return tr[1:] | tr[:-1]


def accels(world: np.ndarray) -> np.ndarray:
    """(T-2,) largest joint second difference (m per frame^2) at frames 1..T-2 of (T, J, 3)."""
    return np.linalg.norm(world[2:] - 2 * world[1:-1] + world[:-2], axis=-1).max(axis=-1)


def source_accels(g) -> np.ndarray:
    """accels of the source clips: frames whose neighbours are consecutive clip frames."""
    from graph.quality import natural_steps
    from mocap.skeleton import forward_kinematics

    _, world = forward_kinematics(g.skeleton, g.positions.astype(float), g.rotations.astype(float))
    nat = natural_steps(g)
    return accels(world)[nat[1:] & nat[:-1]]


def figures(g, frames, pos, rot) -> dict:
    """Largest joint jump (m) and second difference (m/frame^2) at transitions, the largest jump
    overall, planted slide (m/s) of one motion."""
    from graph.quality import jumps, motion_figures
    from mocap.skeleton import forward_kinematics

    _, world = forward_kinematics(g.skeleton, pos, rot)
    step = jumps(world)
    at = transition_steps(g, frames)
    acc = accels(world)[at[1:] | at[:-1]]
    got = motion_figures(g, pos, rot)
    return {
        "jump_tr": float(step[at].max(initial=0.0)),
        "jump_tr_p99": float(np.percentile(step[at], 99)) if at.any() else 0.0,
        "acc_tr": float(acc.max(initial=0.0)),
        "acc_tr_p99": float(np.percentile(acc, 99)) if acc.size else 0.0,
        "jump": float(step.max(initial=0.0)),
        "slide": got.get("slide_contacts", np.nan),
        "check": got.get("slide_check", np.nan),
    }


def best_time(fn, repeat: int) -> float:
    """Seconds of the fastest of `repeat` calls of fn()."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controllers", nargs="+")
    parser.add_argument("--graph", type=Path, required=True)
    parser.add_argument("--scenes", nargs="+", default=["hide", "patrol"])
    parser.add_argument("--starts", type=int, default=1)
    parser.add_argument("--halflife", type=float, default=0.1, help="seconds")
    parser.add_argument("--repeat", type=int, default=3, help="timings: best of this many")
    args = parser.parse_args(argv)

    from control.evaluate.runs import evaluate
    from control.evaluate.starts import start_nodes
    from control.learn.controller import Controller
    from control.world.scenes import load_scene
    from graph.footlock import lock_feet
    from graph.inertia import inertialize
    from graph.quality import source_figures
    from graph.walk import place_frames
    from pipeline.inputs import decision_graph

    sim = decision_graph(args.graph)
    g = sim.motion
    src = source_figures(g)
    rows = []
    for path in args.controllers:
        ctl = Controller.load(path, graph=sim)
        for scene_name in args.scenes:
            scene = load_scene(scene_name)
            for node in start_nodes(sim, args.starts):
                run = evaluate(ctl, sim, scene, node=int(node))
                frames = run.frames
                pos, rot = place_frames(g, frames, run.roots[:-1])
                ipos, irot, icon = inertialize(g, frames, pos, rot, args.halflife)
                motions = {
                    "blend": (pos, rot),
                    "inert": (ipos, irot),
                    "blend+lock": lock_feet(g, frames, pos, rot),
                    "inert+lock": lock_feet(g, frames, ipos, irot, contact=icon),
                }
                t_inert = best_time(partial(inertialize, g, frames, pos, rot), args.repeat)
                t_lock = best_time(partial(lock_feet, g, frames, pos, rot), args.repeat)
                kinds = g.edge_kind[g.frame_edge[frames]]
                n_tr = int(((kinds[1:] == 1) & (kinds[:-1] == 0)).sum())
                for name, (p, r) in motions.items():
                    rows.append(
                        {
                            "controller": Path(path).stem,
                            "scene": scene_name,
                            "start": int(node),
                            "frames": run.n_frames,
                            "transitions": n_tr,
                            "motion": name,
                            **figures(g, frames, p, r),
                            "inert_ms": 1e3 * t_inert,
                            "lock_ms": 1e3 * t_lock,
                        }
                    )
    table = pd.DataFrame(rows)
    pd.set_option("display.width", 250)
    acc = source_accels(g)
    print(
        f"source clips: largest natural jump {src['jump_max']:.4f} m, second difference max "
        f"{acc.max():.4f} (p99 {np.percentile(acc, 99):.4f}) m/frame^2, slide "
        f"{src['slide_contacts']:.4f} m/s (contact rule), {src['slide_check']:.4f} m/s (check)"
    )
    print(table.round(4).to_string(index=False))
    summary = table.groupby("motion", sort=False).agg(
        jump_tr_max=("jump_tr", "max"),
        jump_tr_mean=("jump_tr", "mean"),
        jump_tr_p99_mean=("jump_tr_p99", "mean"),
        acc_tr_max=("acc_tr", "max"),
        acc_tr_p99_mean=("acc_tr_p99", "mean"),
        jump_max=("jump", "max"),
        slide_mean=("slide", "mean"),
        slide_max=("slide", "max"),
        check_mean=("check", "mean"),
        check_max=("check", "max"),
    )
    print(f"\nper motion over {table.controller.nunique()} controllers x {len(args.scenes)} scenes")
    print(summary.round(4).to_string())
    per_frame = 1e3 * (table.inert_ms / table.frames).mean()
    print(
        f"\ninertializing a run: {table.inert_ms.mean():.1f} ms on average ({per_frame:.2f} us a "
        f"frame), locking its feet {table.lock_ms.mean():.1f} ms"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
